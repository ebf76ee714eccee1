//! A crashed agent is restarted and the run goes on, exactly: for three seeds, a seeded
//! choice of agent is killed (SIGKILL) at a seeded point of a lockstep Example 2 run; launch.sh
//! restarts it, the new process rejoins from the latched state, neighbour set and certificate,
//! and the run equals `world_node simulate` bit for bit (summary and `trajectory.csv`). The
//! report lists the crash and the restart; no process is left behind.

mod common;

use std::time::Duration;

use common::*;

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
