//! An agent frozen for good (SIGSTOP, never continued) in a lockstep run: with respawn (the
//! default) the world, at its step timeout, names the agent in stalled.json, launch.sh kills and
//! restarts it, and the run completes equal to `world_node simulate`; with `--no-respawn` the
//! run ends at the timeout (exit 5) naming the agent and the step.

use std::time::Duration;

use crate::common::*;

/// Freezes agent 4 once the run is under way.
const FREEZE: &str = r#"
grown_past 200000
pkill -STOP -P $L -f -- "agent_node --scenario .* --id 4( |$)" && echo frozen >"$O.frozen"
"#;

fn run(name: &str, extra: &str) -> FaultRun {
    let args = format!("--t-final 20 --step-timeout 2 {extra}");
    let r = launch_with_fault(name, &args, FREEZE, Duration::from_secs(240));
    assert!(
        r.marker("frozen").is_some(),
        "agent 4 was not frozen\n{}",
        r.ctx
    );
    r
}

#[test]
fn a_frozen_agent_is_killed_and_restarted_at_the_step_timeout() {
    let r = run("frozen_agent_restarted", "");
    assert_eq!(r.rc, "0", "{}", r.ctx);
    r.assert_nothing_left();
    let procs = read_json(&r.out.join("processes.json"));
    let restarts = procs["restarts"].as_array().expect("restarts");
    assert_eq!(restarts.len(), 1, "{procs}\n{}", r.ctx);
    assert_eq!(restarts[0]["name"], "agent_4");
    assert_eq!(restarts[0]["exit_code"], 137);
    assert!(
        !r.out.join("stalled.json").exists(),
        "stalled.json left behind"
    );
    let world = std::fs::read_to_string(r.out.join("logs/world.log")).unwrap();
    assert!(
        world.contains("asking the supervisor to restart agents [4]"),
        "{world}"
    );
    assert_equals_simulate(
        &r.out,
        "frozen_agent_restarted_simulate",
        &["--t-final", "20"],
    );
}

#[test]
fn without_respawn_a_frozen_agent_is_named_and_the_run_ends() {
    let r = run("frozen_agent_no_respawn", "--no-respawn");
    assert_eq!(r.rc, "5", "{}", r.ctx);
    r.assert_nothing_left();
    let s = read_json(&r.out.join("summary.json"));
    let reason = s["stop_reason"].as_str().expect("stop_reason");
    let steps = s["steps"].as_u64().unwrap();
    assert!(
        reason.starts_with(&format!("agent 4 sent no command for step {steps} ")),
        "{reason}\n{}",
        r.ctx
    );
}
