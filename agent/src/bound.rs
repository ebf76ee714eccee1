//! An envelope of |u_i| over every state the paper's guarantees allow: the default of
//! `model.u_max`, which the world uses to reject commands that cannot be right (a forged
//! `u = [1e300, 0]`, or a controller gone wrong) before they are applied.
//!
//! Each term of (16) is bounded on the set that Theorem 2 keeps the team in, pair by pair,
//! with t = |tau_ij| and r_hat = r_s - t:
//! - connectivity (formation pairs): Psi^e <= mu_1 keeps s = |y_ij| <= r_hat, and
//!   |grad Psi^e| = k_e(s) s grows with s, so it is at most k_e(r_hat) r_hat;
//! - collision: d = |x_ij| stays in [d_s, r_z) while the barrier is on; |grad Psi^c| is the
//!   largest of |k_c(d)| d over a fine grid of that interval and its ends;
//! - formation consensus: G_ij |y_ij| <= G_max (r_s + t), as |y_ij| <= |x_ij| + t < r_s + t;
//! - velocity consensus: G_ij |v_i - v_j| <= 2 G_max v_max, where the energy W of (17)
//!   holds 1/2 sum |v_i|^2 and never exceeds our Remark 2 bound mu_max, so v_max = sqrt(2 mu_max).
//!
//! G_max is the largest weight at the realised theta, and at least 1 (a new edge weighs 1).
//! The sum over all other agents, times [`INPUT_BOUND_MARGIN`] for the discrete-time steps,
//! bounds |u_i|. It is loose (it only has to hold), and finite because the barriers are
//! bounded: Psi^e(r_hat) = mu_1 and Psi^c(d_s) = mu_2 (errata notes in `barrier`).

use formation_core::scenario::design::remark2_mu_max;
use formation_core::vector::norm;
use formation_core::{MuSource, Scenario};

use crate::barrier::{psi_c_gradient_factor, psi_e_gradient_factor};

/// Safety factor of [`input_bound`] over the continuous-time envelope.
pub const INPUT_BOUND_MARGIN: f64 = 2.0;

/// Grid points of the collision interval [d_s, r_z] (plus its ends).
const COLLISION_GRID: usize = 256;

/// The default bound on |u_i| for `scenario` with link weights at `theta` (module docs).
pub fn input_bound(scenario: &Scenario, theta: &[f64]) -> f64 {
    let r = &scenario.radii;
    let g_max = scenario
        .weights_at(theta)
        .iter()
        .map(|&(_, _, w)| w.abs())
        .fold(1.0, f64::max);
    // Already computed when the scenario left mu to Remark 2.
    let mu_max = match scenario.mu_source {
        MuSource::Remark2 { mu_max } => mu_max,
        MuSource::Given => remark2_mu_max(scenario),
    };
    let v_max = (2.0 * mu_max.max(0.0)).sqrt();
    let n = scenario.n_agents();
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let mut total = 0.0;
        for j in (0..n).filter(|&j| j != i) {
            let t = norm(&scenario.tau_ij(i, j));
            if scenario.is_formation_edge(i, j) {
                let r_hat = r.r_s - t;
                total += psi_e_gradient_factor(r_hat, r_hat, scenario.mu1) * r_hat;
            }
            total += collision_gradient_bound(t, r.d_s, r.r_z, scenario.mu2);
            total += g_max * (r.r_s + t) + 2.0 * g_max * v_max;
        }
        worst = worst.max(total);
    }
    INPUT_BOUND_MARGIN * worst
}

/// max |k_c(d)| d over d in [d_s, r_z] (sampled finely, ends included).
fn collision_gradient_bound(t: f64, d_s: f64, r_z: f64, mu2: f64) -> f64 {
    if r_z <= d_s {
        return 0.0;
    }
    (0..=COLLISION_GRID)
        .map(|k| d_s + (r_z - d_s) * k as f64 / COLLISION_GRID as f64)
        .map(|d| (psi_c_gradient_factor(d, t, d_s, mu2) * d).abs())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(name: &str) -> Scenario {
        let path = format!("{}/../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
        Scenario::load(std::path::Path::new(&path)).unwrap()
    }

    #[test]
    fn bounds_are_finite_and_grow_with_the_weights() {
        let s = example("example2.toml");
        let bound = input_bound(&s, &s.theta);
        assert!(bound.is_finite() && bound > 0.0, "{bound}");
        // A larger theta in Omega gives heavier links here (G35 = 3 + 2 t1 + t2).
        assert!(input_bound(&s, &[0.9, 0.3]) >= input_bound(&s, &[-0.9, 0.3]));
        assert!(1e300 > bound);
    }

    #[test]
    fn example3_has_a_finite_bound() {
        let s = example("example3.toml");
        let bound = input_bound(&s, &s.theta);
        assert!(bound.is_finite() && bound > 0.0, "{bound}");
    }
}
