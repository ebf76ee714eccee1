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
    let sim_out = out_dir("crashed_agent_simulate");
    let reference = simulate("scenarios/example2.toml", &sim_out, &["--t-final", HORIZON]);
    let reference_csv = std::fs::read(sim_out.join("trajectory.csv")).unwrap();
    for seed in 1..=3 {
        let (agent, size) = kill_point(seed);
        let out = out_dir(&format!("crashed_agent_seed{seed}"));
        let script = format!(
            r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O" \
    --t-final {HORIZON} >"$O.launch.log" 2>&1 &
L=$!
for i in $(seq 1 600); do
  [[ $(stat -c %s "$O/trajectory.csv" 2>/dev/null || echo 0) -gt {size} ]] && break
  sleep 0.05
done
pkill -KILL -P $L -f -- "agent_node --scenario .* --id {agent}( |$)" && echo killed >"$O.killed"
wait $L; echo $? >"$O.rc"
# Nothing of this run may be left: no node process in this network namespace.
me=$(readlink /proc/self/ns/net)
for p in $(pgrep -x agent_node; pgrep -x world_node; pgrep -x certifier_node); do
  [[ "$(readlink /proc/$p/ns/net 2>/dev/null)" == "$me" ]] && echo "$p" >>"$O.left"
done
touch "$O.left"
"#,
            out = out.display()
        );
        let o = in_netns(&script, Duration::from_secs(240));
        let file = |ext: &str| std::fs::read_to_string(format!("{}.{ext}", out.display()));
        let ctx = format!(
            "seed {seed}: agent {agent} at {size} bytes\nstderr:\n{}\nlaunch.log:\n{}",
            String::from_utf8_lossy(&o.stderr),
            file("launch.log").unwrap_or_default()
        );
        assert!(
            file("killed").is_ok(),
            "agent {agent} was not killed\n{ctx}"
        );
        assert_eq!(file("rc").unwrap_or_default().trim(), "0", "{ctx}");
        assert_eq!(
            file("left").unwrap_or_default().trim(),
            "",
            "processes left\n{ctx}"
        );

        let procs = read_json(&out.join("processes.json"));
        let restarts = procs["restarts"].as_array().expect("restarts");
        assert_eq!(restarts.len(), 1, "{procs}\n{ctx}");
        assert_eq!(restarts[0]["name"], format!("agent_{agent}").as_str());
        assert_eq!(restarts[0]["exit_code"], 137);
        assert_all_exit_after_restart(&procs, &ctx);
        let report = std::fs::read_to_string(out.join("report.txt")).unwrap();
        assert!(
            report.contains(&format!("restarts        agent_{agent} (exit 137 at ")),
            "{report}"
        );

        let s = read_json(&out.join("summary.json"));
        for key in [
            "final_positions",
            "final_velocities",
            "steps",
            "edge_events",
        ] {
            assert_eq!(
                s[key], reference[key],
                "seed {seed}: {key} differs from simulate"
            );
        }
        let csv = std::fs::read(out.join("trajectory.csv")).unwrap();
        assert!(
            csv == reference_csv,
            "seed {seed}: trajectory.csv differs from simulate's"
        );
    }
}

/// Every process, the restarted one included, ended with 0.
fn assert_all_exit_after_restart(procs: &serde_json::Value, ctx: &str) {
    for (name, code) in procs["exit_codes"].as_object().expect("exit_codes") {
        assert_eq!(code, 0, "{name}: {procs}\n{ctx}");
    }
}
