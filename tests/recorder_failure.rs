//! A recorder killed by a full disk, over real processes: `flystand launch --record` with the bag
//! on an 8 MiB tmpfs (mounted in a private mount namespace of the launch process, so nothing
//! outside sees it). When the disk fills, the recorder stops with an error naming the cause,
//! launch says what happened and (default `--on-recorder-failure safe`) holds the drive safe:
//! the drive goes SAFE and refuses the controller's commands, the plant, sensor, estimator and
//! controller keep running, and launch keeps supervising; at Ctrl-C it exits non-zero naming the
//! recorder's failure (before, it stopped the whole stand at once).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::time::{Duration, Instant};

use fly_msgs::fly::DriveState;
use fly_msgs::sensor_msgs::JointState;
use fly_msgs::topics;
use harness::stand_set::{self, NS};
use harness::{bin_path, Stand};

#[test]
// In real-time mode (a stand with hardware): the drive keeps its pace whatever the recorder
// does. (In lockstep the recorder is a lockstep node, so a dead one holds the stand.)
fn a_recorder_killed_by_a_full_disk_leaves_the_stand_safe_and_running() {
    let mut stand = Stand::new("recorder_full_disk");
    let states = stand_set::probe::<DriveState>(&stand, &topics::DRIVE_STATE);
    let angles = stand_set::probe::<JointState>(&stand, &topics::WING_ANGLE);
    let disk = stand.dir.path().join("disk");
    std::fs::create_dir(&disk).unwrap();
    let exe_dir = bin_path("fly_drive").parent().unwrap().to_path_buf();
    let script = format!(
        "mount -t tmpfs -o size=8m flystand-full-disk {disk} && exec {flystand} launch \
         --exe-dir {exe} --params-file {params} --namespace {NS} --record {disk}/bag \
         -- -p fly_drive:clock_mode:=real_time",
        disk = disk.display(),
        flystand = bin_path("flystand").display(),
        exe = exe_dir.display(),
        params = stand_set::params_file().display(),
    );
    stand.spawn("launch", "unshare", &["-m", "sh", "-c", &script]);
    states
        .wait_for(Duration::from_secs(60), "the drive RUNNING", |m| {
            m.iter().any(|(_, s)| s.state == DriveState::STATE_RUNNING)
        })
        .unwrap();
    let launch = stand.proc("launch");
    launch
        .wait_log(Duration::from_secs(120), "fly_recorder exited with code 1")
        .unwrap();
    let t_fail = Instant::now();
    let log = launch.log();
    assert!(log.contains("No space left on device"), "{log}");
    assert!(log.contains("fly_drive held safe"), "{log}");
    assert!(!log.contains("stopping the others"), "{log}");
    // The drive goes SAFE within a second of launch's report, and stays SAFE while the
    // controller keeps commanding it (its commands are counted as rejected).
    states
        .wait_for(Duration::from_secs(2), "the drive SAFE", |m| {
            m.iter()
                .any(|(t, s)| *t >= t_fail && s.state == DriveState::STATE_SAFE)
        })
        .unwrap();
    let safe_from = Instant::now();
    let rejected_at =
        |m: &[(Instant, DriveState)]| m.last().map_or(0, |(_, s)| s.commands_rejected);
    let rejected0 = states.with(rejected_at);
    let angles0 = angles.count();
    states
        .wait_for(Duration::from_secs(10), "100 more rejected commands", |m| {
            rejected_at(m) >= rejected0 + 100
        })
        .unwrap();
    angles
        .wait_for(Duration::from_secs(10), "2000 more wing angles", |m| {
            m.len() >= angles0 + 2000
        })
        .unwrap();
    states.with(|m| {
        let after: Vec<_> = m.iter().filter(|(t, _)| *t >= safe_from).collect();
        assert!(after.len() >= 5, "{} drive states", after.len());
        assert!(
            after
                .iter()
                .all(|(_, s)| s.state == DriveState::STATE_SAFE && s.power_amplitude_m < 300e-6),
            "the drive left SAFE after the recorder failed"
        );
    });
    let launch = stand.proc("launch");
    assert!(
        launch.try_status().is_none(),
        "launch ended: {}",
        launch.log()
    );
    // Ctrl-C: launch stops everything and exits non-zero naming the failure.
    launch.signal(libc::SIGINT);
    let st = launch.wait_exit(Duration::from_secs(20)).unwrap();
    let log = launch.log();
    assert_eq!(st.code(), Some(1), "{log}");
    assert!(
        log.contains("recording stopped") && log.contains("all nodes stopped on request"),
        "{log}"
    );
}
