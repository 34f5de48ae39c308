//! `flystand launch` as a process supervisor: it passes the ROS arguments, prefixes logs, stops
//! everything on SIGINT, and stops everything (naming the culprit) when one node dies.
//! The node executables are small shell stand-ins in a temp folder (`--exe-dir`), so these tests
//! exercise the launcher alone; the real node set is launched by the end-to-end stand tests.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

mod harness;

use std::path::Path;
use std::time::Duration;

use harness::{bin_path, wait_until, Stand};

/// Writes an executable stand-in for each node: it prints its arguments and pid, then runs `body`.
fn fake_nodes(dir: &Path, body: &dyn Fn(&str) -> String) {
    for n in [
        "fly_plant",
        "fly_torque_sensor",
        "fly_estimator",
        "fly_controller",
        "fly_state_publisher",
        "fly_drive",
        "fly_recorder",
    ] {
        let p = dir.join(n);
        let script = format!(
            "#!/bin/sh\necho \"up pid=$$ args=$*\"\necho $$ > {pidfile}\n{body}\n",
            pidfile = dir.join(format!("{n}.pid")).display(),
            body = body(n)
        );
        std::fs::write(&p, script).unwrap();
        std::fs::set_permissions(&p, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    }
}

/// `flystand launch --exe-dir DIR --params-file config/stand.yaml EXTRA...` as child `launch`.
fn launch_fakes<'a>(stand: &'a mut Stand, dir: &Path, extra: &[&str]) -> &'a mut harness::Proc {
    let params = harness::repo_root().join("config/stand.yaml");
    let mut args = vec![
        "launch",
        "--exe-dir",
        dir.to_str().unwrap(),
        "--params-file",
        params.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    stand.spawn("launch", bin_path("flystand"), &args)
}

fn pid_alive(pid: i32) -> bool {
    // A zombie still has /proc/<pid>; treat state Z as dead.
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s.contains(") Z "),
        Err(_) => false,
    }
}

fn read_pid(dir: &Path, n: &str) -> Option<i32> {
    std::fs::read_to_string(dir.join(format!("{n}.pid")))
        .ok()
        .and_then(|s| s.trim().parse().ok())
}

#[test]
fn sigint_stops_every_node_and_exits_zero() {
    let mut stand = Stand::new_without_dds("launch_sigint");
    let dir = stand.dir.path().join("bin");
    std::fs::create_dir(&dir).unwrap();
    fake_nodes(&dir, &|_| {
        "trap 'echo got-int; exit 0' INT\nwhile :; do sleep 0.05; done".into()
    });
    let params = harness::repo_root().join("config/stand.yaml");
    let args = [
        "launch",
        "--exe-dir",
        dir.to_str().unwrap(),
        "--params-file",
        params.to_str().unwrap(),
        "--namespace",
        "/fly2",
        "--",
        "-p",
        "x:=1",
    ];
    let p = stand.spawn("launch", bin_path("flystand"), &args);
    p.wait_log(Duration::from_secs(10), "[launch] started")
        .unwrap();
    // Every node got the namespace, the parameter file and the extra arguments, and its log
    // lines come prefixed with its name.
    for n in ["fly_plant", "fly_drive", "fly_controller"] {
        p.wait_log(Duration::from_secs(10), &format!("[{n}"))
            .unwrap();
    }
    let log = p.log();
    assert!(
        log.contains(&format!(
            "args=--ros-args -r __ns:=/fly2 --params-file {} --enclave /fly2/fly_plant -p x:=1",
            params.display()
        )),
        "{log}"
    );
    assert!(
        !log.contains("[fly_recorder"),
        "the recorder starts only with --record: {log}"
    );
    let nodes = [
        "fly_plant",
        "fly_torque_sensor",
        "fly_estimator",
        "fly_controller",
        "fly_state_publisher",
        "fly_drive",
    ];
    // Every node's pid file, not only the first ones (the launcher starts them in turn).
    wait_until(Duration::from_secs(10), "pid files", || {
        nodes.iter().all(|n| read_pid(&dir, n).is_some())
    })
    .unwrap();
    let pids: Vec<i32> = nodes.iter().map(|n| read_pid(&dir, n).unwrap()).collect();
    p.signal(libc::SIGINT);
    let st = p.wait_exit(Duration::from_secs(10)).unwrap();
    assert_eq!(st.code(), Some(0), "{}", p.log());
    assert!(
        p.log().contains("got-int"),
        "nodes did not get SIGINT: {}",
        p.log()
    );
    for pid in pids {
        assert!(!pid_alive(pid), "node pid {pid} still alive");
    }
}

#[test]
fn one_node_dying_stops_the_rest_and_names_it() {
    let mut stand = Stand::new_without_dds("launch_death");
    let dir = stand.dir.path().join("bin");
    std::fs::create_dir(&dir).unwrap();
    fake_nodes(&dir, &|n| {
        if n == "fly_plant" {
            // Dies once the others are up.
            "sleep 0.5; echo plant-fails >&2; exit 7".into()
        } else {
            "while :; do sleep 0.05; done".into()
        }
    });
    let params = harness::repo_root().join("config/stand.yaml");
    let p = stand.spawn(
        "launch",
        bin_path("flystand"),
        &[
            "launch",
            "--exe-dir",
            dir.to_str().unwrap(),
            "--params-file",
            params.to_str().unwrap(),
        ],
    );
    let st = p.wait_exit(Duration::from_secs(20)).unwrap();
    assert_ne!(st.code(), Some(0));
    let log = p.log();
    assert!(log.contains("fly_plant exited with code 7"), "{log}");
    assert!(
        log.contains("plant-fails"),
        "stderr of the node not relayed: {log}"
    );
    let drive = read_pid(&dir, "fly_drive").unwrap();
    assert!(
        !pid_alive(drive),
        "fly_drive still alive after fly_plant died"
    );
}

#[test]
fn bad_arguments_are_rejected_before_anything_starts() {
    let mut stand = Stand::new_without_dds("launch_bad");
    let p = stand.spawn(
        "launch",
        bin_path("flystand"),
        &["launch", "--nodes", "fly_wing"],
    );
    let st = p.wait_exit(Duration::from_secs(10)).unwrap();
    assert_ne!(st.code(), Some(0));
    assert!(
        p.log().contains("unknown node \"fly_wing\"; valid nodes:"),
        "{}",
        p.log()
    );
    let p = stand.spawn(
        "launch2",
        bin_path("flystand"),
        &["launch", "--params-file", "/nonexistent/stand.yaml"],
    );
    p.wait_exit(Duration::from_secs(10)).unwrap();
    assert!(
        p.log()
            .contains("parameter file /nonexistent/stand.yaml not found"),
        "{}",
        p.log()
    );
}

#[test]
fn record_starts_the_recorder_first_with_its_own_flags() {
    let mut stand = Stand::new_without_dds("launch_record");
    let dir = stand.dir.path().join("bin");
    std::fs::create_dir(&dir).unwrap();
    fake_nodes(&dir, &|_| {
        "trap 'exit 0' INT\nwhile :; do sleep 0.05; done".into()
    });
    let params = harness::repo_root().join("config/stand.yaml");
    let bag = stand.dir.path().join("run_bag");
    let p = launch_fakes(&mut stand, &dir, &["--record", bag.to_str().unwrap()]);
    p.wait_log(Duration::from_secs(10), "[fly_recorder")
        .unwrap();
    p.wait_log(
        Duration::from_secs(10),
        "[launch] started fly_recorder, fly_plant",
    )
    .unwrap();
    // The bag says the drive's clock mode (the stand's parameter file: lockstep).
    let want = format!(
        "args=-o {} -a --custom-data clock_mode=lockstep --ros-args -r __ns:=/fly --params-file {}",
        bag.display(),
        params.display()
    );
    p.wait_log(Duration::from_secs(10), &want).unwrap();
    p.signal(libc::SIGINT);
    assert_eq!(
        p.wait_exit(Duration::from_secs(10)).unwrap().code(),
        Some(0)
    );
}

/// `--on-recorder-failure`: the recorder exits 1 after the set is up. `safe` (the default) sends
/// fly_drive SIGUSR1 and keeps every other node running; `continue` keeps all running and sends
/// nothing; `stop` stops all at once. Launch names the failure and, at Ctrl-C (or at once for
/// `stop`), exits non-zero.
#[test]
fn a_failed_recorder_is_handled_as_the_operator_chose() {
    for policy in ["safe", "continue", "stop"] {
        let mut stand = Stand::new_without_dds(&format!("launch_recfail_{policy}"));
        let dir = stand.dir.path().join("bin");
        std::fs::create_dir(&dir).unwrap();
        let usr1 = dir.join("drive.usr1");
        let usr1_s = usr1.display().to_string();
        fake_nodes(&dir, &|n| match n {
            "fly_recorder" => "sleep 0.5; echo 'error: disk full' >&2; exit 1".into(),
            "fly_drive" => format!(
                "trap 'echo usr1 > {usr1_s}' USR1\ntrap 'exit 0' INT\nwhile :; do sleep 0.05; done"
            ),
            _ => "trap 'exit 0' INT\nwhile :; do sleep 0.05; done".into(),
        });
        let bag = stand.dir.path().join("bag");
        let p = launch_fakes(
            &mut stand,
            &dir,
            &[
                "--record",
                bag.to_str().unwrap(),
                "--on-recorder-failure",
                policy,
            ],
        );
        p.wait_log(Duration::from_secs(10), "fly_recorder exited with code 1")
            .unwrap();
        let drive = read_pid(&dir, "fly_drive").unwrap();
        if policy == "stop" {
            let st = p.wait_exit(Duration::from_secs(10)).unwrap();
            assert_eq!(st.code(), Some(1), "{}", p.log());
            assert!(p.log().contains("stopping the others"), "{}", p.log());
            assert!(!pid_alive(drive), "fly_drive alive after stop");
            continue;
        }
        if policy == "safe" {
            wait_until(Duration::from_secs(5), "SIGUSR1 at fly_drive", || {
                usr1.exists()
            })
            .unwrap();
            assert!(p.log().contains("fly_drive held safe"), "{}", p.log());
        } else {
            assert!(p.log().contains("runs on unrecorded"), "{}", p.log());
        }
        // The others keep running (checked twice, some time apart, to see they are not dying).
        for _ in 0..2 {
            for n in ["fly_plant", "fly_controller", "fly_drive"] {
                let pid = read_pid(&dir, n).unwrap();
                assert!(pid_alive(pid), "{policy}: {n} died: {}", p.log());
            }
            assert!(
                p.try_status().is_none(),
                "{policy}: launch ended: {}",
                p.log()
            );
            // An observation window: a set being stopped is gone well within it.
            std::thread::sleep(Duration::from_millis(300));
        }
        assert_eq!(usr1.exists(), policy == "safe", "{policy}");
        p.signal(libc::SIGINT);
        let st = p.wait_exit(Duration::from_secs(10)).unwrap();
        assert_eq!(st.code(), Some(1), "{policy}: {}", p.log());
        assert!(
            p.log().contains("recording stopped") && p.log().contains("stopped on request"),
            "{}",
            p.log()
        );
    }
}
