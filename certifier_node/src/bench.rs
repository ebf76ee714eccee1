//! The benchmark of the certifier issue (not a test): the ring family for N in 6, 20, 50,
//! 100, 200, each certification in a fresh child process so that its peak memory (VmHWM
//! from /proc/self/status) is its own.

use std::path::Path;
use std::process::Command;

use formation_core::Scenario;

use crate::ring::ring_scenario_toml;
use crate::{certify, CertifyOptions, Formulation};

/// Peak resident memory of this process in MiB (VmHWM), if /proc is there.
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// One measurement (run in the child): certify the ring of size n, print one JSON line.
pub fn bench_one(n: usize, formulation: Formulation) -> Result<String, String> {
    let s = Scenario::from_toml_str(&ring_scenario_toml(n)?).map_err(|e| e.to_string())?;
    let options = CertifyOptions {
        formulation,
        max_dense_gram: 400,
        ..CertifyOptions::default()
    };
    let report = certify(&s, &options).map_err(|e| e.to_string())?;
    let mut v = serde_json::to_value(&report).map_err(|e| e.to_string())?;
    v["peak_memory_mib"] = serde_json::json!(peak_memory_mib());
    Ok(v.to_string())
}

/// Runs `exe bench-one` for each (n, formulation) and formats the table.
pub fn run_bench(exe: &Path, cases: &[(usize, Formulation)]) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "{:>4}  {:<10}  {:>5}  {:>6}  {:>5}  {:>8}  {:>8}  {:>8}  {:>9}  {:>10}  {:>11}  {:>11}  {:<10}\n",
        "N", "form.", "Gram", "vars", "cones", "solve s", "cpu s", "total s", "peak MiB", "c*", "lower bound", "upper bound", "verdict"
    ));
    for &(n, f) in cases {
        let result = Command::new(exe)
            .args([
                "bench-one",
                "--n",
                &n.to_string(),
                "--formulation",
                f.name(),
            ])
            .output();
        let line = match result {
            Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).to_string(),
            Ok(o) => {
                out.push_str(&format!(
                    "{n:>4}  {:<10}  failed: {}\n",
                    f.name(),
                    String::from_utf8_lossy(&o.stderr).trim()
                ));
                continue;
            }
            Err(e) => {
                out.push_str(&format!("{n:>4}  {:<10}  failed to start: {e}\n", f.name()));
                continue;
            }
        };
        let v: serde_json::Value = match serde_json::from_str(line.trim()) {
            Ok(v) => v,
            Err(e) => {
                out.push_str(&format!("{n:>4}  bad output: {e}\n"));
                continue;
            }
        };
        let num = |k: &str| {
            v[k].as_f64()
                .map_or("n/a".to_string(), |x| format!("{x:.6}"))
        };
        out.push_str(&format!(
            "{:>4}  {:<10}  {:>5}  {:>6}  {:>5}  {:>8.3}  {:>8.3}  {:>8.3}  {:>9.1}  {:>10}  {:>11}  {:>11}  {:<10}\n",
            n,
            v["formulation"].as_str().unwrap_or("?"),
            v["sdp_size"]["gram_dim"].as_u64().unwrap_or(0),
            v["sdp_size"]["variables"].as_u64().unwrap_or(0),
            v["sdp_size"]["psd_dims"].as_array().map_or(0, |a| a.len()),
            v["solve_seconds"].as_f64().unwrap_or(f64::NAN),
            v["solve_cpu_seconds"].as_f64().unwrap_or(f64::NAN),
            v["solve_seconds"].as_f64().unwrap_or(0.0) + v["sampling_seconds"].as_f64().unwrap_or(0.0),
            v["peak_memory_mib"].as_f64().unwrap_or(f64::NAN),
            num("c_star"),
            num("lambda_lower_bound"),
            num("lambda_upper_bound"),
            v["verdict"].as_str().unwrap_or("?"),
        ));
    }
    out
}
