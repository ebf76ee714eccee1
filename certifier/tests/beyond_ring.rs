//! Issue #13, "correctness and strength beyond the ring": each case a tiny scenario with its
//! true value from dense sampling computed here (`common::dense_min`), not from the certifier.

use formation_certifier::{certify, CertificateReport, CertifyOptions, Formulation, Verdict};
use formation_core::Scenario;

mod common;
use common::{custom_in, cycle, dense_min, grounded_lambda, lambda_on_ones_perp, pair, path3};

fn default_certify(s: &Scenario) -> CertificateReport {
    let r = certify(s, &CertifyOptions::default()).unwrap();
    eprintln!("{}", r.summary());
    r
}

/// An n-cycle on the unit disc whose node-1 edges weigh 1 + t1 and 1 - t1 and whose other
/// edges alternate 1 + 0.5 t2 / 1 - 0.5 t2.
fn node1_cycle(n: usize) -> Scenario {
    let mut w: Vec<String> = (0..n)
        .map(|k| {
            if k % 2 == 0 {
                "1 + 0.5*t2"
            } else {
                "1 - 0.5*t2"
            }
            .to_string()
        })
        .collect();
    w[0] = "1 + t1".to_string();
    w[n - 1] = "1 - t1".to_string();
    cycle(&w, &["t1", "t2"], &["1 - t1^2 - t2^2"])
}

/// The lower bound is below the sampled truth and within `close` of it.
fn assert_bound_meets(r: &CertificateReport, truth: f64, close: f64) {
    let lb = r.lambda_lower_bound.expect("a certified lower bound");
    assert!(
        lb <= truth + 1e-7,
        "lower bound {lb} above the sampled minimum {truth}"
    );
    assert!(
        truth - lb < close,
        "lower bound {lb}, sampled minimum {truth}"
    );
    let gap = r.gap.expect("a gap");
    assert!((gap - (r.lambda_upper_bound - lb)).abs() < 1e-12);
}

/// The path of 3 with weights 2 + t1 and 2 + t2 on [-1, 1]^2 written as four affine
/// constraints.
fn box_path3() -> Scenario {
    path3(
        "2 + t1",
        "2 + t2",
        &["t1", "t2"],
        &["1 - t1", "1 + t1", "1 - t2", "1 + t2"],
    )
}

/// Omega = [-1, 1]^2 as four affine constraints: the Gram-space c I of eq. (12) makes
/// Theorem 1's c* <= 0 for affine weights (the top-degree Gram diagonal has nothing to pay for
/// c |theta|^2), but the margin program certifies lambda_2 >= 1 (path with weights a, b:
/// lambda_2 = a + b - sqrt(a^2 - a b + b^2), 1 at a = b = 1). That margin is the certificate.
#[test]
fn verified_margin_certifies_when_theorem1_cannot() {
    let s = box_path3();
    let (truth, _) = dense_min(&s, 101, &|t| lambda_on_ones_perp(&s, t));
    assert!((truth - 1.0).abs() < 1e-9, "{truth}");
    let r = default_certify(&s);
    assert_eq!(r.formulation, "paper");
    assert!(r.c_star.unwrap() <= 1e-6, "c* = {:?}", r.c_star);
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(r.certified_by.contains("margin"), "{}", r.certified_by);
    assert_bound_meets(&r, truth, 1e-5);
}

/// A 16-cycle whose node-1 edges weigh 1 + t1 and 1 - t1 and whose other edges alternate
/// 1 + 0.5 t2 / 1 - 0.5 t2 on the unit disc: term sparsity (the structured default) loses the
/// certificate (lower bound -0.94); the exact program finds the grounded minimum 0.011.
#[test]
fn term_sparsity_loss_is_detected_and_the_exact_program_certifies() {
    let s = node1_cycle(16);
    let r = default_certify(&s);
    assert_eq!(r.formulation, "structured");
    let g = r.ground_node.expect("grounded") - 1;
    let (truth, _) = dense_min(&s, 301, &|t| grounded_lambda(&s, g, t));
    assert!(truth > 0.005 && truth < 0.02, "{truth}");
    assert_eq!(r.verdict, Verdict::Certified);
    assert_bound_meets(&r, truth, 1e-4);
    assert!(
        r.notes.iter().any(|n| n.contains("term sparsity")),
        "{:?}",
        r.notes
    );
}

/// w = 1.1 + t^3 on [-1, 1]: lambda_2 = 2 w >= 0.2. H has odd degree 3, so no constant
/// multiplier can make it SOS; the hierarchy raises r_degree to 2 and certifies.
#[test]
fn cubic_weight_is_certified_by_raising_the_multiplier_degree() {
    let s = pair("1.1 + t^3");
    let (truth, _) = dense_min(&s, 2001, &|t| lambda_on_ones_perp(&s, t));
    assert!((truth - 0.2).abs() < 1e-9, "{truth}");
    let r = default_certify(&s);
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(r.certified_by.contains("r_degree 2"), "{}", r.certified_by);
    assert!(
        r.notes.iter().any(|n| n.contains("r_degree 2")),
        "{:?}",
        r.notes
    );
    assert_bound_meets(&r, truth, 1e-5);
}

/// Weights of degree 2 and 4 on the box [-1, 1]^2 (3 agents, w23 = 1): constant multipliers
/// (level 0, the paper's choice) leave both open; the hierarchy certifies with r_degree 2.
/// - w12 = 1.05 + t1 t2 - 0.4 (t1 + t2), an indefinite quadratic with minimum 0.05 at the
///   corners (1, -1) and (-1, 1): the Shor bound of constant multipliers is about -0.03;
/// - w12 = 1 + t1^2 t2^2 - 0.9 t1 t2 - 0.3 t1^3, a quartic.
#[test]
fn degree_two_and_four_weights_are_certified_by_the_hierarchy() {
    for w12 in [
        "1.05 + t1*t2 - 0.4*t1 - 0.4*t2",
        "1 + t1^2*t2^2 - 0.9*t1*t2 - 0.3*t1^3",
    ] {
        let s = path3(w12, "1", &["t1", "t2"], &["1 - t1^2", "1 - t2^2"]);
        let (truth, _) = dense_min(&s, 201, &|t| lambda_on_ones_perp(&s, t));
        assert!(truth > 0.05, "{w12}: {truth}");
        let level0 = CertifyOptions {
            escalation_seconds: 0.0,
            ..CertifyOptions::default()
        };
        let r0 = certify(&s, &level0).unwrap();
        assert_eq!(r0.verdict, Verdict::Inconclusive, "{w12}");
        assert!(r0.hierarchy.is_empty());
        let r = default_certify(&s);
        assert_eq!(r.verdict, Verdict::Certified, "{w12}");
        assert!(r.certified_by.contains("r_degree 2"), "{}", r.certified_by);
        assert_eq!(r.margin_r_degree, 2);
        assert_bound_meets(&r, truth, 1e-5);
        // Level 0's bound, if any (the quartic has none: no constant multiplier makes it SOS).
        let lb = r.lambda_lower_bound.unwrap();
        assert!(
            r0.lambda_lower_bound.is_none_or(|lb0| lb0 < lb),
            "{:?}",
            r0.lambda_lower_bound
        );
    }
}

/// w = 2e-10 + t^2: the true minimum of lambda_2 = 2 w is +4e-10 at t = 0, below the 1e-9
/// witness tolerance but positive: that is numerically singular (inconclusive), not a
/// refutation, and the note gives the number.
#[test]
fn positive_minimum_below_tolerance_is_not_a_refutation() {
    let s = pair("2e-10 + t^2");
    let (truth, _) = dense_min(&s, 2001, &|t| lambda_on_ones_perp(&s, t));
    assert!(truth > 0.0 && truth < 1e-9, "{truth}");
    let r = default_certify(&s);
    assert_eq!(r.verdict, Verdict::Inconclusive);
    assert_eq!(r.exit(), formation_core::Exit::Inconclusive);
    assert!(r.witness_theta.is_none() && r.witness_lambda.is_none());
    assert!(
        r.notes.iter().any(|n| n.contains("numerically singular")),
        "{:?}",
        r.notes
    );
    // Below zero is still refuted.
    let r = default_certify(&pair("t^2 - 1e-6"));
    assert_eq!(r.verdict, Verdict::Refuted);
    assert!(r.witness_lambda.unwrap() <= 0.0);
}

/// w12 = 1 + t1 t2, w23 = 1 - t1 t2 on [-1, 1]^2: at the corners (1, 1) and (-1, 1) one
/// weight is exactly 0 and the path falls apart (lambda_2 = 0). The search reaches a corner
/// only up to bisection rounding (lambda ~ 1e-16 > 0); the round corner next to it is an
/// exact witness, so this is refuted with lambda = 0, not "numerically singular".
#[test]
fn an_exact_zero_at_a_corner_is_refuted() {
    let s = path3(
        "1 + t1*t2",
        "1 - t1*t2",
        &["t1", "t2"],
        &["1 - t1^2", "1 - t2^2"],
    );
    let (truth, _) = dense_min(&s, 101, &|t| lambda_on_ones_perp(&s, t));
    assert!(truth.abs() < 1e-12, "{truth}");
    let r = default_certify(&s);
    assert_eq!(r.verdict, Verdict::Refuted);
    assert_eq!(r.witness_lambda, Some(0.0));
    let w = r.witness_theta.unwrap();
    assert!(s.in_omega(&w));
    assert_eq!((w[0] * w[1]).abs(), 1.0, "{w:?}");
}

/// `constraints = []`: Omega is the bounds box, w = 1 + 0.5 t1 + 0.3 t2 on [-1, 1]^2 gives
/// lambda_2 = 2 w >= 0.4 (it used to "refute" at theta = (-254, -153)).
#[test]
fn no_constraints_means_the_bounds_box() {
    let s = custom_in(
        &[[0.0, 0.0], [3.0, 0.0]],
        &[(1, 2, "1 + 0.5*t1 + 0.3*t2")],
        &[(1, 2)],
        &["t1", "t2"],
        &[],
        Some(&[(-1.0, 1.0), (-1.0, 1.0)]),
    );
    assert!(!s.in_omega(&[-254.0, -153.0]));
    let (truth, _) = dense_min(&s, 101, &|t| lambda_on_ones_perp(&s, t));
    assert!((truth - 0.4).abs() < 1e-9);
    for formulation in [Formulation::Paper, Formulation::Structured] {
        let options = CertifyOptions {
            formulation,
            ..CertifyOptions::default()
        };
        let r = certify(&s, &options).unwrap();
        assert_eq!(r.verdict, Verdict::Certified, "{formulation:?}");
        assert!(s.in_omega(&r.lambda_upper_theta));
    }
}

/// An 8-cycle (weights as in the 16-cycle) grounded at node 5: restricting R_i and S to L_g's
/// pattern (every structured layout) gives 0.11077, below the sampled 0.11489; the bound is
/// certified but loose, so the hierarchy solves once more with dense R_i and S, which meets.
#[test]
fn a_loose_bound_from_the_sparsity_pattern_is_tightened() {
    let s = node1_cycle(8);
    let (truth, _) = dense_min(&s, 301, &|t| grounded_lambda(&s, 4, t));
    let options = CertifyOptions {
        formulation: Formulation::Structured,
        ground_node: Some(4),
        ..CertifyOptions::default()
    };
    let r = certify(&s, &options).unwrap();
    eprintln!("{}", r.summary());
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(r.certified_by.contains("r_degree 0"), "{}", r.certified_by);
    assert_bound_meets(&r, truth, 1e-5);
    assert!(r.hierarchy.iter().any(|h| h.outcome == "Solved"));
}

fn lambda2_options(cells: bool) -> CertifyOptions {
    CertifyOptions {
        formulation: Formulation::Structured,
        structured_margin: formation_certifier::StructuredMargin::Lambda2,
        lambda2_cells: cells,
        ..CertifyOptions::default()
    }
}

/// `--margin lambda2` on a box (module `cells`): lambda_2 of an affine L is concave, so its
/// minimum over the box is at a corner and the bound is the truth up to the level the corners
/// are checked at (1e-9 below their values) and the checks' rounding (path of 3, weights 2 + t1 and 2 + t2 on [-1, 1]^2 as four affine constraints:
/// 1.0 at (-1, -1)), with no SDP.
#[test]
fn cells_on_a_box_give_the_corner_minimum() {
    let s = box_path3();
    let (truth, _) = dense_min(&s, 101, &|t| lambda_on_ones_perp(&s, t));
    let r = certify(&s, &lambda2_options(true)).unwrap();
    assert_eq!(r.formulation, "cells", "{:?}", r.notes);
    assert_eq!(r.verdict, Verdict::Certified);
    assert_eq!(r.lambda2_lower_bound, r.lambda_lower_bound);
    assert_bound_meets(&r, truth, 2e-9);
}

/// `--margin lambda2` on a disc off the origin (centre (0.3, -0.2), radius 0.7; the cells
/// are arcs of its circle): the bound is below the densely sampled minimum and within 1e-4
/// of it, and agrees with the lifted SOS program (`--no-cells`) to 1e-4.
#[test]
fn cells_on_an_offset_disc_meet_the_sampled_minimum_and_the_lifted_program() {
    let w: Vec<String> = (0..10)
        .map(|k| match k % 3 {
            0 => "2 + t1".to_string(),
            1 => "1.5 - 0.5*t2".to_string(),
            _ => "1 + 0.3*t1 + 0.4*t2".to_string(),
        })
        .collect();
    let s = cycle(&w, &["t1", "t2"], &["0.49 - (t1 - 0.3)^2 - (t2 + 0.2)^2"]);
    let (truth, _) = dense_min(&s, 401, &|t| lambda_on_ones_perp(&s, t));
    let cells = certify(&s, &lambda2_options(true)).unwrap();
    assert_eq!(cells.formulation, "cells", "{:?}", cells.notes);
    assert_eq!(cells.verdict, Verdict::Certified);
    assert_bound_meets(&cells, truth, 1e-4 * truth);
    let lifted = certify(&s, &lambda2_options(false)).unwrap();
    assert_eq!(lifted.formulation, "structured");
    assert_bound_meets(&lifted, truth, 1e-4 * truth);
    let (a, b) = (
        cells.lambda_lower_bound.unwrap(),
        lifted.lambda_lower_bound.unwrap(),
    );
    assert!((a - b).abs() <= 1e-4 * truth, "cells {a}, lifted {b}");
}

/// Where the cells do not apply (a weight of degree 2), `--margin lambda2` is the lifted
/// program and says why.
#[test]
fn cells_fall_back_to_the_lifted_program_for_non_affine_weights() {
    let s = path3(
        "1.05 + t1*t2 - 0.4*t1 - 0.4*t2",
        "1",
        &["t1", "t2"],
        &["1 - t1^2", "1 - t2^2"],
    );
    let r = certify(&s, &lambda2_options(true)).unwrap();
    assert_eq!(r.formulation, "structured");
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("does not apply (weight of edge (1, 2) is not affine)")),
        "{:?}",
        r.notes
    );
}
