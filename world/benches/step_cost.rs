//! Cost of one in-process step (all agents' inputs from (16), the exact integration and the
//! hysteresis update), and of the metrics observed after it, at N = 6 (Example 2), 50
//! (Example 3), 1,000 and 10,000 (`world_node generate` lattices), beside the same step in
//! plain numpy (`benches/step_numpy.py`) for N = 6, 50 and 1,000. A benchmark, not a test:
//! it prints figures.
//!
//! cargo bench -p formation_world --bench step_cost
//!
//! Method: each size runs in a fresh process (this binary again, with `STEP_COST_CASE` set)
//! so that its peak resident memory (VmHWM) is its own; the time per step is the median over
//! repeats of the mean over a run of steps from t0, on one thread. The numpy baseline starts
//! from the same state (written to a JSON file), reports its median of 3 runs, and its final
//! positions are compared with the engine's (they agree to rounding, not bit for bit: numpy
//! sums in another order), and its BLAS is held to one thread like the engine. Python: `STEP_COST_PYTHON`, else `.bench-venv/bin/python` at the
//! workspace root when it exists, else `python3`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use formation_core::Scenario;
use formation_world::generate::{swarm_toml, SwarmSpec};
use formation_world::metrics::RunMetrics;
use formation_world::World;

/// (label, steps timed, numpy steps or 0 for none).
const CASES: [(&str, usize, usize); 4] = [
    ("example2", 20_000, 2_000),
    ("example3", 5_000, 500),
    ("swarm1000", 500, 10),
    ("swarm10000", 200, 0),
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scenario(label: &str) -> Scenario {
    let loaded = match label.strip_prefix("swarm") {
        Some(n) => {
            let n: usize = n.parse().expect("swarm size");
            Scenario::from_toml_str(&swarm_toml(&SwarmSpec::new(n)).expect("spec"))
        }
        None => Scenario::load(&root().join("scenarios").join(format!("{label}.toml"))),
    };
    loaded.unwrap_or_else(|e| panic!("{label}: {e}"))
}

/// Median over `repeats` of the mean time per step over `steps` steps, in microseconds.
fn time_steps(s: &Scenario, steps: usize, repeats: usize, with_metrics: bool) -> f64 {
    let mut samples: Vec<f64> = (0..repeats)
        .map(|_| {
            let mut world = World::new(s, &s.theta);
            let mut metrics = RunMetrics::new(&world, s.radii.d_s, s.radii.r_z);
            let mut inputs = vec![0.0; world.n_agents() * world.dimension()];
            let start = Instant::now();
            for _ in 0..steps {
                world.all_inputs(&mut inputs);
                if with_metrics {
                    metrics.observe_inputs(&inputs, world.dimension());
                }
                let changes = world.step(&inputs);
                if with_metrics {
                    metrics.observe_step(&world, &changes);
                }
            }
            std::hint::black_box((&world, &metrics));
            start.elapsed().as_secs_f64() * 1e6 / steps as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[repeats / 2]
}

/// The world at t0 as the numpy script reads it.
fn world_json(s: &Scenario, world: &World) -> serde_json::Value {
    serde_json::json!({
        "n": world.n_agents(), "dim": world.dimension(), "dt": world.dt(),
        "positions": world.positions(), "velocities": world.velocities(),
        "offsets": (0..world.n_agents()).flat_map(|i| world.offset(i).to_vec()).collect::<Vec<_>>(),
        "edges": world.edges().edges().collect::<Vec<_>>(),
        "formation": world.formation_edges(),
        "r_s": s.radii.r_s, "r_z": s.radii.r_z, "d_s": s.radii.d_s,
        "epsilon": s.radii.epsilon, "mu1": s.mu1, "mu2": s.mu2,
    })
}

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("STEP_COST_PYTHON") {
        return p.into();
    }
    let venv = root().join(".bench-venv/bin/python");
    if venv.exists() {
        venv
    } else {
        "python3".into()
    }
}

/// numpy's us per step and the largest deviation of its final positions from the engine's,
/// or why it did not run.
fn numpy(s: &Scenario, steps: usize) -> Result<(f64, f64), String> {
    let world = World::new(s, &s.theta);
    let file = std::env::temp_dir().join(format!("step_numpy_{}.json", std::process::id()));
    std::fs::write(&file, world_json(s, &world).to_string()).map_err(|e| e.to_string())?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/step_numpy.py");
    // One thread, as the engine: numpy's BLAS would otherwise use both cores.
    let out = Command::new(python())
        .env("OPENBLAS_NUM_THREADS", "1")
        .env("OMP_NUM_THREADS", "1")
        .arg(&script)
        .arg(&file)
        .arg(steps.to_string())
        .output()
        .map_err(|e| format!("{}: {e}", python().display()))?;
    let _ = std::fs::remove_file(&file);
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(err.lines().last().unwrap_or("failed").to_string());
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("numpy output: {e}"))?;
    let mut engine = World::new(s, &s.theta);
    let mut inputs = vec![0.0; engine.n_agents() * engine.dimension()];
    for _ in 0..steps {
        engine.all_inputs(&mut inputs);
        engine.step(&inputs);
    }
    let theirs = v["positions"].as_array().ok_or("no positions")?;
    let deviation = engine
        .positions()
        .iter()
        .zip(theirs)
        .map(|(a, b)| (a - b.as_f64().unwrap_or(f64::NAN)).abs())
        .fold(0.0, f64::max);
    Ok((v["us_per_step"].as_f64().ok_or("no time")?, deviation))
}

/// The connectivity metric at t0 (the method `connectivity` picks for this N) and, up to
/// 1,000 agents, the dense solve beside it: value and milliseconds each.
fn connectivity_row(s: &Scenario) -> String {
    let world = World::new(s, &s.theta);
    let timed = |f: &dyn Fn() -> f64| {
        let start = Instant::now();
        let v = f();
        (v, start.elapsed().as_secs_f64() * 1e3)
    };
    let (v, ms) = timed(&|| formation_world::metrics::connectivity(&world));
    let method = match formation_world::metrics::connectivity_every(world.n_agents()) {
        None => "dense, every edge change".to_string(),
        Some(k) => format!("Lanczos, every {k} steps"),
    };
    let dense = if world.n_agents() <= 1000 {
        let (d, dms) = timed(&|| {
            let l = formation_core::graph::laplacian(world.n_agents(), world.edges().edges());
            formation_core::graph::restricted_min_eigenvalue(&l)
        });
        format!("{d:.12} in {dms:.2} ms")
    } else {
        "-".into()
    };
    format!(
        "| {:>6} | {method} | {v:.12} in {ms:.2} ms | {dense} |",
        world.n_agents()
    )
}

fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// One size, in this process: prints its table row.
fn run_case(label: &str) {
    let (_, steps, numpy_steps) = *CASES.iter().find(|c| c.0 == label).expect("case");
    let s = scenario(label);
    let repeats = if steps >= 5000 { 7 } else { 3 };
    let bare = time_steps(&s, steps, repeats, false);
    let full = time_steps(&s, steps, repeats, true);
    let rss = peak_rss_mb();
    let connectivity = connectivity_row(&s);
    let baseline = if numpy_steps == 0 {
        "-".to_string()
    } else {
        match numpy(&s, numpy_steps) {
            Ok((us, dev)) => format!("{us:.1} us ({:.0}x; |dx| {dev:.1e})", us / full),
            Err(e) => format!("not run: {e}"),
        }
    };
    println!(
        "| {:>6} | {:>10.2} | {:>12.2} | {:>9.0} | {:>8.0} | {} |",
        s.n_agents(),
        bare,
        full,
        1e6 / full,
        rss,
        baseline
    );
    eprintln!("{connectivity}");
}

fn main() {
    if let Ok(label) = std::env::var("STEP_COST_CASE") {
        run_case(&label);
        return;
    }
    println!(
        "| N | control+step [us] | with metrics [us] | steps/s | peak RSS [MB] | numpy, same step with metrics [us] (engine speed-up; max |x_engine - x_numpy|) |"
    );
    println!("|---|---|---|---|---|---|");
    let me = std::env::current_exe().expect("bench binary");
    let mut connectivity = Vec::new();
    for (label, _, _) in CASES {
        let out = Command::new(&me)
            .env("STEP_COST_CASE", label)
            .stderr(std::process::Stdio::piped())
            .output()
            .expect("bench case");
        print!("{}", String::from_utf8_lossy(&out.stdout));
        assert!(out.status.success(), "{label}");
        connectivity.push(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    println!("\n| N | connectivity metric | value at t0 | dense solve |\n|---|---|---|---|");
    for row in connectivity {
        println!("{row}");
    }
}
