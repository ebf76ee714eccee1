//! Time of `Scenario::from_toml_str` on a generated chain of N agents (issue 12: N = 4,000
//! spent 16.5 s in validation), with mu from Remark 2 and with mu given.
//!
//!   cargo run --release -p formation_core --example validation_scaling [N ...]
//!
//! Agents 5 apart on a line (r_s = 8: each pair of neighbours is an edge, nothing else is),
//! formation = the chain, offsets = the initial positions.

use std::time::Instant;

use formation_core::Scenario;

/// The chain scenario of `n` agents; `mu` sets mu_1 = mu_2 (else Remark 2 decides).
fn chain(n: usize, mu: Option<f64>) -> String {
    let mut t = String::from("name = \"chain\"\n[model]\ndimension = 2\nr_a = 0.75\nr_s = 8.0\n");
    t += "r_z = 2.5\nr_c = 0.9375\nd_s = 1.875\nepsilon = 0.1\n";
    if let Some(mu) = mu {
        t += &format!("mu_1 = {mu}\nmu_2 = {mu}\n");
    }
    t += "[uncertainty]\nparameters = [\"t1\"]\nconstraints = [\"1 - t1^2\"]\n[graph]\nedges = [\n";
    for i in 1..n {
        t += &format!(
            "  {{ between = [{i}, {}], weight = \"2 + 0.5*t1\" }},\n",
            i + 1
        );
    }
    t += "]\n[formation]\nedges = [";
    for i in 1..n {
        t += &format!("[{i}, {}], ", i + 1);
    }
    t += "]\n";
    for i in 0..n {
        let x = 5.0 * i as f64;
        t += &format!(
            "[[agents]]\nposition = [{x}, 0.0]\nvelocity = [0.0, 0.0]\noffset = [{x}, 0.0]\n"
        );
    }
    t + "[simulation]\ndt = 0.01\nt_final = 1.0\n"
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("N"))
        .collect();
    let sizes = if sizes.is_empty() {
        vec![500, 1000, 2000, 4000]
    } else {
        sizes
    };
    println!("{:>7} {:>16} {:>16}", "N", "mu given (s)", "Remark 2 (s)");
    for n in sizes {
        let mut row = format!("{n:>7}");
        for mu in [Some(1e4), None] {
            let text = chain(n, mu);
            let start = Instant::now();
            let s = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("N = {n}: {e}"));
            assert_eq!(s.n_agents(), n);
            row += &format!(" {:>16.3}", start.elapsed().as_secs_f64());
        }
        println!("{row}");
    }
}
