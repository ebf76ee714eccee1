//! `launch.sh` runs the binaries already in `target/release`: no cargo on PATH is needed
//! unless `--build` asks for a build; a missing binary is an error that says how to build it;
//! `--help` is the header comment on stdout, exit 0.

use std::process::{Command, Output};

use crate::common::*;

/// This PATH without the folders that hold a `cargo`.
fn path_without_cargo() -> String {
    let path = std::env::var("PATH").unwrap_or_default();
    let kept: Vec<&str> = path
        .split(':')
        .filter(|dir| !dir.is_empty() && !std::path::Path::new(dir).join("cargo").exists())
        .collect();
    kept.join(":")
}

fn launch(args: &[&str], envs: &[(&str, &str)]) -> Output {
    Command::new(root().join("launch_scripts/launch.sh"))
        .args(args)
        .env("PATH", path_without_cargo())
        .envs(envs.iter().copied())
        .output()
        .expect("run launch.sh")
}

#[test]
fn help_goes_to_stdout_with_exit_0() {
    let out = launch(&["--help"], &[]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stdout.contains("Usage:") && stdout.contains("--build"),
        "{stdout}"
    );
    assert!(stderr.is_empty(), "{stderr}");
}

#[test]
fn built_binaries_run_without_cargo_on_path() {
    ensure_built();
    let dir = out_dir("launch_needs_no_cargo");
    let bad = bad_scenario(&dir);
    let run = dir.join("run");
    // No cargo on PATH, no build flag: launch.sh gets as far as validating the scenario.
    let out = launch(
        &[
            "--scenario",
            bad.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("model.r_s: must be a positive number"),
        "{err}"
    );
    assert!(!err.contains("cargo"), "{err}");
}

#[test]
fn a_missing_binary_says_how_to_build_it() {
    let dir = out_dir("launch_missing_binary");
    let empty = dir.join("bin");
    std::fs::create_dir_all(&empty).unwrap();
    let run = dir.join("run");
    let scenario = root().join("scenarios/example2.toml");
    let out = launch(
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
        ],
        &[("FORMATION_BIN_DIR", empty.to_str().unwrap())],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("missing binary"), "{err}");
    assert!(err.contains("world_node"), "{err}");
    assert!(err.contains("`cargo build --release`"), "{err}");
    assert!(err.contains("--build"), "{err}");
    assert!(!err.contains("command not found"), "{err}");

    // --build without cargo on PATH: the same clear refusal, not bash's "command not found".
    let args = ["--build", "--scenario", scenario.to_str().unwrap(), "--out"];
    let out = launch(
        &[&args[..], &[run.to_str().unwrap()]].concat(),
        &[("FORMATION_BIN_DIR", empty.to_str().unwrap())],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--build: cargo is not on PATH"), "{err}");
}
