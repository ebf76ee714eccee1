//! Example 3 with 50 agent processes (52 processes in all) in lockstep, to a horizon of
//! t = 5 s (500 steps; the scenario's full 800 s would take hours on 2 cores at the measured
//! ~40 steps/s). Objectives checked so far: no collision, connected throughout, every
//! formation edge kept; and the distributed run equals the in-process run to that horizon.

use std::time::Duration;

use crate::common::*;

const HORIZON: &str = "5";

#[test]
fn fifty_agents_lockstep_to_horizon() {
    let _machine = whole_machine();
    let out = out_dir("fifty_agents_lockstep");
    let sim_out = out_dir("fifty_agents_lockstep_simulate");
    let l = launch(
        "scenarios/example3.toml",
        &out,
        &[
            "--mode",
            "lockstep",
            "--t-final",
            HORIZON,
            "--startup-timeout",
            "300",
        ],
        Duration::from_secs(600),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    let procs = l.json("processes.json");
    assert_eq!(procs["processes"], 52);
    assert_all_exit(&l, &[], 0);
    let s = l.json("summary.json");
    let ctx = l.describe();
    assert_safe_and_connected(&s, &ctx);
    assert_eq!(s["steps"], 500);

    let reference = simulate("scenarios/example3.toml", &sim_out, &["--t-final", HORIZON]);
    for key in ["final_positions", "final_velocities"] {
        let d = max_abs_diff(&matrix(&s[key]), &matrix(&reference[key]));
        assert!(d <= 1e-12, "{key} differ from world_node simulate by {d:e}");
    }
}
