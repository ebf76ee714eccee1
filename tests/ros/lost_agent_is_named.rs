//! A run that loses an agent ends, never hangs, and the report names the agent and the step:
//! - an agent that never starts (step 0, `--without-agent`);
//! - an agent killed (SIGKILL) in the middle of a lockstep run, with `--no-respawn` (by
//!   default launch.sh restarts it: `ros_crashed_agent_is_restarted`).

use std::time::Duration;

use crate::common::*;

#[test]
fn missing_agent_is_named_at_step_zero() {
    let out = out_dir("lost_agent_start");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--without-agent", "6", "--startup-timeout", "5"],
        Duration::from_secs(180),
    );
    assert_eq!(l.code, 5, "{}", l.describe());
    let s = l.json("summary.json");
    let reason = s["stop_reason"].as_str().expect("stop_reason");
    assert!(
        reason.contains("agent 6 sent no command for step 0"),
        "{reason}"
    );
    assert_eq!(s["steps"], 0);
    let report = std::fs::read_to_string(out.join("report.txt")).unwrap();
    assert!(report.contains("agent 6"), "{report}");
    // The other agents learnt of the abort from /formation/graph and exited 5 too.
    assert_all_exit(&l, &[("certifier", 0)], 5);
}

#[test]
fn agent_killed_mid_run_is_named_with_its_step() {
    let out = out_dir("lost_agent_mid_run");
    // Kill agent 3 once the world is well into the run (trajectory.csv past 100 kB, about
    // step 140), then wait for launch.sh.
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O" \
    --step-timeout 3 --no-respawn >"$O.launch.log" 2>&1 &
L=$!
for i in $(seq 1 600); do
  [[ $(stat -c %s "$O/trajectory.csv" 2>/dev/null || echo 0) -gt 100000 ]] && break
  sleep 0.1
done
pkill -KILL -P $L -f -- "agent_node --scenario .* --id 3( |$)" && echo killed >"$O.killed"
wait $L; echo $? >"$O.rc"
"#,
        out = out.display()
    );
    let o = in_netns(&script, Duration::from_secs(180));
    let log = std::fs::read_to_string(format!("{}.launch.log", out.display())).unwrap_or_default();
    let ctx = format!(
        "stderr:\n{}\nlaunch.log:\n{log}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        std::path::Path::new(&format!("{}.killed", out.display())).exists(),
        "agent 3 was not killed\n{ctx}"
    );
    let rc: i32 = std::fs::read_to_string(format!("{}.rc", out.display()))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert_eq!(rc, 5, "{ctx}");
    let s = read_json(&out.join("summary.json"));
    let reason = s["stop_reason"].as_str().expect("stop_reason");
    assert!(
        reason.starts_with("agent 3 sent no command for step "),
        "{reason}"
    );
    let steps = s["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 6000, "stopped at step {steps}");
    assert!(
        reason.contains(&format!("step {steps} ")),
        "the reason names another step than {steps}: {reason}"
    );
}

#[test]
fn dead_certifier_stops_the_run() {
    // The real world, agents and supervisor, and a certifier that dies without a verdict.
    let out = out_dir("dead_certifier");
    let bins = out_dir("dead_certifier_bin");
    for b in ["world_node", "agent_node", "formation_launch"] {
        std::os::unix::fs::symlink(bin(b), bins.join(b)).expect("symlink");
    }
    let fake = bins.join("certifier_node");
    std::fs::write(
        &fake,
        "#!/bin/sh\necho 'certifier: simulated crash' >&2\nexit 1\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let l = launch_with_env(
        "scenarios/example2.toml",
        &out,
        &[],
        &[("FORMATION_BIN_DIR", &bins)],
        Duration::from_secs(120),
    );
    assert_eq!(l.code, 5, "{}", l.describe());
    assert!(
        l.stderr.contains("the certifier died (exit 1)"),
        "{}",
        l.describe()
    );
    // The world may be stopped before it even wrote a summary (the fake certifier dies at
    // once); if it wrote one, it integrated nothing.
    if out.join("summary.json").exists() {
        assert_eq!(
            l.json("summary.json")["steps"],
            0,
            "the world integrated without a certificate"
        );
    }
    assert!(!l.log("world").contains("certificate received"));
    // Everyone was stopped, nobody left running (every process has an exit code).
    let p = l.json("processes.json");
    for (name, code) in p["exit_codes"].as_object().unwrap() {
        assert!(code.is_i64(), "{name} has no exit code: {p}");
    }
}
