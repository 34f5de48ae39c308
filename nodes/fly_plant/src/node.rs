//! The `fly_plant` DDS shell: `drive/samples` in, `wing_angle` (JointState) and `wing_forces`
//! out, around the pure [`crate::core::Plant`]. The model parameters are ROS parameters
//! `model.<flat name>` (fly_model's flat list), their defaults those of `model_preset`.
//!
//! The output is a function of the sample stream only: stamps are the drive's stand time. A gap
//! in the sample index is held through by the core, counted and logged; a plant (re)started
//! mid-stream starts at rest-equilibrium on the first block it receives; a stream that jumps
//! back (the drive restarted) restarts the plant.
//!
//! Lockstep (docs/stand-time.md): blocks are taken in stamp order up to the drive's progress
//! ([`fly_node::lockstep::Intake`]); the node's progress is the last sample of the last block
//! integrated.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::Context as _;
use fly_model::{params::PARAMETERS, FlyParams, Preset};
use fly_msgs::{
    fly::{ActuatorSamples, WingForces},
    sensor_msgs::JointState,
    topics,
};
use fly_node::{
    diagnostics::{Diagnostics, Level},
    lockstep::{self, Intake, Link, Progress},
    topic::LogLimiter,
    FlyNode, NodeConfig, ParamSpec, ParamValues,
};

use crate::core::PlantConfig;

/// The stage and its messages live in `fly_cores` (`cores/`).
pub use crate::core::stage::{
    block_end_ns, joint_state, wing_forces, Counts, RotationRates, Stepper, FRAME_ID, JOINT_NAMES,
};

/// The node's name (and executable).
pub const NODE_NAME: &str = "fly_plant";
/// `lockstep_wait_for` default: the plant's input comes from the drive.
pub const WAIT_FOR_DEFAULT: &str = "fly_drive";
/// Prefix of the model parameters.
pub const MODEL_PREFIX: &str = "model.";

/// The parameters, model defaults from `preset`.
pub fn param_specs(preset: &FlyParams) -> Vec<ParamSpec> {
    let d = PlantConfig::default();
    let mut v = vec![
        ParamSpec::f64("publish_rate_hz", d.publish_rate_hz)
            .unit("Hz")
            .range(1.0, 100_000.0)
            .describe("rate of wing_angle and wing_forces, on the drive's stand clock"),
        ParamSpec::f64("tracking_noise_rad", d.noise_std_rad)
            .unit("rad")
            .range(0.0, 0.5)
            .describe("std of Gaussian noise on the reported wing angles (video tracking)"),
        ParamSpec::i64("noise_seed", d.seed as i64)
            .range(0.0, i64::MAX as f64)
            .describe("seed of the tracking noise"),
        ParamSpec::string("model_preset", Preset::Paper.name())
            .describe("fly_model preset the model.* defaults come from (paper | fig9)"),
        lockstep::wait_for_spec(WAIT_FOR_DEFAULT),
    ];
    let flat = preset.to_flat();
    for s in PARAMETERS {
        let (unit, _) = unit_of(s.doc);
        v.push(
            ParamSpec::f64(
                &format!("{MODEL_PREFIX}{}", s.name),
                flat.get(s.name).copied().unwrap_or(f64::NAN),
            )
            .unit(unit)
            .range(s.min, s.max)
            .describe(s.doc),
        );
    }
    v
}

/// The unit in a fly_model doc line (`"... [N/m] (Table I)"` -> `N/m`), `-` if none.
fn unit_of(doc: &str) -> (&str, &str) {
    match (doc.find('['), doc.find(']')) {
        (Some(a), Some(b)) if b > a => (&doc[a + 1..b], doc),
        _ => ("-", doc),
    }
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
    pub fn from_params(p: &ParamValues) -> anyhow::Result<Settings> {
        let preset = Preset::from_name(&p.string("model_preset")?)
            .map_err(|e| anyhow::anyhow!("parameter `model_preset`: {e}"))?;
        let mut flat = BTreeMap::new();
        for s in PARAMETERS {
            flat.insert(
                s.name.to_string(),
                p.f64(&format!("{MODEL_PREFIX}{}", s.name))?,
            );
        }
        let model = FlyParams::from_flat(&flat)
            .map_err(|e| anyhow::anyhow!("model parameters (model.*): {e}"))?;
        let plant = PlantConfig {
            publish_rate_hz: p.f64("publish_rate_hz")?,
            noise_std_rad: p.f64("tracking_noise_rad")?,
            seed: p.i64("noise_seed")? as u64,
        };
        plant.validate()?;
        Ok(Settings {
            model,
            plant,
            preset,
            wait_for: lockstep::parse_names(&p.string(lockstep::WAIT_FOR)?),
        })
    }
}

/// Parse, resolve and check everything; no DDS yet. Resolves twice when `model_preset` is not
/// `paper`, so that the model defaults are the preset's.
pub fn configure(args: Option<Vec<String>>) -> anyhow::Result<(NodeConfig, Settings)> {
    let build = |preset: &FlyParams| {
        let mut b = fly_node::NodeBuilder::new(NODE_NAME).params(param_specs(preset));
        if let Some(a) = &args {
            b = b.args(a.clone());
        }
        b.configure()
    };
    let mut config = build(&Preset::Paper.params())?;
    let preset = Preset::from_name(&config.params.string("model_preset")?)
        .map_err(|e| anyhow::anyhow!("parameter `model_preset`: {e}"))?;
    if preset != Preset::Paper {
        config = build(&preset.params())?;
    }
    let settings = Settings::from_params(&config.params)?;
    Ok((config, settings))
}

/// Runs the node until SIGINT/SIGTERM.
pub async fn run(mut node: FlyNode, settings: Settings) -> anyhow::Result<()> {
    log::info!(
        "plant: model preset {}, wing_angle at {} Hz, tracking noise {} rad, waits for {:?}",
        settings.preset,
        settings.plant.publish_rate_hz,
        settings.plant.noise_std_rad,
        settings.wait_for
    );
    let wait_for = settings.wait_for.clone();
    let mut stepper =
        Stepper::new(settings.model, settings.plant).context("plant configuration")?;
    let samples = node.subscription::<ActuatorSamples>(&topics::DRIVE_SAMPLES)?;
    let angle_pub = node.publisher::<JointState>(&topics::WING_ANGLE)?;
    let forces_pub = node.publisher::<WingForces>(&topics::WING_FORCES)?;
    let mut link = Link::new(&mut node)?;
    link.tracker.reading([samples.topic()]);
    let mut intake: Intake<ActuatorSamples> =
        Intake::new(wait_for, vec![samples.topic().to_string()], 0);
    let diagnostics = Diagnostics::start(&mut node)?;
    let shutdown = node.shutdown();
    let mut limiter = LogLimiter::new(Duration::from_secs(1));
    let mut diag_tick = tokio::time::interval(Duration::from_secs(1));
    let mut publish_errors: u64 = 0;
    // Progress: the last sample integrated, and the last stamp on each output.
    // Before any input: just before the first sample, so the allowance reaches block 0's end
    // (docs/stand-time.md, fly_drive).
    let mut done_ns: i64 = fly_msgs::stand_time::EPOCH_NS - 1;
    let mut last = [0i64; 2];
    let outputs = [
        angle_pub.topic().to_string(),
        forces_pub.topic().to_string(),
    ];
    let progress = |done_ns: i64, last: &[i64; 2], injected: u64| Progress {
        stamp_ns: done_ns,
        last_stamps: outputs.iter().cloned().zip(last.iter().copied()).collect(),
        injected,
        ..Progress::default()
    };
    link.publish(progress(done_ns, &last, 0))?;
    loop {
        tokio::select! {
            biased;
            _ = shutdown.wait() => break,
            r = link.recv() => {
                r.context("stand/progress subscription closed")?;
            }
            r = samples.recv() => {
                let (block, info) = r.context("drive/samples subscription closed")?;
                let stamp = block.header.stamp.to_nanos();
                intake.arrive(&mut link.tracker, lockstep::source_of(&info), 0, Some(stamp), block);
            }
            _ = diag_tick.tick() => {
                publish_diag(&diagnostics, &stepper.counts, publish_errors, &intake.missing(&link.tracker));
                let _ = link.republish();
                continue;
            }
        }
        for taken in intake.take(&link.tracker) {
            let (msgs, note) = stepper.push(&taken.msg);
            if let Some(n) = note {
                limiter.log(log::Level::Warn, n);
            }
            for (js, wf) in msgs {
                last = [js.header.stamp.to_nanos(), wf.header.stamp.to_nanos()];
                if angle_pub.publish(js).is_err() | forces_pub.publish(wf).is_err() {
                    publish_errors += 1;
                }
            }
            if let Some(end) = block_end_ns(&taken.msg) {
                done_ns = done_ns.max(end);
            }
        }
        if let Err(e) = link.publish(progress(done_ns, &last, intake.injected())) {
            limiter.log(log::Level::Warn, format_args!("stand/progress: {e}"));
        }
    }
    log::info!(
        "fly_plant stopped cleanly after {} blocks",
        stepper.counts.blocks
    );
    Ok(())
}

fn publish_diag(d: &Diagnostics, c: &Counts, publish_errors: u64, missing: &[String]) {
    let waiting = format!("waiting for the progress of {}", missing.join(", "));
    let (level, msg) = if !missing.is_empty() {
        (Level::Ok, waiting.as_str())
    } else if c.blocks == 0 {
        (Level::Ok, "waiting for drive/samples")
    } else if c.gaps > 0 || c.model_failures > 0 || c.rejected_blocks > 0 {
        (
            Level::Warn,
            "running; input gaps, rejected blocks or model failures seen",
        )
    } else {
        (Level::Ok, "running")
    };
    d.set_status(level, msg);
    d.set_value("blocks", c.blocks.to_string());
    d.set_value("gaps", c.gaps.to_string());
    d.set_value("samples_missing", c.samples_missing.to_string());
    d.set_value("stale_blocks", c.stale_blocks.to_string());
    d.set_value("rejected_blocks", c.rejected_blocks.to_string());
    d.set_value("model_failures", c.model_failures.to_string());
    d.set_value("restarts", c.restarts.to_string());
    d.set_value("publish_errors", publish_errors.to_string());
}

#[cfg(test)]
mod tests {
    use super::*;
    use fly_msgs::{stand_time, std_msgs::Header};

    fn settings() -> Settings {
        let specs = param_specs(&FlyParams::paper());
        let p = fly_node::params::resolve(&specs, &[], &[], "/fly/fly_plant", NODE_NAME, NODE_NAME)
            .expect("defaults");
        Settings::from_params(&p).expect("valid")
    }

    fn block(first: u64, n: usize, d2: f64) -> ActuatorSamples {
        let fs = 10_000.0;
        let d1 = (0..n)
            .map(|i| 300e-6 * (std::f64::consts::TAU * 80.0 * (first as f64 + i as f64) / fs).sin())
            .collect();
        ActuatorSamples {
            header: Header {
                stamp: stand_time::of_sample(first, fs),
                frame_id: String::new(),
            },
            sample_rate_hz: fs,
            first_index: first,
            delta1_m: d1,
            delta2_m: vec![d2; n],
            delta3_m: vec![-d2; n],
            ..Default::default()
        }
    }

    #[test]
    fn every_model_parameter_is_declared_with_the_preset_default() {
        let s = settings();
        assert_eq!(s.model, FlyParams::paper());
        let fig9 = FlyParams::preset("fig9").expect("fig9");
        let specs = param_specs(&fig9);
        let p = fly_node::params::resolve(&specs, &[], &[], "/fly/fly_plant", NODE_NAME, NODE_NAME)
            .expect("defaults");
        assert_eq!(Settings::from_params(&p).expect("valid").model, fig9);
        assert_eq!(
            specs
                .iter()
                .filter(|s| s.name.starts_with(MODEL_PREFIX))
                .count(),
            PARAMETERS.len()
        );
    }

    #[test]
    fn a_bad_model_parameter_is_named() {
        let specs = param_specs(&FlyParams::paper());
        let a = fly_node::args::RosArgs::parse("--ros-args -p model.l1_m:=0.0".split(' '))
            .expect("args");
        let p = fly_node::params::resolve(
            &specs,
            &[],
            &a.params,
            "/fly/fly_plant",
            NODE_NAME,
            NODE_NAME,
        )
        .expect("in declared range");
        let e = Settings::from_params(&p).unwrap_err().to_string();
        assert!(e.contains("l1_m"), "{e}");
    }

    #[test]
    fn blocks_become_joint_states_and_forces_stamped_on_stand_time() {
        let mut st = Stepper::new(settings().model, settings().plant).expect("stepper");
        let (m, note) = st.push(&block(0, 100, 50e-6));
        assert!(note.is_none());
        assert_eq!(m.len(), 20); // 10 ms at 2 kHz
        let (js, wf) = &m[3];
        assert_eq!(js.name, JOINT_NAMES.map(String::from).to_vec());
        assert_eq!(js.position.len(), 4);
        assert_eq!(js.velocity.len(), 4);
        assert!(js.effort.is_empty());
        assert_eq!(js.header.frame_id, "body");
        assert_eq!(stand_time::nanos(&js.header.stamp), 1_500_000);
        assert_eq!(wf.header.stamp, js.header.stamp);
        assert_eq!(wf.left.stroke_rad, js.position[0]);
    }

    #[test]
    fn a_gap_is_counted_and_a_jump_back_restarts_the_plant() {
        let mut st = Stepper::new(settings().model, settings().plant).expect("stepper");
        st.push(&block(0, 100, 0.0));
        let (m, note) = st.push(&block(300, 100, 0.0));
        assert!(note.expect("gap reported").contains("expected index 100"));
        assert_eq!(m.len(), 60, "the gap's instants are still emitted");
        assert_eq!((st.counts.gaps, st.counts.samples_missing), (1, 200));
        let (_, note) = st.push(&block(300, 100, 0.0));
        assert!(note.expect("stale").contains("stale"));
        assert_eq!(st.counts.stale_blocks, 1);
        let (m, note) = st.push(&block(0, 100, 0.0));
        assert!(note.expect("restart").contains("restarted"));
        assert_eq!(st.counts.restarts, 1);
        assert_eq!(stand_time::nanos(&m[0].0.header.stamp), 0);
    }

    #[test]
    fn outputs_do_not_depend_on_the_order_blocks_arrive_in() {
        let blocks: Vec<_> = (0..6)
            .map(|k| block(100 * k, 100, 20e-6 * k as f64))
            .collect();
        let run = |order: &[usize]| {
            let mut inbox = lockstep::Inbox::new();
            for &k in order {
                let b = blocks[k].clone();
                inbox.push(b.header.stamp.to_nanos(), 0, b);
            }
            let mut st = Stepper::new(settings().model, settings().plant).expect("stepper");
            let mut out = Vec::new();
            while let Some((_, b)) = inbox.pop_until(i64::MAX) {
                out.extend(st.push(&b).0);
            }
            out
        };
        let a = run(&[0, 1, 2, 3, 4, 5]);
        assert_eq!(a.len(), 120);
        assert_eq!(a, run(&[3, 1, 0, 5, 2, 4]));
    }

    #[test]
    fn a_block_ends_at_its_last_sample() {
        let b = block(200, 100, 0.0);
        assert_eq!(
            block_end_ns(&b).map(|n| n - stand_time::EPOCH_NS),
            Some(29_900_000)
        );
        assert_eq!(block_end_ns(&block(0, 0, 0.0)), None);
    }

    #[test]
    fn rotation_rates_are_backward_differences() {
        let mut r = RotationRates::default();
        assert_eq!(r.next(0.0, [0.0, 1.0]), [0.0, 0.0]);
        assert_eq!(r.next(0.5, [1.0, 0.0]), [2.0, -2.0]);
    }
}
