//! The main command right after the test command is a no-op: `cargo build --release` after
//! `cargo test --release` compiles nothing. Both work on the whole workspace (its
//! `default-members`), so they resolve every crate to the same features; the root package
//! alone resolved serde_core, memchr, syn and others with fewer features, and the build
//! recompiled serde_json, formation_core and this package for about a minute.

use std::process::Command;

fn cargo(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run cargo");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "cargo {}:\n{stderr}", args.join(" "));
    stderr
}

#[test]
fn the_build_after_the_tests_compiles_nothing() {
    // What the test command builds (nothing more when this runs inside it).
    cargo(&["test", "--release", "--no-run", "--offline", "--quiet"]);
    let build = cargo(&["build", "--release", "--offline", "-v"]);
    let compiled: Vec<&str> = build
        .lines()
        .filter(|l| l.trim_start().starts_with("Compiling") || l.contains("Dirty"))
        .collect();
    assert!(
        compiled.is_empty(),
        "cargo build --release compiled:\n{compiled:#?}"
    );
    assert!(build.contains("Fresh formation_system"), "{build}");
}
