//! Cost of one in-process step (all agents' inputs from (16) plus the exact integration
//! and the hysteresis update), and of the metrics observed after it, at N = 6 (Example 2)
//! and N = 50 (Example 3). A benchmark, not a test: it prints figures.
//!
//! cargo bench -p world_node --bench step_cost

use std::path::Path;
use std::time::Instant;

use formation_core::Scenario;
use world_node::metrics::RunMetrics;
use world_node::World;

fn load(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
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
                let changes = world.step(&inputs);
                if with_metrics {
                    metrics.observe_inputs(&inputs, world.dimension());
                    metrics.observe_step(&world, &changes);
                }
            }
            std::hint::black_box(&world);
            start.elapsed().as_secs_f64() * 1e6 / steps as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[repeats / 2]
}

fn main() {
    println!(
        "{:<10} {:>4} {:>8} {:>22} {:>22}",
        "scenario", "N", "steps", "control+step [us/step]", "with metrics [us/step]"
    );
    for (name, steps) in [("example2.toml", 20_000), ("example3.toml", 5_000)] {
        let s = load(name);
        let bare = time_steps(&s, steps, 7, false);
        let full = time_steps(&s, steps, 7, true);
        println!(
            "{:<10} {:>4} {:>8} {:>22.3} {:>22.3}",
            s.name,
            s.n_agents(),
            steps,
            bare,
            full
        );
    }
}
