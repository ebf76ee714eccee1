//! Gating: with Example 2 exactly as printed (G35 = 2 t1 + t2, not robustly connected) the
//! certifier refutes the initial topology; no control is ever applied, the world integrates
//! nothing, every process reports the refusal and exits with its documented code, and the
//! witness theta is in the report.

use std::time::Duration;

use crate::common::*;

#[test]
fn printed_example2_is_refused() {
    let out = out_dir("printed_example2_refused");
    let l = launch(
        "scenarios/example2_printed.toml",
        &out,
        &[],
        Duration::from_secs(300),
    );
    // launch.sh returns the world's code: 4 = refuted (formation_core::Exit::Refuted), the
    // same code for the certifier (as `certifier_node certify`), the world and every agent.
    assert_eq!(l.code, 4, "{}", l.describe());
    assert_all_exit(&l, &[], 4);

    let s = l.json("summary.json");
    assert_eq!(s["steps"], 0, "the world integrated although refused");
    assert_eq!(s["completed"], false);
    assert_eq!(
        s["max_input_norm"].as_f64(),
        Some(0.0),
        "a control input was applied"
    );
    let reason = s["stop_reason"].as_str().expect("stop_reason");
    assert!(
        reason.contains("refused") && reason.contains("witness theta"),
        "{reason}"
    );

    // The witness: a theta in the unit disc where the graph falls apart.
    let cert = l.json("certificate_report.json");
    assert_eq!(cert["verdict"], "refuted");
    let w: Vec<f64> = cert["witness_theta"]
        .as_array()
        .expect("witness")
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(w.len(), 2);
    assert!(
        w[0] * w[0] + w[1] * w[1] <= 1.0 + 1e-9,
        "witness {w:?} outside Omega"
    );
    assert!(
        2.0 * w[0] + w[1] <= 1e-9,
        "at the witness G35 = 2 t1 + t2 must not be positive: {w:?}"
    );
    let report = std::fs::read_to_string(out.join("report.txt")).expect("report.txt");
    assert!(
        report.contains("REFUTED") && report.contains("witness theta"),
        "{report}"
    );

    // No agent ever sent a command (the trajectory holds its header only).
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).expect("trajectory.csv");
    assert_eq!(
        traj.lines().count(),
        1,
        "trajectory rows were written: {traj}"
    );
    for i in 1..=6 {
        let log = l.log(&format!("agent_{i}"));
        assert!(
            log.contains("REFUSED") || log.contains("refusal"),
            "agent {i} did not report the refusal:\n{log}"
        );
    }
}

#[test]
fn printed_example2_runs_loudly_with_allow_uncertified() {
    let out = out_dir("printed_example2_allow_uncertified");
    let l = launch(
        "scenarios/example2_printed.toml",
        &out,
        &["--allow-uncertified", "--t-final", "1"],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    // The certifier still refutes (exit 4); world and agents run anyway.
    assert_all_exit(&l, &[("certifier", 4)], 0);
    assert_eq!(l.json("summary.json")["steps"], 100);
    assert!(
        l.log("world").contains("WARNING: --allow-uncertified"),
        "{}",
        l.log("world")
    );
    for i in 1..=6 {
        let log = l.log(&format!("agent_{i}"));
        assert!(log.contains("WARNING"), "agent {i} ran silently:\n{log}");
    }
}
