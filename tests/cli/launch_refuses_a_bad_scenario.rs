//! `launch.sh` validates the scenario (`world_node info`) before it starts anything: a bad
//! file gets exit 2, a message naming the field, and no process, log or result file (with
//! `--isolated` no `netns.pid` either).

use std::process::Command;

use crate::common::*;

#[test]
fn launch_refuses_a_bad_scenario_before_starting_anything() {
    ensure_built();
    let dir = out_dir("launch_bad_scenario");
    let path = bad_scenario(&dir);
    // Also --isolated (root: a network namespace): its netns.pid and netns.domain go too.
    for isolated in [false, true] {
        let run_dir = dir.join(if isolated { "run_isolated" } else { "run" });
        let mut launch = Command::new(root().join("launch_scripts/launch.sh"));
        launch
            .arg("--scenario")
            .arg(&path)
            .arg("--out")
            .arg(&run_dir);
        if isolated {
            launch.arg("--isolated");
        }
        let out = launch.output().expect("run launch.sh");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains("model.r_s: must be a positive number"),
            "{err}"
        );
        for file in [
            "processes.json",
            "summary.json",
            "report.txt",
            "logs/world.log",
            "netns.pid",
            "netns.domain",
        ] {
            assert!(!run_dir.join(file).exists(), "{file} exists: half-started");
        }
    }
}

#[test]
fn world_node_info_describes_a_valid_scenario() {
    ensure_built();
    let out = Command::new(bin("world_node"))
        .args(["info", "--json", "--scenario"])
        .arg(root().join("scenarios/example3.toml"))
        .output()
        .expect("run world_node info");
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["n_agents"], 50);
    assert_eq!(v["dimension"], 2);
}

/// `--rt-priority` is for real time: a lockstep team under SCHED_FIFO would starve the
/// machine. launch.sh refuses it before starting anything, and so do the nodes themselves
/// when run by hand.
#[test]
fn rt_priority_in_lockstep_is_refused_before_starting_anything() {
    ensure_built();
    let dir = out_dir("launch_rt_lockstep");
    let out = Command::new(root().join("launch_scripts/launch.sh"))
        .args([
            "--scenario",
            "scenarios/example2.toml",
            "--rt-priority",
            "20",
            "--out",
        ])
        .arg(&dir)
        .current_dir(root())
        .output()
        .expect("run launch.sh");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--rt-priority: is for --mode realtime"),
        "{err}"
    );
    assert!(!dir.join("logs/world.log").exists(), "half-started");
    let agent = Command::new(bin("agent_node"))
        .args([
            "--scenario",
            "scenarios/example2.toml",
            "--id",
            "1",
            "--rt-priority",
            "20",
        ])
        .current_dir(root())
        .output()
        .expect("run agent_node");
    let err = String::from_utf8_lossy(&agent.stderr);
    assert_eq!(agent.status.code(), Some(2), "{err}");
    assert!(
        err.contains("error: --rt-priority: is for --mode realtime"),
        "{err}"
    );
    let bad = Command::new(root().join("launch_scripts/launch.sh"))
        .args([
            "--scenario",
            "scenarios/example2.toml",
            "--mode",
            "realtime",
        ])
        .args(["--rt-priority", "100", "--out"])
        .arg(&dir)
        .current_dir(root())
        .output()
        .expect("run launch.sh");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("from 1 to 99, got '100'"), "{err}");
}
