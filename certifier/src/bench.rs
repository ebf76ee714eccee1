//! The benchmark of the certifier issue (not a test): the ring family for N in 6, 20, 50,
//! 100, 200, each certification (paper, structured, the lambda_2 margin by the concavity
//! cells and by the lifted program) in a fresh child process so that its peak memory (VmHWM
//! from /proc/self/status) is its own.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

use formation_core::Scenario;

use crate::basis::{default_ground_node, reduced_laplacian, BasisKind};
use crate::certify::certify;
use crate::options::{CertifyOptions, Formulation, StructuredMargin};
use crate::ring::ring_scenario_toml;

/// Peak resident memory of this process in MiB (VmHWM), if /proc is there.
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// One measurement (run in the child): certify the ring of size n, print one JSON line.
pub fn bench_one(case: Case) -> Result<String, String> {
    let s = Scenario::from_toml_str(&ring_scenario_toml(case.n)?).map_err(|e| e.to_string())?;
    let options = CertifyOptions {
        formulation: case.formulation,
        structured_margin: case.margin,
        lambda2_cells: case.cells,
        max_dense_gram: 400,
        ..CertifyOptions::default()
    };
    let report = certify(&s, &options).map_err(|e| e.to_string())?;
    let mut v = serde_json::to_value(&report).map_err(|e| e.to_string())?;
    v["peak_memory_mib"] = serde_json::json!(peak_memory_mib());
    Ok(v.to_string())
}

/// One benchmark measurement: the ring of size `n` certified as configured.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    pub n: usize,
    pub formulation: Formulation,
    pub margin: StructuredMargin,
    /// `--margin lambda2`: the concavity cells first (false: the lifted program only).
    pub cells: bool,
}

impl Case {
    /// The table's name of the case.
    fn name(&self) -> &'static str {
        match (self.formulation, self.margin, self.cells) {
            (Formulation::Structured, StructuredMargin::Lambda2, true) => "lambda2",
            (Formulation::Structured, StructuredMargin::Lambda2, false) => "lifted",
            _ => self.formulation.name(),
        }
    }
}

/// What the baseline table needs of a row of ours.
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub n: usize,
    pub name: &'static str,
    pub margin: StructuredMargin,
    /// Sampling + solve, wall clock.
    pub total_seconds: f64,
    pub bound: Option<f64>,
}

/// Runs `exe bench-one` for each (n, formulation, margin) and formats the table; also returns
/// the structured rows for [`baseline_table`].
pub fn run_bench(exe: &Path, cases: &[Case]) -> (String, Vec<BenchRow>) {
    let mut rows = Vec::new();
    let mut out = String::new();
    out.push_str(&format!(
        "{:>4}  {:<10}  {:>5}  {:>6}  {:>5}  {:>8}  {:>8}  {:>8}  {:>9}  {:>10}  {:>11}  {:>11}  {:<10}\n",
        "N", "form.", "Gram", "vars", "cones", "solve s", "cpu s", "total s", "peak MiB", "c*", "lower bound", "upper bound", "verdict"
    ));
    for case in cases {
        let (n, f, margin) = (case.n, case.formulation, case.margin);
        let name = case.name();
        let margin_arg = match margin {
            StructuredMargin::Grounded => "grounded",
            StructuredMargin::Lambda2 => "lambda2",
        };
        let mut args = vec![
            "bench-one".to_string(),
            "--n".to_string(),
            n.to_string(),
            "--formulation".to_string(),
            f.name().to_string(),
            "--margin".to_string(),
            margin_arg.to_string(),
        ];
        if !case.cells {
            args.push("--no-cells".to_string());
        }
        let result = Command::new(exe).args(&args).output();
        let line = match result {
            Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).to_string(),
            Ok(o) => {
                out.push_str(&format!(
                    "{n:>4}  {name:<10}  failed: {}\n",
                    String::from_utf8_lossy(&o.stderr).trim()
                ));
                continue;
            }
            Err(e) => {
                out.push_str(&format!("{n:>4}  {name:<10}  failed to start: {e}\n"));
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
        let total = v["solve_seconds"].as_f64().unwrap_or(0.0)
            + v["sampling_seconds"].as_f64().unwrap_or(0.0);
        if f == Formulation::Structured {
            rows.push(BenchRow {
                n,
                name,
                margin,
                total_seconds: total,
                bound: v["lambda_lower_bound"].as_f64(),
            });
        }
        let num = |k: &str| {
            v[k].as_f64()
                .map_or("n/a".to_string(), |x| format!("{x:.6}"))
        };
        out.push_str(&format!(
            "{:>4}  {:<10}  {:>5}  {:>6}  {:>5}  {:>8.3}  {:>8.3}  {:>8.3}  {:>9.1}  {:>10}  {:>11}  {:>11}  {:<10}\n",
            n,
            name,
            v["sdp_size"]["gram_dim"].as_u64().unwrap_or(0),
            v["sdp_size"]["variables"].as_u64().unwrap_or(0),
            v["sdp_size"]["psd_dims"].as_array().map_or(0, |a| a.len()),
            v["solve_seconds"].as_f64().unwrap_or(f64::NAN),
            v["solve_cpu_seconds"].as_f64().unwrap_or(f64::NAN),
            total,
            v["peak_memory_mib"].as_f64().unwrap_or(f64::NAN),
            num("c_star"),
            num("lambda_lower_bound"),
            num("lambda_upper_bound"),
            v["verdict"].as_str().unwrap_or("?"),
        ));
    }
    (out, rows)
}

/// The same programs solved by the baseline (cvxpy + SCS, dense), beside ours, for the rows
/// up to `up_to` agents.
pub fn baseline_table(python: &Path, rows: &[BenchRow], up_to: usize) -> String {
    let mut out = format!(
        "baseline: {} (cvxpy + SCS, eps 1e-6, the dense degree-1 SOS program of the same quantity)\n{:>4}  {:<10}  {:>9}  {:>9}  {:>9}  {:>7}  {:>11}  {:>11}  {}\n",
        python.display(),
        "N", "program", "ours s", "SCS s", "cvxpy s", "ratio", "our bound", "SCS bound", "SCS status"
    );
    for row in rows.iter().filter(|r| r.n <= up_to) {
        let fmt = |b: Option<f64>| b.map_or("n/a".to_string(), |x| format!("{x:.6}"));
        match run_baseline(python, row.n, row.margin) {
            Ok((bound, status, scs, total)) => out.push_str(&format!(
                "{:>4}  {:<10}  {:>9.3}  {:>9.3}  {:>9.3}  {:>6.1}x  {:>11}  {:>11}  {status}\n",
                row.n,
                row.name,
                row.total_seconds,
                scs,
                total,
                total / row.total_seconds,
                fmt(row.bound),
                fmt(bound),
            )),
            Err(e) => out.push_str(&format!(
                "{:>4}  {:<10}  baseline failed: {e}\n",
                row.n, row.name
            )),
        }
    }
    out
}

/// The independent baseline (issue 13): `bench/cvxpy_baseline.py`, the direct SOS program in
/// cvxpy solved by SCS, run by a Python that has cvxpy.
pub const BASELINE_SCRIPT: &str = include_str!("../bench/cvxpy_baseline.py");

/// The baseline's input for the ring of size n: L_hat's coefficient matrices (orthonormal M
/// for lambda_2, the grounded Laplacian for the grounded margin, as `certify` grounds it)
/// and Omega's constraints.
pub fn baseline_input(n: usize, margin: StructuredMargin) -> Result<String, String> {
    let s = Scenario::from_toml_str(&ring_scenario_toml(n)?).map_err(|e| e.to_string())?;
    let kind = match margin {
        StructuredMargin::Lambda2 => BasisKind::Orthonormal,
        StructuredMargin::Grounded => BasisKind::Grounded {
            node: default_ground_node(&s),
        },
    };
    let lhat = reduced_laplacian(&s, kind);
    let dim = lhat.dim;
    let mut by_mono: std::collections::BTreeMap<Vec<u32>, Vec<Vec<f64>>> = Default::default();
    for (&(a, b), p) in &lhat.entries {
        for (m, c) in p.terms() {
            let mat = by_mono
                .entry(m.clone())
                .or_insert_with(|| vec![vec![0.0; dim]; dim]);
            mat[a][b] = c;
            mat[b][a] = c;
        }
    }
    let constraints: Vec<Vec<(Vec<u32>, f64)>> = s
        .constraints
        .iter()
        .map(|p| p.terms().map(|(m, c)| (m.clone(), c)).collect())
        .collect();
    Ok(serde_json::json!({
        "dim": dim,
        "nvars": s.n_params(),
        "matrix": by_mono.into_iter().collect::<Vec<_>>(),
        "constraints": constraints,
    })
    .to_string())
}

/// One baseline solve: (bound, SCS status, SCS solve seconds, compile + solve seconds).
pub fn run_baseline(
    python: &Path,
    n: usize,
    margin: StructuredMargin,
) -> Result<(Option<f64>, String, f64, f64), String> {
    let input = baseline_input(n, margin)?;
    let mut child = Command::new(python)
        .args(["-c", BASELINE_SCRIPT])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("{}: {e}", python.display()))?;
    child
        .stdin
        .take()
        .ok_or("no stdin")?
        .write_all(input.as_bytes())
        .map_err(|e| e.to_string())?;
    let out = child.wait_with_output().map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("bad baseline output: {e}"))?;
    Ok((
        v["bound"].as_f64(),
        v["status"].as_str().unwrap_or("?").to_string(),
        v["solve_seconds"].as_f64().unwrap_or(f64::NAN),
        v["total_seconds"].as_f64().unwrap_or(f64::NAN),
    ))
}

/// Whether `python` imports cvxpy.
pub fn has_cvxpy(python: &Path) -> bool {
    Command::new(python)
        .args(["-c", "import cvxpy"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}
