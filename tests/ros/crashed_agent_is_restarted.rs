//! A crashed agent is restarted and the run goes on, exactly: for three seeds, a seeded
//! choice of agent is killed (SIGKILL) at a seeded point of a lockstep Example 2 run; launch.sh
//! restarts it, the new process rejoins from the latched state, neighbour set and certificate,
//! and the run equals `world_node simulate` bit for bit (summary and `trajectory.csv`). The
//! report lists the crash and the restart; no process is left behind.

use std::time::Duration;

use crate::common::*;

const HORIZON: &str = "30";

/// (agent 1..=6, trajectory.csv size in bytes at which it is killed) of a seed: a fixed
/// multiplicative hash, so each seed always picks the same, and the seeds spread.
fn kill_point(seed: u64) -> (u64, u64) {
    let h = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17);
    (1 + h % 6, 50_000 + (h >> 8) % 550_000)
}

#[test]
fn agents_killed_at_seeded_points_are_restarted_and_the_run_equals_simulate() {
    for seed in 1..=3 {
        let (agent, size) = kill_point(seed);
        let fault = format!(
            r#"
grown_past {size}
pkill -KILL -P $L -f -- "agent_node --scenario .* --id {agent}( |$)" && echo killed >"$O.killed"
"#
        );
        let name = format!("crashed_agent_seed{seed}");
        let args = format!("--t-final {HORIZON}");
        let r = launch_with_fault(&name, &args, &fault, Duration::from_secs(240));
        r.assert_one_restart_after_sigkill(&format!("agent_{agent}"));
        let report = std::fs::read_to_string(r.out.join("report.txt")).unwrap();
        let listed = format!("restarts        agent_{agent} (exit 137 at ");
        assert!(report.contains(&listed), "{report}");
        let sim_name = format!("crashed_agent_seed{seed}_simulate");
        assert_equals_simulate(&r.out, &sim_name, &["--t-final", HORIZON]);
    }
}

/// A crash must not stop the team thousands of steps later. A dead agent's readers stay
/// matched until its participant's lease ends; a reliable writer that kept every sample they
/// never acknowledged stopped the world 8,192 steps (RustDDS's writer limit) after the kill.
/// Here agent 3 is killed early in a 15,000-step run and the world goes on more than 10,000
/// steps past the kill, with its restarted process and its dead one's readers both matched
/// for a while, and the run still equals simulate.
#[test]
fn a_crashed_agent_never_stops_the_world_thousands_of_steps_later() {
    const LONG_HORIZON: &str = "150";
    // About 740 bytes of trajectory.csv a step (one row): the kill falls near step 1,500;
    // the marker holds the rows written by then, a bound above the step of the kill.
    let fault = r#"
grown_past 1100000
pkill -KILL -P $L -f -- "agent_node --scenario .* --id 3( |$)" && wc -l <"$O/trajectory.csv" >"$O.killed"
"#;
    let args = format!("--t-final {LONG_HORIZON}");
    let r = launch_with_fault(
        "crashed_agent_long_run",
        &args,
        fault,
        Duration::from_secs(400),
    );
    r.assert_one_restart_after_sigkill("agent_3");
    let procs = read_json(&r.out.join("processes.json"));
    let report = std::fs::read_to_string(r.out.join("report.txt")).unwrap();
    let summary = read_json(&r.out.join("summary.json"));
    let steps = summary["steps"].as_u64().expect("steps in summary.json");
    let rows_at_kill: u64 = r
        .marker("killed")
        .and_then(|m| m.trim().parse().ok())
        .expect("the row count at the kill");
    assert_eq!(steps, 15_000, "{report}\n{procs}");
    assert!(
        steps > rows_at_kill + 10_000,
        "killed at row {rows_at_kill}, only {steps} steps\n{report}"
    );
    assert_equals_simulate(
        &r.out,
        "crashed_agent_long_run_simulate",
        &["--t-final", LONG_HORIZON],
    );
}
