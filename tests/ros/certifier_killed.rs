//! A certifier killed after its verdict changes nothing: the world relays the certificate it
//! accepted (latched), so an agent that starts only after the certifier died still gets it, and
//! the run completes, equal to `world_node simulate`. (Agent 6 is started by hand after the
//! kill; the world waits for its first command.) One killed before its verdict is restarted
//! by launch.sh and the run completes, equal to `world_node simulate`.

use std::time::Duration;

use crate::common::*;

const LATE_AGENT: &str = r#"
for i in $(seq 1 600); do [[ -e "$O/certificate.json" ]] && break; sleep 0.1; done
pkill -KILL -P $L -f -- "certifier_node run" && echo killed >"$O.killed"
while pgrep -P $L -f -- "certifier_node run" >/dev/null; do sleep 0.1; done
"$ROOT/target/release/agent_node" --scenario "$ROOT/scenarios/example2.toml" --id 6 >"$O.agent6.log" 2>&1
echo $? >"$O.agent6.rc"
"#;

#[test]
fn certifier_killed_after_its_verdict_changes_nothing() {
    let args = "--t-final 5 --without-agent 6";
    let r = launch_with_fault(
        "certifier_killed_after_verdict",
        args,
        LATE_AGENT,
        Duration::from_secs(240),
    );
    let agent6 = r.marker("agent6.log").unwrap_or_default();
    let ctx = format!("{}\nagent6.log:\n{agent6}", r.ctx);
    assert!(
        r.marker("killed").is_some(),
        "the certifier was not killed\n{ctx}"
    );
    assert_eq!(r.rc, "0", "{ctx}");
    r.assert_nothing_left();
    assert_eq!(
        r.marker("agent6.rc").unwrap_or_default().trim(),
        "0",
        "{ctx}"
    );
    assert!(agent6.contains("certificate received"), "{ctx}");
    let procs = read_json(&r.out.join("processes.json"));
    assert_eq!(procs["exit_codes"]["certifier"], 137, "{procs}");
    assert_equals_simulate(
        &r.out,
        "certifier_killed_after_verdict_simulate",
        &["--t-final", "5"],
    );
}

/// Kills the certifier as soon as it exists (it takes about 0.3 s to its verdict and the world
/// writes certificate.json only after relaying it); notes if the certificate was already out.
const EARLY_KILL: &str = r#"
for i in $(seq 1 3000); do
  P=$(pgrep -P $L -f -- "certifier_node run") && break
  sleep 0.01
done
[[ -e "$O/certificate.json" ]] && echo yes >"$O.late"
kill -KILL $P && echo killed >"$O.killed"
"#;

#[test]
fn certifier_killed_before_its_verdict_is_restarted() {
    let r = launch_with_fault(
        "certifier_killed_before_verdict",
        "--t-final 5",
        EARLY_KILL,
        Duration::from_secs(240),
    );
    assert!(
        r.marker("late").is_none(),
        "killed after the verdict\n{}",
        r.ctx
    );
    r.assert_one_restart_after_sigkill("certifier");
    assert_equals_simulate(
        &r.out,
        "certifier_killed_before_verdict_simulate",
        &["--t-final", "5"],
    );
}
