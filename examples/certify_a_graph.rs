//! Certify a graph from Rust code: a ring of 12 agents whose link weights depend on two
//! uncertain parameters on the unit disc (the certifier's ring family), with the default
//! options and then asking for lambda_2 itself.
//!
//!     cargo run --release --example certify_a_graph

use formation_certifier::{certify, ring, CertifyOptions, StructuredMargin};
use formation_core::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Any scenario file's text works the same: Scenario::load(path) reads one from disk.
    let text = ring::ring_scenario_toml(12)?;
    let scenario = Scenario::from_toml_str(&text)?;
    for (name, options) in [
        ("default", CertifyOptions::default()),
        (
            "lambda_2",
            CertifyOptions {
                structured_margin: StructuredMargin::Lambda2,
                ..CertifyOptions::default()
            },
        ),
    ] {
        let report = certify(&scenario, &options)?;
        println!(
            "{name}: {:?} by {} ({}), {} in [{:.6}, {:.6}]",
            report.verdict,
            report.formulation,
            report.certified_by,
            report.margin_quantity,
            report.lambda_lower_bound.unwrap_or(f64::NAN),
            report.lambda_upper_bound,
        );
    }
    Ok(())
}
