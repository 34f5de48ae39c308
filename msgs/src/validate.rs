//! Validation of received messages: NaN and infinity are rejected with the field's path
//! (`left.force_n.x`, `position[2]`), and a few structural rules (parallel arrays of equal
//! length). Range checks are the receiving node's job. The per-field walk is generated.

/// Why a received message is rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Invalid {
    /// A floating-point field is NaN or infinite.
    #[error("field `{field}` is {value}; it must be a finite number")]
    NotFinite {
        /// Path of the field, `left.force_n.x` or `position[2]`.
        field: String,
        /// The value.
        value: f64,
    },
    /// Arrays that must be parallel have different lengths.
    #[error(
        "field `{field}` has {len} elements; it must have {expected} (as `{reference}`){empty}"
    )]
    Length {
        /// The array with the wrong length.
        field: String,
        /// Its length.
        len: usize,
        /// The length required.
        expected: usize,
        /// The array it must match.
        reference: String,
        /// `" or 0"` where an empty array is allowed.
        empty: &'static str,
    },
    /// An index into a parallel array is past its end.
    #[error(
        "field `{field}` is {value}; it must be less than {limit} (the length of `{reference}`)"
    )]
    Index {
        /// The index field, `applied_at[1]`.
        field: String,
        /// Its value.
        value: u64,
        /// The length it must stay below.
        limit: usize,
        /// The array it indexes.
        reference: String,
    },
}

/// A message that can check itself on receipt.
pub trait Validate {
    /// Checks every float below this value; paths are prefixed with `prefix`.
    fn validate_fields(&self, prefix: &str) -> Result<(), Invalid>;

    /// Rejects NaN/inf (naming the field) and broken structure.
    fn validate(&self) -> Result<(), Invalid> {
        self.validate_fields("")
    }
}

fn path(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

#[doc(hidden)]
pub fn finite(value: f64, prefix: &str, name: &str) -> Result<(), Invalid> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Invalid::NotFinite {
            field: path(prefix, name),
            value,
        })
    }
}

#[doc(hidden)]
pub fn finite_each(
    values: impl Iterator<Item = f64>,
    prefix: &str,
    name: &str,
) -> Result<(), Invalid> {
    for (i, value) in values.enumerate() {
        if !value.is_finite() {
            return Err(Invalid::NotFinite {
                field: format!("{}[{i}]", path(prefix, name)),
                value,
            });
        }
    }
    Ok(())
}

#[doc(hidden)]
pub fn nested<T: Validate>(value: &T, prefix: &str, name: &str) -> Result<(), Invalid> {
    value.validate_fields(&path(prefix, name))
}

#[doc(hidden)]
pub fn nested_each<'a, T: Validate + 'a>(
    values: impl Iterator<Item = &'a T>,
    prefix: &str,
    name: &str,
) -> Result<(), Invalid> {
    for (i, v) in values.enumerate() {
        v.validate_fields(&format!("{}[{i}]", path(prefix, name)))?;
    }
    Ok(())
}

/// Structural rules of particular types (called by the generated `validate`).
pub mod structure {
    use super::Invalid;
    use crate::fly::ActuatorSamples;
    use crate::sensor_msgs::JointState;

    fn same_len(
        field: &str,
        len: usize,
        reference: &str,
        expected: usize,
        empty_ok: bool,
    ) -> Result<(), Invalid> {
        if len == expected || (empty_ok && len == 0) {
            Ok(())
        } else {
            Err(Invalid::Length {
                field: field.to_string(),
                len,
                expected,
                reference: reference.to_string(),
                empty: if empty_ok { " or 0" } else { "" },
            })
        }
    }

    /// `position`, `velocity`, `effort` each empty or as long as `name`.
    pub fn sensor_msgs_joint_state(m: &JointState) -> Result<(), Invalid> {
        let n = m.name.len();
        same_len("position", m.position.len(), "name", n, true)?;
        same_len("velocity", m.velocity.len(), "name", n, true)?;
        same_len("effort", m.effort.len(), "name", n, true)
    }

    /// `delta2_m` and `delta3_m` as long as `delta1_m`; `applied_at` as long as
    /// `applied_command_stamps`, each offset inside the block (less than `delta1_m`'s length).
    pub fn fly_msgs_actuator_samples(m: &ActuatorSamples) -> Result<(), Invalid> {
        let n = m.delta1_m.len();
        same_len("delta2_m", m.delta2_m.len(), "delta1_m", n, false)?;
        same_len("delta3_m", m.delta3_m.len(), "delta1_m", n, false)?;
        same_len(
            "applied_at",
            m.applied_at.len(),
            "applied_command_stamps",
            m.applied_command_stamps.len(),
            false,
        )?;
        for (i, &at) in m.applied_at.iter().enumerate() {
            if at as usize >= n {
                return Err(Invalid::Index {
                    field: format!("applied_at[{i}]"),
                    value: at.into(),
                    limit: n,
                    reference: "delta1_m".to_string(),
                });
            }
        }
        Ok(())
    }
}
