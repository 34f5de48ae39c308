//! The `fly_drive` DDS shell: parameters, the stand clock, `/clock`, `drive/state`,
//! `drive/command`, `stand/progress` and diagnostics around the pure [`crate::core::Drive`].
//!
//! Stand time is `sample index / sample_rate_hz`; on the wire every stamp the drive writes
//! (samples, `/clock`, `drive/state`, diagnostics, its progress) is that plus the stand epoch
//! (`fly_msgs::stand_time`). The watchdog measures command age in stand time.
//!
//! `clock_mode: lockstep` (default, docs/stand-time.md): before block 0 the drive waits for every
//! node in `lockstep_wait_for`; it generates block `k` only when the horizon of the other
//! nodes' progress allows it ([`gate`]), paced by the wall clock at most `real_time_factor`
//! (0: as fast as allowed); a stand node's command (`origin` ORIGIN_STAND, held until its
//! sender's progress has arrived) takes effect at the first sample stamped at or after its
//! stamp plus `loop_delay_s` (plus a seeded jitter), an operator's (`origin` 0) at the next
//! block's first sample, each applied sample-accurately by the core and listed in
//! `drive/samples`. After each block it publishes its progress.
//! `clock_mode: real_time`: blocks paced by the wall clock ([`pacing`]), commands applied when
//! they arrive, no horizon.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use fly_msgs::{
    builtin_interfaces::Time,
    fly::{ActuatorSamples, DriveCommand as DriveCommandMsg, DriveState as DriveStateMsg},
    rosgraph_msgs::Clock,
    stand_time, topics,
};
use fly_node::{
    clock::NodeClock,
    diagnostics::{Diagnostics, Level},
    lockstep::{self, Progress, Source, Tracker},
    topic::LogLimiter,
    FlyNode, NodeConfig, NodeError, ParamSpec, ParamValues,
};

use crate::core::{Drive, DriveCommand, DriveState, LoopDelay, RunState};

/// The stage and its messages live in `fly_cores` (`cores/`).
pub use crate::core::stage::{
    command_from_msg, samples_msg, state_msg, state_name, BlockOut, Stage,
};

use fly_node::pacing;

/// The drive's parameter table, settings and start-up command live in `fly_cores` (`cores/`).
pub use crate::core::params::{
    startup_command, ClockMode, Params, Settings, CLOCK_MODE, DEFAULT_WAIT_FOR, MAX_LOOP_DELAY_S,
    NODE_NAME,
};

/// Every parameter of the node ([`Params`], the drive core's [`crate::core::Config`] plus the
/// shell's pacing and rates).
pub fn param_specs() -> Vec<ParamSpec> {
    Params::param_specs()
}

/// The drive sample a lockstep node's command stamped `stamp` takes effect at: the first one
/// stamped at or after `stamp + loop delay (+ jitter)`, never before `not_before` (the previous
/// command from the same sender, so a jitter never reorders one sender's commands).
pub fn effect_index(stamp: &Time, delay: &LoopDelay, rate_hz: f64, not_before: u64) -> u64 {
    let t = stand_time::nanos(stamp);
    let due = crate::core::first_sample_at_or_after(t.saturating_add(delay.of(t)), rate_hz);
    due.max(not_before)
}

/// Whether the lockstep drive may generate the block ending before sample `end_index`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Gate {
    /// The horizon allows it (or no other node is live).
    Go,
    /// Not yet: the horizon on the wire [ns] and the node that sets it.
    Wait { horizon_ns: i64, holder: String },
}

/// Block `[t_k, t_k + block)` ending before sample `end_index` may be generated when the other
/// nodes' horizon ([`Tracker::horizon_of`], ns on the wire) is at least the stamp of sample
/// `end_index`, `t_k + block`. `command_topic`: the resolved `drive/command`.
pub fn gate(
    tracker: &Tracker,
    me: &str,
    command_topic: &str,
    s: &Settings,
    end_index: u64,
) -> Gate {
    let end_ns = stand_time::of_sample(end_index, s.drive.sample_rate_hz).to_nanos();
    match tracker.horizon_of(
        me,
        command_topic,
        s.loop_delay.delay_ns,
        s.lockstep_window_ns,
    ) {
        Some((holder, h)) if h < end_ns => Gate::Wait {
            horizon_ns: h,
            holder,
        },
        _ => Gate::Go,
    }
}

/// Notices a stalled stand (pure, wall time passed in): the horizon and every node's confirmed
/// progress unchanged for `after_s` of wall time while the drive waits, so every node waits on
/// another; reported once per stall.
#[derive(Debug, Clone, Default)]
pub struct StallWatch {
    key: Option<Vec<(String, i64)>>,
    since_s: f64,
    reported: bool,
}

impl StallWatch {
    /// The drive waits at wall time `now_s` with `horizon_ns` and the tracker's progress; true
    /// once the state has not changed for `after_s`.
    pub fn waiting(&mut self, now_s: f64, horizon_ns: i64, t: &Tracker, after_s: f64) -> bool {
        let mut key: Vec<(String, i64)> = t
            .nodes()
            .map(|(n, p)| (n.to_string(), p.map_or(i64::MIN, |p| p.stamp_ns)))
            .collect();
        key.push((String::new(), horizon_ns));
        if self.key.as_ref() != Some(&key) {
            self.key = Some(key);
            self.since_s = now_s;
            self.reported = false;
            return false;
        }
        if !self.reported && now_s - self.since_s >= after_s {
            self.reported = true;
            return true;
        }
        false
    }

    /// The drive generated a block.
    pub fn moved(&mut self) {
        self.key = None;
    }
}

/// The drive's progress after the block whose samples message was stamped `samples_stamp` and
/// ended before sample `next_index` (stamp: its last sample), with the stamp of the last
/// `drive/state` (zero: none yet).
pub fn progress(
    next_index: u64,
    rate_hz: f64,
    (samples_topic, samples_stamp): (&str, &Time),
    (state_topic, state_stamp): (&str, &Time),
    injected: u64,
) -> Progress {
    let stamp_ns = if next_index == 0 {
        // Nothing taken or published yet: just before the first sample.
        stand_time::of_sample(0, rate_hz).to_nanos() - 1
    } else {
        stand_time::of_sample(next_index - 1, rate_hz).to_nanos()
    };
    Progress {
        node: NODE_NAME.to_string(),
        stamp_ns,
        horizon_ns: 0,
        last_stamps: vec![
            (samples_topic.to_string(), samples_stamp.to_nanos()),
            (state_topic.to_string(), state_stamp.to_nanos()),
        ],
        injected,
        clock_mode: String::new(),
        inputs: Vec::new(), // filled in by Link::publish
    }
}

/// Resolves when the next block is due: at once when it is due now (not through the timer,
/// whose millisecond ticks would pace an unpaced stand at one block per tick), after `d`, or
/// after 200 ms when no block may be generated (the loop looks again).
async fn block_due(ready: Option<Duration>) {
    match ready {
        Some(d) if d.is_zero() => tokio::task::yield_now().await,
        Some(d) => tokio::time::sleep(d).await,
        None => tokio::time::sleep(Duration::from_millis(200)).await,
    }
}

/// Parse, resolve and check everything; no DDS yet.
pub fn configure(args: Option<Vec<String>>) -> Result<(NodeConfig, Settings), NodeError> {
    fly_node::NodeBuilder::new(NODE_NAME)
        .params(param_specs())
        .configure_with(args, Settings::from_params)
}

/// Counters the shell keeps beside the core's.
#[derive(Debug, Default, Clone, Copy)]
struct ShellCounts {
    late_blocks: u64,
    resyncs: u64,
    blocks: u64,
    publish_errors: u64,
    /// Lockstep commands whose effect sample had already been generated.
    late_commands: u64,
}

/// What `/diagnostics` says about the stand clock.
#[derive(Debug, Clone, Default)]
struct ClockDiag {
    mode: &'static str,
    /// Generated samples per wall second over the last period.
    sample_rate_wall_hz: f64,
    /// Stand seconds per wall second over the last period.
    real_time_factor_achieved: f64,
    /// The lockstep horizon in stand seconds (None: no other node, or real time).
    horizon_s: Option<f64>,
    /// The node holding the horizon while the drive waits on it (or those not announced yet).
    waiting_for: String,
}

/// How long nothing may move before the drive says the stand is stalled [s of wall time].
const STALL_S: f64 = 5.0;

/// Runs the node until SIGINT/SIGTERM.
pub async fn run(mut node: FlyNode, settings: Settings) -> anyhow::Result<()> {
    let mut stage = Stage::new(settings.drive.clone(), settings.state_rate_hz)
        .context("drive configuration")?;
    let fs = settings.drive.sample_rate_hz;
    let n = settings.drive.block_samples;
    let in_lockstep = settings.clock_mode == ClockMode::Lockstep;
    let samples_pub = node.publisher::<ActuatorSamples>(&topics::DRIVE_SAMPLES)?;
    let state_pub = node.publisher::<DriveStateMsg>(&topics::DRIVE_STATE)?;
    let clock_pub = node.publisher::<Clock>(&topics::CLOCK)?;
    // Volatile: a restarted drive is never given the commands published before it started.
    let commands = node.subscription_named::<DriveCommandMsg>(
        topics::DRIVE_COMMAND.name,
        &topics::DRIVE_COMMAND_DRIVE_QOS,
    )?;
    let mut link = lockstep::Link::new(&mut node)?;
    // Diagnostics are stamped with the stand time the drive has reached.
    let stand_clock = NodeClock::manual(stand_time::of_sample(0, fs).to_nanos());
    let diagnostics = Diagnostics::start_with_clock(&mut node, stand_clock.clone())?;
    let shutdown = node.shutdown();
    let batcher = fly_node::Batcher::of(&node);
    let mut updates = node.param_updates();
    let mut params = node.params();
    let command_topic = commands.topic().to_string();
    // A peer's progress is confirmed by the data it names on drive/command alone (the drive
    // reads no other topic: the plant's or the experiment's outputs never reach it).
    link.tracker.reading([command_topic.as_str()]);
    let samples_topic = samples_pub.topic().to_string();
    let state_topic = state_pub.topic().to_string();
    let outputs = [
        samples_topic.clone(),
        state_topic.clone(),
        clock_pub.topic().to_string(),
    ];
    let participant = node.context().domain_participant();

    if let Some(startup) = startup_command(&settings) {
        let o = stage.drive.apply_command(0.0, &startup)?;
        log::info!("start-up power command applied (limited: {})", o.limited);
    }

    let wall0 = Instant::now();
    let wall_s = || wall0.elapsed().as_secs_f64();
    let wall_ns = || u64::try_from(wall0.elapsed().as_nanos()).unwrap_or(u64::MAX);
    let mut rtf = settings.real_time_factor;
    let mut pacer = pacing::Pacer::new(
        wall_ns(),
        0,
        (settings.block_s() * 1e9).round() as u64,
        if rtf > 0.0 { rtf } else { 1.0 },
        (settings.max_lag_s * 1e9).round() as u64,
    );
    let mut counts = ShellCounts::default();
    let mut reach_log = fly_node::topic::LogLimiter::new(Duration::from_secs(1));
    let mut block_k: u64 = 0;
    let mut wall_rate_mark = (Instant::now(), 0u64);
    log::info!(
        "drive at {fs} Hz, {n} samples per block, clock_mode {}, real-time factor {rtf}, \
         watchdog {} s, loop delay {} s (+ jitter up to {} s)",
        settings.clock_mode.name(),
        settings.drive.watchdog_timeout_s,
        settings.loop_delay.delay_ns as f64 * 1e-9,
        settings.loop_delay.jitter_ns as f64 * 1e-9,
    );
    let mut clock_diag = ClockDiag {
        mode: settings.clock_mode.name(),
        ..ClockDiag::default()
    };
    publish_diag(&diagnostics, &stage.drive, &counts, &clock_diag);

    // Lockstep state: commands not placed yet (placed when the next block is generated), each
    // sender's last effect sample, inputs from outside the lockstep.
    let mut unplaced: Vec<(Source, DriveCommandMsg)> = Vec::new();
    // Since when (wall time) a stand command waits for its sender's progress: diagnostics only.
    let mut unannounced_since: Option<(Instant, bool)> = None;
    let mut last_effect: HashMap<Source, u64> = HashMap::new();
    let mut injected: u64 = 0;
    let (mut samples_stamp, mut state_stamp) = (Time::default(), Time::default());
    let mut started = !in_lockstep;
    let mut wait_log: Option<Instant> = None;
    let mut stall = StallWatch::default();
    let mode_name = settings.clock_mode.name();
    let publish_progress = |link: &mut lockstep::Link, mut p: Progress| {
        // Every node learns the stand's clock mode from the drive's progress.
        p.clock_mode = mode_name.to_string();
        if let Err(e) = link.publish(p) {
            log::warn!("stand/progress: {e}");
        }
    };
    publish_progress(
        &mut link,
        progress(
            0,
            fs,
            (&samples_topic, &samples_stamp),
            (&state_topic, &state_stamp),
            injected,
        ),
    );

    // SIGUSR1: the operator's (or launch's) stop: SAFE, and held there until restarted.
    let mut hold_signal =
        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::user_defined1())
            .context("SIGUSR1 handler")?;
    // Repeated rejections and publish errors: one line per second each.
    let mut reject_log = LogLimiter::new(Duration::from_secs(1));
    let mut publish_log = LogLimiter::new(Duration::from_secs(1));
    loop {
        link.drain();
        // Diagnostics once per second of wall time, blocks or not.
        let (mark_t, mark_blocks) = wall_rate_mark;
        let el = mark_t.elapsed().as_secs_f64();
        if el >= 1.0 {
            clock_diag.sample_rate_wall_hz = (counts.blocks - mark_blocks) as f64 * n as f64 / el;
            clock_diag.real_time_factor_achieved = clock_diag.sample_rate_wall_hz / fs;
            publish_diag(&diagnostics, &stage.drive, &counts, &clock_diag);
            wall_rate_mark = (Instant::now(), counts.blocks);
            let _ = link.republish();
        }
        // A stand node's command is placed by its sender's progress (DDS orders per writer, not
        // across topics: a restarted controller's first command can overtake its
        // announcement), so the next block waits for that progress however long it takes.
        let unannounced = in_lockstep
            && unplaced.iter().any(|(source, msg)| {
                msg.origin == DriveCommandMsg::ORIGIN_STAND && !link.tracker.is_lockstep(source)
            });
        match (&mut unannounced_since, unannounced) {
            (None, true) => unannounced_since = Some((Instant::now(), false)),
            (Some(_), false) => unannounced_since = None,
            (Some((since, reported)), true)
                if !*reported && since.elapsed().as_secs_f64() >= STALL_S =>
            {
                *reported = true;
                log::error!(
                    "the stand is stalled: for {STALL_S} s of wall time a drive/command with \
                     origin ORIGIN_STAND has waited for its sender's stand/progress, which has \
                     not arrived (a tool that sets origin 1 but is no lockstep node?)"
                );
            }
            _ => {}
        }
        // When the next block may go: None while the lockstep holds it.
        let ready: Option<Duration> = if unannounced {
            clock_diag.waiting_for = "the sender of a drive/command".to_string();
            None
        } else if !in_lockstep {
            Some(match pacer.decide(wall_ns(), block_k) {
                pacing::Decision::Wait(d) => d,
                pacing::Decision::Emit { late } => {
                    if late {
                        counts.late_blocks += 1;
                    }
                    Duration::ZERO
                }
                pacing::Decision::Resync => {
                    counts.resyncs += 1;
                    counts.late_blocks += 1;
                    log::warn!(
                        "drive fell more than {} s behind its schedule; pacing restarts at block {block_k}",
                        settings.max_lag_s
                    );
                    pacer.rebase(wall_ns(), block_k);
                    Duration::ZERO
                }
            })
        } else {
            if !started {
                let mut missing = link
                    .tracker
                    .missing(settings.wait_for.iter().map(String::as_str));
                if missing.is_empty() {
                    // A volatile writer's messages before a reader matched never reach it: the
                    // first block waits until the drive's writers know every waited-for node's
                    // readers of them (a secured stand matches endpoints well after the
                    // participants' first progress).
                    missing = link.unmatched_readers(&participant, &settings.wait_for, &outputs);
                }
                if missing.is_empty() {
                    started = true;
                    log::info!("every node in lockstep_wait_for announced itself and its readers of the drive's outputs are matched; block 0 may go");
                    pacer.rebase(wall_ns(), block_k);
                } else {
                    if wait_log.is_none_or(|t| t.elapsed() >= Duration::from_secs(5)) {
                        log::info!(
                            "waiting before block 0 for the stand/progress of: {}",
                            missing.join(", ")
                        );
                        wait_log = Some(Instant::now());
                    }
                    clock_diag.waiting_for = missing.join(",");
                }
            }
            let h = link.tracker.horizon_of(
                link.name(),
                &command_topic,
                settings.loop_delay.delay_ns,
                settings.lockstep_window_ns,
            );
            clock_diag.horizon_s = h
                .as_ref()
                .filter(|(_, h)| *h > i64::MIN)
                .map(|(_, h)| stand_time::seconds(&Time::from_nanos(*h)));
            if !started {
                None
            } else {
                let end = stage.drive.next_index() + n as u64;
                match gate(&link.tracker, link.name(), &command_topic, &settings, end) {
                    Gate::Wait { horizon_ns, holder } => {
                        if stall.waiting(wall_s(), horizon_ns, &link.tracker, STALL_S) {
                            log::error!(
                                "{}",
                                stall_line(&link.tracker, &holder, &command_topic, &settings)
                            );
                        }
                        clock_diag.waiting_for = holder;
                        None
                    }
                    Gate::Go => {
                        clock_diag.waiting_for.clear();
                        if rtf > 0.0 {
                            // Never faster than the factor: a late block restarts the schedule.
                            Some(match pacer.decide(wall_ns(), block_k) {
                                pacing::Decision::Wait(d) => d,
                                pacing::Decision::Emit { late: false } => Duration::ZERO,
                                _ => {
                                    pacer.rebase(wall_ns(), block_k);
                                    Duration::ZERO
                                }
                            })
                        } else {
                            Some(Duration::ZERO)
                        }
                    }
                }
            }
        };
        tokio::select! {
            biased;
            _ = shutdown.wait() => break,
            Some(()) = hold_signal.recv() => {
                stage.drive.hold_safe(HOLD_REASON);
                log::warn!("SIGUSR1 received: the drive goes SAFE and takes no command until it is restarted");
                publish_diag(&diagnostics, &stage.drive, &counts, &clock_diag);
                // Say so at once, even while the lockstep holds the next block (its sender, a
                // failed recorder, may be what holds it).
                let t1 = stage.drive.next_index();
                let snap = stage.drive.snapshot(t1 as f64 / fs);
                if let Err(e) = state_pub.publish(state_msg(&snap, stand_time::of_sample(t1, fs))) {
                    publish_log.log(log::Level::Warn, e);
                }
            }
            r = link.recv() => {
                r.context("stand/progress subscription closed")?;
                link.drain();
            }
            r = commands.recv() => {
                let (msg, info) = r.context("drive/command subscription closed")?;
                if in_lockstep {
                    let source = lockstep::source_of(&info);
                    link.tracker.data(source, &command_topic, msg.header.stamp.to_nanos());
                    unplaced.push((source, msg));
                } else {
                    let outcome = stage.command(&msg);
                    log_outcome(&outcome, &stage.drive, &mut reach_log, &mut reject_log);
                }
            }
            Ok(()) = updates.changed() => {
                let new = updates.borrow_and_update().clone();
                let operator = apply_param_changes(
                    &params, &new, &mut stage.drive, &mut pacer, &mut rtf, in_lockstep, wall_ns(), block_k, fs,
                );
                if operator && in_lockstep {
                    injected += 1;
                }
                params = new;
            }
            _ = block_due(ready) => {
                if ready.is_none() {
                    continue;
                }
                // Place the commands: a stand node's (origin ORIGIN_STAND, its sender
                // announced) at its stamp plus the loop delay, an operator's at this block's
                // first sample.
                let next = stage.drive.next_index();
                for (source, msg) in unplaced.drain(..) {
                    let at = if msg.origin == DriveCommandMsg::ORIGIN_STAND {
                        let before = last_effect.get(&source).copied().unwrap_or(0);
                        let at = effect_index(&msg.header.stamp, &settings.loop_delay, fs, before);
                        last_effect.insert(source, at);
                        if at < next {
                            counts.late_commands += 1;
                        }
                        at
                    } else {
                        injected += 1;
                        next
                    };
                    stage.schedule(&msg, at);
                }
                // The block's samples, clock, state and progress go out together.
                let batch = batcher.hold();
                let out = stage.block()?;
                for a in stage.applied() {
                    log_outcome(&a.outcome, &stage.drive, &mut reach_log, &mut reject_log);
                }
                block_k += 1;
                counts.blocks += 1;
                stall.moved();
                samples_stamp = out.samples.header.stamp.clone();
                if let Err(e) = samples_pub.publish(out.samples) {
                    counts.publish_errors += 1;
                    publish_log.log(log::Level::Warn, e);
                }
                let next = stage.drive.next_index();
                let next_stamp = stand_time::of_sample(next, fs);
                stand_clock.set_ns(next_stamp.to_nanos());
                if let Err(e) = clock_pub.publish(Clock { clock: next_stamp }) {
                    counts.publish_errors += 1;
                    log::debug!("{e}");
                }
                if let Some((msg, left)) = out.state {
                    if let Some(from) = left {
                        log::warn!(
                            "drive state {} -> {} at stand time {:.3} s",
                            state_name(from),
                            state_name(stage.drive.run_state()),
                            stand_time::seconds(&msg.header.stamp)
                        );
                    }
                    state_stamp = msg.header.stamp.clone();
                    if let Err(e) = state_pub.publish(msg) {
                        counts.publish_errors += 1;
                        publish_log.log(log::Level::Warn, e);
                    }
                }
                publish_progress(
                    &mut link,
                    progress(
                        next,
                        fs,
                        (&samples_topic, &samples_stamp),
                        (&state_topic, &state_stamp),
                        injected,
                    ),
                );
                drop(batch);
                if rtf == 0.0 {
                    // As fast as allowed, but let the runtime's other tasks run.
                    tokio::task::yield_now().await;
                }
            }
        }
    }
    // What went out reaches every live reader before the process exits.
    fly_node::deliver_before_exit(
        &[&samples_pub, &state_pub, &clock_pub, &link],
        fly_node::DELIVER_AT_EXIT,
    );
    log::info!(
        "fly_drive stopped cleanly after {} samples ({} late blocks)",
        stage.drive.next_index(),
        counts.late_blocks
    );
    Ok(())
}

/// The error line of a stalled stand: who holds the horizon, and the likely cause.
fn stall_line(t: &Tracker, holder: &str, command_topic: &str, s: &Settings) -> String {
    let mut line = format!(
        "the stand is stalled: for {STALL_S} s of wall time no node has progressed and the \
         lockstep horizon has not moved; {holder} holds it"
    );
    match t.confirmed(holder) {
        None => {
            line.push_str(" (its progress is not confirmed yet: the data it names has not arrived)")
        }
        Some(p) => line.push_str(&format!(
            " at stand time {:.6} s",
            stand_time::seconds(&Time::from_nanos(p.stamp_ns))
        )),
    }
    let sends_commands = t
        .confirmed(holder)
        .is_some_and(|p| p.publishes(command_topic));
    if holder == "fly_controller" || sends_commands {
        line.push_str(&format!(
            "; loop_delay_s ({} s) may be shorter than the loop's latency (one block plus the \
             estimator's detection latency)",
            s.loop_delay.delay_ns as f64 * 1e-9
        ));
    }
    line
}

/// Logs a command's outcome (reach clamps and rejections rate-limited).
fn log_outcome(
    outcome: &Result<crate::core::CommandOutcome, crate::core::CommandError>,
    drive: &Drive,
    reach_log: &mut LogLimiter,
    reject_log: &mut LogLimiter,
) {
    match outcome {
        Ok(o) if o.reach_limited => {
            if let Some(held) = reach_log.admit(Instant::now()) {
                log::warn!("{}", reach_clamp_line(&drive.snapshot(0.0), held));
            }
        }
        Ok(o) if o.limited => log::debug!("command clamped to the limits"),
        Ok(_) => {}
        Err(e) => reject_log.log(
            log::Level::Warn,
            format_args!("drive/command rejected: {e}"),
        ),
    }
}

/// Live parameter changes: power values become an operator command (applied before the next
/// block; true when there was one), the real-time factor re-paces (0 only in lockstep).
#[allow(clippy::too_many_arguments)]
fn apply_param_changes(
    old: &ParamValues,
    new: &ParamValues,
    drive: &mut Drive,
    pacer: &mut pacing::Pacer,
    rtf: &mut f64,
    in_lockstep: bool,
    wall_ns: u64,
    block_k: u64,
    fs: f64,
) -> bool {
    let changed = |name: &str| match (old.get(name), new.get(name)) {
        (Ok(a), Ok(b)) => a != b,
        _ => false,
    };
    let value = |name: &str| new.f64(name).unwrap_or(f64::NAN);
    let mut cmd = DriveCommand::default();
    for (name, bit) in [
        ("power_frequency_hz", DriveCommand::SET_FREQUENCY),
        ("power_amplitude_m", DriveCommand::SET_AMPLITUDE),
        ("power_offset_m", DriveCommand::SET_OFFSET),
    ] {
        if changed(name) {
            cmd.fields |= bit;
        }
    }
    cmd.power_frequency_hz = value("power_frequency_hz");
    cmd.power_amplitude_m = value("power_amplitude_m");
    cmd.power_offset_m = value("power_offset_m");
    let operator = cmd.fields != 0;
    if operator {
        let now_s = drive.next_index() as f64 / fs;
        match drive.apply_command(now_s, &cmd) {
            Ok(o) => log::info!(
                "operator power command from parameters (limited: {})",
                o.limited
            ),
            Err(e) => log::warn!("parameter command rejected: {e}"),
        }
    }
    if changed("real_time_factor") {
        let v = value("real_time_factor");
        if v > 0.0 {
            pacer.set_real_time_factor(wall_ns, block_k, v);
            *rtf = v;
            log::info!("real-time factor now {v}");
        } else if in_lockstep {
            *rtf = 0.0;
            log::info!("real-time factor now 0: as fast as the lockstep allows");
        } else {
            log::warn!(
                "parameter `real_time_factor` = {v} ignored: clock_mode real_time needs (0, 100]; \
                 still {}",
                *rtf
            );
        }
    }
    operator
}

/// Why a drive that got SIGUSR1 is held safe (in its rejections and `/diagnostics`).
pub const HOLD_REASON: &str = "SIGUSR1: held safe by the operator";

/// The log line of a command clamped to the linkage's reach (`held`: clamps not logged since).
fn reach_clamp_line(s: &DriveState, held: u64) -> String {
    let t = &s.target;
    let r = &s.reach;
    format!(
        "drive/command past the linkage's reach (eq. (1) toggle point, margin included): \
         clamped to amplitude {:.1} um, offset {:.1} um at delta2 {:.1} um, delta3 {:.1} um \
         (reachable: offset - {f} amplitude >= {:.1} um, offset + {f} amplitude <= {:.1} um at the \
         present delta2/delta3); {held} more clamped since the last line",
        t.power_amplitude_m * 1e6,
        t.power_offset_m * 1e6,
        t.delta2_m * 1e6,
        t.delta3_m * 1e6,
        r.power_min_m * 1e6,
        r.power_max_m * 1e6,
        f = r.amplitude_factor,
    )
}

fn publish_diag(d: &Diagnostics, drive: &Drive, c: &ShellCounts, clock: &ClockDiag) {
    let s = drive.snapshot(drive.next_index() as f64 / drive.config().sample_rate_hz);
    let (level, msg) = match s.state {
        RunState::Safe if drive.held().is_some() => (
            Level::Warn,
            "SAFE: held (SIGUSR1); restart the drive to resume",
        ),
        RunState::Safe => (Level::Warn, "SAFE: watchdog tripped (no command in time)"),
        RunState::Idle => (Level::Ok, "IDLE: waiting for a first command"),
        RunState::Running if s.reach_limited => (
            Level::Warn,
            "RUNNING, last command clamped to the linkage's reach",
        ),
        RunState::Running if s.limited => {
            (Level::Warn, "RUNNING, last command clamped to the limits")
        }
        RunState::Running => (Level::Ok, "RUNNING"),
    };
    d.set_status(level, msg);
    d.set_value("state", state_name(s.state));
    d.set_value("held_safe", drive.held().is_some().to_string());
    d.set_value(
        "watchdog",
        if s.state == RunState::Safe {
            "tripped"
        } else if s.state == RunState::Running {
            "armed"
        } else {
            "idle"
        },
    );
    d.set_value("limited", s.limited.to_string());
    d.set_value("reach_limited", s.reach_limited.to_string());
    d.set_value("reach_clamps", s.reach_clamps.to_string());
    d.set_value("reach_held_samples", s.reach_held_samples.to_string());
    d.set_value("reach_power_min_m", format!("{:.4e}", s.reach.power_min_m));
    d.set_value("reach_power_max_m", format!("{:.4e}", s.reach.power_max_m));
    d.set_value("command_age_s", format!("{:.3}", s.command_age_s));
    d.set_value("commands_accepted", s.commands_accepted.to_string());
    d.set_value("commands_rejected", s.commands_rejected.to_string());
    d.set_value("samples_emitted", s.samples_emitted.to_string());
    d.set_value(
        "sample_rate_wall_hz",
        format!("{:.1}", clock.sample_rate_wall_hz),
    );
    d.set_value(CLOCK_MODE, clock.mode);
    d.set_value(
        "real_time_factor_achieved",
        format!("{:.3}", clock.real_time_factor_achieved),
    );
    d.set_value(
        "lockstep_horizon_s",
        clock
            .horizon_s
            .map_or_else(String::new, |h| format!("{h:.6}")),
    );
    d.set_value("lockstep_waiting_for", clock.waiting_for.clone());
    d.set_value("late_commands", c.late_commands.to_string());
    d.set_value("late_blocks", c.late_blocks.to_string());
    d.set_value("pacing_resyncs", c.resyncs.to_string());
    d.set_value("publish_errors", c.publish_errors.to_string());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_give_a_valid_drive_with_the_brief_watchdog() {
        let specs = param_specs();
        let params =
            fly_node::params::resolve(&specs, &[], &[], "/fly/fly_drive", NODE_NAME, NODE_NAME)
                .expect("defaults resolve");
        let s = Settings::from_params(&params).expect("defaults are valid");
        assert_eq!(s.drive.watchdog_timeout_s, 0.25);
        assert_eq!(
            s.drive.watchdog_timeout_s,
            crate::core::Config::default().watchdog_timeout_s
        );
        assert_eq!(s.clock_mode, ClockMode::Lockstep);
        assert_eq!(s.loop_delay.delay_ns, 20_000_000);
        assert_eq!(s.drive.block_samples, 100);
        assert!((s.block_s() - 0.01).abs() < 1e-15);
    }

    #[test]
    fn a_cross_checked_parameter_is_named_with_its_range() {
        let specs = param_specs();
        let args = fly_node::args::RosArgs::parse(
            "--ros-args -p sample_rate_hz:=1000.0 -p frequency_max_hz:=200.0".split(' '),
        )
        .expect("args");
        let params = fly_node::params::resolve(
            &specs,
            &[],
            &args.params,
            "/fly/fly_drive",
            NODE_NAME,
            NODE_NAME,
        )
        .expect("each value alone is in range");
        let e = Settings::from_params(&params).unwrap_err().to_string();
        assert!(
            e.contains("frequency_max_hz") && e.contains("200") && e.contains("100]"),
            "{e}"
        );
        let args =
            fly_node::args::RosArgs::parse("--ros-args -p power_frequency_hz:=500.0".split(' '))
                .expect("args");
        let params = fly_node::params::resolve(
            &specs,
            &[],
            &args.params,
            "/fly/fly_drive",
            NODE_NAME,
            NODE_NAME,
        )
        .expect("in the declared range");
        let e = Settings::from_params(&params).unwrap_err().to_string();
        assert!(e.contains("power_frequency_hz") && e.contains("500"), "{e}");
    }
}
