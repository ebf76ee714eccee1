//! The robust margin live (`launch.sh --margin`): the world publishes every edge event on
//! `/formation/edge_events`, the certifier follows them after its verdict and re-certifies
//! the current uncertain graph beside the team (`certifier_node run --margin`). In lockstep
//! its series equals `world_node simulate --margin`'s, row for row (every column but the
//! compute time) and link for link, and the run still equals `simulate` bit for bit.

use std::time::Duration;

use crate::common::*;

const T_FINAL: &str = "20";

/// margin.csv without its last column (compute_seconds, the one measured figure).
fn without_compute_time(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string())
        .collect()
}

#[test]
fn lockstep_margin_series_equals_simulate() {
    let out = out_dir("margin_lockstep");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--margin", "--t-final", T_FINAL],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_equals_simulate(&out, "margin_lockstep_simulate", &["--t-final", T_FINAL]);
    let sim = out_dir("margin_lockstep_simulate_margin");
    simulate(
        "scenarios/example2.toml",
        &sim,
        &["--t-final", T_FINAL, "--margin"],
    );
    let read = |dir: &std::path::Path, name: &str| {
        std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let (ours, theirs) = (read(&out, "margin.csv"), read(&sim, "margin.csv"));
    let rows = without_compute_time(&ours);
    assert_eq!(rows, without_compute_time(&theirs), "margin.csv");
    // G(t0, theta) and Example 2's edge events to t = 20 (10 of them).
    assert!(rows.len() >= 1 + 1 + 5, "{ours}");
    assert_eq!(
        read(&out, "critical_links.csv"),
        read(&sim, "critical_links.csv"),
        "critical_links.csv"
    );
    // Each row was published on /formation/margin with its lag, and the certifier waited for
    // the world's last edge event before leaving (no warning that it did not come).
    let log = l.log("certifier");
    assert_eq!(
        log.matches("robust margin at step").count(),
        rows.len() - 1,
        "{log}"
    );
    assert!(!log.contains("did not come"), "{log}");
    assert!(!log.contains("not proven positive"), "{log}");
}
