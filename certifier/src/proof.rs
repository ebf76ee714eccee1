//! A refutation is a proof: the witness theta lies in Omega and L(theta) has a non-positive
//! eigenvalue on the complement of 1, both checked in exact rational arithmetic on the
//! scenario's decimal texts (module `formation_core::exact`).
//!
//! - **Membership.** Every constraint text s_i, evaluated exactly at the witness (an `f64`
//!   vector, read as the binary fractions it is), is >= 0, and the witness lies in
//!   `uncertainty.bounds` as written. Floating point cannot decide this near the boundary:
//!   the box [47.98, 47.9800016099] written as (hi - t)(t - lo) >= 0 evaluates to 0 in `f64`
//!   at a point where it is exactly -1.7e-13.
//! - **The eigenvalue.** For any x, x^T L x = sum_e w_e (x_i - x_j)^2 (eq. 4's Laplacian) does
//!   not change when a multiple of 1 is added to x, so x^T L x < 0 for one x proves that the
//!   smallest eigenvalue on the complement of 1 is < 0, and bounds it above by
//!   x^T L x / |P x|^2 (P the projection onto 1-perp, |P x|^2 = |x|^2 - (sum x)^2 / N). The
//!   weights w_e are the exact values of their texts; x is the computed eigenvector. With
//!   every weight exactly >= 0 and the edges of positive weight not connecting all agents,
//!   the eigenvalue is exactly 0 (a kernel of dimension >= 2): also a refutation.
//!
//! A value like -7.4e-17 at weights of 1e-300 is rounding, not a witness: there x^T L x > 0
//! for every x, and the proof fails.

use formation_core::exact::{self, rational, show};
use formation_core::graph::laplacian;
use formation_core::Scenario;
use num_rational::BigRational;
use num_traits::{Signed, Zero};

/// Most agents for the dense eigenvector of the proof (N^3 flops).
pub const MAX_PROOF_AGENTS: usize = 3_000;

/// How many eigenvectors (most negative first) are tried as x.
const EIGENVECTORS_TRIED: usize = 3;

/// A proven witness: lambda on 1-perp <= `lambda_bound` (0 exactly when `disconnected`).
#[derive(Clone, Debug, PartialEq)]
pub struct Proof {
    pub lambda_bound: f64,
    pub disconnected: bool,
}

/// Proves that `theta` refutes connectivity, or says why it does not.
pub fn prove_witness(s: &Scenario, theta: &[f64]) -> Result<Proof, String> {
    check_membership(s, theta)?;
    let weights = exact_weights_at(s, theta)?;
    if exactly_disconnected(s, &weights) {
        return Ok(Proof {
            lambda_bound: 0.0,
            disconnected: true,
        });
    }
    negative_quadratic_form(s, &weights).map(|lambda_bound| Proof {
        lambda_bound,
        disconnected: false,
    })
}

/// `theta` is in `uncertainty.bounds` as written and satisfies every constraint exactly.
pub fn check_membership(s: &Scenario, theta: &[f64]) -> Result<(), String> {
    let point: Vec<BigRational> = theta
        .iter()
        .map(|&t| rational(t).ok_or_else(|| format!("theta {theta:?} is not finite")))
        .collect::<Result<_, _>>()?;
    for (k, ((lo, hi), t)) in s.exact_bounds().iter().zip(&point).enumerate() {
        if t < lo || t > hi {
            return Err(format!(
                "theta {theta:?} lies outside uncertainty.bounds[{k}] = [{}, {}]",
                s.bounds[k].0, s.bounds[k].1
            ));
        }
    }
    for text in &s.constraint_texts {
        let v = exact::value_at(text, &s.parameters, theta)?;
        if v.is_negative() {
            return Err(format!(
                "theta {theta:?} is outside Omega: constraint '{text}' is {} there in exact arithmetic",
                show(&v)
            ));
        }
    }
    Ok(())
}

fn exact_weights_at(s: &Scenario, theta: &[f64]) -> Result<Vec<BigRational>, String> {
    s.edges
        .iter()
        .map(|e| exact::value_at(&e.weight_text, &s.parameters, theta))
        .collect()
}

/// Every weight >= 0 and the positive ones leave the graph disconnected.
fn exactly_disconnected(s: &Scenario, weights: &[BigRational]) -> bool {
    if weights.iter().any(Signed::is_negative) {
        return false;
    }
    let positive = s
        .edges
        .iter()
        .zip(weights)
        .filter(|(_, w)| w.is_positive())
        .map(|(e, _)| (e.i, e.j));
    !formation_core::graph::is_connected(s.n_agents(), positive, &mut Vec::new())
}

/// An x with x^T L x < 0 among the computed eigenvectors, and the bound it gives (rounded
/// up to an `f64`).
fn negative_quadratic_form(s: &Scenario, weights: &[BigRational]) -> Result<f64, String> {
    let n = s.n_agents();
    if n > MAX_PROOF_AGENTS {
        return Err(format!(
            "{n} agents: above {MAX_PROOF_AGENTS}, the exact check of the witness's eigenvalue is not run"
        ));
    }
    // The eigenvectors do not change when every weight is divided by the same power of two:
    // weights of 1e300 (or 1e-300) are brought near 1 first, so that the Laplacian's sums
    // neither overflow nor lose digits to subnormal numbers.
    let top = weights
        .iter()
        .filter_map(exact::log2_magnitude)
        .max()
        .unwrap_or(0);
    let unit = exact::power_of_two(-top);
    let rounded: Vec<(usize, usize, f64)> = s
        .edges
        .iter()
        .zip(weights)
        .map(|(e, w)| (e.i, e.j, exact::down(&(w * &unit))))
        .collect();
    let eig = nalgebra::SymmetricEigen::new(laplacian(n, rounded));
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut best = None;
    for &k in order.iter().take(EIGENVECTORS_TRIED) {
        let x: Vec<f64> = eig.eigenvectors.column(k).iter().copied().collect();
        let (form, norm2) = quadratic_form(s, weights, &x);
        if form.is_negative() {
            return Ok(exact::up(&(form / norm2)));
        }
        best.get_or_insert(form);
    }
    Err(format!(
        "x^T L x is not negative in exact arithmetic for the computed eigenvectors (the most negative gives {}): the computed eigenvalue is rounding",
        best.as_ref().map_or("nothing".to_string(), show)
    ))
}

/// x^T L x = sum_e w_e (x_i - x_j)^2 and |P x|^2 = |x|^2 - (sum x)^2 / N, exactly.
fn quadratic_form(s: &Scenario, weights: &[BigRational], x: &[f64]) -> (BigRational, BigRational) {
    let q: Vec<BigRational> = x
        .iter()
        .map(|&v| rational(v).unwrap_or_else(Zero::zero))
        .collect();
    let mut form = BigRational::zero();
    for (e, w) in s.edges.iter().zip(weights) {
        let d = &q[e.i] - &q[e.j];
        form += w * &d * &d;
    }
    let sum: BigRational = q.iter().sum();
    let squares: BigRational = q.iter().map(|v| v * v).sum();
    let n = BigRational::from_integer(s.n_agents().into());
    (form, squares - &sum * &sum / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(name: &str) -> Scenario {
        let path = format!("{}/tests/cases/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        Scenario::load(std::path::Path::new(&path)).unwrap()
    }

    /// The tester's false witness: f64 says the constraint is 0 there, exact arithmetic -1.7e-13.
    #[test]
    fn a_witness_outside_omega_in_exact_arithmetic_is_no_proof() {
        let s = case("box_falsewit_cycle30");
        let theta = [47.97999990099922];
        assert!(s.in_omega(&theta), "f64 membership, as the tester found");
        let why = prove_witness(&s, &theta).unwrap_err();
        assert!(why.contains("outside"), "{why}");
    }

    /// Weights of 1e-300: the computed -7.4e-17 is rounding; no x makes x^T L x negative.
    #[test]
    fn rounding_at_tiny_weights_is_no_proof() {
        let s = case("num_tiny_ball");
        let why = prove_witness(&s, &[0.0, 0.0]).unwrap_err();
        assert!(why.contains("not negative in exact arithmetic"), "{why}");
    }

    /// Inside the collapsed box, just above 47.98, edge 1-2 weighs about -3: proven, and the
    /// bound is the computed eigenvalue up to the rounding of the f64 weights.
    #[test]
    fn a_negative_weight_inside_omega_is_proven() {
        let s = case("box_collapse_cycle30");
        let theta = [47.98 + 1e-12];
        let p = prove_witness(&s, &theta).unwrap();
        let computed = crate::report::restricted_lambda(&s, &theta);
        assert!(!p.disconnected && p.lambda_bound < 0.0, "{p:?}");
        // The f64 weight 1 + 4969252.7 (t1 - 47.98...) cancels to about 3e-8; exactly it does not.
        let close = (p.lambda_bound - computed).abs() <= 1e-6 * computed.abs();
        assert!(close, "{} vs {computed}", p.lambda_bound);
        // The double nearest 47.98 lies below 47.98: outside Omega.
        assert!(prove_witness(&s, &[47.98]).is_err());
    }

    /// Outside `bounds` (where Omega = {t1^2 >= 0.25} goes on) is no proof either.
    #[test]
    fn a_witness_outside_the_bounds_is_no_proof() {
        let s = case("fb_halflines_1d");
        let why = prove_witness(&s, &[-308.7990726632985]).unwrap_err();
        assert!(why.contains("uncertainty.bounds[0]"), "{why}");
    }
}
