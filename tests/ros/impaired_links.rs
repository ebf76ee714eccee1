//! Separate hosts and impaired links: every process in a network namespace of its own on a
//! bridge (`launch.sh --hosts`), 5% of the packets dropped on arrival, each delayed 2 ms +- 1 ms
//! (so also reordered) and 1% duplicated (`--impair`, the issue's impairment). Lockstep
//! Example 2 still completes and equals `world_node simulate` bit for bit (reliable DDS
//! repairs every loss and puts samples back in order; RustDDS patch 4 makes that quick, see
//! `launch_scripts/bench_impair.sh` for the speed); the delay handlers (`link_impair`, one per
//! host) end with the run. The same on loopback with netem's `reorder`. An impairment that
//! cannot be applied is refused before anything starts.

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use crate::common::*;

/// The fault script of an impaired run: once it is under way, the pids of the link_impair
/// handlers (descendants of launch.sh: its children, or a node's in a host of its own) go to
/// `$O.watch`, so that the test sees them end with the run; their count to `$O.handlers`.
const WATCH_HANDLERS: &str = r#"
grown_past 2000
descendants() { local p; for p in $(pgrep -P "$1"); do echo "$p"; descendants "$p"; done; }
for p in $(descendants $L); do
  [[ "$(cat /proc/$p/comm 2>/dev/null)" == link_impair ]] && echo "$p"
done >"$O.watch"
wc -l <"$O.watch" >"$O.handlers"
"#;

/// Example 2 in lockstep to t = 5 under `launch_args`: completes, equals simulate, and the
/// `handlers` delay handlers it ran are gone after it. Returns its out dir.
fn impaired_run_equals_simulate(
    name: &str,
    launch_args: &str,
    banner: &str,
    handlers: usize,
) -> PathBuf {
    let run = launch_with_fault(
        name,
        &format!("{launch_args} --t-final 5"),
        WATCH_HANDLERS,
        Duration::from_secs(300),
    );
    assert_eq!(run.rc, "0", "{}", run.ctx);
    assert!(run.ctx.contains(banner), "{}", run.ctx);
    let seen = run.marker("handlers").unwrap_or_default();
    assert_eq!(seen.trim(), handlers.to_string(), "{}", run.ctx);
    run.assert_nothing_left();
    assert_equals_simulate(&run.out, &format!("{name}_simulate"), &["--t-final", "5"]);
    run.out
}

#[test]
fn lockstep_over_lossy_delayed_separate_hosts_equals_simulate() {
    let impair = "loss 5% delay 2ms 1ms duplicate 1%";
    let out = impaired_run_equals_simulate(
        "impaired_hosts",
        &format!("--hosts --impair '{impair}'"),
        &format!("one host per process on bridge fbr0, links impaired: {impair}"),
        // One handler per host: the certifier, the world and six agents.
        8,
    );
    let procs = read_json(&out.join("processes.json"));
    assert_eq!(procs["hosts"], true, "{procs}");
    assert_eq!(procs["impair"], impair, "{procs}");
}

#[test]
fn lockstep_over_reordering_loopback_equals_simulate() {
    let impair = "delay 1ms reorder 10%";
    impaired_run_equals_simulate(
        "impaired_loopback",
        &format!("--impair '{impair}'"),
        &format!("isolated network namespace, links impaired: {impair}"),
        // One handler for the namespace's loopback.
        1,
    );
}

#[test]
fn an_impairment_that_cannot_be_applied_is_refused() {
    ensure_built();
    for (impair, why) in [
        ("loss 200%", "--impair: loss: 200% is not in [0%, 100%)"),
        (
            "loss five",
            "--impair: loss: expected a percentage like 5%, got 'five'",
        ),
        (
            "delay 2ms 3ms",
            "--impair: delay: the jitter 3ms exceeds the delay 2ms",
        ),
        (
            "delay 20s",
            "--impair: delay: expected a time like 2ms (at most 10s), got '20s'",
        ),
        (
            "loss 1% reorder 5%",
            "--impair: reorder: needs a delay (reordered packets overtake delayed ones)",
        ),
        ("jitter 1%", "--impair: unknown impairment 'jitter'"),
    ] {
        let run_dir = out_dir("impair_refused").join("run");
        let out = Command::new(root().join("launch_scripts/launch.sh"))
            .args([
                "--no-build",
                "--scenario",
                "scenarios/example2.toml",
                "--impair",
                impair,
            ])
            .arg("--out")
            .arg(&run_dir)
            .current_dir(root())
            .output()
            .expect("run launch.sh");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{impair}: {err}");
        assert!(err.contains(why), "{impair}: {err}");
        assert!(
            !run_dir.join("processes.json").exists(),
            "{impair}: half-started"
        );
    }
}
