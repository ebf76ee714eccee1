//! Design constants derived from a scenario: mu_1, mu_2 (Remark 2) and samples of Omega.
//!
//! Remark 2 cannot be used as printed (errata item 2): its epsilon-hat interval
//! (0, min{d_s/2 - r_c, epsilon}) is empty when d_s = 2 r_c, its mu_max is circular (Psi^e
//! depends on mu_1, Psi^c on mu_2), and Psi^c is evaluated inside the collision region.
//! Our reading keeps its intent, "mu exceeds every value the Lyapunov-like function W of
//! (17) can reach", and bounds W without circularity, using that Psi^e and Psi^c grow with
//! mu, so their mu -> infinity limits bound them for every mu:
//!
//! mu_max = W(t0) bound
//!        + sum over pairs of (r_z - |tau_ij|)^2 / (r_z - d_s)   (Psi^c switching on at r_z)
//!        + sum over pairs outside E(t0) of (r_s - epsilon + |tau_ij|)^2 / 2
//!          (a new edge of weight 1 enters W with |y_ij| <= |x_ij| + |tau_ij|),
//!
//! where W(t0) takes the largest sampled G_ij(theta) over Omega. mu_1 = mu_2 =
//! MU_MARGIN * mu_max.

use std::collections::HashMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::types::{MuSource, Scenario, ScenarioError};
use crate::vector::{distance, norm, sub};

/// mu_1 = mu_2 = MU_MARGIN * mu_max when the scenario does not set them.
pub const MU_MARGIN: f64 = 2.0;

/// Samples of Omega used for sampled bounds (not certificates).
pub const OMEGA_SAMPLES: usize = 4096;

/// Rejection sampling of Omega draws at most this many points per sample kept.
pub const MAX_TRIES_PER_SAMPLE: usize = 50;

/// The most polynomial terms Remark 2's sampling may evaluate (about 0.7 s): a weight such as
/// `(1 + t1 + t2)^64` has 2145 terms, each evaluated at every sample of Omega.
pub const MAX_SAMPLED_TERMS: f64 = 1e8;

/// The term evaluations [`remark2_mu_max`] costs at most: (distinct weight terms, constraint
/// terms, total), the weights at [`OMEGA_SAMPLES`] points and the constraints at up to
/// [`MAX_TRIES_PER_SAMPLE`] times as many (rejection).
pub fn sampling_work(s: &Scenario) -> (usize, usize, f64) {
    let mut seen = std::collections::HashSet::new();
    let weights: usize = s
        .edges
        .iter()
        .filter(|e| seen.insert(e.weight_text.as_str()))
        .map(|e| e.weight.terms().count())
        .sum();
    let constraints: usize = s.constraints.iter().map(|c| c.terms().count()).sum();
    let samples = OMEGA_SAMPLES as f64;
    let total =
        samples * weights as f64 + (MAX_TRIES_PER_SAMPLE as f64 * samples) * constraints as f64;
    (weights, constraints, total)
}

/// Our non-circular reading of Remark 2's mu_max (module docs).
pub fn remark2_mu_max(s: &Scenario) -> f64 {
    let r = &s.radii;
    let n = s.n_agents();
    let y = |i: usize| sub(&s.agents[i].position, &s.agents[i].offset);
    let mut total = 0.0;
    // Psi^e(|y_ij(t0)|) with mu_1 -> infinity, once per formation pair.
    for &(i, j) in &s.formation_edges {
        let rhat = r.r_s - norm(&s.tau_ij(i, j));
        let yij = norm(&sub(&y(i), &y(j)));
        total += yij * yij / (rhat - yij);
    }
    // (1/2) y^T (L(t0, theta) (x) I) y with the largest sampled weight of each edge (one
    // maximum per distinct weight text: the default weight is sampled once).
    let samples = omega_samples(s, OMEGA_SAMPLES, 0);
    let mut gmax_of: HashMap<&str, f64> = HashMap::new();
    for e in &s.edges {
        let gmax = *gmax_of
            .entry(e.weight_text.as_str())
            .or_insert_with(|| samples.iter().map(|t| e.weight.eval(t)).fold(0.0, f64::max));
        let yij = norm(&sub(&y(e.i), &y(e.j)));
        total += 0.5 * gmax * yij * yij;
    }
    total += 0.5
        * s.agents
            .iter()
            .map(|a| norm(&a.velocity).powi(2))
            .sum::<f64>();
    // Sums over all pairs, as the bound is defined: no allocation per pair, and the edges
    // (sorted by (i, j)) found by binary search.
    for i in 0..n {
        let (a, b) = (&s.agents[i], &s.agents[i + 1..]);
        for (k, other) in b.iter().enumerate() {
            let j = i + 1 + k;
            let tau = distance(&a.offset, &other.offset);
            let d = distance(&a.position, &other.position);
            if d < r.r_z {
                total += (d - tau).powi(2) / (d - r.d_s);
            }
            total += (r.r_z - tau).powi(2) / (r.r_z - r.d_s);
            if s.edges
                .binary_search_by_key(&(i, j), |e| (e.i, e.j))
                .is_err()
            {
                total += 0.5 * (r.r_s - r.epsilon + tau).powi(2);
            }
        }
    }
    total
}

/// Up to `count` points of Omega drawn uniformly from `bounds` by rejection (fixed seed),
/// always starting with the realised theta. Deterministic for a given scenario and seed.
pub fn omega_samples(s: &Scenario, count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![s.theta.clone()];
    let max_tries = MAX_TRIES_PER_SAMPLE * count.max(1);
    let mut tries = 0;
    while out.len() < count && tries < max_tries {
        tries += 1;
        let t: Vec<f64> = s
            .bounds
            .iter()
            .map(|&(lo, hi)| rng.random_range(lo..hi))
            .collect();
        if s.in_omega(&t) {
            out.push(t);
        }
    }
    out
}

/// Sets mu_1 and mu_2: both from the file when it gives both, else MU_MARGIN times our
/// reading of Remark 2's mu_max (module docs). Called by the scenario's validation, last.
pub fn resolve_mu(
    s: &mut Scenario,
    mu1: Option<f64>,
    mu2: Option<f64>,
) -> Result<(), ScenarioError> {
    if let (Some(m1), Some(m2)) = (mu1, mu2) {
        s.mu1 = m1;
        s.mu2 = m2;
        s.mu_source = MuSource::Given;
        return Ok(());
    }
    let (weights, constraints, work) = sampling_work(s);
    if work > MAX_SAMPLED_TERMS {
        return Err(ScenarioError {
            field: "model.mu_1".into(),
            reason: format!(
                "Remark 2 would evaluate {work:.3e} polynomial terms sampling Omega (weights: \
                 {weights} terms at {OMEGA_SAMPLES} points, constraints: {constraints} terms at \
                 up to {} points), above the limit {MAX_SAMPLED_TERMS:e}: set mu_1 and mu_2, or \
                 use fewer or lower-degree polynomials",
                MAX_TRIES_PER_SAMPLE * OMEGA_SAMPLES
            ),
        });
    }
    let mu_max = remark2_mu_max(s);
    if !(mu_max.is_finite() && mu_max > 0.0) {
        return Err(ScenarioError {
            field: "model.mu_1".into(),
            reason: format!("Remark 2 gives no usable mu_max ({mu_max}); set mu_1 and mu_2"),
        });
    }
    s.mu1 = MU_MARGIN * mu_max;
    s.mu2 = MU_MARGIN * mu_max;
    s.mu_source = MuSource::Remark2 { mu_max };
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(name: &str) -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(name);
        Scenario::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    /// The mu values the README quotes come from this reading of Remark 2.
    #[test]
    fn remark2_gives_the_quoted_mu_for_the_examples() {
        for (name, quoted, tolerance) in [
            ("example2.toml", 2725.0, 0.5),
            ("example3.toml", 9.2e6, 0.05e6),
        ] {
            let s = load(name);
            let mu_max = remark2_mu_max(&s);
            assert!(
                matches!(s.mu_source, MuSource::Remark2 { mu_max: m } if m == mu_max),
                "{name}: mu taken from Remark 2"
            );
            assert_eq!((s.mu1, s.mu2), (MU_MARGIN * mu_max, MU_MARGIN * mu_max));
            assert!(
                (s.mu1 - quoted).abs() <= tolerance,
                "{name}: mu = {} (README: {quoted})",
                s.mu1
            );
        }
    }

    #[test]
    fn omega_samples_are_deterministic_start_at_theta_and_lie_in_omega() {
        let s = load("example2.toml");
        let a = omega_samples(&s, 64, 7);
        assert_eq!(a, omega_samples(&s, 64, 7));
        assert_ne!(a, omega_samples(&s, 64, 8));
        assert_eq!(a[0], s.theta);
        for t in &a {
            assert!(s.constraints.iter().all(|c| c.eval(t) >= 0.0), "{t:?}");
        }
    }
}
