//! The node binaries refuse a bad flag before any node starts: `error: FLAG: REASON`, exit 2.
//! Each runs in a network namespace of its own (`unshare --net`, root), so even a check that
//! regressed and let the node start could not reach the network.

use std::process::{Command, Output};

fn scenario() -> String {
    format!("{}/../scenarios/example2.toml", env!("CARGO_MANIFEST_DIR"))
}

fn isolated(bin: &str, args: &[&str]) -> Output {
    Command::new("unshare")
        .arg("--net")
        .arg("--")
        .arg(bin)
        .args(args)
        .output()
        .expect("unshare (needs root)")
}

fn assert_refused(out: &Output, starts: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with(starts),
        "expected '{starts}...', got: {err}"
    );
}

#[test]
fn agent_node_names_the_flag() {
    let bin = env!("CARGO_BIN_EXE_agent_node");
    let s = scenario();
    let out = isolated(bin, &["--scenario", &s, "--id", "9"]);
    assert_refused(
        &out,
        "error: --id: 9 is not an agent of the scenario (1..=6)",
    );
    let out = isolated(bin, &["--scenario", &s, "--id", "1", "--idle-timeout", "0"]);
    assert_refused(
        &out,
        "error: --idle-timeout: must be a positive number, got 0",
    );
    let out = isolated(bin, &["--scenario", "/nonexistent.toml", "--id", "1"]);
    assert_refused(&out, "error: --scenario: /nonexistent.toml: cannot read");
}

#[test]
fn world_node_run_names_the_flag() {
    let bin = env!("CARGO_BIN_EXE_world_node");
    let s = scenario();
    let out_dir = std::env::temp_dir().join("formation_node_flags_world");
    let o = out_dir.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "--scenario", &s, "--out", o];
        args.extend_from_slice(extra);
        isolated(bin, &args)
    };
    let out = run(&["--step-timeout=-1"]);
    assert_refused(
        &out,
        "error: --step-timeout: must be a positive number, got -1",
    );
    let out = run(&["--graph-every", "0"]);
    assert_refused(&out, "error: --graph-every: must be at least 1");
    let out = run(&["--t-final", "2e7"]);
    assert_refused(&out, "error: --t-final: more than 1e9 steps");
    let out = run(&["--theta", "5,5"]);
    assert_refused(&out, "error: --theta: [5.0, 5.0] is outside Omega");
}

#[test]
fn certifier_node_run_names_the_flag() {
    let bin = env!("CARGO_BIN_EXE_certifier_node");
    let out = isolated(bin, &["run", "--scenario", &scenario(), "--exit-after=-2"]);
    assert_refused(&out, "error: --exit-after: must be a number >= 0, got -2");
}
