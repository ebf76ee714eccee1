//! A frozen agent answers again: agent 3 of a lockstep Example 2 run is stopped (SIGSTOP) for
//! 1 s and continued (SIGCONT) ten times in a row. After each freeze the run goes on (the
//! trajectory grows), it completes with exit 0, and its result equals `world_node simulate`
//! bit for bit. (RustDDS's event loops used to end on the EINTR that epoll_wait returns after
//! SIGCONT, and the agent never answered again: third_party/rustdds/PATCHES.md.)

mod common;

use std::time::Duration;

use common::*;

const FREEZES: usize = 10;

#[test]
fn frozen_agent_answers_again_and_the_run_is_unchanged() {
    let out = out_dir("frozen_agent");
    let sim_out = out_dir("frozen_agent_simulate");
    // Progress is read from trajectory.csv's size (about 300 bytes a step, written in 8 kB
    // blocks): 40 kB more after each freeze is about 130 steps.
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O" \
    --step-timeout 5 >"$O.launch.log" 2>&1 &
L=$!
grown_past() {{
  for i in $(seq 1 600); do
    [[ $(stat -c %s "$O/trajectory.csv" 2>/dev/null || echo 0) -gt $1 ]] && return 0
    sleep 0.1
  done
  return 1
}}
if grown_past 50000; then
  P=$(pgrep -P $L -f -- "agent_node --scenario .* --id 3( |$)")
  for k in $(seq 1 {FREEZES}); do
    size=$(stat -c %s "$O/trajectory.csv")
    kill -STOP $P; sleep 1; kill -CONT $P
    grown_past $((size + 40000)) || {{ echo "no progress after freeze $k" >"$O.stuck"; break; }}
    echo $k >>"$O.freezes"
  done
fi
wait $L; echo $? >"$O.rc"
"#,
        out = out.display()
    );
    let o = in_netns(&script, Duration::from_secs(300));
    let file = |ext: &str| std::fs::read_to_string(format!("{}.{ext}", out.display()));
    let ctx = format!(
        "stderr:\n{}\nlaunch.log:\n{}\nstuck: {:?}",
        String::from_utf8_lossy(&o.stderr),
        file("launch.log").unwrap_or_default(),
        file("stuck").ok()
    );
    let freezes = file("freezes").unwrap_or_default().lines().count();
    assert_eq!(
        freezes, FREEZES,
        "the run did not go on after every freeze\n{ctx}"
    );
    assert_eq!(file("rc").unwrap_or_default().trim(), "0", "{ctx}");

    let distributed = read_json(&out.join("summary.json"));
    let reference = simulate("scenarios/example2.toml", &sim_out, &[]);
    for key in [
        "final_positions",
        "final_velocities",
        "steps",
        "edge_events",
    ] {
        assert_eq!(
            distributed[key], reference[key],
            "{key} differs from simulate"
        );
    }
    let a = std::fs::read(out.join("trajectory.csv")).unwrap();
    let b = std::fs::read(sim_out.join("trajectory.csv")).unwrap();
    assert!(a == b, "trajectory.csv differs from world_node simulate's");
}
