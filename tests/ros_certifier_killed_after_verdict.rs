//! A certifier killed after its verdict changes nothing: the world relays the certificate it
//! accepted (latched), so an agent that starts only after the certifier died still gets it, and
//! the run completes, equal to `world_node simulate`. (Agent 6 is started by hand after the
//! kill; the world waits for its first command.)

mod common;

use std::time::Duration;

use common::*;

#[test]
fn certifier_killed_after_its_verdict_changes_nothing() {
    let out = out_dir("certifier_killed_after_verdict");
    let sim_out = out_dir("certifier_killed_after_verdict_simulate");
    let script = format!(
        r#"
O={out}
S="$ROOT/scenarios/example2.toml"
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$S" --out "$O" --t-final 5 \
    --without-agent 6 >"$O.launch.log" 2>&1 &
L=$!
for i in $(seq 1 600); do [[ -e "$O/certificate.json" ]] && break; sleep 0.1; done
pkill -KILL -P $L -f -- "certifier_node run" && echo killed >"$O.killed"
while pgrep -P $L -f -- "certifier_node run" >/dev/null; do sleep 0.1; done
"$ROOT/target/release/agent_node" --scenario "$S" --id 6 >"$O.agent6.log" 2>&1
echo $? >"$O.agent6.rc"
wait $L; echo $? >"$O.rc"
"#,
        out = out.display()
    );
    let o = in_netns(&script, Duration::from_secs(240));
    let file = |ext: &str| std::fs::read_to_string(format!("{}.{ext}", out.display()));
    let ctx = format!(
        "stderr:\n{}\nlaunch.log:\n{}\nagent6.log:\n{}",
        String::from_utf8_lossy(&o.stderr),
        file("launch.log").unwrap_or_default(),
        file("agent6.log").unwrap_or_default()
    );
    assert!(
        file("killed").is_ok(),
        "the certifier was not killed\n{ctx}"
    );
    assert_eq!(file("rc").unwrap_or_default().trim(), "0", "{ctx}");
    assert_eq!(file("agent6.rc").unwrap_or_default().trim(), "0", "{ctx}");
    assert!(
        file("agent6.log")
            .unwrap_or_default()
            .contains("certificate received"),
        "{ctx}"
    );
    let procs = read_json(&out.join("processes.json"));
    assert_eq!(procs["exit_codes"]["certifier"], 137, "{procs}");

    let distributed = read_json(&out.join("summary.json"));
    let reference = simulate("scenarios/example2.toml", &sim_out, &["--t-final", "5"]);
    for key in ["final_positions", "final_velocities", "steps"] {
        assert_eq!(
            distributed[key], reference[key],
            "{key} differs from simulate"
        );
    }
}
