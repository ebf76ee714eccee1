//! An agent frozen for good (SIGSTOP, never continued) in a lockstep run: with respawn (the
//! default) the world, at its step timeout, names the agent in stalled.json, launch.sh kills and
//! restarts it, and the run completes equal to `world_node simulate`; with `--no-respawn` the
//! run ends at the timeout (exit 5) naming the agent and the step.

mod common;

use std::path::PathBuf;
use std::time::Duration;

use common::*;

const HORIZON: &str = "20";

/// Runs Example 2 with `extra` flags, freezes agent 4 once the run is under way, waits.
fn run_with_frozen_agent(name: &str, extra: &str) -> (PathBuf, String, String) {
    let out = out_dir(name);
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O" \
    --t-final {HORIZON} --step-timeout 2 {extra} >"$O.launch.log" 2>&1 &
L=$!
for i in $(seq 1 600); do
  [[ $(stat -c %s "$O/trajectory.csv" 2>/dev/null || echo 0) -gt 200000 ]] && break
  sleep 0.05
done
pkill -STOP -P $L -f -- "agent_node --scenario .* --id 4( |$)" && echo frozen >"$O.frozen"
wait $L; echo $? >"$O.rc"
"#,
        out = out.display()
    );
    let o = in_netns(&script, Duration::from_secs(240));
    let file = |ext: &str| std::fs::read_to_string(format!("{}.{ext}", out.display()));
    let ctx = format!(
        "stderr:\n{}\nlaunch.log:\n{}",
        String::from_utf8_lossy(&o.stderr),
        file("launch.log").unwrap_or_default()
    );
    assert!(file("frozen").is_ok(), "agent 4 was not frozen\n{ctx}");
    let rc = file("rc").unwrap_or_default().trim().to_string();
    (out, rc, ctx)
}

#[test]
fn a_frozen_agent_is_killed_and_restarted_at_the_step_timeout() {
    let (out, rc, ctx) = run_with_frozen_agent("frozen_agent_restarted", "");
    assert_eq!(rc, "0", "{ctx}");
    let procs = read_json(&out.join("processes.json"));
    let restarts = procs["restarts"].as_array().expect("restarts");
    assert_eq!(restarts.len(), 1, "{procs}\n{ctx}");
    assert_eq!(restarts[0]["name"], "agent_4");
    assert_eq!(restarts[0]["exit_code"], 137);
    assert!(!out.join("stalled.json").exists(), "stalled.json left behind");
    let world = std::fs::read_to_string(out.join("logs/world.log")).unwrap();
    assert!(world.contains("asking the supervisor to restart agents [4]"), "{world}");

    let sim_out = out_dir("frozen_agent_restarted_simulate");
    let reference = simulate("scenarios/example2.toml", &sim_out, &["--t-final", HORIZON]);
    let s = read_json(&out.join("summary.json"));
    for key in ["final_positions", "final_velocities", "steps", "edge_events"] {
        assert_eq!(s[key], reference[key], "{key} differs from simulate");
    }
    let a = std::fs::read(out.join("trajectory.csv")).unwrap();
    let b = std::fs::read(sim_out.join("trajectory.csv")).unwrap();
    assert!(a == b, "trajectory.csv differs from world_node simulate's");
}

#[test]
fn without_respawn_a_frozen_agent_is_named_and_the_run_ends() {
    let (out, rc, ctx) = run_with_frozen_agent("frozen_agent_no_respawn", "--no-respawn");
    assert_eq!(rc, "5", "{ctx}");
    let s = read_json(&out.join("summary.json"));
    let reason = s["stop_reason"].as_str().expect("stop_reason");
    let steps = s["steps"].as_u64().unwrap();
    assert!(
        reason.starts_with(&format!("agent 4 sent no command for step {steps} ")),
        "{reason}\n{ctx}"
    );
}
