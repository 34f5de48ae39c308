//! The runner: drives the stand through topics and parameters only, as an operator's script
//! would. Per point: the setpoint goes out (`actuator_setpoint` in open loop, `torque_setpoint`
//! in closed loop), settling is detected on `stroke` (two consecutive windows agree within the
//! plan's tolerances, counted only once `drive/state` shows the drive at its targets), then the
//! plan's strokes are measured; `experiment/event` marks carry the schedule into the bag.
//! The controller runs as its own process so a closed-loop section can restart it with
//! `mode` and `torque_map_file` (the map measured by the earlier sections of the same run).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use fly_msgs::fly::{
    DriveCommand, DriveState, ExperimentEvent, StrokeEstimate, TorqueSensorStatus,
};
use fly_msgs::geometry_msgs::{Vector3, Vector3Stamped};
use fly_msgs::std_msgs::{Empty, Header};
use fly_msgs::topics;
use fly_node::torque_map::MapFile as _;
use fly_node::{FlyNode, NodeBuilder, Pub, Sub};
use indicatif::{ProgressBar, ProgressStyle};

use super::analysis::{self, Inputs, Marks, PointResult, Run};
use super::lockstep::{self as ls, Input, Lock, Schedule};
use super::plan::{FeedforwardSource, Plan, Point, Section, SectionBody, Settle};
use crate::supervisor::{self as launch, describe, NodeSet};

/// How to run a plan.
#[derive(Debug, Clone)]
pub struct Options {
    /// Results folder (the bag goes to `<out>/bag`).
    pub out: PathBuf,
    /// The stand's parameter file.
    pub params_file: PathBuf,
    /// Namespace of the stand.
    pub namespace: String,
    /// Drive, plant, torque sensor and estimator are already running: start only the
    /// recorder and the controller.
    pub use_running: bool,
    /// Folder of the node executables (default: beside this executable).
    pub exe_dir: Option<PathBuf>,
    /// fly_drive's `clock_mode`: lockstep (the record is a function of the plan) or real_time.
    pub clock_mode: ClockMode,
    /// fly_drive's `real_time_factor` (None: the parameter file's).
    pub real_time_factor: Option<f64>,
    /// fly_drive's loop delay [s] (recorded in the bag's metadata) and block [s] (for the lead).
    pub loop_delay_s: f64,
    pub block_s: f64,
    /// Wait this long for the stand's first stroke [s].
    pub startup_timeout_s: f64,
    /// Also copy the nodes' logs to the terminal (they always go to `<out>/logs/`).
    pub verbose: bool,
    /// Also start `flystand view` on this HOST:PORT (read-only: the plan commands the stand).
    pub view: Option<String>,
    /// Run secured (SROS2) with this keystore's enclaves (docs/security.md).
    pub keystore: Option<PathBuf>,
    /// Compose the nodes and the recorder into one `fly_container` (docs/composition.md).
    pub composed: bool,
}

/// fly_drive's `clock_mode` (docs/stand-time.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ClockMode {
    /// One stand time: the record depends on the plan, the parameters and the seed only.
    #[default]
    Lockstep,
    /// Samples paced by the wall clock, commands applied when they arrive (hardware in the loop).
    #[value(name = "real_time")]
    RealTime,
}

impl ClockMode {
    /// fly_drive's mode (this enum only adds the command-line parsing).
    pub fn drive(self) -> fly_cores::drive::ClockMode {
        match self {
            ClockMode::Lockstep => fly_cores::drive::ClockMode::Lockstep,
            ClockMode::RealTime => fly_cores::drive::ClockMode::RealTime,
        }
    }

    /// The parameter value (and the name in the bag's metadata and the report): fly_drive's.
    pub fn name(self) -> &'static str {
        self.drive().name()
    }
}

/// Lockstep: what fly_drive's watchdog allows beyond the plan's slowest stroke, for the
/// start-up (the power amplitude ramps from zero before the estimator sees a stroke) [s].
const WATCHDOG_START_S: f64 = 1.0;

/// Lockstep: wall time the stand may stand still on a setpoint the controller has not taken
/// before the setpoints are sent again (failure recovery, see [`Io::resend_setpoints`]).
const RESEND_AFTER: Duration = Duration::from_secs(3);

/// Lockstep: stand time without a stroke (or 20 stroke periods, if longer) that ends a run [s].
const NO_STROKE_S: f64 = 5.0;

/// The nodes the drive waits for in lockstep before its first sample.
pub fn drive_waits_for() -> String {
    let mut v: Vec<&str> = launch::STAND_NODES
        .iter()
        .copied()
        .filter(|n| *n != "fly_drive")
        .collect();
    v.extend([ls::NODE_NAME, "fly_recorder"]);
    v.join(",")
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Ending {
    /// Every point done.
    Complete,
    /// Ctrl-C / SIGTERM.
    Interrupted,
    /// A node exited mid-run (its name and how).
    NodeDied(String),
    /// The stand stopped answering or a publish failed.
    Failed(String),
}

/// What the run produced.
#[derive(Debug)]
pub struct Outcome {
    pub ending: Ending,
    pub bag: PathBuf,
    pub points_done: usize,
    /// Wall time of the run [s] and the stand time it reached [s since the first sample].
    pub wall_s: f64,
    pub stand_s: f64,
    /// Lockstep: how often the setpoints were sent again because the controller had not taken
    /// them ([`Io::resend_setpoints`]); 0 when nothing was lost.
    pub setpoints_resent: u64,
}

enum Stop {
    Interrupted,
    Died(String),
    Failed(String),
}

impl From<Stop> for Ending {
    fn from(s: Stop) -> Ending {
        match s {
            Stop::Interrupted => Ending::Interrupted,
            Stop::Died(m) => Ending::NodeDied(m),
            Stop::Failed(m) => Ending::Failed(m),
        }
    }
}

/// The controller configuration a section needs.
#[derive(Debug, Clone, PartialEq)]
struct CtlConfig {
    mode: ControllerMode,
    map_file: Option<PathBuf>,
}

use fly_cores::controller::Mode as ControllerMode;

/// The controller's `mode` parameter value of `m`, spelled by the controller's own parser.
fn mode_parameter(m: ControllerMode) -> &'static str {
    ["closed_loop", "open_loop", "feedforward_only"]
        .into_iter()
        .find(|n| fly_cores::controller::stage::mode_from_name(n) == Some(m))
        .unwrap_or("closed_loop")
}

/// The controller mode of a closed-loop section.
fn loop_mode(m: super::plan::LoopMode) -> ControllerMode {
    match m {
        super::plan::LoopMode::ClosedLoop => ControllerMode::ClosedLoop,
        super::plan::LoopMode::FeedforwardOnly => ControllerMode::FeedforwardOnly,
    }
}

const OPEN_LOOP: CtlConfig = CtlConfig {
    mode: ControllerMode::OpenLoop,
    map_file: None,
};

/// fly_recorder, started here with its own command line (`-o BAG -a --ros-args ...`), as a
/// process or loaded into the run's container (`--composed`).
struct Recorder {
    child: RecorderHost,
    log: PathBuf,
}

enum RecorderHost {
    Process(std::process::Child),
    Composed(std::sync::Arc<dyn crate::container::Components>),
}

impl Recorder {
    fn start(
        exe_dir: &std::path::Path,
        bag: &std::path::Path,
        a: &launch::Args,
        custom: &[(String, String)],
    ) -> Result<Recorder> {
        let exe = exe_dir.join("fly_recorder");
        if !a.composed && !exe.is_file() {
            bail!(
                "executable {} not found (build with `cargo build --release --workspace --bins`, or give --exe-dir)",
                exe.display()
            );
        }
        let log_dir = a.log_dir.clone().unwrap_or_else(|| PathBuf::from("."));
        std::fs::create_dir_all(&log_dir)?;
        let log_path = log_dir.join("fly_recorder.log");
        if a.composed {
            let secure = match &a.keystore {
                Some(k) => crate::supervisor::security_env(k)?,
                None => Vec::new(),
            };
            let c = crate::container::Container::shared(exe_dir, Some(&log_dir), &secure)?;
            let mut args: Vec<String> = vec!["-o".into(), bag.display().to_string(), "-a".into()];
            for (k, v) in custom {
                args.extend(["--custom-data".into(), format!("{k}={v}")]);
            }
            args.extend([
                "--ros-args".into(),
                "-r".into(),
                format!("__ns:={}", a.namespace),
                "--params-file".into(),
                a.params_file.display().to_string(),
                "--enclave".into(),
                crate::supervisor::enclave_of(&a.namespace, "fly_recorder"),
                "--log-level".into(),
                "warn".into(),
            ]);
            c.load("fly_recorder", &args, Some(&log_dir))?;
            return Ok(Recorder {
                child: RecorderHost::Composed(c),
                log: log_path,
            });
        }
        let log = std::fs::File::create(&log_path)?;
        let mut cmd = std::process::Command::new(&exe);
        cmd.arg("-o").arg(bag).arg("-a");
        for (k, v) in custom {
            cmd.arg("--custom-data").arg(format!("{k}={v}"));
        }
        if let Some(k) = &a.keystore {
            cmd.envs(crate::supervisor::security_env(k)?);
        }
        cmd.args([
            "--ros-args",
            "-r",
            &format!("__ns:={}", a.namespace),
            "--params-file",
        ])
        .arg(&a.params_file)
        .args([
            "--enclave",
            &crate::supervisor::enclave_of(&a.namespace, "fly_recorder"),
        ])
        .args(["--log-level", "warn"])
        .stdin(std::process::Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
        let child = cmd
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        Ok(Recorder {
            child: RecorderHost::Process(child),
            log: log_path,
        })
    }

    /// How it ended, with its error line (a full disk, ...) if it logged one.
    fn poll(&mut self) -> Option<String> {
        let status = match &mut self.child {
            RecorderHost::Process(c) => c.try_wait().ok().flatten(),
            RecorderHost::Composed(c) => c.exited("fly_recorder"),
        };
        match status {
            Some(st) => {
                let text = std::fs::read_to_string(&self.log).unwrap_or_default();
                Some(match text.lines().rev().find(|l| l.contains("error:")) {
                    Some(e) => format!("fly_recorder {} ({})", describe(st), e.trim()),
                    None => format!("fly_recorder {}", describe(st)),
                })
            }
            _ => None,
        }
    }

    /// SIGINT (the recorder closes the bag), SIGKILL after 10 s.
    fn stop(&mut self) {
        let child = match &mut self.child {
            RecorderHost::Process(c) => c,
            RecorderHost::Composed(c) => {
                c.unload("fly_recorder");
                return;
            }
        };
        if let Ok(None) = child.try_wait() {
            let _ = fly_node::process::send_signal(child.id(), libc::SIGINT);
        }
        let deadline = Instant::now() + Duration::from_secs(10);
        while let Ok(None) = child.try_wait() {
            if Instant::now() > deadline {
                eprintln!("fly_recorder did not stop within 10 s; killing it");
                let _ = child.kill();
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = child.wait();
    }
}

struct Stand {
    recorder: Option<Recorder>,
    sets: Vec<NodeSet>,
    controller: Option<NodeSet>,
    ctl_config: Option<CtlConfig>,
    launch_args: launch::Args,
}

impl Stand {
    fn poll(&mut self) -> Option<String> {
        if let Some(d) = self.recorder.as_mut().and_then(Recorder::poll) {
            return Some(d);
        }
        for s in self.sets.iter_mut().chain(self.controller.iter_mut()) {
            if let Some((name, st)) = s.poll() {
                let mut m = format!("{name} {}", describe(st));
                // Its log is not on the terminal: its last lines say why.
                if let Some((path, tail)) = s.log_tail(&name, 8) {
                    m.push_str(&format!("; the end of {}:", path.display()));
                    for l in tail {
                        m.push_str("\n    ");
                        m.push_str(&l);
                    }
                }
                return Some(m);
            }
        }
        None
    }

    fn stop_controller(&mut self) {
        if let Some(mut c) = self.controller.take() {
            c.stop_all();
        }
    }

    /// Starts the controller for `cfg` (stopping the old one); `start_s`: its
    /// `lockstep_start_s` (lockstep: it takes no input stamped at or before it).
    fn start_controller(&mut self, cfg: CtlConfig, lockstep: Option<f64>) -> Result<()> {
        if self.ctl_config.as_ref() == Some(&cfg) {
            return Ok(());
        }
        self.stop_controller();
        let mut args = self.launch_args.clone();
        args.nodes = vec!["fly_controller".into()];
        args.record = None;
        args.view = None;
        args.ros_args.extend([
            "-p".into(),
            format!("fly_controller:mode:={}", mode_parameter(cfg.mode)),
        ]);
        if let Some(start_s) = lockstep {
            args.ros_args.extend([
                "-p".into(),
                format!(
                    "fly_controller:{}:=fly_estimator,{}",
                    fly_node::lockstep::WAIT_FOR,
                    ls::NODE_NAME
                ),
            ]);
            // Its first command and status reach the drive and the bag in every run: it
            // announces itself only once its writers matched their readers.
            args.ros_args.extend([
                "-p".into(),
                format!(
                    "fly_controller:lockstep_readers:={},fly_recorder",
                    fly_cores::drive::params::NODE_NAME
                ),
            ]);
            if start_s > 0.0 {
                args.ros_args.extend([
                    "-p".into(),
                    format!("fly_controller:lockstep_start_s:={start_s}"),
                ]);
            }
        }
        if let Some(f) = &cfg.map_file {
            args.ros_args.extend([
                "-p".into(),
                format!("fly_controller:torque_map_file:={}", f.display()),
            ]);
        }
        self.controller = Some(NodeSet::start(&args)?);
        self.ctl_config = Some(cfg);
        Ok(())
    }

    fn stop(&mut self) {
        if let Some(mut c) = self.controller.take() {
            c.stop_all();
        }
        while let Some(mut s) = self.sets.pop() {
            s.stop_all();
        }
        // The recorder last, so it hears everything up to the end.
        if let Some(mut r) = self.recorder.take() {
            r.stop();
        }
        crate::container::Container::end_shared();
    }
}

struct Io {
    node: FlyNode,
    events: Pub<ExperimentEvent>,
    actuator: Pub<DriveCommand>,
    torque: Pub<Vector3Stamped>,
    tare: Pub<Empty>,
    strokes: Sub<StrokeEstimate>,
    drive: Sub<DriveState>,
    sensor: Sub<TorqueSensorStatus>,
    /// The latest drive states, oldest first (the last is the drive's state now).
    drive_log: std::collections::VecDeque<DriveState>,
    plan_name: String,
    /// Lockstep: the experiment's stand time and link (None in real_time mode).
    lock: Option<Lock>,
    /// The last setpoints sent (lockstep: sent again, unchanged, to a controller that shows it
    /// never received them; see [`Io::resend_setpoints`]).
    last_actuator: Option<DriveCommand>,
    last_torque: Option<Vector3Stamped>,
    /// Times the setpoints went out again ([`Io::resend_setpoints`]).
    resent: u64,
    /// The plan's power drive frequency [Hz], at which the runner starts fly_drive: the lead's
    /// frequency until the drive reports its own.
    start_hz: f64,
}

impl Io {
    /// The header of a message on `topic` decided now: stamped `anchor + lead` in lockstep
    /// (noted as the topic's last stamp), the node's clock in real_time mode.
    fn header(&mut self, topic: &str) -> Header {
        // The lead covers two strokes at the drive's present frequency (before the first
        // drive state: the one the drive starts at). Every decision gets it: it was set only by actuator
        // setpoints, from the lower of the present and the new frequency, so a closed-loop
        // section after the 1 Hz quasi-static run kept a 2 s lead and its steps took effect
        // 2 s after their marks (the default plan's model-feedforward steps "did not settle").
        let f = self
            .drive_log
            .back()
            .map_or(self.start_hz, |d| d.power_frequency_hz);
        let ns = match &mut self.lock {
            Some(l) => {
                l.set_frequency(f);
                l.stamp_output(topic)
            }
            None => self.node.clock().now_ns(),
        };
        Header {
            stamp: fly_msgs::builtin_interfaces::Time::from_nanos(ns),
            frame_id: String::new(),
        }
    }

    /// Lockstep: hold the stand until the controller took the setpoint stamped `h`.
    fn await_controller(&mut self, h: &Header) {
        if let Some(l) = &mut self.lock {
            l.await_controller(h.stamp.to_nanos());
        }
    }

    /// Lockstep: publish the experiment's progress (after its outputs).
    fn progress(&mut self) -> Result<(), Stop> {
        match &mut self.lock {
            Some(l) => l
                .publish()
                .map_err(|e| Stop::Failed(format!("stand/progress: {e}"))),
            None => Ok(()),
        }
    }

    fn event(
        &mut self,
        kind: u8,
        section: &str,
        index: u32,
        p: Option<&Point>,
        detail: String,
    ) -> Result<(), Stop> {
        let nan = f64::NAN;
        let p = p.copied().unwrap_or(Point {
            frequency_hz: nan,
            amplitude_m: nan,
            offset_m: nan,
            delta2_m: nan,
            delta3_m: nan,
            setpoint_yaw_nm: nan,
            setpoint_pitch_nm: nan,
        });
        let topic = self.events.topic().to_string();
        let e = ExperimentEvent {
            header: self.header(&topic),
            kind,
            plan: self.plan_name.clone(),
            section: section.to_string(),
            point_index: index,
            power_frequency_hz: p.frequency_hz,
            power_amplitude_m: p.amplitude_m,
            power_offset_m: p.offset_m,
            delta2_m: p.delta2_m,
            delta3_m: p.delta3_m,
            setpoint_yaw_nm: p.setpoint_yaw_nm,
            setpoint_pitch_nm: p.setpoint_pitch_nm,
            detail,
        };
        self.events
            .publish(e)
            .map_err(|e| Stop::Failed(e.to_string()))?;
        self.progress()
    }

    fn drain_drive(&mut self) {
        while let Ok(Some((s, _))) = self.drive.try_recv() {
            if self.drive_log.len() >= DRIVE_LOG_MAX {
                self.drive_log.pop_front();
            }
            self.drive_log.push_back(s);
        }
    }

    /// The drive reports the point's values as its targets and has ramped to them.
    fn drive_at(&self, p: &Point) -> bool {
        self.drive_log.back().is_some_and(|d| state_at(d, p))
    }

    /// Stand time [s] since which the drive has been at `p` without interruption (the stamp of
    /// the first drive state of the trailing run at the point), if it is there now.
    fn at_point_since_s(&self, p: &Point) -> Option<f64> {
        at_point_since_s(&self.drive_log, p)
    }

    fn send_actuators(&mut self, p: &Point) -> Result<(), Stop> {
        let topic = self.actuator.topic().to_string();
        let header = self.header(&topic);
        self.await_controller(&header);
        let c = DriveCommand {
            header,
            fields: DriveCommand::SET_ALL,
            power_frequency_hz: p.frequency_hz,
            power_amplitude_m: p.amplitude_m,
            power_offset_m: p.offset_m,
            delta2_m: p.delta2_m,
            delta3_m: p.delta3_m,
            origin: DriveCommand::ORIGIN_STAND,
        };
        self.last_actuator = Some(c.clone());
        self.actuator
            .publish(c)
            .map_err(|e| Stop::Failed(e.to_string()))?;
        self.progress()
    }

    /// Lockstep: the controller has not taken a setpoint for long (a volatile reader that
    /// matched our writer just after the sample went out never gets it, and then cannot trust
    /// our progress): the last setpoints go out again, identical (same stamp and values), so
    /// the controller takes the same inputs as when nothing was lost.
    fn resend_setpoints(&mut self) -> Result<(), Stop> {
        self.resent += 1;
        if let Some(c) = self.last_actuator.clone() {
            self.actuator
                .publish(c)
                .map_err(|e| Stop::Failed(e.to_string()))?;
        }
        if let Some(v) = self.last_torque.clone() {
            self.torque
                .publish(v)
                .map_err(|e| Stop::Failed(e.to_string()))?;
        }
        Ok(())
    }

    fn send_torque(&mut self, p: &Point) -> Result<(), Stop> {
        let topic = self.torque.topic().to_string();
        let mut h = self.header(&topic);
        self.await_controller(&h);
        h.frame_id = fly_msgs::frames::BODY.into();
        let v = Vector3Stamped {
            header: h,
            vector: Vector3 {
                x: 0.0,
                y: p.setpoint_pitch_nm,
                z: p.setpoint_yaw_nm,
            },
        };
        self.last_torque = Some(v.clone());
        self.torque
            .publish(v)
            .map_err(|e| Stop::Failed(e.to_string()))?;
        self.progress()
    }
}

/// Settling detector: means of the last two windows of `w` strokes agree within tolerance.
pub struct Settler {
    settle: Settle,
    values: Vec<[f64; 6]>,
}

impl Settler {
    pub fn new(settle: Settle) -> Self {
        Settler {
            settle,
            values: Vec::new(),
        }
    }

    /// Adds a stroke (invalid ones are skipped); true once settled.
    pub fn push(&mut self, s: &StrokeEstimate) -> bool {
        if s.valid {
            self.values.push([
                s.left.total_rad,
                s.left.mean_rad,
                s.right.total_rad,
                s.right.mean_rad,
                s.torque_yaw_nm,
                s.torque_pitch_nm,
            ]);
        }
        self.settled()
    }

    /// Both windows full and their means within the tolerances.
    pub fn settled(&self) -> bool {
        let w = self.settle.window_strokes.0 as usize;
        let n = self.values.len();
        if n < 2 * w {
            return false;
        }
        let mean = |from: usize, k: usize| {
            self.values[from..from + w]
                .iter()
                .map(|v| v[k])
                .sum::<f64>()
                / w as f64
        };
        (0..6).all(|k| {
            let tol = if k < 4 {
                self.settle.stroke_tol_rad.0
            } else {
                self.settle.torque_tol_nm.0
            };
            (mean(n - w, k) - mean(n - 2 * w, k)).abs() < tol
        })
    }

    pub fn clear(&mut self) {
        self.values.clear();
    }
}

/// A drive state at point `p`: its targets are the point's and the ramps have finished.
fn state_at(d: &DriveState, p: &Point) -> bool {
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol;
    let m = 1e-9;
    d.state == DriveState::STATE_RUNNING
        && close(d.target_power_frequency_hz, p.frequency_hz, 1e-6)
        && close(d.target_power_amplitude_m, p.amplitude_m, m)
        && close(d.target_power_offset_m, p.offset_m, m)
        && close(d.target_delta2_m, p.delta2_m, m)
        && close(d.target_delta3_m, p.delta3_m, m)
        && close(d.power_frequency_hz, d.target_power_frequency_hz, 1e-6)
        && close(d.power_amplitude_m, d.target_power_amplitude_m, m)
        && close(d.power_offset_m, d.target_power_offset_m, m)
        && close(d.delta2_m, d.target_delta2_m, m)
        && close(d.delta3_m, d.target_delta3_m, m)
}

/// Stand time [s] of the first of the trailing drive states (oldest first) that are all at `p`;
/// None if the latest is not.
pub fn at_point_since_s<'a>(
    log: impl IntoIterator<Item = &'a DriveState, IntoIter: DoubleEndedIterator>,
    p: &Point,
) -> Option<f64> {
    let mut since = None;
    for d in log.into_iter().rev() {
        if !state_at(d, p) {
            break;
        }
        since = Some(d.header.stamp.to_secs_f64());
    }
    since
}

/// Drive states kept for [`Io::at_point_since_s`] (at 20 Hz: 50 s).
const DRIVE_LOG_MAX: usize = 1000;

/// Open loop: strokes allowed for the drive's ramps to a point, per `max_strokes` of its settle.
const RAMP_STROKES_PER_MAX: usize = 10;

struct Runner<'a> {
    plan: &'a Plan,
    io: Io,
    stand: Stand,
    opts: &'a Options,
    bar: ProgressBar,
    live: Vec<PointResult>,
    stroke_timeout: Duration,
    /// Lockstep: `lockstep_start_s` of each controller restarted since the last point start,
    /// written into the next point-start mark (`controller_start_s=`), so a replay knows where
    /// each controller process began without inferring it.
    restarts_s: Vec<f64>,
}

impl Runner<'_> {
    /// The next stroke, watching for Ctrl-C, node deaths and a silent stand.
    async fn stroke(
        &mut self,
        period_s: f64,
        resend: Option<&Point>,
    ) -> Result<StrokeEstimate, Stop> {
        if self.io.lock.is_some() {
            return self.lockstep_stroke(period_s).await;
        }
        let limit = self.stroke_timeout + Duration::from_secs_f64(3.0 * period_s);
        let deadline = Instant::now() + limit;
        let shutdown = self.io.node.shutdown();
        let mut last_send = Instant::now();
        loop {
            if let Some(p) = resend {
                // No stroke for a while (e.g. a command lost while the controller came up).
                if last_send.elapsed() > Duration::from_secs(1) {
                    self.io.send_actuators(p)?;
                    last_send = Instant::now();
                }
            }
            if shutdown.is_triggered() {
                return Err(Stop::Interrupted);
            }
            if let Some(d) = self.stand.poll() {
                return Err(Stop::Died(d));
            }
            if Instant::now() > deadline {
                return Err(Stop::Failed(format!(
                    "no {} from fly_estimator for {:.1} s",
                    self.io.strokes.topic(),
                    limit.as_secs_f64()
                )));
            }
            tokio::select! {
                _ = shutdown.wait() => return Err(Stop::Interrupted),
                r = self.io.strokes.recv() => match r {
                    Ok((s, _)) => {
                        self.io.drain_drive();
                        self.stroke_timeout = Duration::from_secs(5);
                        return Ok(s);
                    }
                    Err(e) => return Err(Stop::Failed(e.to_string())),
                },
                _ = tokio::time::sleep(Duration::from_millis(100)) => {}
            }
        }
    }

    /// Lockstep: the next stroke in stamp order (drive states before it go to the drive log).
    /// The wall-clock limit only detects a stand that stopped.
    async fn lockstep_stroke(&mut self, period_s: f64) -> Result<StrokeEstimate, Stop> {
        let limit = self.stroke_timeout + Duration::from_secs_f64(3.0 * period_s);
        let what = format!("a {} from fly_estimator", self.io.strokes.topic());
        // A stand that runs on without strokes (the drive held safe, ...) fails in stand time.
        let since = self.io.lock.as_ref().map_or(0, |l| l.schedule.anchor_ns);
        let give_up = since + (NO_STROKE_S.max(20.0 * period_s) * 1e9) as i64;
        let st = self
            .pump(&what, limit, None, true, move |l: &Lock| {
                l.schedule.anchor_ns > give_up
            })
            .await?;
        self.stroke_timeout = Duration::from_secs(5).max(self.stroke_timeout / 2);
        st.ok_or_else(|| {
            Stop::Failed(format!(
                "no {} from fly_estimator for {:.1} s of stand time",
                self.io.strokes.topic(),
                NO_STROKE_S.max(20.0 * period_s)
            ))
        })
    }

    /// Lockstep: takes inputs in stamp order (up to `cap`, if given) and publishes the progress
    /// (`announce`), until a stroke is taken (returned, when `done` is never true) or `done`
    /// holds with the anchor at `cap`. Fails when nothing moves for `limit` of wall time.
    async fn pump(
        &mut self,
        what: &str,
        limit: Duration,
        cap: Option<i64>,
        announce: bool,
        done: impl Fn(&Lock) -> bool,
    ) -> Result<Option<StrokeEstimate>, Stop> {
        let shutdown = self.io.node.shutdown();
        let mut deadline = Instant::now() + limit;
        let stroke_topic = self.io.strokes.topic().to_string();
        let drive_topic = self.io.drive.topic().to_string();
        let mut anchor = i64::MIN;
        let mut stuck_since = Instant::now();
        loop {
            let Some(lock) = self.io.lock.as_mut() else {
                return Err(Stop::Failed("pump without lockstep".into()));
            };
            // Take what the watermark allows, one input at a time.
            loop {
                let at_cap = cap.is_some_and(|c| lock.schedule.anchor_ns >= c);
                if at_cap {
                    break;
                }
                let next = match cap {
                    Some(c) => lock.next_until(c),
                    None => lock.next_input(),
                };
                match next {
                    Some(Input::Drive(d)) => {
                        if self.io.drive_log.len() >= DRIVE_LOG_MAX {
                            self.io.drive_log.pop_front();
                        }
                        self.io.drive_log.push_back(d);
                    }
                    Some(Input::Stroke(st)) if cap.is_none() => {
                        if announce {
                            self.io.progress()?;
                        }
                        return Ok(Some(st));
                    }
                    Some(Input::Stroke(_)) => {} // taken while holding: not the plan's
                    None => break,
                }
            }
            let Some(lock) = self.io.lock.as_mut() else {
                return Err(Stop::Failed("pump without lockstep".into()));
            };
            if lock.schedule.anchor_ns != anchor {
                anchor = lock.schedule.anchor_ns;
                deadline = Instant::now() + limit;
                stuck_since = Instant::now();
            }
            let waiting_for_controller = !lock.schedule.pending.is_empty();
            if waiting_for_controller && stuck_since.elapsed() > RESEND_AFTER {
                stuck_since = Instant::now();
                self.io.resend_setpoints()?;
            }
            if announce {
                self.io.progress()?;
            }
            let Some(lock) = self.io.lock.as_ref() else {
                return Err(Stop::Failed("pump without lockstep".into()));
            };
            if done(lock) && cap.is_none_or(|c| lock.schedule.anchor_ns >= c) {
                return Ok(None);
            }
            if shutdown.is_triggered() {
                return Err(Stop::Interrupted);
            }
            if let Some(d) = self.stand.poll() {
                return Err(Stop::Died(d));
            }
            if Instant::now() > deadline {
                return Err(Stop::Failed(format!(
                    "the stand stopped at {:.6} s of stand time while waiting for {what} ({:.1} s)",
                    fly_msgs::stand_time::seconds(&fly_msgs::builtin_interfaces::Time::from_nanos(
                        anchor
                    )),
                    limit.as_secs_f64()
                )));
            }
            let io = &mut self.io;
            let Some(lock) = io.lock.as_mut() else {
                return Err(Stop::Failed("pump without lockstep".into()));
            };
            tokio::select! {
                _ = shutdown.wait() => return Err(Stop::Interrupted),
                r = io.strokes.recv() => match r {
                    Ok((m, info)) => {
                        let t = m.header.stamp.to_nanos();
                        lock.link.tracker.data(fly_node::lockstep::source_of(&info), &stroke_topic, t);
                        lock.inbox.push(t, 0, Input::Stroke(m));
                    }
                    Err(e) => return Err(Stop::Failed(e.to_string())),
                },
                r = io.drive.recv() => match r {
                    Ok((m, info)) => {
                        let t = m.header.stamp.to_nanos();
                        lock.link.tracker.data(fly_node::lockstep::source_of(&info), &drive_topic, t);
                        lock.inbox.push(t, 1, Input::Drive(m));
                    }
                    Err(e) => return Err(Stop::Failed(e.to_string())),
                },
                r = lock.link.recv() => {
                    if let Err(e) = r {
                        return Err(Stop::Failed(format!("stand/progress: {e}")));
                    }
                    lock.link.drain();
                }
                _ = tokio::time::sleep(Duration::from_millis(100)) => {}
            }
        }
    }

    /// Lockstep, after the plan-end mark: hold the stand at it and wait until the recorder has
    /// everything up to it, then until the stand is at rest (nothing more can be computed).
    async fn finish(&mut self) -> Result<(), Stop> {
        let Some(lock) = self.io.lock.as_mut() else {
            return Ok(());
        };
        let end = lock.schedule.action_ns();
        lock.schedule.hold_ns = Some(end);
        let up = Duration::from_secs_f64(self.opts.startup_timeout_s);
        let recorded = move |l: &Lock| {
            l.link
                .tracker
                .latest("fly_recorder")
                .is_some_and(|p| p.stamp_ns >= end)
        };
        self.pump(
            "fly_recorder to record the plan's end",
            up,
            Some(end),
            true,
            recorded,
        )
        .await?;
        // At rest: the recorder's progress has not moved for a while (the stand is held).
        let mut last = None;
        let mut still = Instant::now();
        while still.elapsed() < Duration::from_millis(1500) {
            let now = self
                .io
                .lock
                .as_ref()
                .and_then(|l| l.link.tracker.latest("fly_recorder").map(|p| p.stamp_ns));
            if now != last {
                last = now;
                still = Instant::now();
            }
            if let Some(l) = self.io.lock.as_mut() {
                l.link.drain();
            }
            if let Some(d) = self.stand.poll() {
                return Err(Stop::Died(d));
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        Ok(())
    }

    fn live_run(&self) -> Run {
        Run {
            plan: self.plan.name.clone(),
            plan_yaml: String::new(),
            plant_preset: self.plan.plant.model_preset.clone(),
            namespace: self.opts.namespace.clone(),
            clock_mode: self.opts.clock_mode.name().to_string(),
            sections: self.plan.sections.iter().map(|s| s.name.clone()).collect(),
            points: self.live.clone(),
            loops: Vec::new(),
            complete: false,
            aborted: None,
            incomplete_points: 0,
            strokes_total: 0,
            strokes_invalid: 0,
            damage: Vec::new(),
            plant_model_failures: 0,
            drive_reach_clamps: 0,
        }
    }

    async fn section(&mut self, s: &Section) -> Result<(), Stop> {
        let points = self.plan.points(s);
        let settle = self.plan.settle_of(s);
        let measure = self.plan.measure_of(s).0 as usize;
        let (hold, closed) = match &s.body {
            SectionBody::Sweep(_) => {
                self.controller(OPEN_LOOP).await?;
                (None, None)
            }
            SectionBody::ClosedLoop(c) => {
                // The controller commands the control actuators and the offset; bring the
                // power drive to the plan's frequency and amplitude first, in open loop.
                self.controller(OPEN_LOOP).await?;
                let d = &self.plan.drive;
                let base = Point {
                    frequency_hz: d.frequency_hz.0,
                    amplitude_m: d.amplitude_m.0,
                    offset_m: 0.0,
                    delta2_m: 0.0,
                    delta3_m: 0.0,
                    setpoint_yaw_nm: f64::NAN,
                    setpoint_pitch_nm: f64::NAN,
                };
                self.io.send_actuators(&base)?;
                let mut n = 0;
                while !self.io.drive_at(&base) && n < settle.max_strokes.0 {
                    self.stroke(1.0 / base.frequency_hz, Some(&base)).await?;
                    n += 1;
                }
                let map_file = match c.feedforward {
                    FeedforwardSource::Model => None,
                    FeedforwardSource::Measured => {
                        let map = analysis::torque_map(&self.live_run())
                            .map_err(|e| Stop::Failed(format!("section `{}`: {e:#}", s.name)))?;
                        let f = self.opts.out.join("torque_map.json");
                        map.save(&f).map_err(|e| Stop::Failed(e.to_string()))?;
                        Some(f)
                    }
                };
                self.controller(CtlConfig {
                    mode: loop_mode(c.mode),
                    map_file,
                })
                .await?;
                // Lead-in (not measured): the restarted controller takes over the drive at the
                // first step's setpoint before that step is marked; otherwise the first hold
                // would measure its start-up (discovery, first commands) rather than tracking.
                if let Some(first) = points.first() {
                    self.io.send_torque(first)?;
                    for k in 0..c.hold_strokes.0 {
                        self.bar
                            .set_message(format!("{}: lead-in, stroke {}", s.name, k + 1));
                        self.stroke(1.0 / first.frequency_hz, None).await?;
                    }
                }
                (
                    Some(c.hold_strokes.0 as usize),
                    Some((c.feedforward, c.mode)),
                )
            }
        };
        for (k, p) in points.iter().enumerate() {
            let idx = k as u32;
            let mut start_detail = match closed {
                Some((ff, mode)) => format!("feedforward={} mode={}", ff.name(), mode.parameter()),
                None => String::new(),
            };
            if !self.restarts_s.is_empty() {
                let starts: Vec<String> =
                    self.restarts_s.drain(..).map(|h| format!("{h}")).collect();
                if !start_detail.is_empty() {
                    start_detail.push(' ');
                }
                start_detail.push_str(&format!("controller_start_s={}", starts.join(",")));
            }
            self.io.event(
                ExperimentEvent::KIND_POINT_START,
                &s.name,
                idx,
                Some(p),
                start_detail,
            )?;
            let open = closed.is_none();
            if open {
                self.io.send_actuators(p)?;
            } else {
                self.io.send_torque(p)?;
            }
            let period = 1.0 / p.frequency_hz;
            let mut settler = Settler::new(settle);
            // Strokes at the point (n) and, open loop, before the drive got there (ramping).
            let (mut n, mut ramping) = (0usize, 0usize);
            let mut hold_first = None;
            let mut settled = false;
            let max = settle.max_strokes.0 as usize;
            let label = format!("{} #{}", s.name, k);
            // Settling (open loop) or the first part of the hold (closed loop).
            loop {
                let st = self.stroke(period, open.then_some(p)).await?;
                hold_first.get_or_insert(st.cycle);
                // A stroke is the point's only if it began after the drive got there (in stand
                // time: strokes of a ramp may still be queued when the drive state says "there").
                let began = st.cycle_start.to_secs_f64();
                let at_point = self.io.at_point_since_s(p).is_some_and(|t| began >= t);
                if open && !at_point {
                    // Strokes during the drive's ramps are not the point's: they neither count
                    // toward max_strokes nor get measured (a 140 -> 1 Hz ramp alone is ~50 strokes).
                    ramping += 1;
                    settler.clear();
                    if ramping.is_multiple_of(20) {
                        self.io.send_actuators(p)?; // the controller may have missed it
                    }
                    if ramping > RAMP_STROKES_PER_MAX * max {
                        return Err(Stop::Failed(format!(
                            "{label}: the drive did not reach the point within {ramping} strokes"
                        )));
                    }
                    continue;
                }
                n += 1;
                if settler.push(&st) && !settled {
                    settled = true;
                }
                self.bar
                    .set_message(format!("{label}: settling, stroke {n}"));
                let done = match hold {
                    None => settled || n >= max,
                    Some(h) => n + measure >= h,
                };
                if done {
                    break;
                }
            }
            let settle_strokes = (n + ramping) as u64;
            self.io.event(
                ExperimentEvent::KIND_POINT_SETTLED,
                &s.name,
                idx,
                Some(p),
                format!("settled={settled} settle_strokes={settle_strokes}"),
            )?;
            let mut measured = Vec::with_capacity(measure);
            while measured.len() < measure {
                let st = self.stroke(period, None).await?;
                self.bar.set_message(format!(
                    "{label}: measuring {}/{measure}",
                    measured.len() + 1
                ));
                measured.push(st);
            }
            let marks = Marks {
                settled,
                settle_strokes,
                hold_first_cycle: hold_first.unwrap_or(0),
                first_cycle: measured.first().map_or(0, |s| s.cycle),
                last_cycle: measured.last().map_or(0, |s| s.cycle),
            };
            self.io.event(
                ExperimentEvent::KIND_POINT_END,
                &s.name,
                idx,
                Some(p),
                marks.detail(),
            )?;
            let refs: Vec<&StrokeEstimate> = measured.iter().collect();
            self.live.push(analysis::point_result(
                &s.name,
                idx,
                inputs_of(p),
                marks,
                &refs,
                None,
            ));
            self.bar.inc(1);
            if self.bar.is_hidden() {
                // No terminal: one line per point, so logs (and tests) can follow the run.
                println!(
                    "point done: {label} ({} of {})",
                    self.live.len(),
                    self.plan.point_count()
                );
            }
            if !settled && open {
                self.bar.println(format!(
                    "warning: {label} did not settle within {max} strokes; measured anyway"
                ));
            }
        }
        Ok(())
    }

    /// Runs the controller `cfg` needs. Lockstep: hold the stand at `H = anchor + lead`, wait
    /// until the old controller has taken everything up to `H`, stop it, start the new one with
    /// `lockstep_start_s` at `H`, wait for its announcement, release.
    async fn controller(&mut self, cfg: CtlConfig) -> Result<(), Stop> {
        let restart = self.stand.ctl_config.as_ref() != Some(&cfg);
        if !restart {
            return Ok(());
        }
        let up = Duration::from_secs_f64(self.opts.startup_timeout_s);
        let lockstep_start = match self.io.lock.as_mut() {
            None => None,
            Some(_) if self.stand.controller.is_none() => Some(0.0),
            Some(lock) => {
                let hold = lock.schedule.action_ns();
                lock.schedule.hold_ns = Some(hold);
                let taken = move |l: &Lock| {
                    l.link
                        .tracker
                        .latest(ls::CONTROLLER)
                        .is_some_and(|p| p.stamp_ns >= hold)
                };
                self.pump(
                    "fly_controller to take every input up to the hold",
                    up,
                    Some(hold),
                    true,
                    taken,
                )
                .await?;
                self.stand.stop_controller();
                let h = fly_msgs::stand_time::seconds(
                    &fly_msgs::builtin_interfaces::Time::from_nanos(hold),
                );
                self.restarts_s.push(h);
                Some(h)
            }
        };
        let before = self
            .io
            .lock
            .as_ref()
            .and_then(|l| l.link.tracker.latest(ls::CONTROLLER).cloned());
        self.stand
            .start_controller(cfg, lockstep_start)
            .map_err(|e| Stop::Failed(format!("starting fly_controller: {e:#}")))?;
        self.io.drive_log.clear();
        if let Some(hold) = self.io.lock.as_ref().and_then(|l| l.schedule.hold_ns) {
            // The new controller announces itself (a progress other than the old one's last).
            let announced = move |l: &Lock| {
                l.link
                    .tracker
                    .latest(ls::CONTROLLER)
                    .is_some_and(|p| Some(p) != before.as_ref())
            };
            self.pump(
                "the restarted fly_controller to announce itself",
                up,
                Some(hold),
                true,
                announced,
            )
            .await?;
        }
        let deadline = Instant::now() + up;
        loop {
            let (at, tt) = (
                self.io.actuator.topic().to_string(),
                self.io.torque.topic().to_string(),
            );
            if let Some(l) = self.io.lock.as_mut() {
                // Lockstep: this controller's own readers (its progress names its inputs), not
                // just any (the recorder's): a setpoint sent before it reads would be lost.
                let participant = self.io.node.context().domain_participant();
                let missing = l.link.unmatched_readers(
                    &participant,
                    &[ls::CONTROLLER.to_string()],
                    &[at.clone(), tt.clone()],
                );
                if missing.is_empty() {
                    break;
                }
            } else {
                let ros = self.io.node.ros_node();
                let count =
                    |t: &str| ros.subscription_count(t) + fly_node::intra::readers_in_process(t);
                if count(&at) > 0 && count(&tt) > 0 {
                    break;
                }
            }
            if let Some(d) = self.stand.poll() {
                return Err(Stop::Died(d));
            }
            if Instant::now() > deadline {
                return Err(Stop::Failed(
                    "fly_controller did not subscribe to actuator_setpoint and torque_setpoint in time".into(),
                ));
            }
            match self.io.lock.as_mut() {
                Some(l) => tokio::select! {
                    r = l.link.recv() => {
                        r.map_err(|e| Stop::Failed(format!("stand/progress: {e}")))?;
                        l.link.drain();
                    }
                    _ = tokio::time::sleep(Duration::from_millis(20)) => {}
                },
                None => tokio::time::sleep(Duration::from_millis(50)).await,
            }
        }
        if let Some(l) = self.io.lock.as_mut() {
            // The new controller cannot have the setpoints sent to the old one: nothing of
            // ours to wait for on its inputs (the topics stay listed: they are still ours).
            for t in [self.io.actuator.topic(), self.io.torque.topic()] {
                l.outputs.insert(t.to_string(), 0);
            }
            l.schedule.hold_ns = None;
        }
        self.io.progress()?;
        Ok(())
    }
}

fn inputs_of(p: &Point) -> Inputs {
    Inputs {
        frequency_hz: p.frequency_hz,
        amplitude_m: p.amplitude_m,
        offset_m: p.offset_m,
        delta2_m: p.delta2_m,
        delta3_m: p.delta3_m,
        setpoint_yaw_nm: p.setpoint_yaw_nm,
        setpoint_pitch_nm: p.setpoint_pitch_nm,
    }
}

/// Runs `plan` (its text goes into the plan-start mark) and records it into `<out>/bag`.
pub fn run(plan: &Plan, plan_text: &str, opts: &Options) -> Result<Outcome> {
    // Composed (`fly_container experiment`): on the nodes' runtime (fly_node::exec).
    let (p, t, o) = (plan.clone(), plan_text.to_string(), opts.clone());
    if let Ok(r) = fly_node::exec::run_shared(async move { run_async(&p, &t, &o).await }) {
        return r;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(run_async(plan, plan_text, opts))
}

async fn run_async(plan: &Plan, plan_text: &str, opts: &Options) -> Result<Outcome> {
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let bag = opts.out.join("bag");
    if bag.exists() {
        bail!(
            "{} exists already: give a fresh --out folder",
            bag.display()
        );
    }
    let mut ros_args = vec!["--log-level".to_string(), "warn".to_string()];
    // The plan names the stand's fly (over the parameter file's fly_plant model_preset).
    ros_args.extend([
        "-p".into(),
        format!("fly_plant:model_preset:={}", plan.plant.model_preset),
    ]);
    if opts.use_running && plan.plant.model_preset != fly_model::Preset::Paper.name() {
        eprintln!(
            "warning: --use-running: the running fly_plant is taken to run model_preset `{}` (the plan's plant); the report's model column assumes it",
            plan.plant.model_preset
        );
    }
    ros_args.extend([
        "-p".into(),
        format!("fly_drive:clock_mode:={}", opts.clock_mode.name()),
    ]);
    if let Some(rtf) = opts.real_time_factor {
        ros_args.extend(["-p".into(), format!("fly_drive:real_time_factor:={rtf}")]);
    }
    let lockstep = opts.clock_mode == ClockMode::Lockstep;
    {
        // The controller answers strokes (in both clock modes) and an idle drive makes none: the
        // drive starts at the plan's power drive (a start-up command at stand time 0, the same
        // in every run), and its watchdog allows the slowest stroke of the plan between two
        // commands.
        let d = &plan.drive;
        let f_min = plan
            .sections
            .iter()
            .flat_map(|s| plan.points(s))
            .map(|p| p.frequency_hz)
            .fold(d.frequency_hz.0, f64::min);
        // Plus the start-up: the amplitude ramps from zero before the first stroke is seen.
        let watchdog_s =
            (2.0 / f_min + 2.0 * opts.block_s + opts.loop_delay_s).max(0.25) + WATCHDOG_START_S;
        ros_args.extend([
            "-p".into(),
            format!("fly_drive:power_frequency_hz:={}", d.frequency_hz.0),
            "-p".into(),
            format!("fly_drive:power_amplitude_m:={}", d.amplitude_m.0),
            "-p".into(),
            format!("fly_drive:watchdog_timeout_s:={watchdog_s}"),
        ]);
    }
    if lockstep {
        // The tare (crate::replay::LOCKSTEP_SENSOR_PARAMS).
        for p in crate::replay::LOCKSTEP_SENSOR_PARAMS {
            ros_args.extend(["-p".into(), format!("fly_torque_sensor:{p}")]);
        }
        ros_args.extend([
            "-p".into(),
            format!(
                "fly_drive:{}:={}",
                fly_node::lockstep::WAIT_FOR,
                drive_waits_for()
            ),
            // The description and the fixed transforms are in every run's bag, at its start.
            "-p".into(),
            format!(
                "{}:lockstep_readers:=fly_recorder",
                fly_cores::state_publisher::params::NODE_NAME
            ),
        ]);
    }
    let launch_args = launch::Args {
        params_file: opts.params_file.clone(),
        nodes: launch::STAND_NODES
            .iter()
            .filter(|n| **n != "fly_controller")
            .map(|n| n.to_string())
            .collect(),
        namespace: opts.namespace.clone(),
        record: None,
        // The runner starts and watches the recorder itself: a run without it has no data, so
        // its failure ends the run (naming the recorder's error), which stops the stand.
        on_recorder_failure: launch::OnRecorderFailure::Stop,
        exe_dir: opts.exe_dir.clone(),
        log_dir: Some(opts.out.join("logs")),
        // The nodes' logs go to <out>/logs only: the terminal shows the run's progress.
        quiet: !opts.verbose,
        view: opts.view.clone(),
        view_allow_publish: false,
        keystore: opts.keystore.clone(),
        composed: opts.composed,
        ros_args,
    };
    let exe_dir = launch::exe_dir(opts.exe_dir.as_deref())?;
    // The recorder first, so it hears the other nodes from their first message.
    let custom = [
        (
            crate::replay::CLOCK_MODE_KEY.to_string(),
            opts.clock_mode.name().to_string(),
        ),
        ("loop_delay_s".to_string(), format!("{}", opts.loop_delay_s)),
    ];
    let wall_start = Instant::now();
    let recorder = Recorder::start(&exe_dir, &bag, &launch_args, &custom)?;
    let sets = if opts.use_running {
        vec![]
    } else {
        vec![NodeSet::start(&launch_args)?]
    };
    let stand = Stand {
        recorder: Some(recorder),
        sets,
        controller: None,
        ctl_config: None,
        launch_args,
    };
    // Lockstep: the experiment is the lockstep node `experiment` the drive waits for.
    let name = if lockstep {
        ls::NODE_NAME
    } else {
        "flystand_experiment"
    };
    let mut builder = NodeBuilder::new(name)
        .namespace(&opts.namespace)
        .default_enclave(fly_node::security::EXPERIMENT_ENCLAVE);
    if let Some(k) = &opts.keystore {
        // The process's environment, secured as launch secures the nodes.
        let secure = crate::supervisor::security_env(k)?;
        let mut env: Vec<(String, String)> = std::env::vars()
            .filter(|(k, _)| !secure.iter().any(|(s, _)| s == k))
            .collect();
        env.extend(secure.into_iter().map(|(k, v)| (k.to_string(), v)));
        builder = builder.env(env);
    }
    let mut node = builder
        .args(["--ros-args", "--log-level", "warn"])
        .build()
        .context("starting the experiment's ROS 2 node")?;
    let lock = if lockstep {
        // The drive starts at the plan's power drive frequency.
        let first_hz = plan.drive.frequency_hz.0;
        let margin = (2.0 * opts.block_s * 1e9).ceil() as i64;
        let mut outputs = std::collections::BTreeMap::new();
        for t in [
            &topics::EXPERIMENT_EVENT,
            &topics::ACTUATOR_SETPOINT,
            &topics::TORQUE_SETPOINT,
        ] {
            outputs.insert(t.resolve(&opts.namespace), 0);
        }
        let inputs = vec![
            topics::STROKE.resolve(&opts.namespace),
            topics::DRIVE_STATE.resolve(&opts.namespace),
        ];
        let mut link = fly_node::lockstep::Link::new(&mut node)?;
        link.tracker.reading(inputs.iter().map(String::as_str));
        Some(Lock {
            link,
            inbox: fly_node::lockstep::Inbox::new(),
            schedule: Schedule::new(ls::lead_ns(first_hz, opts.block_s, margin), margin),
            inputs,
            outputs,
            block_s: opts.block_s,
            announced: false,
        })
    } else {
        None
    };
    let io = Io {
        events: node.publisher(&topics::EXPERIMENT_EVENT)?,
        actuator: node.publisher(&topics::ACTUATOR_SETPOINT)?,
        torque: node.publisher(&topics::TORQUE_SETPOINT)?,
        tare: node.publisher(&topics::TORQUE_SENSOR_TARE)?,
        strokes: node.subscription(&topics::STROKE)?,
        drive: node.subscription(&topics::DRIVE_STATE)?,
        sensor: node.subscription(&topics::TORQUE_SENSOR_STATUS)?,
        node,
        drive_log: Default::default(),
        plan_name: plan.name.clone(),
        lock,
        last_actuator: None,
        last_torque: None,
        resent: 0,
        start_hz: plan.drive.frequency_hz.0,
    };
    let bar = ProgressBar::new(plan.point_count() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} points, ETA {eta}  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut r = Runner {
        plan,
        io,
        stand,
        opts,
        bar,
        live: Vec::new(),
        stroke_timeout: Duration::from_secs_f64(opts.startup_timeout_s),
        restarts_s: Vec::new(),
    };
    let result = body(&mut r, plan_text).await;
    let ending = match result {
        Ok(()) => {
            let _ =
                r.io.event(ExperimentEvent::KIND_PLAN_END, "", 0, None, String::new());
            if r.io.lock.is_some() {
                if let Err(e) = r.finish().await {
                    let e: Ending = e.into();
                    eprintln!("warning: the stand did not come to rest at the plan's end: {e:?}");
                }
            }
            Ending::Complete
        }
        Err(stop) => {
            let ending: Ending = stop.into();
            let why = match &ending {
                Ending::Interrupted => "interrupted (Ctrl-C)".to_string(),
                Ending::NodeDied(m) => format!("node died: {m}"),
                Ending::Failed(m) => m.clone(),
                Ending::Complete => String::new(),
            };
            let _ = r.io.event(ExperimentEvent::KIND_ABORTED, "", 0, None, why);
            ending
        }
    };
    r.bar.finish_and_clear();
    if r.io.lock.is_none() {
        // Give the recorder the last marks (reliable, transient-local) before it is stopped.
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let stand_s = match &r.io.lock {
        Some(l) => fly_msgs::stand_time::seconds(&fly_msgs::builtin_interfaces::Time::from_nanos(
            l.schedule.anchor_ns,
        )),
        None => {
            r.io.drive_log
                .back()
                .map_or(0.0, |d| fly_msgs::stand_time::seconds(&d.header.stamp))
        }
    };
    r.stand.stop();
    Ok(Outcome {
        ending,
        bag,
        points_done: r.live.len(),
        wall_s: wall_start.elapsed().as_secs_f64(),
        stand_s,
        setpoints_resent: r.io.resent,
    })
}

async fn body(r: &mut Runner<'_>, plan_text: &str) -> Result<(), Stop> {
    // The stand is up when strokes arrive (the drive starts at zero amplitude: wait for the
    // controller's first forwarded command to move it, so start the controller first).
    r.controller(OPEN_LOOP).await?;
    let up = Duration::from_secs_f64(r.opts.startup_timeout_s);
    let ns_events = r.io.events.topic().to_string();
    let matched = {
        let io = &mut r.io;
        let deadline = Instant::now() + up;
        loop {
            let topic = io.events.topic().to_string();
            // Discovered by this participant (so its writer has matched the reader), not only
            // seen in the graph: the first event then goes straight to the recorder.
            let participant = io.node.context().domain_participant();
            let n = io
                .node
                .ros_node()
                .subscription_count(&topic)
                .min(fly_node::raw::discovered_readers(&participant, &topic))
                + fly_node::intra::readers_in_process(&topic);
            if n > 0 || Instant::now() > deadline {
                break n > 0;
            }
            if let Some(d) = r.stand.poll() {
                return Err(Stop::Died(d));
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    };
    if !matched {
        return Err(Stop::Failed(format!(
            "fly_recorder did not subscribe to {ns_events} within {:.0} s",
            up.as_secs_f64()
        )));
    }
    if r.io.lock.is_some() {
        lockstep_tare(r).await?;
        if let Some(l) = r.io.lock.as_mut() {
            l.announced = true;
        }
        r.io.progress()?;
        r.io.event(
            ExperimentEvent::KIND_PLAN_START,
            "",
            0,
            None,
            plan_text.to_string(),
        )?;
        // The plan's first mark delivered before any other: a first sample repaired late would
        // be recorded after the next mark of the same stamp on a busy machine.
        let events = &r.io.events;
        if !fly_node::exec::blocking(|| events.wait_acknowledged(up)) {
            return Err(Stop::Failed(format!(
                "fly_recorder did not acknowledge the plan's start on {ns_events} within {:.0} s",
                up.as_secs_f64()
            )));
        }
        for s in &r.plan.sections {
            r.section(s).await?;
        }
        return Ok(());
    }
    r.io.event(
        ExperimentEvent::KIND_PLAN_START,
        "",
        0,
        None,
        plan_text.to_string(),
    )?;
    // Tare the torque sensor with the wings at rest (the drive starts at zero amplitude).
    let mut before = None;
    let deadline = Instant::now() + up;
    while before.is_none() && Instant::now() < deadline {
        while let Ok(Some((s, _))) = r.io.sensor.try_recv() {
            before = Some(s.tare_count);
        }
        if let Some(d) = r.stand.poll() {
            return Err(Stop::Died(d));
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let Some(before) = before else {
        return Err(Stop::Failed(format!(
            "no {} within {:.0} s: is fly_torque_sensor running?",
            topics::TORQUE_SENSOR_STATUS.resolve(&r.opts.namespace),
            up.as_secs_f64()
        )));
    };
    r.io.tare
        .publish(Empty::default())
        .map_err(|e| Stop::Failed(e.to_string()))?;
    let mut tared = false;
    let deadline = Instant::now() + Duration::from_secs(5);
    while !tared && Instant::now() < deadline {
        while let Ok(Some((s, _))) = r.io.sensor.try_recv() {
            tared |= s.tare_count > before;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    if !tared {
        r.bar
            .println("warning: the torque sensor did not confirm the tare within 5 s");
    }
    for s in &r.plan.sections {
        r.section(s).await?;
    }
    Ok(())
}

/// Lockstep: the sensor tares over its first readings (`tare_at_start`, a parameter: no
/// message to lose); before the experiment announces itself (so before the drive's first
/// sample), it checks that the sensor says so.
async fn lockstep_tare(r: &mut Runner<'_>) -> Result<(), Stop> {
    let up = Duration::from_secs_f64(r.opts.startup_timeout_s);
    let epoch = Some(fly_msgs::stand_time::EPOCH_NS);
    r.pump("fly_torque_sensor's progress", up, epoch, false, |l| {
        l.link.tracker.latest(ls::TORQUE_SENSOR).is_some()
    })
    .await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use fly_msgs::builtin_interfaces::Time;

    fn state(t_s: f64, frequency_hz: f64, target_hz: f64, delta2_m: f64) -> DriveState {
        DriveState {
            header: Header {
                stamp: Time::from_secs_f64(t_s),
                ..Header::default()
            },
            state: DriveState::STATE_RUNNING,
            power_frequency_hz: frequency_hz,
            power_amplitude_m: 300e-6,
            delta2_m,
            target_power_frequency_hz: target_hz,
            target_power_amplitude_m: 300e-6,
            target_delta2_m: delta2_m,
            ..DriveState::default()
        }
    }

    fn point(frequency_hz: f64, delta2_m: f64) -> Point {
        Point {
            frequency_hz,
            amplitude_m: 300e-6,
            offset_m: 0.0,
            delta2_m,
            delta3_m: 0.0,
            setpoint_yaw_nm: f64::NAN,
            setpoint_pitch_nm: f64::NAN,
        }
    }

    #[test]
    fn a_point_starts_when_the_drive_has_finished_its_ramp() {
        let p = point(1.0, 100e-6);
        // 140 -> 1 Hz at 200 Hz/s: still ramping at 0.0 .. 0.6 s, there from 0.7 s on.
        let log: Vec<DriveState> = (0..16)
            .map(|k| {
                let t = 0.05 * k as f64 + 0.05;
                state(t, (140.0 - 200.0 * t).max(1.0), 1.0, 100e-6)
            })
            .collect();
        let since = at_point_since_s(&log, &p).expect("at the point at the end");
        assert!((since - 0.7).abs() < 1e-9, "{since}");
        // Not there while ramping, nor at another point's targets.
        assert_eq!(at_point_since_s(&log[..13], &p), None);
        assert_eq!(at_point_since_s(&log, &point(1.0, -100e-6)), None);
        // Leaving the point and coming back restarts the run.
        let mut again = log.clone();
        again.push(state(0.85, 1.0, 1.0, 50e-6));
        again.push(state(0.9, 1.0, 1.0, 100e-6));
        assert_eq!(at_point_since_s(&again, &p), Some(0.9));
    }
}
