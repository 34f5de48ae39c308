//! Model parameters (all SI), their flat ROS 2 parameter names, ranges and presets.
//!
//! `FlyParams::paper()` is the defended set (Table I of the paper plus the calibrated values the
//! paper does not give; see `docs/model.md`, "Calibration"); `FlyParams::preset("fig9")` the
//! strongest alternative; `FlyParams::preset("test_device")` Section IV's test device (the wings
//! coupled through the central link, the right pivot grounded; docs/model.md "Presets"). `validate()` checks every value and that the linkage stays clear of its
//! singularity over the whole operating range.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::calibrate::Preset;
use crate::kinematics;

/// Transmission link lengths of eq. (1) (Fig. 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Linkage {
    /// Coupler from the power actuator tip to the wing lever [m].
    pub l1_m: f64,
    /// Link L2 [m] (only L2 - L4 matters, Section II).
    pub l2_m: f64,
    /// Wing lever L3 [m].
    pub l3_m: f64,
    /// Link L4 [m].
    pub l4_m: f64,
}

/// A piezoelectric bimorph actuator (Table I).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Actuator {
    /// Actuator mass [kg] (Table I; its kinetic energy is neglected, Section III).
    pub mass_kg: f64,
    /// Free (unloaded) tip displacement amplitude +-delta [m] (Table I).
    pub range_m: f64,
    /// Equivalent linear stiffness k [N/m] (Table I, eq. 6).
    pub stiffness_n_per_m: f64,
    /// Blocked force F_b [N] (Table I): the force over the full peak-to-peak free stroke,
    /// F_b = k * 2 * range (see `docs/model.md`, "Drive").
    pub blocked_force_n: f64,
}

/// The operating range the stand drives the actuators over (Sections II-IV: +-300 um, +-100 um).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatingRange {
    /// Largest |offset| + amplitude of the power actuator's unloaded command delta1 [m].
    pub power_max_m: f64,
    /// Largest |delta2|, |delta3| of the control actuators [m].
    pub control_max_m: f64,
}

/// Wing inertia and geometry (eqs. 10, 17).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wing {
    /// Inertia about the stroke axis when the chord lies along it (psi = 0, wing vertical) [kg m^2].
    pub j_yy_kg_m2: f64,
    /// Inertia about the stroke axis when the wing lies flat (psi = 90 deg) [kg m^2];
    /// a thin plate has J_zz = J_yy + J_xx >= J_yy.
    pub j_zz_kg_m2: f64,
    /// Spanwise radius of the centre of pressure from the wing base [m] (paper: ~10.7 mm).
    pub r_cp_m: f64,
}

/// Quasi-steady aerodynamic constants (eqs. 12-15).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aero {
    /// Normal-force coefficient amplitude a in C_N = a sin(alpha) (eq. 12).
    pub a: f64,
    /// Tangential-force coefficient amplitude b in C_T = b cos^2(2 alpha) (eq. 13).
    pub b: f64,
    /// Force constant c in F = c * theta_dot^2 * C (eqs. 14-15), c = rho/2 * int r^2 chord dr [kg m].
    pub c_kg_m: f64,
}

/// Where the wing bases sit relative to the body's centre of mass (REP-103 body axes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// Wing bases' x (toward the head) [m].
    pub wing_base_x_m: f64,
    /// Wing bases' |y|: the left base is at +y, the right at -y [m].
    pub wing_base_y_m: f64,
    /// Wing bases' z (dorsal) [m].
    pub wing_base_z_m: f64,
}

/// How the one power actuator drives both wings through the central link (docs/model.md,
/// "One power actuator, two wings"). The defaults are today's per-wing model: each wing is the
/// paper's one-sided system of eq. (18), driven by the whole actuator, independent of the other.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coupling {
    /// sigma: the share of the power actuator's force, stiffness and damping (eqs. 5-7) each
    /// wing's transmission takes in the symmetric stroke [-]. 1 (default): each wing driven by the
    /// whole actuator (the paper's one-sided model, Section III); 0.5: one actuator on the central
    /// link drives both transmissions (the mechanism, Fig. 2).
    pub power_wing_share: f64,
    /// rho: stiffness and damping of the central link's differential (rocking) mode, in which
    /// the two couplers' ends move apart along delta1, relative to its common mode [-]. 1
    /// (default): no cross-stiffness, the two sides independent; large: the rigid central link of
    /// the paper's kinematics (both couplers at one delta1); 0: a central link free to rock
    /// (equal forces on both couplers).
    pub central_link_rocking_ratio: f64,
    /// Lateral compliance of the central link, 1 / k_lat [m/N] (Section IV, Table II: "the lateral
    /// stiffness of the transmission is not infinite"). 0 (default): laterally rigid, as the
    /// kinematics assume, so a control actuator cannot move the opposite wing through it.
    pub central_link_lateral_compliance_m_per_n: f64,
    /// 1: the right wing's pivot is attached to ground (Section IV's test device: one control
    /// actuator, on the left) and delta3 is ignored; 0 (default): it rides on the right control
    /// actuator.
    pub right_pivot_grounded: f64,
}

impl Default for Coupling {
    fn default() -> Self {
        Coupling {
            power_wing_share: 1.0,
            central_link_rocking_ratio: 1.0,
            central_link_lateral_compliance_m_per_n: 0.0,
            right_pivot_grounded: 0.0,
        }
    }
}

impl Coupling {
    /// Whether the two wings are independent one-sided systems (no cross-stiffness, laterally
    /// rigid central link): the per-wing integration of `dynamics` applies exactly.
    pub fn wings_independent(&self) -> bool {
        self.central_link_rocking_ratio == 1.0
            && self.central_link_lateral_compliance_m_per_n == 0.0
    }

    /// Whether delta3 moves the right pivot (false: grounded, delta3 ignored).
    pub fn right_pivot_moves(&self) -> bool {
        self.right_pivot_grounded == 0.0
    }
}

/// Losses and departures from the ideal stand the paper names but does not quantify (Section IV:
/// "over-estimation of the power actuator force and displacement ... debris and epoxy in the
/// flexure gaps"). Neutral by default; ready for a calibration against the measurements.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Losses {
    /// Fraction of the nominal force k_act * delta1_cmd (eq. 5), hence of the free displacement,
    /// the power actuator delivers [-]; 1 (default): nominal.
    pub power_force_factor: f64,
    /// Torsional stiffness of the transmission's flexures lumped in wing space about
    /// theta_w = 0 [N m/rad] (neglected in Section III); 0 (default): none.
    pub flexure_stiffness_n_m_per_rad: f64,
    /// Viscous loss of the transmission's flexures in wing space [N m s/rad]; 0 (default): none.
    pub flexure_damping_n_m_s_per_rad: f64,
}

impl Default for Losses {
    fn default() -> Self {
        Losses {
            power_force_factor: 1.0,
            flexure_stiffness_n_m_per_rad: 0.0,
            flexure_damping_n_m_s_per_rad: 0.0,
        }
    }
}

/// Every parameter of the fly model, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlyParams {
    /// Transmission geometry, eq. (1).
    pub linkage: Linkage,
    /// Power actuator (Table I), shared by both wings.
    pub power: Actuator,
    /// Power actuator's equivalent damping b_act [N s/m] (eq. 7).
    pub power_damping_n_s_per_m: f64,
    /// Control actuators delta2 (left) and delta3 (right) (Table I).
    pub control: Actuator,
    /// Range the stand drives the actuators over.
    pub operating: OperatingRange,
    /// Wing inertia and centre of pressure.
    pub wing: Wing,
    /// Aerodynamic constants.
    pub aero: Aero,
    /// Body geometry.
    pub body: Body,
    /// Default fixed integration step [s] (RK4; see `docs/model.md`, "Step size").
    pub step_s: f64,
    /// How the power actuator and the central link couple the two wings (default: independent).
    #[serde(default)]
    pub coupling: Coupling,
    /// Losses of the built stand (default: none).
    #[serde(default)]
    pub losses: Losses,
}

/// Bad parameters, found at load time.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// A value is NaN or infinite.
    #[error("parameter `{name}` = {value} is not finite")]
    NonFinite { name: &'static str, value: f64 },
    /// A value lies outside its allowed range.
    #[error("parameter `{name}` = {value} is out of range {range}")]
    OutOfRange {
        name: &'static str,
        value: f64,
        range: String,
    },
    /// A flat parameter name that the model does not know.
    #[error("unknown model parameter `{name}` (known: {known})")]
    Unknown { name: String, known: String },
    /// A flat parameter map lacks a required parameter.
    #[error("missing model parameter `{name}`")]
    Missing { name: &'static str },
    /// No preset of that name.
    #[error("unknown parameter preset `{name}` (available: {available})")]
    UnknownPreset { name: String, available: String },
    /// The operating range exceeds what the actuator can do (Table I).
    #[error("parameter `{name}` = {value} exceeds the actuator's range `{limit_name}` = {limit}")]
    ExceedsActuator {
        name: &'static str,
        value: f64,
        limit_name: &'static str,
        limit: f64,
    },
    /// The linkage has no solution or passes its singularity inside the operating range.
    #[error(
        "linkage (L1..L4 = {l_m:?} m) fails inside the operating range \
         (|delta1| <= {power_max_m} m, |delta2| <= {control_max_m} m): {source}"
    )]
    Linkage {
        l_m: [f64; 4],
        power_max_m: f64,
        control_max_m: f64,
        source: kinematics::KinematicsError,
    },
}

/// One flat (ROS 2 parameter) name with its allowed range.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    /// Flat name, e.g. `l1_m`.
    pub name: &'static str,
    /// Lower bound.
    pub min: f64,
    /// Whether `min` itself is excluded.
    pub min_exclusive: bool,
    /// Upper bound (inclusive).
    pub max: f64,
    /// One-line description with the unit.
    pub doc: &'static str,
}

impl ParamSpec {
    fn check(&self, value: f64) -> Result<(), ParamError> {
        if !value.is_finite() {
            return Err(ParamError::NonFinite {
                name: self.name,
                value,
            });
        }
        let low_ok = if self.min_exclusive {
            value > self.min
        } else {
            value >= self.min
        };
        if !low_ok || value > self.max {
            return Err(ParamError::OutOfRange {
                name: self.name,
                value,
                range: self.range_text(),
            });
        }
        Ok(())
    }

    /// The range as text, e.g. `(0, 0.01]`.
    pub fn range_text(&self) -> String {
        format!(
            "{}{}, {}]",
            if self.min_exclusive { "(" } else { "[" },
            self.min,
            self.max
        )
    }
}

macro_rules! flat_params {
    ($( $name:literal => $($field:ident).+ , $min:expr, $excl:expr, $max:expr, $doc:literal; )*) => {
        /// Every model parameter by flat name, in declaration order.
        pub const PARAMETERS: &[ParamSpec] = &[
            $( ParamSpec { name: $name, min: $min, min_exclusive: $excl, max: $max, doc: $doc } ),*
        ];
        fn flat_get(p: &FlyParams, name: &str) -> Option<f64> {
            match name { $( $name => Some(p.$($field).+), )* _ => None }
        }
        fn flat_mut<'a>(p: &'a mut FlyParams, name: &str) -> Option<&'a mut f64> {
            match name { $( $name => Some(&mut p.$($field).+), )* _ => None }
        }
    };
}

flat_params! {
    "l1_m" => linkage.l1_m, 0.0, true, 0.01, "link L1 [m] (eq. 1)";
    "l2_m" => linkage.l2_m, 0.0, true, 0.01, "link L2 [m] (eq. 1)";
    "l3_m" => linkage.l3_m, 0.0, true, 0.01, "link L3 [m] (eq. 1)";
    "l4_m" => linkage.l4_m, 0.0, true, 0.01, "link L4 [m] (eq. 1)";
    "power_mass_kg" => power.mass_kg, 0.0, false, 0.01, "power actuator mass [kg] (Table I)";
    "power_range_m" => power.range_m, 0.0, true, 0.005, "power actuator free displacement +- [m] (Table I)";
    "power_stiffness_n_per_m" => power.stiffness_n_per_m, 0.0, true, 1.0e6, "power actuator stiffness k_act [N/m] (Table I)";
    "power_blocked_force_n" => power.blocked_force_n, 0.0, true, 100.0, "power actuator blocked force F_b [N] (Table I)";
    "power_damping_n_s_per_m" => power_damping_n_s_per_m, 0.0, false, 100.0, "power actuator damping b_act [N s/m] (eq. 7)";
    "control_mass_kg" => control.mass_kg, 0.0, false, 0.01, "control actuator mass [kg] (Table I)";
    "control_range_m" => control.range_m, 0.0, true, 0.005, "control actuator free displacement +- [m] (Table I)";
    "control_stiffness_n_per_m" => control.stiffness_n_per_m, 0.0, true, 1.0e6, "control actuator stiffness [N/m] (Table I)";
    "control_blocked_force_n" => control.blocked_force_n, 0.0, true, 100.0, "control actuator blocked force [N] (Table I)";
    "operating_power_max_m" => operating.power_max_m, 0.0, true, 0.005, "largest |offset|+amplitude of delta1 driven [m]";
    "operating_control_max_m" => operating.control_max_m, 0.0, false, 0.005, "largest |delta2|, |delta3| driven [m]";
    "wing_j_yy_kg_m2" => wing.j_yy_kg_m2, 0.0, true, 1.0e-6, "wing inertia, chord along the stroke axis [kg m^2] (eq. 10)";
    "wing_j_zz_kg_m2" => wing.j_zz_kg_m2, 0.0, true, 1.0e-6, "wing inertia, wing flat [kg m^2] (eq. 10)";
    "wing_r_cp_m" => wing.r_cp_m, 0.0, true, 0.1, "radius of the centre of pressure [m] (eq. 17)";
    "aero_a" => aero.a, 0.0, false, 20.0, "normal-force coefficient a (eq. 12)";
    "aero_b" => aero.b, 0.0, false, 20.0, "tangential-force coefficient b (eq. 13)";
    "aero_c_kg_m" => aero.c_kg_m, 0.0, false, 1.0e-5, "aerodynamic force constant c [kg m] (eqs. 14-15)";
    "body_wing_base_x_m" => body.wing_base_x_m, -0.05, false, 0.05, "wing bases' x from the centre of mass [m]";
    "body_wing_base_y_m" => body.wing_base_y_m, 0.0, false, 0.05, "wing bases' |y| from the centre of mass [m]";
    "body_wing_base_z_m" => body.wing_base_z_m, -0.05, false, 0.05, "wing bases' z from the centre of mass [m]";
    "step_s" => step_s, 0.0, true, 1.0e-3, "fixed RK4 step [s]";
    "power_wing_share" => coupling.power_wing_share, 0.0, true, 1.0, "share of the power actuator's force, stiffness and damping each wing takes [-] (1: one-sided eq. 18 per wing; 0.5: one actuator for both)";
    "central_link_rocking_ratio" => coupling.central_link_rocking_ratio, 0.0, true, RHO_MAX, "central link's differential over common-mode stiffness [-] (1: wings independent; large: rigid link)";
    "central_link_lateral_compliance_m_per_n" => coupling.central_link_lateral_compliance_m_per_n, 0.0, false, 1.0e-3, "central link's lateral compliance 1/k_lat [m/N] (0: rigid; Table II)";
    "right_pivot_grounded" => coupling.right_pivot_grounded, 0.0, false, 1.0, "right wing pivot grounded, delta3 ignored [-] (1: Section IV) or on its control actuator (0)";
    "power_force_factor" => losses.power_force_factor, 0.0, true, 2.0, "fraction of the nominal power force k_act delta1_cmd delivered [-] (eq. 5; Section IV)";
    "flexure_stiffness_n_m_per_rad" => losses.flexure_stiffness_n_m_per_rad, 0.0, false, 1.0e-3, "transmission flexure stiffness in wing space [N m/rad] (Section IV)";
    "flexure_damping_n_m_s_per_rad" => losses.flexure_damping_n_m_s_per_rad, 0.0, false, 1.0e-5, "transmission flexure damping in wing space [N m s/rad] (Section IV)";
}

/// Largest `central_link_rocking_ratio`: the differential mode oscillates sqrt(rho) times faster
/// than the common one, and the coupled integration sub-steps to resolve it (20x the common mode
/// here); the test device's Table II strokes move by at most 1.1 deg from rho = 100 to 400.
pub const RHO_MAX: f64 = 400.0;

/// Names of the presets `FlyParams::preset` knows.
pub const PRESETS: &[&str] = &[
    Preset::Paper.name(),
    Preset::Fig9.name(),
    Preset::TestDevice.name(),
];

/// The Section IV test device's coupling (`Preset::TestDevice`, docs/model.md "Presets"): the
/// `paper` wings with their calibrated common mode (sigma = 1), a rigid central link, its lateral
/// compliance, the right pivot grounded.
pub const TEST_DEVICE_COUPLING: Coupling = Coupling {
    power_wing_share: 1.0,
    central_link_rocking_ratio: 100.0,
    central_link_lateral_compliance_m_per_n: 2.5e-4,
    right_pivot_grounded: 1.0,
};

/// Table I: power actuator free displacement, +-415 um (the drive's and the plans' largest
/// |delta1| = amplitude + |offset|).
pub const TABLE_I_POWER_LIMIT_M: f64 = 415e-6;
/// Table I: control actuator free displacement, +-110 um (largest |delta2|, |delta3|).
pub const TABLE_I_CONTROL_LIMIT_M: f64 = 110e-6;

impl FlyParams {
    /// The defended parameter set: Table I, the paper's linkage and r_cp, and the calibrated
    /// J_yy, J_zz, b_act, c (re-run with `flystand reproduce --calibrate`).
    pub fn paper() -> Self {
        FlyParams {
            linkage: Linkage {
                l1_m: 400e-6,
                l2_m: 300e-6,
                l3_m: 300e-6,
                l4_m: 450e-6,
            },
            power: Actuator {
                mass_kg: 143e-6,
                range_m: TABLE_I_POWER_LIMIT_M,
                stiffness_n_per_m: 514.0,
                blocked_force_n: 0.430,
            },
            power_damping_n_s_per_m: CALIBRATED_PAPER.b_act,
            control: Actuator {
                mass_kg: 41e-6,
                range_m: TABLE_I_CONTROL_LIMIT_M,
                stiffness_n_per_m: 2094.0,
                blocked_force_n: 0.473,
            },
            operating: OperatingRange {
                power_max_m: 300e-6,
                control_max_m: 100e-6,
            },
            wing: Wing {
                j_yy_kg_m2: CALIBRATED_PAPER.j_yy,
                j_zz_kg_m2: CALIBRATED_PAPER.j_yy * CALIBRATED_PAPER.j_ratio,
                r_cp_m: 10.7e-3,
            },
            aero: Aero {
                a: 3.4,
                b: 0.4,
                c_kg_m: CALIBRATED_PAPER.c,
            },
            body: Body {
                wing_base_x_m: 0.0,
                wing_base_y_m: 0.7e-3,
                wing_base_z_m: 0.0,
            },
            step_s: 1.0e-4,
            coupling: Coupling::default(),
            losses: Losses::default(),
        }
    }

    /// A named preset: `paper` (defended) or `fig9` (fits the resonance shift of Fig. 9 and
    /// Table III better at the cost of physical plausibility; see `docs/model.md`).
    pub fn preset(name: &str) -> Result<Self, ParamError> {
        Preset::from_name(name).map(Preset::params)
    }

    /// Checks every value against its range, the operating range against Table I, the wing
    /// inertias against the thin-plate bound, and the linkage over the whole operating range.
    pub fn validate(&self) -> Result<(), ParamError> {
        for spec in PARAMETERS {
            let value = flat_get(self, spec.name).unwrap_or(f64::NAN);
            spec.check(value)?;
        }
        let grounded = self.coupling.right_pivot_grounded;
        if grounded != 0.0 && grounded != 1.0 {
            return Err(ParamError::OutOfRange {
                name: "right_pivot_grounded",
                value: grounded,
                range: "{0, 1} (0: on the control actuator, 1: grounded)".into(),
            });
        }
        for (name, value, limit_name, limit) in [
            (
                "operating_power_max_m",
                self.operating.power_max_m,
                "power_range_m",
                self.power.range_m,
            ),
            (
                "operating_control_max_m",
                self.operating.control_max_m,
                "control_range_m",
                self.control.range_m,
            ),
        ] {
            if value > limit {
                return Err(ParamError::ExceedsActuator {
                    name,
                    value,
                    limit_name,
                    limit,
                });
            }
        }
        if self.wing.j_zz_kg_m2 < self.wing.j_yy_kg_m2 {
            return Err(ParamError::OutOfRange {
                name: "wing_j_zz_kg_m2",
                value: self.wing.j_zz_kg_m2,
                range: format!(
                    "[wing_j_yy_kg_m2 = {}, 1e-6] (thin plate: J_zz = J_yy + J_xx)",
                    self.wing.j_yy_kg_m2
                ),
            });
        }
        kinematics::check_operating_range(
            &self.linkage,
            self.operating.power_max_m,
            self.operating.control_max_m,
        )
        .map_err(|source| ParamError::Linkage {
            l_m: [
                self.linkage.l1_m,
                self.linkage.l2_m,
                self.linkage.l3_m,
                self.linkage.l4_m,
            ],
            power_max_m: self.operating.power_max_m,
            control_max_m: self.operating.control_max_m,
            source,
        })
    }

    /// All parameters by flat name (the ROS 2 parameter names of the plant node).
    pub fn to_flat(&self) -> BTreeMap<String, f64> {
        PARAMETERS
            .iter()
            .map(|s| {
                (
                    s.name.to_string(),
                    flat_get(self, s.name).unwrap_or(f64::NAN),
                )
            })
            .collect()
    }

    /// Builds parameters from a complete flat map (every name of `PARAMETERS` required, no
    /// unknown names), then validates them.
    pub fn from_flat(map: &BTreeMap<String, f64>) -> Result<Self, ParamError> {
        for spec in PARAMETERS {
            if !map.contains_key(spec.name) {
                return Err(ParamError::Missing { name: spec.name });
            }
        }
        Self::paper().with_overrides(map)
    }

    /// Copies these parameters with some flat names overridden, then validates them.
    pub fn with_overrides(mut self, map: &BTreeMap<String, f64>) -> Result<Self, ParamError> {
        for (name, value) in map {
            match flat_mut(&mut self, name) {
                Some(slot) => *slot = *value,
                None => {
                    return Err(ParamError::Unknown {
                        name: name.clone(),
                        known: PARAMETERS
                            .iter()
                            .map(|s| s.name)
                            .collect::<Vec<_>>()
                            .join(", "),
                    })
                }
            }
        }
        self.validate()?;
        Ok(self)
    }

    /// Power actuator force amplitude per metre of unloaded command: F = k_act * delta1 (eq. 5),
    /// so the +-300 um drive is F_0 = 154 mN, i.e. F_b * 300 / (2 * 415) (see `docs/model.md`).
    pub fn force_per_command_n_per_m(&self) -> f64 {
        self.power.stiffness_n_per_m
    }
}

/// The four calibrated values (output of `calibrate::calibrate`, pasted here and checked by a test).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibratedSet {
    /// J_yy [kg m^2].
    pub j_yy: f64,
    /// J_zz / J_yy.
    pub j_ratio: f64,
    /// b_act [N s/m].
    pub b_act: f64,
    /// Aerodynamic c [kg m].
    pub c: f64,
}

impl CalibratedSet {
    /// These values applied to a parameter set.
    pub fn apply(&self, mut p: FlyParams) -> FlyParams {
        p.wing.j_yy_kg_m2 = self.j_yy;
        p.wing.j_zz_kg_m2 = self.j_yy * self.j_ratio;
        p.power_damping_n_s_per_m = self.b_act;
        p.aero.c_kg_m = self.c;
        p
    }

    /// The values read back from a parameter set.
    pub fn of(p: &FlyParams) -> Self {
        CalibratedSet {
            j_yy: p.wing.j_yy_kg_m2,
            j_ratio: p.wing.j_zz_kg_m2 / p.wing.j_yy_kg_m2,
            b_act: p.power_damping_n_s_per_m,
            c: p.aero.c_kg_m,
        }
    }
}

/// Defended calibration (`paper`): J_zz/J_yy fixed by the thin-plate wing geometry.
pub const CALIBRATED_PAPER: CalibratedSet = CalibratedSet {
    j_yy: 6.033413165539672e-11,
    j_ratio: 1.05,
    b_act: 0.281760053765803,
    c: 2.440666439233809e-9,
};

/// Alternative calibration (`fig9`): J_zz/J_yy free, Fig. 9 resonances weighted strongly; lands
/// on a 3x lighter wing damped almost only by the air.
pub const CALIBRATED_FIG9: CalibratedSet = CalibratedSet {
    j_yy: 1.9132460011728414e-11,
    j_ratio: 1.0010158856817806,
    b_act: 0.003687540371164453,
    c: 3.031929856411694e-9,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_set_is_valid_and_round_trips_through_flat_names() {
        let p = FlyParams::paper();
        p.validate().expect("paper set valid");
        let flat = p.to_flat();
        assert_eq!(flat.len(), PARAMETERS.len());
        assert_eq!(FlyParams::from_flat(&flat).expect("from_flat"), p);
    }

    #[test]
    fn every_preset_is_valid() {
        for name in PRESETS {
            FlyParams::preset(name)
                .expect("preset")
                .validate()
                .expect("valid");
        }
        assert!(matches!(
            FlyParams::preset("nope"),
            Err(ParamError::UnknownPreset { .. })
        ));
    }

    #[test]
    fn bad_values_name_the_parameter_value_and_range() {
        let mut p = FlyParams::paper();
        p.linkage.l3_m = -1e-4;
        let e = p.validate().unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("l3_m") && text.contains("-0.0001") && text.contains("(0, 0.01]"),
            "{text}"
        );
        let mut p = FlyParams::paper();
        p.aero.c_kg_m = f64::NAN;
        assert!(matches!(
            p.validate(),
            Err(ParamError::NonFinite {
                name: "aero_c_kg_m",
                ..
            })
        ));
        let mut p = FlyParams::paper();
        p.wing.j_zz_kg_m2 = 0.5 * p.wing.j_yy_kg_m2;
        assert!(matches!(
            p.validate(),
            Err(ParamError::OutOfRange {
                name: "wing_j_zz_kg_m2",
                ..
            })
        ));
    }

    #[test]
    fn missing_and_unknown_flat_names_are_errors() {
        let mut flat = FlyParams::paper().to_flat();
        flat.remove("l1_m");
        assert_eq!(
            FlyParams::from_flat(&flat),
            Err(ParamError::Missing { name: "l1_m" })
        );
        let mut extra = BTreeMap::new();
        extra.insert("l9_m".to_string(), 1.0);
        assert!(matches!(
            FlyParams::paper().with_overrides(&extra),
            Err(ParamError::Unknown { .. })
        ));
    }

    #[test]
    fn operating_range_beyond_table_one_is_rejected() {
        let mut p = FlyParams::paper();
        p.operating.power_max_m = 500e-6;
        assert!(matches!(
            p.validate(),
            Err(ParamError::ExceedsActuator {
                name: "operating_power_max_m",
                ..
            })
        ));
    }

    #[test]
    fn linkage_through_its_singularity_is_rejected_at_load_time() {
        // Full Table I range (+-415 um with +-110 um) takes this linkage past its toggle.
        let mut p = FlyParams::paper();
        p.operating.power_max_m = 415e-6;
        p.operating.control_max_m = 110e-6;
        let e = p.validate().unwrap_err();
        assert!(matches!(e, ParamError::Linkage { .. }), "{e}");
        // A linkage that cannot be assembled at all.
        let mut p = FlyParams::paper();
        p.linkage.l1_m = 50e-6;
        assert!(matches!(p.validate(), Err(ParamError::Linkage { .. })));
    }
}
