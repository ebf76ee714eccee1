//! The `certifier_node` command line: JSON fields, exit codes, bad input, the ring generator,
//! the help text.

use std::path::PathBuf;
use std::process::Command;

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_certifier_node"))
}

#[test]
fn cli_json_has_the_documented_fields_and_exit_codes() {
    let out = bin()
        .args(["certify", "--scenario"])
        .arg(scenario_path("example2.toml"))
        .arg("--json")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "certified",
        "verdict",
        "formulation",
        "c_star",
        "lambda_lower_bound",
        "lambda_upper_bound",
        "witness_theta",
        "witness_lambda",
        "solver_status",
        "sdp_size",
        "solve_seconds",
        "certified_by",
        "gap",
        "hierarchy",
        "ground_node",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["certified"], true);
    assert!(v["witness_theta"].is_null());
    assert!(v["certified_by"].as_str().unwrap().starts_with("Theorem 1"));
    let gap = v["gap"].as_f64().unwrap();
    let (lb, ub) = (
        v["lambda_lower_bound"].as_f64().unwrap(),
        v["lambda_upper_bound"].as_f64().unwrap(),
    );
    assert!((gap - (ub - lb)).abs() < 1e-12);
    for key in ["gram_dim", "variables", "constraints"] {
        assert!(v["sdp_size"][key].as_u64().unwrap() > 0, "{key}");
    }

    let out = bin()
        .args(["certify", "--formulation", "structured", "--scenario"])
        .arg(scenario_path("example2_printed.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4));
    assert!(String::from_utf8_lossy(&out.stdout).contains("REFUTED"));

    // Inconclusive: an absurd certification tolerance, and no witness exists.
    let out = bin()
        .args(["certify", "--tol", "1e9", "--scenario"])
        .arg(scenario_path("example2.toml"))
        .arg("--json")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(6));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["verdict"], "inconclusive");
}

#[test]
fn cli_bad_input_is_reported_without_panic() {
    let out = bin()
        .args(["certify", "--scenario", "/nonexistent/x.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: /nonexistent/x.toml: cannot read"),
        "{err}"
    );

    let dir = std::env::temp_dir().join(format!("certifier_bad_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(scenario_path("example2.toml"))
        .unwrap()
        .replace("weight = \"3 + 2*t1\"", "weight = \"3 + 2*t9\"");
    std::fs::write(&bad, text).unwrap();
    let out = bin()
        .args(["certify", "--scenario"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("error: graph.edges[0].weight:"), "{err}");
    assert!(!err.contains("panicked"));

    let out = bin()
        .args(["certify", "--formulation", "paper", "--scenario"])
        .arg(scenario_path("ring50_certify.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("error: formulation:"));

    let out = bin()
        .args(["certify", "--escalation-seconds=-1", "--scenario"])
        .arg(scenario_path("example2.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("error: escalation_seconds:"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cli_generate_ring_matches_shipped_file() {
    let out = bin().args(["generate-ring", "--n", "50"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let shipped = std::fs::read_to_string(scenario_path("ring50_certify.toml")).unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout), shipped);
}

#[test]
fn help_documents_exit_codes() {
    let out = bin().args(["certify", "--help"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("0 = certified") && text.contains("4 = refuted"));
    assert!(text.contains("6 = inconclusive") && text.contains("2 = bad input"));
}

/// `--margin lambda2` on the shipped ring of 50: the concavity cells (no SDP) certify a
/// lambda_2 bound within 1e-4 of their own upper bound and well above the grounded margin;
/// `--no-cells` asks for the lifted SDP (here on Example 2, structured, to stay quick).
#[test]
fn cli_lambda2_margin_by_cells_and_by_the_lifted_program() {
    let json = |args: &[&str], scenario: &str| -> serde_json::Value {
        let out = bin()
            .args(["certify", "--json", "--quiet", "--margin", "lambda2"])
            .args(args)
            .arg("--scenario")
            .arg(scenario_path(scenario))
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let v = json(&[], "ring50_certify.toml");
    assert_eq!(v["formulation"], "cells");
    assert_eq!(v["solver_status"], "none (no SDP)");
    let (lb, ub) = (
        v["lambda_lower_bound"].as_f64().unwrap(),
        v["lambda_upper_bound"].as_f64().unwrap(),
    );
    assert!(lb > 0.0 && lb <= ub && ub - lb <= 1e-4 * ub, "{lb} {ub}");
    assert_eq!(v["lambda2_lower_bound"].as_f64(), Some(lb));
    // The grounded margin of the same ring is 0.026144 (README).
    assert!(lb > 4.0 * 0.026144, "{lb}");
    let v = json(
        &["--no-cells", "--formulation", "structured"],
        "example2.toml",
    );
    assert_eq!(v["formulation"], "structured");
    assert!(v["structure"].as_str().unwrap().contains("mean-tree"));
    assert!((v["lambda_lower_bound"].as_f64().unwrap() - 0.45309).abs() < 1e-4);
}
