//! `world_node sweep` on the shipped scenarios, driven as a user would: the binary, its
//! files and its exit status.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

use crate::common::{bin, ensure_built, out_dir, read_json, root};

fn sweep(scenario: &Path, out: &Path, extra: &[&str]) -> Output {
    ensure_built();
    Command::new(bin("world_node"))
        .arg("sweep")
        .arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn sweep_ok(scenario: &str, out: &Path, extra: &[&str]) -> (String, Value) {
    let run = sweep(&root().join(scenario), out, extra);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("runs (100%)"), "progress lines: {stderr}");
    let text = std::fs::read_to_string(out.join("sweep.json")).unwrap();
    (text, read_json(&out.join("sweep.json")))
}

fn count(v: &Value, key: &str) -> u64 {
    v["counts"][key]
        .as_u64()
        .unwrap_or_else(|| panic!("counts.{key}: {}", v["counts"]))
}

#[test]
fn a_tiny_sweep_of_example2_meets_every_objective_and_repeats_exactly() {
    let (a_dir, b_dir, c_dir) = (out_dir("sweep_a"), out_dir("sweep_b"), out_dir("sweep_c"));
    let args = ["--samples", "6", "--seed", "11"];
    let (a, v) = sweep_ok(
        "scenarios/example2.toml",
        &a_dir,
        &[&args[..], &["--jobs", "2"]].concat(),
    );
    // Same seed, another number of threads: the same file, byte for byte.
    let (b, _) = sweep_ok(
        "scenarios/example2.toml",
        &b_dir,
        &[&args[..], &["--jobs", "1"]].concat(),
    );
    assert_eq!(a, b);
    let (c, _) = sweep_ok(
        "scenarios/example2.toml",
        &c_dir,
        &["--samples", "6", "--seed", "12"],
    );
    assert_ne!(a, c, "another seed samples other points");
    // The realised theta, the certifier's worst-margin point, then the samples.
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 8);
    assert_eq!(points[0]["source"], "realised");
    assert_eq!(points[1]["source"], "worst_margin");
    for p in points {
        let t: Vec<f64> = p["theta"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(t[0] * t[0] + t[1] * t[1] <= 1.0, "{t:?} outside Omega");
    }
    // The corrected Example 2 is certified: the paper's guarantee holds at every point.
    assert_eq!(count(&v, "objectives_met"), 8);
    assert_eq!(count(&v, "initially_disconnected"), 0);
    let worst = v["worst"].as_array().unwrap();
    assert_eq!(worst.len(), 5);
    assert!(worst.iter().all(|w| w["met"] == true), "{worst:?}");
    let svg = std::fs::read_to_string(a_dir.join("sweep_scatter.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("example2"));
}

/// The printed G35 = 2 t1 + t2 is negative on half of the disc, where 3-5 is a bridge: the
/// sweep must find initial graphs that are disconnected and say so per point.
#[test]
fn a_sweep_of_the_printed_example2_finds_where_the_initial_graph_is_disconnected() {
    let dir = out_dir("sweep_printed");
    let (_, v) = sweep_ok(
        "scenarios/example2_printed.toml",
        &dir,
        &["--samples", "12"],
    );
    assert!(count(&v, "initially_disconnected") > 0);
    let points = v["points"].as_array().unwrap();
    let witness = &points[1];
    assert_eq!(witness["source"], "worst_margin");
    assert!(witness["initial_connectivity"].as_f64().unwrap() < 0.0);
    assert_eq!(witness["connected_throughout"], false);
    let connectivity = &v["worst"][1];
    assert_eq!(connectivity["met"], false);
    for p in points {
        let t: Vec<f64> = p["theta"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        // Lemma 1 at t0: disconnected exactly where the bridge weight is not positive.
        let bridge = 2.0 * t[0] + t[1];
        let lambda = p["initial_connectivity"].as_f64().unwrap();
        assert_eq!(
            lambda <= 1e-9,
            bridge <= 1e-9,
            "{t:?}: lambda {lambda}, G35 {bridge}"
        );
    }
}

#[test]
fn bad_sweeps_are_refused_with_exit_2_naming_the_field() {
    let dir = out_dir("sweep_bad");
    let example2 = root().join("scenarios/example2.toml");
    let refused = |scenario: &Path, extra: &[&str], field: &str| {
        let run = sweep(scenario, &dir, extra);
        assert_eq!(run.status.code(), Some(2));
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(&format!("error: {field}:")), "{err}");
        assert!(!dir.join("sweep.json").exists(), "nothing written");
    };
    refused(&example2, &["--samples", "0"], "--samples");
    refused(&example2, &["--samples", "3", "--jobs", "0"], "--jobs");
    // An Omega of one point: the realised theta is in it, no sample ever lands in it.
    let thin = dir.with_extension("thin.toml");
    let text = std::fs::read_to_string(&example2)
        .unwrap()
        .replace("\"1 - t1^2 - t2^2\"", "\"1e-300 - t1^2 - t2^2\"")
        .replace("theta = [0.5, 0.3]", "theta = [0.0, 0.0]");
    assert!(text.contains("1e-300"), "the constraint was replaced");
    std::fs::write(&thin, text).unwrap();
    refused(&thin, &["--samples", "5"], "uncertainty.constraints");
}
