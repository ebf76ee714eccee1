//! Known answers for the certifier (issue #3, "Correctness checks"). No test is timing-based.

use std::path::PathBuf;

use formation_certifier::basis::BasisKind;
use formation_certifier::ring::ring_scenario_toml;
use formation_certifier::{certify, CertificateReport, CertifyOptions, Formulation, Verdict};
use formation_core::Scenario;

mod common;
use common::{custom, pair, path3};

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

fn load(name: &str) -> Scenario {
    Scenario::load(&scenario_path(name)).unwrap()
}

fn run(s: &Scenario, formulation: Formulation, basis: BasisKind) -> CertificateReport {
    let options = CertifyOptions {
        formulation,
        basis,
        ..CertifyOptions::default()
    };
    certify(s, &options).unwrap()
}

fn paper(s: &Scenario) -> CertificateReport {
    run(s, Formulation::Paper, BasisKind::Orthonormal)
}

fn structured(s: &Scenario) -> CertificateReport {
    run(s, Formulation::Structured, BasisKind::Orthonormal)
}

/// K4 with constant weight 2 (square of side 3): L = 2 (4 I - J), lambda_2 = 8; no
/// uncertain parameter. Theorem 1 with orthonormal M: L_hat = 8 I, so P L_hat + L_hat P =
/// 16 P with trace P = 1 gives c* = 16 / 3. Grounded: L_g = 2 (4 I_3 - J_3), lambda_min = 2.
fn complete4() -> Scenario {
    let sq = [[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0]];
    let edges: Vec<(usize, usize, &str)> = vec![
        (1, 2, "2"),
        (1, 3, "2"),
        (1, 4, "2"),
        (2, 3, "2"),
        (2, 4, "2"),
        (3, 4, "2"),
    ];
    custom(&sq, &edges, &[(1, 2), (2, 3), (3, 4)], &[], &[])
}

/// Path 1-2-3 (3 apart) with w12 = 1 + 0.5 t, w23 = 1, t in [-1, 1]. lambda_2 of a path
/// with weights a, b is a + b - sqrt(a^2 - a b + b^2), increasing in a: the margin is at
/// t = -1, 1.5 - sqrt(0.75).
fn path_interval() -> Scenario {
    path3("1 + 0.5*t", "1", &["t"], &["1 - t^2"])
}

/// The same path with the bridge 1-2 weighted t: disconnected at t = 0, negative below;
/// the minimum over [-1, 1] is -sqrt(3) at t = -1.
fn path_bridge() -> Scenario {
    path3("t", "1", &["t"], &["1 - t^2"])
}

#[test]
fn complete_graph_constant_weights() {
    let s = complete4();
    let p = paper(&s);
    assert_eq!(p.verdict, Verdict::Certified);
    assert!(
        (p.c_star.unwrap() - 16.0 / 3.0).abs() < 1e-5,
        "{:?}",
        p.c_star
    );
    assert!((p.lambda_lower_bound.unwrap() - 8.0).abs() < 1e-5);
    assert!((p.lambda_upper_bound - 8.0).abs() < 1e-9);
    let g = structured(&s);
    assert_eq!(g.verdict, Verdict::Certified);
    assert!((g.lambda_lower_bound.unwrap() - 2.0).abs() < 1e-5);
    assert!((g.lambda_upper_bound - 2.0).abs() < 1e-9);
    assert_eq!(p.exit(), formation_core::Exit::Ok);
}

#[test]
fn path_with_one_interval_weight() {
    let s = path_interval();
    let want = 1.5 - 0.75f64.sqrt();
    let p = paper(&s);
    assert_eq!(p.verdict, Verdict::Certified);
    assert!(
        (p.lambda_lower_bound.unwrap() - want).abs() < 1e-5,
        "{:?}",
        p.lambda_lower_bound
    );
    assert!((p.lambda_upper_bound - want).abs() < 1e-6);
    assert!(p.lambda_lower_bound.unwrap() <= p.lambda_upper_bound + 1e-9);
    let g = structured(&s);
    assert_eq!(g.verdict, Verdict::Certified);
    assert!(g.lambda_lower_bound.unwrap() <= g.lambda_upper_bound + 1e-9);
    assert!((g.lambda_lower_bound.unwrap() - g.lambda_upper_bound).abs() < 1e-5);
}

#[test]
fn bridge_weight_crossing_zero_is_refuted() {
    let s = path_bridge();
    for r in [paper(&s), structured(&s)] {
        assert_eq!(r.verdict, Verdict::Refuted, "{}", r.formulation);
        assert!(!r.certified);
        assert_eq!(r.exit(), formation_core::Exit::Refuted);
        let w = r.witness_theta.clone().unwrap();
        assert!(s.in_omega(&w));
        assert!(w[0] < 0.0);
        assert!(r.witness_lambda.unwrap() <= 0.0);
        assert!(r.c_star.unwrap() <= 0.0);
    }
    let p = paper(&s);
    assert!(
        (p.witness_lambda.unwrap() + 3f64.sqrt()).abs() < 1e-6,
        "{:?}",
        p.witness_lambda
    );
    assert!((p.lambda_lower_bound.unwrap() + 3f64.sqrt()).abs() < 1e-5);
}

#[test]
fn example2_as_printed_is_refuted() {
    let s = load("example2_printed.toml");
    let orth = paper(&s);
    assert_eq!(orth.verdict, Verdict::Refuted);
    assert!(!orth.certified);
    let c = orth.c_star.unwrap();
    assert!(
        c <= 0.0 && (c + 0.002).abs() < 5e-4,
        "orthonormal M: c* = {c}"
    );
    let inc = run(&s, Formulation::Paper, BasisKind::Incidence);
    let c = inc.c_star.unwrap();
    assert!(
        c <= 0.0 && (c + 0.0004).abs() < 2e-4,
        "M = [I; -1^T]: c* = {c}"
    );
    assert_eq!(inc.verdict, Verdict::Refuted);
    // Witness near (-0.894, -0.447) (where G35 = -sqrt 5) with eigenvalue about -2.571.
    let w = orth.witness_theta.clone().unwrap();
    assert!(s.in_omega(&w));
    assert!(
        (w[0] + 0.894).abs() < 0.05 && (w[1] + 0.447).abs() < 0.05,
        "{w:?}"
    );
    assert!(
        (orth.witness_lambda.unwrap() + 2.571).abs() < 2e-3,
        "{:?}",
        orth.witness_lambda
    );
    // The margin is negative and bracketed.
    let (lb, ub) = (orth.lambda_lower_bound.unwrap(), orth.lambda_upper_bound);
    assert!(lb <= ub + 1e-9 && (ub - lb) < 1e-4, "{lb} {ub}");
    let g = structured(&s);
    assert_eq!(g.verdict, Verdict::Refuted);
    assert!(g.c_star.unwrap() < 0.0);
    assert!(g.witness_lambda.unwrap() < -2.5);
}

#[test]
fn example2_corrected_is_certified_with_margin_045309() {
    let s = load("example2.toml");
    let r = paper(&s);
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(r.certified);
    assert_eq!(r.solver_status, "Solved");
    assert!(r.c_star_verified.unwrap() > 1e-6);
    let (lb, ub) = (r.lambda_lower_bound.unwrap(), r.lambda_upper_bound);
    assert!((lb - 0.45309).abs() < 1e-4, "lower {lb}");
    assert!((ub - 0.45309).abs() < 1e-4, "upper {ub}");
    assert!(lb <= ub + 1e-9);
    assert!(r.witness_theta.is_none());
    // The a-posteriori check of the returned Gram matrix.
    let v = r.verification.clone().unwrap();
    assert!(v.gram_min_eigenvalue > -1e-7, "{v:?}");
    assert!(v.p_min_eigenvalue.unwrap() > -1e-7);
    assert_eq!(structured(&s).verdict, Verdict::Certified);
}

/// Numbers of the notes with G35 = 2: c* = 0.4594 (M = [I; -1^T]), 0.3488 (orthonormal),
/// robust margin 0.72453.
#[test]
fn example2_with_constant_g35_reproduces_the_notes() {
    let text = std::fs::read_to_string(scenario_path("example2_printed.toml"))
        .unwrap()
        .replace("weight = \"2*t1 + t2\"", "weight = \"2\"");
    let s = Scenario::from_toml_str(&text).unwrap();
    let inc = run(&s, Formulation::Paper, BasisKind::Incidence);
    let orth = paper(&s);
    assert!(
        (inc.c_star.unwrap() - 0.4594).abs() < 1e-4,
        "{:?}",
        inc.c_star
    );
    assert!(
        (orth.c_star.unwrap() - 0.3488).abs() < 1e-4,
        "{:?}",
        orth.c_star
    );
    assert!((orth.lambda_lower_bound.unwrap() - 0.72453).abs() < 1e-5);
    assert!((orth.lambda_upper_bound - 0.72453).abs() < 1e-5);
}

/// Configurable degrees. With c subtracted in Gram space (eq. 12), H's highest-degree
/// diagonal terms must be able to carry c: P of degree 2 with a constant multiplier makes
/// deg H = 3, whose degree-4 Gram diagonal is forced to 0, so c* = 0 exactly (reported with
/// a note); a degree-2 multiplier restores it. The verdict does not hang on c* alone: the
/// verified margin (0.45309 > 0) certifies either way, and says so.
#[test]
fn degree_two_p_needs_degree_two_multipliers() {
    let s = load("example2.toml");
    let c0 = paper(&s).c_star.unwrap();
    let options = |p_degree, r_degree| CertifyOptions {
        formulation: Formulation::Paper,
        p_degree,
        r_degree,
        ..CertifyOptions::default()
    };
    let r = certify(&s, &options(2, 0)).unwrap();
    assert_eq!((r.p_degree, r.gram_half_degree), (2, 2));
    assert!(r.c_star.unwrap().abs() < 1e-6);
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(r.certified_by.contains("margin"), "{}", r.certified_by);
    assert!(
        r.notes.iter().any(|n| n.contains("r_degree")),
        "{:?}",
        r.notes
    );
    let r = certify(&s, &options(2, 2)).unwrap();
    assert_eq!((r.p_degree, r.r_degree, r.gram_half_degree), (2, 2, 2));
    assert_eq!(r.verdict, Verdict::Certified);
    assert!(
        r.certified_by.starts_with("Theorem 1"),
        "{}",
        r.certified_by
    );
    assert!(c0 > 0.0 && r.c_star.unwrap() > 0.0);
    // The margin is a property of the graph, not of the degrees.
    assert!((r.lambda_lower_bound.unwrap() - 0.45309).abs() < 1e-4);
}

#[test]
fn formulations_agree_on_every_test_scenario() {
    let ring6 = Scenario::from_toml_str(&ring_scenario_toml(6).unwrap()).unwrap();
    let scenarios = vec![
        ("example2", load("example2.toml")),
        ("example2_printed", load("example2_printed.toml")),
        ("complete4", complete4()),
        ("path_interval", path_interval()),
        ("path_bridge", path_bridge()),
        ("ring6", ring6),
    ];
    for (name, s) in scenarios {
        let p = paper(&s);
        let g = structured(&s);
        assert_eq!(
            p.verdict, g.verdict,
            "{name}: paper {} vs structured {}",
            p.verdict, g.verdict
        );
        assert_eq!(p.formulation, "paper");
        assert_eq!(g.formulation, "structured");
    }
}

#[test]
fn ring_family_structured_bounds_meet() {
    for n in [6, 20] {
        let s = Scenario::from_toml_str(&ring_scenario_toml(n).unwrap()).unwrap();
        let r = structured(&s);
        assert_eq!(r.verdict, Verdict::Certified, "N = {n}");
        let (lb, ub) = (r.lambda_lower_bound.unwrap(), r.lambda_upper_bound);
        assert!(
            lb > 0.0 && lb <= ub + 1e-9 && ub - lb < 1e-5 * (1.0 + ub),
            "N = {n}: {lb} {ub}"
        );
        // lambda_2 beside the grounded margin: the concavity cells, tighter than interlacing,
        // within 1e-4 of their own upper bound; without them, interlacing (the grounded
        // margin bounds lambda_2 from below).
        let l2 = r.lambda2_lower_bound.unwrap();
        let l2_upper = r.lambda2_upper_bound.unwrap();
        assert_eq!(r.lambda2_source, "concavity cells (module cells)");
        assert!(
            l2 > lb && l2 <= l2_upper && l2_upper - l2 <= 1e-4 * l2_upper,
            "{l2} {l2_upper}"
        );
        let options = CertifyOptions {
            formulation: Formulation::Structured,
            lambda2_cells: false,
            ..CertifyOptions::default()
        };
        let without = certify(&s, &options).unwrap();
        assert_eq!(without.lambda2_lower_bound, Some(lb));
        assert!(without.lambda2_source.starts_with("interlacing"));
        assert_eq!(without.lambda2_upper_bound, None);
        assert_eq!(r.sdp_size.gram_dim, 4 * (n - 1));
        // R's cone is implied by S >= 0 (S's (theta_k, theta_k) block is R) and not sent to
        // Clarabel; the verification still finds it PSD, up to its proven rounding slack
        // (the reported eigenvalues are proven lower bounds).
        let v = r.verification.clone().unwrap();
        assert!(v.r_min_eigenvalues[0] > -1e-15, "{v:?}");
        assert!(
            !r.sdp_size.psd_dims.contains(&(n - 1)),
            "{:?}",
            r.sdp_size.psd_dims
        );
    }
}

#[test]
fn shipped_ring50_loads_and_auto_picks_structured() {
    let s = load("ring50_certify.toml");
    assert_eq!(s.n_agents(), 50);
    assert_eq!(s.edges.len(), 100);
    let r = certify(&s, &CertifyOptions::default()).unwrap();
    assert_eq!(r.formulation, "structured");
    assert_eq!(r.verdict, Verdict::Certified);
    assert_eq!(r.sdp_size.gram_dim, 196);
}

#[test]
fn paper_formulation_refuses_huge_dense_instances() {
    let s = load("ring50_certify.toml");
    let options = CertifyOptions {
        formulation: Formulation::Paper,
        ..CertifyOptions::default()
    };
    let e = certify(&s, &options).unwrap_err();
    assert!(e.to_string().starts_with("formulation:"), "{e}");
}

/// Where c I is subtracted: Gram space (eq. 12, the default) means H - c (1 + |theta|^2) I is
/// SOS; polynomial space means H - c I is SOS. On the unit disc the latter is exactly twice
/// the former (the notes' observation), for both choices of M.
#[test]
fn c_in_polynomial_space_is_twice_gram_space_on_example2() {
    use formation_certifier::problems::CSpace;
    let s = load("example2.toml");
    for basis in [BasisKind::Orthonormal, BasisKind::Incidence] {
        let c = |c_space| {
            let options = CertifyOptions {
                formulation: Formulation::Paper,
                basis,
                c_space,
                ..CertifyOptions::default()
            };
            certify(&s, &options).unwrap()
        };
        let (gram, poly) = (c(CSpace::Gram), c(CSpace::Polynomial));
        assert!(gram.c_subtracted.contains("Gram space"));
        assert!(poly.c_subtracted.contains("polynomial space"));
        let (cg, cp) = (gram.c_star.unwrap(), poly.c_star.unwrap());
        assert!((cp - 2.0 * cg).abs() < 1e-6, "{basis:?}: {cp} vs 2 * {cg}");
        assert_eq!(gram.verdict, Verdict::Certified);
        assert_eq!(poly.verdict, Verdict::Certified);
    }
}

/// Omega as a box with two constraints (one multiplier each) on Example 2's graph: the
/// corners of [-0.5, 0.5]^2 are inside, G35 = 3 + 2 t1 + t2 >= 1.5 there.
#[test]
fn box_omega_with_two_multipliers() {
    let text = std::fs::read_to_string(scenario_path("example2.toml"))
        .unwrap()
        .replace(
            "constraints = [\"1 - t1^2 - t2^2\"]",
            "constraints = [\"0.25 - t1^2\", \"0.25 - t2^2\"]",
        )
        .replace(
            "bounds = [[-1, 1], [-1, 1]]",
            "bounds = [[-0.5, 0.5], [-0.5, 0.5]]",
        )
        .replace("theta = [0.5, 0.3]", "theta = [0.1, 0.3]");
    let s = Scenario::from_toml_str(&text).unwrap();
    assert_eq!(s.constraints.len(), 2);
    let p = paper(&s);
    let g = structured(&s);
    assert_eq!(p.verdict, Verdict::Certified);
    assert_eq!(g.verdict, Verdict::Certified);
    for r in [&p, &g] {
        let (lb, ub) = (r.lambda_lower_bound.unwrap(), r.lambda_upper_bound);
        assert!(
            lb <= ub + 1e-9 && ub - lb < 1e-4,
            "{}: {lb} {ub}",
            r.formulation
        );
        assert_eq!(r.verification.as_ref().unwrap().r_min_eigenvalues.len(), 2);
    }
}

/// Two agents, one edge: lambda_2 = 2 w. w = 1 + 0.5 t on [-1, 1]: margin 1 (paper); the
/// grounded Laplacian is the 1 x 1 matrix w, margin 0.5. w = t: refuted at t = -1, -2.
#[test]
fn two_agents_one_edge() {
    let s = pair("1 + 0.5*t");
    let p = paper(&s);
    let g = structured(&s);
    assert_eq!(
        (p.verdict.as_str(), g.verdict.as_str()),
        ("certified", "certified")
    );
    assert!((p.lambda_lower_bound.unwrap() - 1.0).abs() < 1e-6);
    assert!((g.lambda_lower_bound.unwrap() - 0.5).abs() < 1e-6);
    let s = pair("t");
    for r in [paper(&s), structured(&s)] {
        assert_eq!(r.verdict, Verdict::Refuted);
        assert!(
            (r.witness_lambda.unwrap() + 2.0).abs() < 1e-6,
            "{:?}",
            r.witness_lambda
        );
    }
}

/// Term sparsity and the clique layout are restrictions of the structured program; on the
/// ring family they lose nothing measurable against the plain sparse pattern.
#[test]
fn structured_layouts_agree_on_ring6() {
    use formation_certifier::problems::Sparsity;
    let s = Scenario::from_toml_str(&ring_scenario_toml(6).unwrap()).unwrap();
    let mut values = Vec::new();
    for (sparsity, term_sparsity) in [
        (Sparsity::Pattern, false),
        (Sparsity::Cliques, false),
        (Sparsity::Cliques, true),
        (Sparsity::GramChordal, true),
        (Sparsity::Dense, false),
    ] {
        let options = CertifyOptions {
            formulation: Formulation::Structured,
            sparsity,
            term_sparsity,
            ..CertifyOptions::default()
        };
        let r = certify(&s, &options).unwrap();
        assert_eq!(r.verdict, Verdict::Certified, "{sparsity:?}");
        values.push(r.lambda_lower_bound.unwrap());
    }
    for v in &values {
        assert!((v - values[0]).abs() < 1e-6, "{values:?}");
    }
}

/// `--margin lambda2` reproduces the orthonormal-M margin on Example 2 both ways: by the
/// concavity cells (module `cells`; the printed Example 2's G35 is negative on Omega, so
/// there the lifted program runs and refutes) and by the lifted program (module `lifted`).
#[test]
fn structured_lambda2_margin_on_example2() {
    for cells in [true, false] {
        structured_lambda2_on_example2(cells);
    }
}

fn structured_lambda2_on_example2(cells: bool) {
    use formation_certifier::StructuredMargin;
    let options = CertifyOptions {
        formulation: Formulation::Structured,
        structured_margin: StructuredMargin::Lambda2,
        lambda2_cells: cells,
        ..CertifyOptions::default()
    };
    let r = certify(&load("example2.toml"), &options).unwrap();
    assert_eq!(r.verdict, Verdict::Certified);
    assert_eq!(r.formulation, if cells { "cells" } else { "structured" });
    assert!((r.lambda_lower_bound.unwrap() - 0.45309).abs() < 1e-4);
    assert_eq!(r.lambda2_lower_bound, r.lambda_lower_bound);
    let r = certify(&load("example2_printed.toml"), &options).unwrap();
    assert_eq!(r.verdict, Verdict::Refuted);
    let lb = r.lambda_lower_bound.unwrap();
    assert!(
        lb <= r.lambda_upper_bound + 1e-9 && (lb + 2.5711).abs() < 1e-3,
        "{lb}"
    );
}

/// The lifted lambda_2 program on the ring of 12 (issue 13): its bound is below lambda_2 at
/// every theta sampled here independently (dense eigenvalues on the unit sphere, where the
/// minimum of lambda_2 of an affine L lies: lambda_2 is concave), within 1e-5 relative of the
/// smallest of them, and well above the grounded margin.
/// The concavity cells (module `cells`, the default of `--margin lambda2` here) meet the
/// same lattice.
#[test]
fn lifted_lambda2_margin_is_tight_on_ring12() {
    for cells in [false, true] {
        lambda2_margin_on_ring12(cells);
    }
}

fn lambda2_margin_on_ring12(cells: bool) {
    use formation_certifier::StructuredMargin;
    let s = Scenario::from_toml_str(&ring_scenario_toml(12).unwrap()).unwrap();
    let options = CertifyOptions {
        formulation: Formulation::Structured,
        structured_margin: StructuredMargin::Lambda2,
        lambda2_cells: cells,
        ..CertifyOptions::default()
    };
    let r = certify(&s, &options).unwrap();
    assert_eq!(r.verdict, Verdict::Certified, "{:?}", r.notes);
    assert_eq!(r.formulation, if cells { "cells" } else { "structured" });
    let lb = r.lambda_lower_bound.unwrap();
    let mut truth = f64::INFINITY;
    // A Fibonacci lattice of 20,000 points on the sphere.
    let k = 20_000;
    for i in 0..k {
        let z = 1.0 - 2.0 * (i as f64 + 0.5) / k as f64;
        let phi = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let rho = (1.0 - z * z).sqrt();
        let theta = [rho * phi.cos(), rho * phi.sin(), z];
        let l = formation_core::graph::laplacian(12, s.weights_at(&theta));
        let mut eig = l.symmetric_eigenvalues().as_slice().to_vec();
        eig.sort_by(f64::total_cmp);
        truth = truth.min(eig[1]);
    }
    assert!(lb <= truth, "{lb} > {truth}");
    // The lattice itself is about 1.4e-6 above the refined minimum (1.8038476).
    assert!(lb >= truth * (1.0 - 1e-5), "{lb} vs {truth}");
    let grounded = structured(&s).lambda_lower_bound.unwrap();
    assert!(lb > 3.0 * grounded, "{lb} vs grounded {grounded}");
}

#[test]
fn a_weight_of_huge_degree_is_refused_before_anything_is_built() {
    let text = std::fs::read_to_string(scenario_path("example2.toml")).unwrap();
    let text = text.replacen("\"3 + 2*t1\"", "\"(1 + t1 + t2)^64\"", 1);
    let s = Scenario::from_toml_str(&text).expect("a valid scenario");
    for formulation in [Formulation::Auto, Formulation::Structured] {
        let options = CertifyOptions {
            formulation,
            ..CertifyOptions::default()
        };
        match certify(&s, &options) {
            Err(formation_certifier::CertifyError::BadInput { field, reason }) => {
                assert_eq!(field, "graph.edges");
                assert!(reason.contains("agents 1-2 has degree 64"), "{reason}");
                assert!(reason.contains("561 monomials per Gram row"), "{reason}");
            }
            other => panic!("expected a refusal, got {other:?}"),
        }
    }
    // It used to try to allocate 3 TB after 5.6 s; the refusal comes before anything is built.
    assert_eq!(formation_certifier::monomials::power_vector_len(2, 32), 561);
    assert_eq!(
        formation_certifier::monomials::power_vector_len(40, 200),
        usize::MAX
    );
}

/// A lambda_2 bound from the concavity cells (module `cells`) certifies beside a grounded
/// margin that cannot: a tolerance between the two (ring of 20: grounded 0.1468, lambda_2
/// 0.6826, tol 0.3). Without the cells the same run is inconclusive.
#[test]
fn cells_beside_the_grounded_margin_certify_above_it() {
    let s = Scenario::from_toml_str(&ring_scenario_toml(20).unwrap()).unwrap();
    let options = CertifyOptions {
        formulation: Formulation::Structured,
        certify_tol: 0.3,
        ..CertifyOptions::default()
    };
    let r = certify(&s, &options).unwrap();
    assert_eq!(r.verdict, Verdict::Certified, "{:?}", r.notes);
    assert!(
        r.certified_by.starts_with("lambda_2 by concavity"),
        "{}",
        r.certified_by
    );
    assert!(r.lambda_lower_bound.unwrap() < 0.3);
    assert!(r.lambda2_lower_bound.unwrap() > 0.68);
    let off = CertifyOptions {
        lambda2_cells: false,
        ..options
    };
    assert_eq!(certify(&s, &off).unwrap().verdict, Verdict::Inconclusive);
}

/// `--margin lambda2` on the ring of 400, where the vertex checks are sparse (Haar basis) and
/// the approximate values come from the block iteration: the bound is below the dense
/// lambda_2 at the reported minimiser and within 1e-4 of it, and it is lambda2_lower_bound.
#[test]
fn cells_on_the_ring_of_400_meet_the_dense_value_at_their_minimiser() {
    use formation_certifier::StructuredMargin;
    let s = Scenario::from_toml_str(&ring_scenario_toml(400).unwrap()).unwrap();
    let options = CertifyOptions {
        formulation: Formulation::Structured,
        structured_margin: StructuredMargin::Lambda2,
        ..CertifyOptions::default()
    };
    let r = certify(&s, &options).unwrap();
    assert_eq!(r.formulation, "cells", "{:?}", r.notes);
    let lb = r.lambda_lower_bound.unwrap();
    let at = formation_core::graph::laplacian(400, s.weights_at(&r.lambda_upper_theta));
    let mut eig = at.symmetric_eigenvalues().as_slice().to_vec();
    eig.sort_by(f64::total_cmp);
    assert!(
        lb <= eig[1] && eig[1] - lb <= 1e-4 * eig[1],
        "{lb} vs {}",
        eig[1]
    );
    assert!((r.lambda_upper_bound - eig[1]).abs() <= 1e-9 * eig[1]);
    assert_eq!(r.lambda2_lower_bound, Some(lb));
}
