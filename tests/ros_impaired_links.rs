//! Separate hosts and impaired links: every process in a network namespace of its own on a
//! bridge (`launch.sh --hosts`), 5% of the packets dropped on arrival and 1% duplicated
//! (`--impair`). Lockstep Example 2 still completes and equals `world_node simulate` bit for
//! bit (reliable DDS repairs every loss; RustDDS patch 4 makes that quick, see
//! `launch_scripts/bench_impair.sh` for the speed). An impairment that cannot be applied is
//! refused before anything starts.

mod common;

use std::process::Command;
use std::time::Duration;

use common::*;

#[test]
fn lockstep_over_lossy_separate_hosts_equals_simulate() {
    let out = out_dir("impaired_hosts");
    let args = [
        "--hosts",
        "--impair",
        "loss 5% duplicate 1%",
        "--t-final",
        "5",
    ];
    let run = launch(
        "scenarios/example2.toml",
        &out,
        &args,
        Duration::from_secs(300),
    );
    assert_eq!(run.code, 0, "{}", run.describe());
    assert!(
        run.stderr
            .contains("one host per process on bridge fbr0, links impaired: loss 5% duplicate 1%"),
        "{}",
        run.describe()
    );
    let procs = run.json("processes.json");
    assert_eq!(procs["hosts"], true, "{procs}");
    assert_eq!(procs["impair"], "loss 5% duplicate 1%", "{procs}");
    assert_equals_simulate(&out, "impaired_hosts_simulate", &["--t-final", "5"]);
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
        ("delay 2ms 1ms", "--impair: delay needs an NFQUEUE handler"),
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
