//! `world_node generate`: a lattice team that `info` and `simulate` accept, driven as a user
//! would.

use std::process::{Command, Output};

use crate::common::{bin, ensure_built, out_dir, read_json};

fn world_node(args: &[&str]) -> Output {
    ensure_built();
    Command::new(bin("world_node")).args(args).output().unwrap()
}

fn ok(run: &Output) -> String {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    String::from_utf8_lossy(&run.stdout).into_owned()
}

#[test]
fn a_generated_team_loads_and_runs_above_the_dense_connectivity_limit() {
    let dir = out_dir("generate_300");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("swarm.toml");
    let f = file.to_str().unwrap();
    let args = [
        "generate",
        "--agents",
        "300",
        "--seed",
        "2",
        "--t-final",
        "1",
        "--out",
        f,
    ];
    ok(&world_node(&args));
    let first = std::fs::read(&file).unwrap();
    ok(&world_node(&args));
    assert_eq!(first, std::fs::read(&file).unwrap(), "same seed, same file");
    let info = ok(&world_node(&["info", "--scenario", f, "--json"]));
    let info: serde_json::Value = serde_json::from_str(info.trim()).unwrap();
    assert_eq!(info["n_agents"], 300);
    let out = dir.join("run");
    ok(&world_node(&[
        "simulate",
        "--scenario",
        f,
        "--out",
        out.to_str().unwrap(),
    ]));
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["steps"], 100);
    assert_eq!(
        s["connectivity_every"], 100,
        "the sparse metric's rate is stated"
    );
    assert_eq!(s["connected_throughout"], true);
    assert_eq!(s["collision"], false);
    assert!(s["min_algebraic_connectivity"].as_f64().unwrap() > 0.0);
}

#[test]
fn a_team_that_cannot_be_valid_is_refused_with_exit_2_naming_the_flag() {
    let dir = out_dir("generate_bad");
    let f = dir.with_extension("toml");
    for (flag, value) in [("--agents", "1"), ("--jitter", "3")] {
        let mut args = vec!["generate", "--out", f.to_str().unwrap()];
        if flag == "--agents" {
            args.extend([flag, value]);
        } else {
            args.extend(["--agents", "10", flag, value]);
        }
        let run = world_node(&args);
        assert_eq!(run.status.code(), Some(2));
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(&format!("error: {flag}:")), "{err}");
        assert!(!f.exists(), "nothing written");
    }
}
