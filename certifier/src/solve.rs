//! Solving and verifying the SDPs of one certificate: the memory guard before Clarabel, the
//! retries, the a-posteriori verification, and level 0 of each formulation (the paper's
//! Theorem 1 and margin programs, the grounded margin, the lifted lambda_2 program).

use clarabel::solver::SolverStatus;
use formation_core::Scenario;

use crate::basis::{reduced_laplacian, BasisKind, SymMatPoly};
use crate::options::*;
use crate::problems::{build_margin, build_theorem1_in, Built, CSpace, Sparsity};
use crate::report::*;
use crate::rounding::DataRounding;
use crate::sdp::{SdpSolution, SolveSettings};
use crate::verify::{verify_margin, verify_theorem1, Verification};
use crate::{basis, lifted, memory, monomials, problems, rounding};

pub(crate) struct Solved {
    pub(crate) built: Built,
    pub(crate) sol: SdpSolution,
    pub(crate) ver: Option<Verification>,
}

/// Refuses, before Clarabel allocates anything (module `memory`), a program whose cones do
/// not fit in `available` bytes. Only the cones Clarabel gets count: an implied multiplier
/// block (the ring's R, N - 1 rows, see `problems::mark_implied_multipliers`) is never sent,
/// and counting it refused the ring at N = 1,000 (12083.9 GiB for a 999 x 999 block).
pub(crate) fn memory_check(
    built: &Built,
    available: Option<u64>,
    advice: memory::Advice,
) -> Result<(), CertifyError> {
    memory::check(&built.problem.solver_psd_dims(), available, advice)
        .map_err(|r| CertifyError::bad("scenario", r))
}

/// How a returned point is verified (module `verify`), for [`solve_built`].
pub(crate) type Verifier<'a> = &'a dyn Fn(&Built, &[f64]) -> Verification;

/// Solves and verifies; a solve that does not end `Solved` is retried with iterative
/// refinement on and equilibration off (what rescued the dense N = 20 instance, which stops
/// with NumericalError at iteration 1 under equilibration), then with both on, unless its
/// verified point is already [`accepted`] (retries only cost time then: the ring at
/// N = 1,000 ends AlmostSolved three times with bounds equal to 6e-5 relative, 72 s in
/// all). The first settled attempt wins, else the first point, else the last status.
/// `advice`: what a memory refusal suggests (never the formulation in use).
pub(crate) fn solve_built(
    built: Built,
    (settings, advice): (&SolveSettings, memory::Advice),
    tol: f64,
    verify: Verifier<'_>,
) -> Result<Solved, CertifyError> {
    memory_check(&built, memory::available_bytes(), advice)?;
    let attempts = [
        settings.clone(),
        SolveSettings {
            refinement: true,
            equilibrate: false,
            ..settings.clone()
        },
        SolveSettings {
            refinement: true,
            equilibrate: true,
            ..settings.clone()
        },
    ];
    let (mut seconds, mut cpu) = (0.0, 0.0);
    let mut best: Option<(SdpSolution, Option<Verification>)> = None;
    for (k, attempt) in attempts.iter().enumerate() {
        if k > 0 && *attempt == attempts[0] {
            continue;
        }
        let sol = built.problem.solve(attempt)?;
        seconds += sol.seconds;
        cpu += sol.cpu_seconds;
        let ver = sol.has_point().then(|| verify(&built, &sol.x));
        let done = settled(&sol, &ver, tol);
        let better = match &best {
            None => true,
            Some((b, _)) => done || (sol.has_point() && !b.has_point()),
        };
        if better {
            best = Some((sol, ver));
        }
        if done {
            break;
        }
    }
    let (mut sol, ver) = best.expect("at least one attempt");
    sol.seconds = seconds;
    sol.cpu_seconds = cpu;
    sol.size.gram_dim = built.gram.dim;
    Ok(Solved { built, sol, ver })
}

/// No retry can improve the verdict: Clarabel solved it, or its verified point is accepted.
pub(crate) fn settled(sol: &SdpSolution, ver: &Option<Verification>, tol: f64) -> bool {
    sol.status == SolverStatus::Solved || accepted(sol, ver, tol)
}

/// Accepts a verified solution for the verdict: Solved with verified > tol, or
/// AlmostSolved with verified > 10 tol and a Gram matrix whose smallest eigenvalue is above
/// -[`GRAM_EIGENVALUE_SLACK`] (the verified value already pays for any negative eigenvalue,
/// see [`verify`]).
pub(crate) fn accepted(sol: &SdpSolution, ver: &Option<Verification>, tol: f64) -> bool {
    let Some(v) = ver else { return false };
    match sol.status {
        SolverStatus::Solved => v.verified > tol,
        SolverStatus::AlmostSolved => {
            v.verified > 10.0 * tol && v.gram_min_eigenvalue > -GRAM_EIGENVALUE_SLACK
        }
        _ => false,
    }
}

/// The level-0 SDPs and what they are about.
pub(crate) struct Level0 {
    /// Theorem 1 (paper) or the margin program (structured).
    pub(crate) main: Solved,
    /// The paper formulation's separate margin SDP (orthonormal M).
    pub(crate) margin: Option<Solved>,
    /// The matrix the margin program bounds (L itself for the lifted program), and the
    /// lifted program's mean tree.
    pub(crate) margin_lhat: SymMatPoly,
    /// The proven rounding of `margin_lhat`'s data (None: the exact data could not be
    /// formed; then nothing is certified, see `verify`).
    pub(crate) margin_rounding: Option<DataRounding>,
    pub(crate) tree: Option<lifted::MeanLift>,
    pub(crate) basis_text: String,
    pub(crate) c_text: String,
    pub(crate) margin_quantity: String,
    /// Short name of the bounded quantity, for messages.
    pub(crate) margin_symbol: &'static str,
}

pub(crate) fn solve_level0(
    scenario: &Scenario,
    options: &CertifyOptions,
    formulation: Formulation,
    ground: usize,
    d_p: u32,
    d_r: u32,
) -> Result<Level0, CertifyError> {
    let n = scenario.n_agents();
    let (constraints, bounds) = (&scenario.constraints, &scenario.bounds);
    if formulation == Formulation::Paper {
        let lhat_main = reduced_laplacian(scenario, options.basis);
        let main_rounding = rounding_of(scenario, options.basis, &lhat_main);
        let m = solve_built(
            build_theorem1_in(&lhat_main, constraints, d_p, d_r, options.c_space),
            (&options.solver, memory::Advice::Paper { d_p, d_r }),
            options.certify_tol,
            &|b, x| {
                verify_theorem1(
                    b,
                    x,
                    &lhat_main,
                    constraints,
                    bounds,
                    main_rounding.as_ref(),
                )
            },
        )?;
        let (lhat_orth, orth_rounding) = if options.basis == BasisKind::Orthonormal {
            (lhat_main, main_rounding)
        } else {
            let l = reduced_laplacian(scenario, BasisKind::Orthonormal);
            let r = rounding_of(scenario, BasisKind::Orthonormal, &l);
            (l, r)
        };
        let g = solve_built(
            build_margin(&lhat_orth, constraints, d_r, Sparsity::Dense, false),
            (&options.solver, memory::Advice::Paper { d_p, d_r }),
            options.certify_tol,
            &|b, x| verify_margin(b, x, constraints, bounds, orth_rounding.as_ref()),
        )?;
        let c_text = match options.c_space {
            CSpace::Gram => "c I subtracted in Gram space (eq. 12): H(theta) - c phi^T phi I is SOS, trace(P_bar) = 1",
            CSpace::Polynomial => "c I subtracted in polynomial space: H(theta) - c I is SOS, trace(P_bar) = 1 (not eq. 12 as printed)",
        };
        return Ok(Level0 {
            main: m,
            margin: Some(g),
            margin_lhat: lhat_orth,
            margin_rounding: orth_rounding,
            tree: None,
            basis_text: options.basis.describe(n),
            c_text: c_text.to_string(),
            margin_quantity: "min over Omega of lambda_min(M^T L M), M orthonormal = smallest eigenvalue of L on the complement of 1".to_string(),
            margin_symbol: "lambda_min(M^T L M)",
        });
    }
    if options.structured_margin == StructuredMargin::Lambda2 {
        return solve_lifted_level0(scenario, options, d_r);
    }
    let kind = BasisKind::Grounded { node: ground };
    let lhat_main = reduced_laplacian(scenario, kind);
    // Refused before it is built when its cliques alone are too large (building the
    // 401-agent ring with 400 chords took 1.7 GB and 6 s before the estimate could refuse).
    memory::check(
        &grounded_level0_dims(&lhat_main, scenario, options, d_r),
        memory::available_bytes(),
        memory::Advice::Structured { d_r },
    )
    .map_err(|why| CertifyError::bad("scenario", why))?;
    let rounding = rounding_of(scenario, kind, &lhat_main);
    let built = problems::build_margin(
        &lhat_main,
        constraints,
        d_r,
        options.sparsity,
        options.term_sparsity,
    );
    let m = solve_margin(built, scenario, options, d_r, rounding.as_ref())?;
    Ok(Level0 {
        main: m,
        margin: None,
        margin_lhat: lhat_main,
        margin_rounding: rounding,
        tree: None,
        basis_text: kind.describe(n),
        c_text: "gamma I subtracted in polynomial space: L_g(theta) - gamma I - sum R_i s_i is SOS (P = I)".to_string(),
        margin_quantity: format!(
            "min over Omega of lambda_min(L_g), L_g = L without row/column {} (grounded Laplacian)",
            ground + 1
        ),
        margin_symbol: "lambda_min(L_g)",
    })
}

/// The PSD blocks of level 0's grounded margin program on `lg`, before it is built
/// ([`memory::margin_dims`]).
pub(crate) fn grounded_level0_dims(
    lg: &SymMatPoly,
    scenario: &Scenario,
    options: &CertifyOptions,
    d_r: u32,
) -> Vec<usize> {
    let d_h = problems::margin_half_degree(lg, &scenario.constraints, d_r);
    let l = monomials::power_vector(scenario.n_params(), d_h).len();
    memory::margin_dims(lg, l, options.sparsity)
}

/// [`solve_built`] for a margin program, verified with [`verify_margin`].
pub(crate) fn solve_margin(
    built: Built,
    scenario: &Scenario,
    options: &CertifyOptions,
    d_r: u32,
    rounding: Option<&DataRounding>,
) -> Result<Solved, CertifyError> {
    let (constraints, bounds) = (&scenario.constraints, &scenario.bounds);
    let settings = (&options.solver, memory::Advice::Structured { d_r });
    solve_built(built, settings, options.certify_tol, &|b, x| {
        verify_margin(b, x, constraints, bounds, rounding)
    })
}

/// Why a solver value above tol did not verify, when the rounding is what it lost to.
pub(crate) fn rounding_note(v: &Verification, tol: f64) -> Option<String> {
    if v.raw <= tol || v.verified + v.rounding_cost <= tol {
        return None;
    }
    Some(if v.rounding_cost.is_finite() {
        format!(
            "the solver's value {:.6e} lost {:.3e} to proven rounding bounds (the data's rounding and the SMR residual, module verify): inconclusive rather than a bound the exact data may not allow",
            v.raw, v.rounding_cost
        )
    } else {
        "the exact data (the scenario's texts in rational arithmetic) could not be formed, so no bound is proven".to_string()
    })
}

/// The proven rounding of L_hat = M^T L M for the basis `kind` (module `rounding`); None
/// when the exact data cannot be formed (then the verification certifies nothing).
pub(crate) fn rounding_of(
    scenario: &Scenario,
    kind: BasisKind,
    lhat: &SymMatPoly,
) -> Option<DataRounding> {
    let rows = basis::basis_rows(kind, scenario.n_agents());
    let inexact = kind == BasisKind::Orthonormal;
    rounding::data_rounding(scenario, &rows, lhat, inexact).ok()
}

/// Level 0 of `--margin lambda2`: the lifted program (module [`lifted`]) over a balanced
/// mean tree whose leaves are the agents in id order.
pub(crate) fn solve_lifted_level0(
    scenario: &Scenario,
    options: &CertifyOptions,
    d_r: u32,
) -> Result<Level0, CertifyError> {
    let n = scenario.n_agents();
    let constraints = &scenario.constraints;
    let laplacian = basis::laplacian_poly(scenario);
    let order: Vec<usize> = (0..n).collect();
    let tree = lifted::MeanLift::balanced(&order);
    // Refused before it is built (K70 with two parameters: 132.8 GiB estimated only after
    // 2.5 s and 174 MB of building).
    memory::check(
        &lifted::lifted_dims(&laplacian, &tree, constraints, d_r),
        memory::available_bytes(),
        memory::Advice::Structured { d_r },
    )
    .map_err(|why| CertifyError::bad("scenario", why))?;
    let built =
        lifted::build_lifted_margin(&laplacian, &tree, constraints, d_r, options.term_sparsity);
    // L itself: M = I, whose rows are exact.
    let rows: Vec<Vec<(usize, f64)>> = (0..n).map(|v| vec![(v, 1.0)]).collect();
    let rounding = rounding::data_rounding(scenario, &rows, &laplacian, false).ok();
    let m = solve_margin(built, scenario, options, d_r, rounding.as_ref())?;
    Ok(Level0 {
        main: m,
        margin: None,
        margin_lhat: laplacian,
        margin_rounding: rounding,
        basis_text: format!(
            "none: x in R^{n} lifted by a balanced tree of partial sums ({} nodes, |y|^2 <= {} |x|^2 on ker B), B v = 0 by a Finsler multiplier",
            tree.nodes.len(),
            tree.kappa()
        ),
        tree: Some(tree),
        c_text: "gamma I subtracted from the agents' block in polynomial space: x^T (L - gamma I) x + beta y_root^2 + 2 (B v)^T Lambda v - sum R_i s_i is SOS".to_string(),
        margin_quantity: "min over Omega of the smallest eigenvalue of L on the complement of 1 (lambda_2), via the lifted program".to_string(),
        margin_symbol: "lambda_2",
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ring;
    use crate::sdp::SdpSize;

    /// The structured margin program of `generate-ring --n N`, as level 0 builds it.
    fn ring_program(n: usize) -> Built {
        let s = Scenario::from_toml_str(&ring::ring_scenario_toml(n).unwrap()).unwrap();
        let lg = reduced_laplacian(&s, BasisKind::Grounded { node: 0 });
        build_margin(&lg, &s.constraints, 0, Sparsity::Cliques, true)
    }

    #[test]
    fn ring_cones_stay_small_and_the_memory_check_counts_only_them() {
        for n in [50, 1000] {
            let built = ring_program(n);
            let dims = built.problem.solver_psd_dims();
            // Cliques of 4 nodes x 4 monomials (the fan of `chordal_extension`), split by
            // term sparsity into blocks of at most 7 rows, whatever N.
            assert_eq!(dims.iter().max(), Some(&7), "N = {n}");
            // R (N - 1 rows) is in the model for the verification, but implied by S >= 0.
            let r = &built.problem.blocks[built.r_blocks[0]];
            assert!(r.implied && r.dim == n - 1, "N = {n}");
            assert!(memory::estimated_bytes(&dims) < 1 << 30, "N = {n}");
            assert!(
                memory_check(&built, Some(1 << 30), memory::Advice::Structured { d_r: 0 }).is_ok()
            );
            // The estimate before building counts the cliques of 4 nodes x 4 monomials
            // before term sparsity splits them: larger (about 1 GiB at N = 1,000), still small.
            let lg = reduced_laplacian(
                &Scenario::from_toml_str(&ring::ring_scenario_toml(n).unwrap()).unwrap(),
                BasisKind::Grounded { node: 0 },
            );
            let before = memory::margin_dims(&lg, 4, Sparsity::Cliques);
            assert!(before.iter().all(|&d| d <= 16), "N = {n}: {before:?}");
            assert!(memory::estimated_bytes(&before) < 5 << 29, "N = {n}");
            assert!(memory::check(
                &before,
                Some(2 << 30),
                memory::Advice::Structured { d_r: 0 }
            )
            .is_ok());
        }
    }

    #[test]
    fn ring_blocks_are_presplit_with_no_dense_rows() {
        let built = ring_program(200);
        // Every block Clarabel gets is a clique of the split (no decomposition by Clarabel,
        // whose set-up is O(cones x variables)) of at most 8 rows.
        assert!(!built.problem.needs_solver_decomposition());
        let sent: Vec<_> = built.problem.blocks.iter().filter(|b| !b.implied).collect();
        assert!(sent.iter().all(|b| b.presplit && b.dim <= 8));
        // No entry depends on more than a few variables (the hub node's equations, in every
        // clique, used to put N deltas into one entry): gamma, two deltas, the multiplier.
        let widest = sent
            .iter()
            .flat_map(|b| b.entries.values())
            .map(|e| e.terms.len())
            .max();
        assert!(widest <= Some(4), "{widest:?}");
    }

    /// A solver value above tol that only the rounding cost pushed below gets a note with
    /// both figures; one below tol anyway, or lost to other penalties, gets none.
    #[test]
    fn a_bound_lost_to_rounding_says_so() {
        let v = |raw, verified, rounding_cost| Verification {
            raw,
            verified,
            gram_min_eigenvalue: 0.0,
            p_min_eigenvalue: None,
            r_min_eigenvalues: Vec::new(),
            rounding_cost,
        };
        let note = rounding_note(&v(3e-6, 5e-7, 2.5e-6), 1e-6).unwrap();
        assert!(
            note.contains("3.000000e-6") && note.contains("2.500e-6"),
            "{note}"
        );
        assert!(rounding_note(&v(3e-6, 5e-7, 1e-7), 1e-6).is_none());
        assert!(rounding_note(&v(5e-7, 4e-7, 1e-7), 1e-6).is_none());
        let unknown = rounding_note(&v(3e-6, f64::NEG_INFINITY, f64::INFINITY), 1e-6).unwrap();
        assert!(unknown.contains("could not be formed"), "{unknown}");
    }

    fn outcome(status: SolverStatus, verified: f64, gram_min: f64) -> bool {
        let sol = SdpSolution {
            status,
            x: vec![verified],
            objective: -verified,
            iterations: 20,
            seconds: 1.0,
            cpu_seconds: 1.0,
            size: SdpSize::default(),
        };
        let ver = sol.has_point().then(|| Verification {
            raw: verified,
            verified,
            gram_min_eigenvalue: gram_min,
            p_min_eigenvalue: None,
            r_min_eigenvalues: Vec::new(),
            rounding_cost: 0.0,
        });
        settled(&sol, &ver, 1e-6)
    }

    #[test]
    fn an_accepted_almost_solved_point_is_not_solved_again() {
        // The ring at N = 1,000: AlmostSolved, verified 7.0e-5, Gram matrix PSD to 1e-11.
        assert!(outcome(SolverStatus::AlmostSolved, 7.0e-5, -1e-11));
        // Not accepted (below 10 tol, or a Gram matrix too far from PSD): retried.
        assert!(!outcome(SolverStatus::AlmostSolved, 5e-6, 0.0));
        assert!(!outcome(SolverStatus::AlmostSolved, 7.0e-5, -1e-3));
        assert!(!outcome(SolverStatus::NumericalError, 1.0, 0.0));
        // Solved settles whatever the value (a negative c* is an answer, not a failure).
        assert!(outcome(SolverStatus::Solved, -0.5, 0.0));
    }
}
