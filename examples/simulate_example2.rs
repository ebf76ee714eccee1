//! Run `world_node simulate` from Rust: Example 2 of the paper for its first 5 s, in process
//! (the controller of eq. 13-16 on every agent, the dynamics of eq. 1, the edge hysteresis of
//! Fig. 2), nothing written to disk.
//!
//!     cargo run --release --example simulate_example2

use formation_core::Scenario;
use formation_world::{simulate, SimOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/example2.toml");
    let scenario = Scenario::load(&path)?;
    let options = SimOptions {
        t_final: Some(5.0),
        ..SimOptions::default()
    };
    let summary = simulate(&scenario, &options)?;
    println!(
        "{} steps: minimum distance {:.4} (d_s = {}), connected throughout: {}, smallest lambda_2 {:.4}",
        summary.steps,
        summary.min_distance,
        summary.d_s,
        summary.connected_throughout,
        summary.min_algebraic_connectivity,
    );
    Ok(())
}
