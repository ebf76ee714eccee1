//! No sample can corrupt the run or end it for everyone: an rclpy publisher injects forged
//! commands (NaN, 1e300, wrong length, wrong id, a step 10^9 ahead; 10 of each) on
//! `/formation/agent_1/cmd` of a running Example 2. Every one is rejected and counted per
//! reason in `summary.json`, the run completes, and in lockstep it still equals
//! `world_node simulate` bit for bit.

use std::path::PathBuf;
use std::time::Duration;

use crate::common::*;
use serde_json::Value;

const KINDS: [&str; 5] = [
    "non_finite",
    "too_large",
    "wrong_size",
    "wrong_id",
    "future_step",
];
const PER_KIND: u64 = 10;

fn venv_python() -> PathBuf {
    let py = root().join(".venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: run launch_scripts/setup_venv.sh",
        py.display()
    );
    py
}

/// Launches Example 2 with `args` and injects the forged commands beside it.
fn run_with_forgery(name: &str, args: &str) -> (PathBuf, String) {
    let inject = format!(
        r#"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 60 inject-commands --agent 1 --count {PER_KIND} \
    >"$O.inject.json" 2>"$O.inject.err"; echo $? >"$O.inject.rc"
"#,
        py = venv_python().display(),
    );
    let r = launch_with_fault(name, args, &inject, Duration::from_secs(300));
    let ctx = format!(
        "{}\ninject: {} {}",
        r.ctx,
        r.marker("inject.json").unwrap_or_default(),
        r.marker("inject.err").unwrap_or_default(),
    );
    assert_eq!(
        r.marker("inject.rc").unwrap_or_default().trim(),
        "0",
        "{ctx}"
    );
    assert_eq!(r.rc, "0", "{ctx}");
    r.assert_nothing_left();
    (r.out, ctx)
}

fn assert_all_rejected(summary: &Value, ctx: &str) {
    let rejected = &summary["rejected_commands"];
    for kind in KINDS {
        assert_eq!(
            rejected["agent_1"][kind].as_u64(),
            Some(PER_KIND),
            "{kind}: {rejected}\n{ctx}"
        );
    }
    let others: Vec<&String> = rejected
        .as_object()
        .expect("rejected_commands")
        .keys()
        .filter(|k| *k != "agent_1")
        .collect();
    assert!(others.is_empty(), "{rejected}");
}

#[test]
fn forged_commands_are_rejected_in_lockstep_and_the_run_equals_simulate() {
    let (out, ctx) = run_with_forgery("forged_commands_lockstep", "--mode lockstep");
    let s = read_json(&out.join("summary.json"));
    assert_all_rejected(&s, &ctx);
    let sim = assert_equals_simulate(&out, "forged_commands_lockstep_simulate", &[]);
    assert_eq!(
        s["max_input_norm"], sim["max_input_norm"],
        "max_input_norm differs"
    );
    let report = std::fs::read_to_string(out.join("report.txt")).unwrap();
    assert!(report.contains("REJECTED        agent_1: "), "{report}");
}

/// At 1x (10 ms a step). Decision: not at 4x, as this test first ran: at 4x (2.5 ms a step)
/// on 2 cores beside the lockstep test's 8 processes, 30-98% of the agent-steps held an older
/// command, and zero-order holds of stale barrier commands broke a formation edge at t = 0.39
/// in one run of four (all 50 forged commands rejected): a throughput limit of real time on
/// this machine (issue 11), not something a forged sample did.
#[test]
fn forged_commands_are_rejected_in_real_time_and_the_objectives_hold() {
    let _machine = whole_machine();
    let (out, ctx) = run_with_forgery(
        "forged_commands_realtime",
        "--mode realtime --realtime-factor 1 --t-final 10",
    );
    let s = read_json(&out.join("summary.json"));
    assert_all_rejected(&s, &ctx);
    assert_safe_and_connected(&s, &ctx);
    let max_u = s["max_input_norm"].as_f64().unwrap();
    assert!(
        max_u < 1e3,
        "a forged input was applied: max |u_i| = {max_u}"
    );
}
