//! The supervisor's watchdog (`launch.sh --watchdog`, default 5 s): a node frozen for good
//! (SIGSTOP, never continued) is found within seconds, killed and restarted as a crashed one;
//! with `--no-respawn` the run ends with exit 5 naming it. The three cases: the world (its
//! heartbeat stops), the certifier before its verdict (its heartbeat stops), and in real time
//! an agent whose commands stopped (the world's heartbeat names it overdue). Each run goes on
//! thousands of steps past the fault; in lockstep it still equals `world_node simulate`.

use std::time::Duration;

use crate::common::*;
use serde_json::Value;

/// The one restart of `name`, after the watchdog found it frozen and killed it (SIGKILL).
fn assert_one_frozen_restart(r: &FaultRun, name: &str) -> Value {
    let procs = read_json(&r.out.join("processes.json"));
    let restarts = procs["restarts"].as_array().expect("restarts");
    assert_eq!(restarts.len(), 1, "{procs}\n{}", r.ctx);
    assert_eq!(restarts[0]["name"], name, "{procs}");
    assert_eq!(restarts[0]["exit_code"], 137, "{procs}");
    assert_eq!(restarts[0]["cause"], "frozen", "{procs}");
    assert!(
        r.ctx.contains(&format!("{name} made no progress")),
        "{}",
        r.ctx
    );
    procs
}

/// Ended by the watchdog with --no-respawn: exit 5, the frozen node named, nothing left.
fn assert_ended_naming(r: &FaultRun, name: &str) {
    assert!(r.marker("frozen").is_some(), "not frozen\n{}", r.ctx);
    assert_eq!(r.rc, "5", "{}", r.ctx);
    r.assert_nothing_left();
    assert!(
        r.ctx.contains(&format!("{name} made no progress")),
        "{}",
        r.ctx
    );
    assert!(r.ctx.contains("--no-respawn"), "{}", r.ctx);
    let procs = read_json(&r.out.join("processes.json"));
    assert_eq!(procs["exit_code"], 5, "{procs}");
    assert!(
        procs["restarts"].as_array().is_some_and(Vec::is_empty),
        "{procs}"
    );
}

const FREEZE_WORLD: &str = r#"
grown_past 200000
pkill -STOP -P $L -x world_node && echo frozen >"$O.frozen"
"#;

/// 6,000 steps of lockstep, frozen after about 700.
const WORLD_HORIZON: &str = "60";

#[test]
fn a_frozen_world_is_killed_and_resumes_and_the_run_equals_simulate() {
    let r = launch_with_fault(
        "watchdog_world",
        &format!("--t-final {WORLD_HORIZON}"),
        FREEZE_WORLD,
        Duration::from_secs(240),
    );
    assert!(r.marker("frozen").is_some(), "not frozen\n{}", r.ctx);
    assert_eq!(r.rc, "0", "{}", r.ctx);
    r.assert_nothing_left();
    assert_one_frozen_restart(&r, "world");
    let world = read_json(&r.out.join("world_run.json"));
    assert_eq!(world["incarnation"], 1, "{world}");
    assert_equals_simulate(
        &r.out,
        "watchdog_world_simulate",
        &["--t-final", WORLD_HORIZON],
    );
}

#[test]
fn without_respawn_a_frozen_world_ends_the_run_naming_it() {
    let r = launch_with_fault(
        "watchdog_world_no_respawn",
        &format!("--t-final {WORLD_HORIZON} --no-respawn"),
        FREEZE_WORLD,
        Duration::from_secs(240),
    );
    assert_ended_naming(&r, "world");
}

/// Freezes the certifier as soon as it exists (it takes about 0.3 s to its verdict and the
/// world writes certificate.json only after relaying it); notes if the verdict was out.
const FREEZE_CERTIFIER: &str = r#"
for i in $(seq 1 3000); do
  P=$(pgrep -P $L -f -- "certifier_node run") && break
  sleep 0.01
done
kill -STOP $P && echo frozen >"$O.frozen"
[[ -e "$O/certificate.json" ]] && echo yes >"$O.late"
"#;

#[test]
fn a_certifier_frozen_before_its_verdict_is_restarted() {
    let r = launch_with_fault(
        "watchdog_certifier",
        "--t-final 30",
        FREEZE_CERTIFIER,
        Duration::from_secs(240),
    );
    assert!(r.marker("frozen").is_some(), "not frozen\n{}", r.ctx);
    assert!(
        r.marker("late").is_none(),
        "frozen after the verdict\n{}",
        r.ctx
    );
    assert_eq!(r.rc, "0", "{}", r.ctx);
    r.assert_nothing_left();
    assert_one_frozen_restart(&r, "certifier");
    assert_equals_simulate(&r.out, "watchdog_certifier_simulate", &["--t-final", "30"]);
}

#[test]
fn without_respawn_a_frozen_certifier_ends_the_run_naming_it() {
    let r = launch_with_fault(
        "watchdog_certifier_no_respawn",
        "--t-final 30 --no-respawn",
        FREEZE_CERTIFIER,
        Duration::from_secs(240),
    );
    assert!(
        r.marker("late").is_none(),
        "frozen after the verdict\n{}",
        r.ctx
    );
    assert_ended_naming(&r, "certifier");
}

/// Freezes agent 3 of a real-time run once it is under way.
const FREEZE_AGENT: &str = r#"
grown_past 150000
pkill -STOP -P $L -f -- "agent_node --scenario .* --id 3( |$)" && echo frozen >"$O.frozen"
"#;

/// In real time at 1x: 4,000 steps, frozen after about 500.
#[test]
fn in_real_time_an_agent_whose_commands_stopped_is_restarted() {
    let _machine = whole_machine();
    let r = launch_with_fault(
        "watchdog_agent",
        "--mode realtime --t-final 40",
        FREEZE_AGENT,
        Duration::from_secs(240),
    );
    assert!(r.marker("frozen").is_some(), "not frozen\n{}", r.ctx);
    assert_eq!(r.rc, "0", "{}", r.ctx);
    r.assert_nothing_left();
    assert_one_frozen_restart(&r, "agent_3");
    let s = read_json(&r.out.join("summary.json"));
    assert_safe_and_connected(&s, &r.ctx);
    // Braked while it was frozen, by the world's fallback.
    assert!(
        s["braked_steps"]["agent_3"].as_u64().is_some_and(|n| n > 0),
        "{}",
        s["braked_steps"]
    );
}

#[test]
fn without_respawn_an_agent_whose_commands_stopped_ends_the_run_naming_it() {
    let _machine = whole_machine();
    let r = launch_with_fault(
        "watchdog_agent_no_respawn",
        "--mode realtime --t-final 40 --no-respawn",
        FREEZE_AGENT,
        Duration::from_secs(240),
    );
    assert_ended_naming(&r, "agent_3");
}
