//! The outside tester's cases (`tests/cases/`): no claim of the certifier may contradict the
//! exact truth. Each case runs with the option sets the tester used (default; `--margin
//! lambda2`; `--formulation structured --margin lambda2`) through the library API. The truth
//! is computed here where it is cheap, from the weights' texts evaluated in exact rational
//! arithmetic (the decimals as written) and a dense f64 eigenvalue, independently of the
//! certifier's code; the tester's exact figures are checked against it.

use formation_certifier::{
    certify, CertificateReport, CertifyError, CertifyOptions, Formulation, StructuredMargin,
    Verdict,
};
use formation_core::exact::decimal;
use formation_core::{ExactPoly, Scenario};
use nalgebra::DMatrix;
use num_rational::BigRational;
use num_traits::ToPrimitive;

fn case(name: &str) -> Scenario {
    let path = format!("{}/tests/cases/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(std::path::Path::new(&path)).unwrap()
}

/// The option sets of the tester's runs.
fn option_sets() -> Vec<(&'static str, CertifyOptions)> {
    let lambda2 = CertifyOptions {
        structured_margin: StructuredMargin::Lambda2,
        ..CertifyOptions::default()
    };
    vec![
        ("default", CertifyOptions::default()),
        ("--margin lambda2", lambda2.clone()),
        (
            "--formulation structured --margin lambda2",
            CertifyOptions {
                formulation: Formulation::Structured,
                ..lambda2
            },
        ),
    ]
}

fn run_all(s: &Scenario) -> Vec<(&'static str, CertificateReport)> {
    option_sets()
        .into_iter()
        .map(|(name, o)| {
            let r = certify(s, &o).unwrap();
            eprintln!("[{name}] {}", r.summary());
            (name, r)
        })
        .collect()
}

/// Every lower bound the report certifies (on lambda_2, or on the margin when that is
/// lambda_2 itself), when the verdict is certified.
fn certified_lambda2_bounds(r: &CertificateReport) -> Vec<f64> {
    if r.verdict != Verdict::Certified {
        return Vec::new();
    }
    r.lambda2_lower_bound.into_iter().collect()
}

/// lambda_min of L on the complement of 1, dense: L + c 1 1^T / N moves the eigenvalue of 1
/// above every other one.
fn lambda_perp(n: usize, weights: &[(usize, usize, f64)]) -> f64 {
    let mut l = DMatrix::<f64>::zeros(n, n);
    let mut size = 0.0;
    for &(i, j, w) in weights {
        l[(i, i)] += w;
        l[(j, j)] += w;
        l[(i, j)] -= w;
        l[(j, i)] -= w;
        size += 4.0 * w.abs();
    }
    let lifted = l.add_scalar(size.max(1.0) / n as f64 * 10.0);
    lifted.symmetric_eigenvalues().min()
}

/// The weights at a rational theta, each text evaluated exactly, then rounded.
fn weights_at(s: &Scenario, theta: &[BigRational]) -> Vec<(usize, usize, f64)> {
    s.edges
        .iter()
        .map(|e| {
            let w = ExactPoly::value_of_text(&e.weight_text, &s.parameters, theta);
            (e.i, e.j, w.unwrap().to_f64().unwrap())
        })
        .collect()
}

/// min of lambda_perp over `k + 1` evenly spaced rational points of [lo, hi] (its ends
/// included: with affine weights lambda_perp is concave, so its minimum is at an end).
fn interval_minimum(s: &Scenario, lo: &str, hi: &str, k: i64) -> f64 {
    let (lo, hi) = (decimal(lo).unwrap(), decimal(hi).unwrap());
    (0..=k)
        .map(|i| {
            let t = &lo + (&hi - &lo) * BigRational::new(i.into(), k.into());
            lambda_perp(s.n_agents(), &weights_at(s, &[t]))
        })
        .fold(f64::INFINITY, f64::min)
}

/// 30-cycle on the box [47.98, 47.9800016099]: at t1 = 47.98 edge 1-2 weighs -3 and
/// lambda_perp = -5.14, so no option may certify; the answer is a proven refutation.
#[test]
fn box_collapse_is_never_certified() {
    let s = case("box_collapse_cycle30");
    let at_lo = lambda_perp(30, &weights_at(&s, &[decimal("47.98").unwrap()]));
    assert!((at_lo + 5.142857).abs() < 1e-5, "{at_lo}");
    for (name, r) in run_all(&s) {
        assert_ne!(r.verdict, Verdict::Certified, "{name}");
        assert_eq!(r.verdict, Verdict::Refuted, "{name}");
        let bound = r.witness_lambda_bound.unwrap();
        assert!(bound < 0.0 && bound <= at_lo + 1e-3, "{name}: {bound}");
        let theta = r.witness_theta.unwrap();
        let inside = theta[0] >= 47.98 && theta[0] <= 47.9800016099;
        assert!(inside, "{name}: {theta:?}");
    }
}

/// The same box with edge 1-2 = 0.05 at 47.98 and larger above: connected on all of
/// Omega, exact minimum 0.02135. Never refuted; any certified bound at most that.
#[test]
fn box_falsewit_is_never_refuted_and_its_bounds_hold() {
    let s = case("box_falsewit_cycle30");
    let truth = interval_minimum(&s, "47.98", "47.9800016099", 400);
    assert!((truth - 0.02135).abs() < 1e-5, "{truth}");
    for (name, r) in run_all(&s) {
        assert_ne!(r.verdict, Verdict::Refuted, "{name}");
        for lb in certified_lambda2_bounds(&r) {
            assert!(lb <= truth, "{name}: {lb} > {truth}");
        }
    }
    // The cells certify it (lambda_2 >= 0.02132 against the true 0.02135).
    let r = certify(&s, &option_sets()[2].1).unwrap();
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(r.lambda2_lower_bound.unwrap() > 0.0213);
}

/// The thin rotated ellipse (axes 1 and 1e7): exact minimum 1.6156328 (the tester's,
/// exact arithmetic); the cells used to claim 1.6159781.
#[test]
fn ell_thin_bounds_stay_below_the_exact_minimum() {
    let s = case("ell_thin_exact_a0.3_e1e-14");
    for (name, r) in run_all(&s) {
        assert_ne!(r.verdict, Verdict::Refuted, "{name}");
        for lb in certified_lambda2_bounds(&r) {
            assert!(lb <= 1.6156328, "{name}: {lb}");
        }
        // The sampled value is attained somewhere in Omega: at least the minimum.
        if r.margin_quantity.contains("lambda_2") {
            assert!(r.lambda_upper_bound >= 1.6156328 - 1e-6, "{name}");
        }
    }
    let r = certify(&s, &option_sets()[2].1).unwrap();
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(r.lambda2_lower_bound.unwrap() > 1.6155, "{r:?}");
}

/// The path 1-2-3 with weights a = 1e8 + 1e7 t1 and b = 1e-4 - 1e-5 t2 on the unit disc:
/// lambda_2 lambda_3 = 3 a b and lambda_3 = a + b + sqrt(a^2 - a b + b^2) (no cancellation,
/// where a dense eigenvalue solver loses 1e-8 to the weights of 1e8), minimum 1.35e-4
/// (less 6e-17) at t2 = 1.
fn mixed_scale_truth(s: &Scenario) -> f64 {
    let k = 4000;
    (0..k)
        .map(|i| {
            let angle = 2.0 * std::f64::consts::PI * i as f64 / k as f64;
            // Points just inside the circle, read exactly.
            let theta: Vec<BigRational> = [angle.cos(), angle.sin()]
                .iter()
                .map(|x| BigRational::from_float(x * (1.0 - 1e-12)).unwrap())
                .collect();
            let w = weights_at(s, &theta);
            let (a, b) = (w[0].2, w[1].2);
            3.0 * a * b / (a + b + (a * a - a * b + b * b).sqrt())
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn num_mixed_scale_cells_bound_holds() {
    let s = case("num_mixed_scale");
    let truth = mixed_scale_truth(&s);
    assert!((truth - 1.35e-4).abs() < 1e-9, "{truth}");
    let (name, options) = &option_sets()[2];
    let r = certify(&s, options).unwrap();
    assert_eq!(r.verdict, Verdict::Certified, "{name}");
    for lb in certified_lambda2_bounds(&r) {
        assert!(lb <= 1.35e-4 && lb <= truth, "{name}: {lb}");
    }
}

/// Every option set's SDP bounds pay for the rounding of L_hat's entries (weights near
/// 1e8: about 1e-8 absolute, more through the orthonormal basis's square roots) and of the
/// SMR identity: the default margin bound used to be 1.35001254e-4, 9.3e-6 relative above
/// the exact minimum 1.35e-4.
#[test]
fn num_mixed_scale_sdp_bounds_hold() {
    let s = case("num_mixed_scale");
    for (name, r) in run_all(&s) {
        for lb in certified_lambda2_bounds(&r) {
            assert!(lb <= 1.35e-4, "{name}: {lb}");
        }
        // Theorem 1's c* (trace(P_bar) = 1, N = 3) is not above lambda_min either.
        if let Some(c) = r
            .c_star_verified
            .filter(|_| r.verdict == Verdict::Certified)
        {
            assert!(c <= 1.35e-4, "{name}: c* = {c}");
        }
    }
    // The defaults still certify, by a margin the rounding leaves positive.
    let r = certify(&s, &CertifyOptions::default()).unwrap();
    assert_eq!(r.verdict, Verdict::Certified);
    let margin = r.margin_verification.as_ref().unwrap();
    assert!(margin.rounding_cost > 1e-9, "{margin:?}");
    assert!(
        margin.verified <= margin.raw - margin.rounding_cost,
        "{margin:?}"
    );
}

/// Every weight about 1e-300 and positive on the disc: connected everywhere. The -7.4e-17
/// the eigenvalue solver returned is rounding; no option may refute.
#[test]
fn num_tiny_ball_is_never_refuted() {
    let s = case("num_tiny_ball");
    let half = BigRational::new(1.into(), 2.into());
    let w = weights_at(&s, &[half.clone(), half]);
    assert!(w.iter().all(|e| e.2 > 0.0), "{w:?}");
    for (name, r) in run_all(&s) {
        assert_ne!(r.verdict, Verdict::Refuted, "{name}");
        assert!(r.witness_theta.is_none(), "{name}");
    }
}

/// t1^2 - 0.25 >= 0 is two half-lines; Omega leaves bounds = [-1, 1]. The certifier refuses
/// the scenario, naming the constraint, instead of answering about a box Omega is not in.
#[test]
fn fb_halflines_is_refused_naming_the_constraint() {
    let s = case("fb_halflines_1d");
    // Independently: 1.5 lies in Omega (1.5^2 >= 0.25) and outside the box.
    let v = ExactPoly::value_of_text(
        &s.constraint_texts[0],
        &s.parameters,
        &[decimal("1.5").unwrap()],
    );
    assert!(v.unwrap() > BigRational::from_integer(0.into()));
    for (name, o) in option_sets() {
        match certify(&s, &o) {
            Err(CertifyError::BadInput { field, reason }) => {
                assert_eq!(field, "uncertainty.constraints", "{name}");
                assert!(reason.contains("'t1^2 - 0.25'"), "{name}: {reason}");
                assert!(reason.contains("outside bounds[0]"), "{name}: {reason}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
}
