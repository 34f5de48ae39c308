//! Every parameter of `fly_plant`: its own table ([`Params`], the core's [`PlantConfig`] plus the
//! preset and lockstep) and the model's `model.<flat name>` parameters, declared by fly_model's
//! table ([`fly_model::params::PARAMETERS`]: name, range, doc with unit) with the preset's values
//! as defaults.

use std::collections::BTreeMap;

use fly_model::{params::PARAMETERS, FlyParams, Preset};

use super::PlantConfig;
use crate::params::{parse_names, ParamSpec, ParamValues, SettingsError, WAIT_FOR_DESCRIPTION};

/// The node's name (and executable).
pub const NODE_NAME: &str = "fly_plant";

/// `lockstep_wait_for` default: the plant's input comes from the drive.
pub const WAIT_FOR_DEFAULT: &str = "fly_drive";
/// Prefix of the model parameters.
pub const MODEL_PREFIX: &str = "model.";

crate::param_table! {
    /// The plant's own parameters (the `model.*` ones come from fly_model's table).
    pub struct Params {
        /// rate of wing_angle and wing_forces, on the drive's stand clock
        publish_rate_hz: f64 = 2000.0, unit("Hz"), range(1.0, 100_000.0);
        /// std of Gaussian noise on the reported wing angles (video tracking)
        tracking_noise_rad: f64 = 0.0, unit("rad"), range(0.0, 0.5);
        /// seed of the tracking noise
        noise_seed: u64 = 0, range(0.0, i64::MAX as f64);
        /// fly_model preset the model.* defaults come from (paper | fig9 | test_device)
        model_preset: String = "paper";
        lockstep_wait_for: String = WAIT_FOR_DEFAULT, describe(WAIT_FOR_DESCRIPTION);
    }
}

// The plant core's settings: these parameters.
crate::param_config!(Params => PlantConfig {
    publish_rate_hz,
    tracking_noise_rad,
    noise_seed,
});

/// Every parameter of the node: [`Params`], then `model.<flat name>` for each of fly_model's
/// parameters, defaults from `preset`.
pub fn param_specs(preset: &FlyParams) -> Vec<ParamSpec> {
    let mut v = Params::param_specs();
    let flat = preset.to_flat();
    for s in PARAMETERS {
        v.push(
            ParamSpec::f64(
                &format!("{MODEL_PREFIX}{}", s.name),
                flat.get(s.name).copied().unwrap_or(f64::NAN),
            )
            .unit(unit_of(s.doc))
            .range(s.min, s.max)
            .describe(s.doc),
        );
    }
    v
}

/// The unit in a fly_model doc line (`"... [N/m] (Table I)"` -> `N/m`), `-` if none.
fn unit_of(doc: &str) -> &str {
    match (doc.find('['), doc.find(']')) {
        (Some(a), Some(b)) if b > a => &doc[a + 1..b],
        _ => "-",
    }
}

/// The preset `model_preset` names.
pub fn preset_of(values: &ParamValues) -> Result<Preset, SettingsError> {
    Preset::from_name(&values.string("model_preset")?)
        .map_err(|e| SettingsError::Conflict(format!("parameter `model_preset`: {e}")))
}

/// Settings checked before any DDS endpoint exists.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The model.
    pub model: FlyParams,
    /// Rates and noise.
    pub plant: PlantConfig,
    /// The preset named.
    pub preset: Preset,
    /// Nodes waited for before any input is taken (`lockstep_wait_for`).
    pub wait_for: Vec<String>,
}

impl Settings {
    /// From resolved parameters; the model's own checks (exclusive bounds, linkage over the
    /// operating range, Table I) name the parameter.
    pub fn from_params(values: &ParamValues) -> Result<Settings, SettingsError> {
        let preset = preset_of(values)?;
        let mut flat = BTreeMap::new();
        for s in PARAMETERS {
            flat.insert(
                s.name.to_string(),
                values.f64(&format!("{MODEL_PREFIX}{}", s.name))?,
            );
        }
        let model = FlyParams::from_flat(&flat)
            .map_err(|e| SettingsError::Conflict(format!("model parameters (model.*): {e}")))?;
        let p = Params::from_params(values)?;
        p.check_ranges()?;
        let plant = p.config();
        plant
            .validate()
            .map_err(|e| SettingsError::Conflict(e.to_string()))?;
        Ok(Settings {
            model,
            plant,
            preset,
            wait_for: parse_names(&p.lockstep_wait_for),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_the_cores_and_the_presets() {
        let mut values = ParamValues::default();
        for s in param_specs(&FlyParams::paper()) {
            values.set(&s.name, s.default);
        }
        let s = Settings::from_params(&values).unwrap();
        assert_eq!(s.plant, PlantConfig::default());
        assert_eq!(s.model, FlyParams::paper());
        assert_eq!(s.preset, Preset::Paper);
        values.set(
            "model_preset",
            crate::params::ParamValue::Str("nope".into()),
        );
        let e = Settings::from_params(&values).unwrap_err().to_string();
        assert!(e.contains("model_preset"), "{e}");
    }

    #[test]
    fn units_come_from_the_model_docs() {
        assert_eq!(unit_of("stiffness [N/m] (Table I)"), "N/m");
        assert_eq!(unit_of("a ratio"), "-");
    }
}
