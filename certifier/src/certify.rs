//! The certificate's orchestration ([`certify`]): input checks, normalisation, the
//! concavity cells where they apply, sampling Omega for a witness, level 0 and the hierarchy,
//! and the verdict with its notes.

use std::time::Instant;

use clarabel::solver::SolverStatus;
use formation_core::Scenario;

use crate::basis::{default_ground_node, reduced_laplacian, BasisKind, SymMatPoly};
use crate::monomials::{half_degree, power_vector_len};
use crate::options::*;
use crate::problems::{CSpace, Sparsity};
use crate::report::*;
use crate::sampling::{minimise_over_omega, SearchBudget};
use crate::sdp::SdpSize;
use crate::solve::*;
use crate::sparse_eig::GroundedPlan;
use crate::{
    basis, cells, escalation, floors, lifted, memory, normalise, omega, proof, sampling, sdp, sos,
};
use formation_core::Verdict;

/// What [`check_input`] decided: the formulation and the degrees the SDPs will have.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputPlan {
    pub formulation: Formulation,
    /// Half degrees of P(theta) and of the multipliers R_i(theta).
    pub d_p: u32,
    pub d_r: u32,
    /// Degree of L_hat (the largest weight degree).
    pub lhat_deg: u32,
    /// Monomials per Gram row.
    pub basis_len: usize,
}

/// The checks [`certify`] makes before it builds anything: sizes only, cheap for any input.
pub fn check_input(
    scenario: &Scenario,
    options: &CertifyOptions,
) -> Result<InputPlan, CertifyError> {
    let n = scenario.n_agents();
    let r = scenario.n_params();
    if n < 2 {
        return Err(CertifyError::bad("agents", "need at least 2 agents"));
    }
    if let Some(g) = options.ground_node {
        if g >= n {
            return Err(CertifyError::bad(
                "ground_node",
                format!("node {} is not one of 1..={n}", g + 1),
            ));
        }
    }
    for (name, v) in [
        ("certify_tol", options.certify_tol),
        ("witness_tol", options.witness_tol),
        ("escalation_seconds", options.escalation_seconds),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CertifyError::bad(
                name,
                format!("must be a finite number >= 0, got {v}"),
            ));
        }
    }
    for (name, v) in [
        ("p_degree", options.p_degree),
        ("r_degree", options.r_degree),
    ] {
        if v > formation_core::poly::MAX_DEGREE {
            return Err(CertifyError::bad(
                name,
                format!(
                    "{v} is above the limit {}",
                    formation_core::poly::MAX_DEGREE
                ),
            ));
        }
    }
    let d_p = half_degree(options.p_degree);
    let d_r = half_degree(options.r_degree);
    let constraints = &scenario.constraints;
    let lhat_deg = scenario
        .edges
        .iter()
        .map(|e| e.weight.degree())
        .max()
        .unwrap_or(0);
    let mut deg_h = lhat_deg + 2 * d_p;
    for s in constraints {
        deg_h = deg_h.max(2 * d_r + s.degree());
    }
    let basis_len = power_vector_len(r, half_degree(deg_h));
    if basis_len > MAX_BASIS_LEN {
        // Refused before anything is built: every Gram block has at least this many rows.
        let (i, j, d) = scenario
            .edges
            .iter()
            .map(|e| (e.i + 1, e.j + 1, e.weight.degree()))
            .max_by_key(|&(_, _, d)| d)
            .unwrap_or((0, 0, 0));
        return Err(CertifyError::bad(
            "graph.edges",
            format!(
                "the weight of agents {i}-{j} has degree {d}: the SOS certificate of degree \
                 {deg_h} needs {basis_len} monomials per Gram row, above the limit \
                 {MAX_BASIS_LEN} (memory grows like the 4th power of that)"
            ),
        ));
    }
    let dense_gram = (n - 1) * basis_len;
    let formulation = match options.formulation {
        Formulation::Auto if dense_gram <= options.auto_dense_limit => Formulation::Paper,
        Formulation::Auto => Formulation::Structured,
        f => f,
    };
    if formulation == Formulation::Paper && dense_gram > options.max_dense_gram {
        return Err(CertifyError::bad(
            "formulation",
            format!(
                "the paper's dense formulation needs a {dense_gram} x {dense_gram} Gram matrix here \
                 (limit {}; memory grows like its 4th power): use --formulation structured",
                options.max_dense_gram
            ),
        ));
    }
    Ok(InputPlan {
        formulation,
        d_p,
        d_r,
        lhat_deg,
        basis_len,
    })
}

/// Decides whether G(t0, theta) is connected for every theta in Omega (module docs).
pub fn certify(
    scenario: &Scenario,
    options: &CertifyOptions,
) -> Result<CertificateReport, CertifyError> {
    certify_observed(scenario, options, &|_| {})
}

/// [`certify`], telling `stage` what it starts (sampling, level 0, the hierarchy) for a
/// progress display (`certifier_node certify` draws it; the node logs it).
///
/// The checks (sizes, Omega inside the bounds), then the certificate on the normalised data
/// when the scenario can be normalised, else on the data as given.
pub fn certify_observed(
    scenario: &Scenario,
    options: &CertifyOptions,
    stage: &dyn Fn(&str),
) -> Result<CertificateReport, CertifyError> {
    check_input(scenario, options)?;
    let mut notes: Vec<String> = omega_in_bounds(scenario)?.into_iter().collect();
    match normalised_or_note(scenario, &mut notes) {
        None => certify_as_given(scenario, options, stage, notes),
        Some(norm) => certify_normalised(scenario, &norm, options, stage, notes),
    }
}

/// The scenario rewritten exactly (module [`normalise`]: bounds onto [-1, 1]^r, weights and
/// constraints by powers of two), so that the absolute tolerances meet every scenario at the
/// same scale; None when it needs no rewriting, or, with a note, when it cannot be rewritten
/// (the tolerances are then absolute).
fn normalised_or_note(
    scenario: &Scenario,
    notes: &mut Vec<String>,
) -> Option<normalise::Normalised> {
    normalise::Normalised::of(scenario).unwrap_or_else(|why| {
        notes.push(format!(
            "the data could not be normalised ({why}): the tolerances are absolute"
        ));
        None
    })
}

/// [`certify_as_given`] on the normalised data, with `certify_tol` and `witness_tol` scaled
/// by its 2^e (relative to the smallest weight's size), reported in the scenario's units
/// ([`in_scenario_units`]) with the tolerances as asked.
fn certify_normalised(
    scenario: &Scenario,
    norm: &normalise::Normalised,
    options: &CertifyOptions,
    stage: &dyn Fn(&str),
    notes: Vec<String>,
) -> Result<CertificateReport, CertifyError> {
    let scaled = 2f64.powi(norm.tolerance_exponent);
    let relative = CertifyOptions {
        certify_tol: options.certify_tol * scaled,
        witness_tol: options.witness_tol * scaled,
        ..options.clone()
    };
    let mut report = certify_as_given(&norm.scenario, &relative, stage, notes)?;
    report.tolerances = Tolerances::of(options);
    Ok(in_scenario_units(scenario, norm, report))
}

/// The report of the normalised scenario in the scenario's own units (module
/// [`normalise`]): bounds times 2^e (lower bounds rounded down), thetas mapped back, and the
/// witness proven again on the scenario's texts at the point reported (else the answer is
/// not a refutation).
pub(crate) fn in_scenario_units(
    scenario: &Scenario,
    norm: &normalise::Normalised,
    mut r: CertificateReport,
) -> CertificateReport {
    let lower = |v: Option<f64>| v.map(|x| norm.lower_bound(x));
    r.lambda_lower_bound = lower(r.lambda_lower_bound);
    r.lambda2_lower_bound = lower(r.lambda2_lower_bound);
    r.c_star_verified = lower(r.c_star_verified);
    r.c_star = r.c_star.map(|x| norm.value(x));
    r.lambda_upper_bound = norm.value(r.lambda_upper_bound);
    r.lambda2_upper_bound = r.lambda2_upper_bound.map(|x| norm.value(x));
    r.gap = r.lambda_lower_bound.map(|lb| r.lambda_upper_bound - lb);
    r.lambda_upper_theta = norm.to_theta(&r.lambda_upper_theta);
    let summary = &norm.summary;
    r.notes.push(format!(
        "normalised data: weights divided by 2^{}, theta = c + h phi with c = {:?}, h = {:?} (phi in [-1, 1]^r), constraints divided by 2^{:?}; bounds and thetas are reported in the scenario's units, certify_tol and witness_tol applied to the normalised data times 2^{} (relative to the smallest weight's size)",
        summary.weight_exponent, summary.theta_centre, summary.theta_half_width, summary.constraint_exponents, summary.tolerance_exponent
    ));
    if let Some(phi) = r.witness_theta.take() {
        let candidate = sampling::Minimum {
            theta: norm.to_theta_inward(&phi),
            value: norm.value(r.witness_lambda.unwrap_or(0.0)),
            evaluations: 0,
        };
        match proven_witness(scenario, candidate, &mut r.notes) {
            Some(w) => {
                r.witness_theta = Some(w.min.theta);
                r.witness_lambda = Some(w.min.value);
                r.witness_lambda_bound = Some(w.proof.lambda_bound);
            }
            None => {
                r.witness_lambda = None;
                r.witness_lambda_bound = None;
                if r.verdict == Verdict::Refuted {
                    r.verdict = Verdict::Inconclusive;
                    r.certified = false;
                }
            }
        }
    }
    r.normalisation = Some(summary.clone());
    r
}

/// [`certify_observed`] on the data as it is (normalised or not), after the checks: plan the
/// formulation, let the concavity cells answer where they decide alone, sample Omega for a
/// witness, solve level 0 (Theorem 1's eq. 12 and/or the margin program, Lemma 3 with
/// P = I/2), climb the hierarchy while the answer is open, decide, report.
pub(crate) fn certify_as_given(
    scenario: &Scenario,
    options: &CertifyOptions,
    stage: &dyn Fn(&str),
    mut notes: Vec<String>,
) -> Result<CertificateReport, CertifyError> {
    let plan = check_input(scenario, options)?;
    notes.extend(odd_degree_note(scenario, options, &plan));
    let ground = options
        .ground_node
        .unwrap_or_else(|| default_ground_node(scenario));
    let setup = Setup {
        scenario,
        options,
        plan,
        ground,
    };
    if let Some(report) = cells_instead_of_sdp(&setup, stage, &mut notes) {
        return Ok(report);
    }
    let sampled = sample_for_witness(&setup, stage, &mut notes);
    if let Some(report) = instead_of_a_large_level0(&setup, &sampled, stage, &mut notes) {
        return Ok(report);
    }
    let clock = Clock::start();
    stage(&format!("level 0: the {} SDPs", plan.formulation.name()));
    let (d_p, d_r) = (plan.d_p, plan.d_r);
    let level0 = solve_level0(scenario, options, plan.formulation, ground, d_p, d_r)?;
    let (hierarchy, ladder) =
        climb_hierarchy(&setup, &level0, &sampled, clock.wall, stage, &mut notes)?;
    let beside = (setup.grounded() && options.lambda2_cells && sampled.witness.is_none())
        .then(|| lambda2_beside(scenario, &mut notes))
        .flatten();
    let seconds = clock.elapsed();
    let decision = decide_verdict(&setup, &level0, &ladder, &sampled, beside, &mut notes);
    explain_verdict(&setup, &sampled, &decision, &mut notes);
    Ok(report_of(
        &setup, &level0, sampled, hierarchy, decision, seconds, notes,
    ))
}

/// What every stage of [`certify_as_given`] reads: the input, its plan, the ground node.
struct Setup<'a> {
    scenario: &'a Scenario,
    options: &'a CertifyOptions,
    plan: InputPlan,
    /// The node the grounded Laplacian L_g drops (0-based).
    ground: usize,
}

impl Setup<'_> {
    /// The structured formulation on L_g: M^T L M > 0 (eq. 5-6 with P = I/2) holds iff the
    /// grounded Laplacian is positive definite, which keeps the graph's sparsity.
    fn grounded(&self) -> bool {
        self.plan.formulation == Formulation::Structured
            && self.options.structured_margin == StructuredMargin::Grounded
    }

    fn tol(&self) -> f64 {
        self.options.certify_tol
    }
}

/// Theorem 1 in Gram space (eq. 12) subtracts c phi^T phi I: when deg H (eq. 9) is odd and
/// comes from P L_hat alone, H's top-degree diagonal Gram entries are forced to 0, so c*
/// cannot exceed 0 whatever the graph. A note says which r_degree lifts that.
fn odd_degree_note(
    scenario: &Scenario,
    options: &CertifyOptions,
    plan: &InputPlan,
) -> Option<String> {
    let constraints = &scenario.constraints;
    let top_from_p = plan.lhat_deg + 2 * plan.d_p;
    let top_from_r = constraints
        .iter()
        .map(|s| 2 * plan.d_r + s.degree())
        .max()
        .unwrap_or(0);
    let forced = plan.formulation == Formulation::Paper
        && options.c_space == CSpace::Gram
        && top_from_p % 2 == 1
        && top_from_p > top_from_r;
    forced.then(|| {
        format!(
            "deg H = {top_from_p} is odd and comes from P L_hat alone: its degree-{} Gram diagonal \
             is forced to 0, so the Gram-space c* cannot exceed 0; raise r_degree to {}",
            top_from_p + 1,
            top_from_p + 1 - constraints.iter().map(|s| s.degree()).min().unwrap_or(0)
        )
    })
}

/// The concavity cells (module [`cells`]) answer before any SDP where they apply: for
/// `--margin lambda2` always (a verified bound on lambda_2 itself, Lemma 1), for the
/// grounded margin when its level-0 SDP would need more than [`CELLS_FIRST_BYTES`]. Their
/// report when they certify; else why not joins `notes` and the SDPs run.
fn cells_instead_of_sdp(
    setup: &Setup,
    stage: &dyn Fn(&str),
    notes: &mut Vec<String>,
) -> Option<CertificateReport> {
    let Setup {
        scenario, options, ..
    } = *setup;
    if setup.plan.formulation == Formulation::Structured
        && options.structured_margin == StructuredMargin::Lambda2
        && options.lambda2_cells
    {
        match cells_first(scenario, options, stage, notes) {
            Ok(report) => return Some(report),
            Err(why) => notes.push(format!("{why}: the lifted program")),
        }
    }
    if !(setup.grounded() && options.lambda2_cells) {
        return None;
    }
    let lg = reduced_laplacian(scenario, BasisKind::Grounded { node: setup.ground });
    let dims = grounded_level0_dims(&lg, scenario, options, setup.plan.d_r);
    let need = memory::estimated_bytes(&dims);
    if need <= CELLS_FIRST_BYTES {
        return None;
    }
    match cells_first(scenario, options, stage, notes) {
        Ok(mut report) => {
            report.notes.push(format!(
                "the grounded margin SDP would need about {} (estimate, module memory): lambda_2 by concavity answered first, no SDP",
                memory::human(need)
            ));
            Some(report)
        }
        Err(why) => {
            notes.push(format!(
                "the grounded margin SDP is estimated at {}: {why}",
                memory::human(need)
            ));
            None
        }
    }
}

/// What sampling Omega found (module [`sampling`]).
struct Sampled {
    /// The smallest sampled lambda_2 (the verdict's quantity): an upper bound on its
    /// minimum over Omega.
    lambda2: sampling::Minimum,
    /// The smallest sampled value of the margin's quantity: an upper bound on the margin.
    upper: sampling::Minimum,
    /// A theta in Omega where L(theta) is proven not positive on the complement of 1.
    witness: Option<Witness>,
    seconds: f64,
}

/// Samples Omega before any SDP: a proven witness refutes (Lemma 1: lambda_2 <= 0 there) and
/// spares the hierarchy; the smallest sampled margin is the upper bound that the certified
/// lower bound meets or not.
fn sample_for_witness(setup: &Setup, stage: &dyn Fn(&str), notes: &mut Vec<String>) -> Sampled {
    let Setup {
        scenario,
        options,
        ground,
        ..
    } = *setup;
    let t_sample = Instant::now();
    let lhat_grounded = setup
        .grounded()
        .then(|| reduced_laplacian(scenario, BasisKind::Grounded { node: ground }));
    let budget = options
        .search
        .unwrap_or_else(|| SearchBudget::for_size(scenario.n_agents()));
    stage(&format!(
        "sampling Omega ({} points, {} refined)",
        budget.samples, budget.starts
    ));
    let (verdict_min, upper) = sample_omega(scenario, budget, lhat_grounded.as_ref(), ground);
    let seconds = t_sample.elapsed().as_secs_f64();
    let witness = witness_of(scenario, &verdict_min, options.witness_tol, notes);
    Sampled {
        lambda2: verdict_min,
        upper,
        witness,
        seconds,
    }
}

/// Wall clock and the thread's CPU time from level 0 on (`solve_seconds`,
/// `solve_cpu_seconds`).
struct Clock {
    wall: Instant,
    cpu: f64,
}

impl Clock {
    fn start() -> Self {
        let wall = Instant::now();
        let cpu = sdp::thread_cpu_seconds();
        Clock { wall, cpu }
    }

    /// (wall seconds, CPU seconds) since [`Clock::start`].
    fn elapsed(&self) -> (f64, f64) {
        let wall = self.wall.elapsed().as_secs_f64();
        (wall, sdp::thread_cpu_seconds() - self.cpu)
    }
}

/// Theorem 1's verified c* > tol (eq. 12), in the paper formulation.
fn theorem1_certified(setup: &Setup, level0: &Level0) -> bool {
    setup.plan.formulation == Formulation::Paper
        && accepted(&level0.main.sol, &level0.main.ver, setup.tol())
}

/// Level 0's margin program: the paper formulation's separate one, else the main SDP.
fn level0_margin(level0: &Level0) -> &Solved {
    level0.margin.as_ref().unwrap_or(&level0.main)
}

/// Level 0's restriction of the margin program, where the hierarchy starts.
fn level0_rung(setup: &Setup) -> escalation::Rung {
    let structured = setup.plan.formulation == Formulation::Structured;
    escalation::Rung {
        half_r: setup.plan.d_r,
        term_sparsity: structured && setup.options.term_sparsity,
        structured,
        layout: match setup.plan.formulation {
            Formulation::Paper => Sparsity::Dense,
            _ => setup.options.sparsity,
        },
    }
}

/// The hierarchy's rungs (module [`escalation`]): none after a witness or without a time
/// budget; when level 0 decided, or no certificate can exist (the sampled value is <= tol),
/// only the same-degree rungs, and only while the bound may be a sparsity restriction's loss.
fn rungs_to_try(
    setup: &Setup,
    level0: &Level0,
    sampled: &Sampled,
    rung0: escalation::Rung,
) -> Vec<escalation::Rung> {
    let (options, tol, d_r) = (setup.options, setup.tol(), setup.plan.d_r);
    let margin0 = level0_margin(level0);
    let certified0 = theorem1_certified(setup, level0) || accepted(&margin0.sol, &margin0.ver, tol);
    let loose = gap_is_loose(margin_bound(margin0, &mut Vec::new()), sampled.upper.value);
    // The lifted program has one layout (cliques).
    let dense_gram = (setup.scenario.n_agents() - 1) * setup.plan.basis_len;
    let dense_ok = dense_gram <= options.auto_dense_limit && level0.tree.is_none();
    let mut rungs = escalation::rungs(rung0, dense_ok);
    if sampled.witness.is_some() || options.escalation_seconds <= 0.0 {
        rungs.clear();
    } else if certified0 || sampled.upper.value <= tol {
        rungs.retain(|r| r.half_r == d_r && loose);
    }
    rungs
}

/// Level 0's rung and the rungs above it that the hierarchy solved, in order.
struct Ladder {
    rung0: escalation::Rung,
    rungs: Vec<escalation::Rung>,
    solved: Vec<Solved>,
}

/// The hierarchy while the answer is open: margin programs (Lemma 3 with P = I/2) with fewer
/// restrictions or multipliers R_i of higher degree, within `escalation_seconds` of
/// `started`. Stops at a certificate whose bound meets the sampled value, or at the last rung
/// of level 0's degree (raising it for a tighter bound alone is not worth the time).
fn climb_hierarchy(
    setup: &Setup,
    level0: &Level0,
    sampled: &Sampled,
    started: Instant,
    stage: &dyn Fn(&str),
    notes: &mut Vec<String>,
) -> Result<(Vec<escalation::RungReport>, Ladder), CertifyError> {
    let (options, tol, d_r) = (setup.options, setup.tol(), setup.plan.d_r);
    let rung0 = level0_rung(setup);
    let rungs = rungs_to_try(setup, level0, sampled, rung0);
    if !rungs.is_empty() {
        stage(&format!(
            "hierarchy: up to {} more margin programs within {} s",
            rungs.len(),
            options.escalation_seconds
        ));
    }
    let program = escalation::MarginProgram {
        lhat: &level0.margin_lhat,
        rounding: level0.margin_rounding.as_ref(),
        tree: level0.tree.as_ref(),
        constraints: &setup.scenario.constraints,
        bounds: &setup.scenario.bounds,
        solver: &options.solver,
        tol,
        max_dense_gram: options.max_dense_gram,
    };
    let upper = sampled.upper.value;
    let last = (level0_margin(level0).sol.seconds, rung0);
    let budget = options.escalation_seconds;
    let (hierarchy, solved) =
        escalation::climb(&program, &rungs, last, started, budget, |k, s| {
            accepted(&s.sol, &s.ver, tol)
                && (!gap_is_loose(margin_bound(s, &mut Vec::new()), upper)
                    || rungs.get(k + 1).is_none_or(|next| next.half_r > d_r))
        })?;
    if !hierarchy.is_empty() {
        notes.push(hierarchy_note(rung0, &rungs, &hierarchy));
    }
    let ladder = Ladder {
        rung0,
        rungs,
        solved,
    };
    Ok((hierarchy, ladder))
}

/// The verdict and the bounds it reports.
struct Decision<'a> {
    /// The margin program with the largest verified bound (every one is a valid bound).
    best: &'a Solved,
    best_rung: escalation::Rung,
    /// The deciding SDP: Theorem 1 in the paper formulation, `best` otherwise.
    main: &'a Solved,
    /// Which verified program certified (empty: none did).
    certified_by: String,
    certified: bool,
    verdict: Verdict,
    lambda_lower_bound: Option<f64>,
    lambda2_lower_bound: Option<f64>,
    lambda2_source: &'static str,
    /// lambda_2 by concavity beside a grounded margin.
    beside: Option<cells::CellsBound>,
}

/// The verdict: certified by Theorem 1 (eq. 12), by the best margin program (Lemma 3 with
/// P = I/2: lambda_min(M^T L M) > 0 on Omega is (6)) or by lambda_2's concavity cells; refuted
/// by a proven witness; both at once is a contradiction (inconclusive).
fn decide_verdict<'a>(
    setup: &Setup,
    level0: &'a Level0,
    ladder: &'a Ladder,
    sampled: &Sampled,
    beside: Option<cells::CellsBound>,
    notes: &mut Vec<String>,
) -> Decision<'a> {
    let mut candidates = vec![(level0_margin(level0), ladder.rung0)];
    candidates.extend(
        ladder
            .solved
            .iter()
            .zip(&ladder.rungs)
            .map(|(s, r)| (s, *r)),
    );
    let (best, best_rung) = best_margin(&candidates);
    let theorem1 = theorem1_certified(setup, level0);
    let certified_by = certified_by_text(
        (setup.tol(), theorem1),
        level0.margin_symbol,
        (best, best_rung),
        &candidates,
        beside.as_ref(),
    );
    let certified_sdp = !certified_by.is_empty();
    if setup.plan.formulation == Formulation::Paper && !theorem1 && certified_sdp {
        notes.push(
            "Theorem 1's c* did not certify, the verified margin did: lambda_min(M^T L M) > 0 on Omega is (6) with P = I/2 (Lemma 3)"
                .to_string(),
        );
    }
    let (certified, verdict) = decide(certified_sdp, &sampled.witness, notes);
    let lambda_lower_bound = margin_bound(best, notes);
    let (lambda2_lower_bound, lambda2_source) =
        lambda2_bound(setup.grounded(), lambda_lower_bound, beside.as_ref());
    let main = match setup.plan.formulation {
        Formulation::Paper => &level0.main,
        _ => best,
    };
    Decision {
        best,
        best_rung,
        main,
        certified_by,
        certified,
        verdict,
        lambda_lower_bound,
        lambda2_lower_bound,
        lambda2_source,
        beside,
    }
}

/// `certified_by`: Theorem 1 when its c* certifies; else the best bound's margin program when
/// it certifies, else the first that does (`candidates[0]` is level 0's); else lambda_2 by
/// concavity beside a grounded margin; else empty.
fn certified_by_text(
    (tol, theorem1): (f64, bool),
    margin_symbol: &str,
    best: (&Solved, escalation::Rung),
    candidates: &[(&Solved, escalation::Rung)],
    beside: Option<&cells::CellsBound>,
) -> String {
    if theorem1 {
        return "Theorem 1 (eq. 12): verified c* > tol".to_string();
    }
    let rung0 = candidates[0].1;
    let by_margin = std::iter::once(&best)
        .chain(candidates)
        .find(|(s, _)| accepted(&s.sol, &s.ver, tol));
    match (by_margin, beside) {
        (Some((_, rung)), _) => format!(
            "the margin program (Lemma 3 with P = I/2): verified lower bound on {} > tol, {}{}",
            margin_symbol,
            rung.describe(),
            if *rung == rung0 { "" } else { " (raised by the hierarchy)" }
        ),
        (None, Some(b)) if b.lower > tol => {
            "lambda_2 by concavity (module cells): verified lower bound on lambda_2 > tol, beside a grounded margin that did not certify".to_string()
        }
        _ => String::new(),
    }
}

/// `lambda2_lower_bound` and its source: the concavity cells when at least as good, else
/// Cauchy interlacing (lambda_1(L_g) <= lambda_2(L) whenever lambda_2 >= 0) from a positive
/// grounded margin, else the margin itself when it bounds lambda_2 (not grounded).
fn lambda2_bound(
    grounded: bool,
    lambda_lower_bound: Option<f64>,
    beside: Option<&cells::CellsBound>,
) -> (Option<f64>, &'static str) {
    let interlaced = lambda_lower_bound.filter(|v| grounded && *v > 0.0);
    match (beside, interlaced) {
        (Some(b), i) if i.is_none_or(|i| b.lower >= i) => {
            (Some(b.lower), "concavity cells (module cells)")
        }
        (_, Some(i)) => (Some(i), "interlacing: lambda_min(L_g) <= lambda_2"),
        _ if grounded => (None, "none (the grounded margin is not positive)"),
        _ => (lambda_lower_bound, "the margin itself"),
    }
}

/// The notes that explain the verdict's numbers: a certified bound above the sampled value
/// (numerical trouble), why the deciding SDP did not certify, interlacing, removed Gram rows.
fn explain_verdict(setup: &Setup, sampled: &Sampled, d: &Decision, notes: &mut Vec<String>) {
    let (tol, upper) = (setup.tol(), sampled.upper.value);
    if let Some(lb) = d.lambda_lower_bound {
        if lb > upper + BOUND_CONSISTENCY_RTOL * (1.0 + upper.abs()) {
            notes.push(format!(
                "inconsistent: certified lower bound {lb} exceeds sampled value {upper} (numerical trouble)"
            ));
        }
    }
    let main = d.main;
    if !main.sol.has_point() {
        notes.push(format!("deciding SDP returned {:?}", main.sol.status));
    } else if d.certified_by.is_empty() {
        if let Some(v) = &main.ver {
            notes.push(format!(
                "not certified: verified c* = {:.3e} <= {:e} (status {:?})",
                v.verified, tol, main.sol.status
            ));
            notes.extend(rounding_note(v, tol));
        }
    }
    if setup.grounded() && d.lambda_lower_bound.is_some_and(|v| v > 0.0) {
        notes.push(
            "lambda_min(L_g) <= lambda_2(L) by interlacing, so the grounded margin also bounds lambda_2 from below"
                .to_string(),
        );
    }
    if main.built.gram.removed_rows > 0 {
        notes.push(format!(
            "{} identically zero Gram rows removed",
            main.built.gram.removed_rows
        ));
    }
}

/// The report: the verdict, the deciding SDP's and the best margin program's figures, the
/// sampled upper bound and witness, the hierarchy, timings and notes.
fn report_of(
    setup: &Setup,
    level0: &Level0,
    sampled: Sampled,
    hierarchy: Vec<escalation::RungReport>,
    d: Decision,
    (solve_seconds, solve_cpu_seconds): (f64, f64),
    notes: Vec<String>,
) -> CertificateReport {
    let Setup {
        scenario,
        options,
        plan,
        ground,
    } = *setup;
    let (main, best, upper, witness) = (d.main, d.best, sampled.upper, sampled.witness);
    let margin_report = level0.margin.is_some().then_some(best);
    CertificateReport {
        scenario: scenario.name.clone(),
        n_agents: scenario.n_agents(),
        n_params: scenario.n_params(),
        certified: d.certified,
        verdict: d.verdict,
        certified_by: d.certified_by,
        formulation: plan.formulation.name().to_string(),
        basis: level0.basis_text.clone(),
        c_subtracted: level0.c_text.clone(),
        structure: structure_text(plan.formulation, options, &level0.main.built.gram),
        ground_node: setup.grounded().then_some(ground + 1),
        c_star: main.ver.as_ref().map(|v| v.raw),
        c_star_verified: main.ver.as_ref().map(|v| v.verified),
        lambda_lower_bound: d.lambda_lower_bound,
        lambda_upper_bound: upper.value,
        gap: d.lambda_lower_bound.map(|lb| upper.value - lb),
        lambda_upper_theta: upper.theta,
        margin_quantity: level0.margin_quantity.clone(),
        lambda2_lower_bound: d.lambda2_lower_bound,
        lambda2_upper_bound: d.beside.as_ref().map(|b| b.upper),
        lambda2_source: d.lambda2_source.to_string(),
        witness_theta: witness.as_ref().map(|w| w.min.theta.clone()),
        witness_lambda: witness.as_ref().map(|w| w.min.value),
        witness_lambda_bound: witness.as_ref().map(|w| w.proof.lambda_bound),
        solver_status: main.sol.status_text(),
        margin_solver_status: best.sol.status_text(),
        sdp_size: main.sol.size.clone(),
        margin_sdp_size: margin_report.map(|g| g.sol.size.clone()),
        solve_seconds,
        solve_cpu_seconds,
        sampling_seconds: sampled.seconds,
        iterations: main.sol.iterations,
        p_degree: 2 * plan.d_p,
        r_degree: 2 * plan.d_r,
        margin_r_degree: 2 * d.best_rung.half_r,
        gram_half_degree: main.built.d_h,
        verification: main.ver.clone(),
        margin_verification: margin_report.and_then(|g| g.ver.clone()),
        hierarchy,
        tolerances: Tolerances::of(options),
        normalisation: None,
        notes,
    }
}

/// Every check of the certifier (the sampling, the SDP verification's bounds on the box,
/// the witness's membership) assumes Omega inside `uncertainty.bounds` (module [`omega`]):
/// a scenario whose Omega provably leaves the box is refused, naming the constraints; one
/// where it is neither proven nor refuted gets a note (its answers are about Omega within
/// the bounds).
pub(crate) fn omega_in_bounds(scenario: &Scenario) -> Result<Option<String>, CertifyError> {
    match omega::containment(scenario) {
        omega::Containment::Proven(_) => Ok(None),
        omega::Containment::Unproven(why) => Ok(Some(format!(
            "{why}; every answer is about the part of Omega inside the bounds"
        ))),
        omega::Containment::Refuted(why) => Err(CertifyError::bad("uncertainty.constraints", why)),
    }
}

/// `--margin lambda2` by the concavity cells (module [`cells`]): the whole answer when the
/// scenario fits (affine weights, Omega a ball or a box) and the verified bound certifies;
/// else why not, for the notes of the lifted program that runs instead.
pub(crate) fn cells_first(
    scenario: &Scenario,
    options: &CertifyOptions,
    stage: &dyn Fn(&str),
    notes: &[String],
) -> Result<CertificateReport, String> {
    let case = cells::AffineCase::of(scenario)
        .map_err(|why| format!("lambda_2 by concavity does not apply ({why})"))?;
    stage("lambda_2 by concavity over Omega's boundary cells");
    let start = Instant::now();
    let cpu_start = sdp::thread_cpu_seconds();
    let b = cells::lambda2_by_cells(&case, cells::DEFAULT_REL_GAP).ok_or_else(|| {
        "lambda_2 by concavity: a vertex value is <= 0 (no positive margin)".to_string()
    })?;
    let tol = options.certify_tol;
    if !(b.converged && b.lower > tol) {
        return Err(format!(
            "lambda_2 by concavity gave {:.6e} (upper {:.6e}, {} vertices{}): not a certificate",
            b.lower,
            b.upper,
            b.vertices,
            if b.converged {
                ""
            } else {
                ", stopped at the vertex limit"
            }
        ));
    }
    let seconds = start.elapsed().as_secs_f64();
    let cpu = sdp::thread_cpu_seconds() - cpu_start;
    let mut report = cells_report(scenario, options, b, seconds, cpu);
    report.notes.extend_from_slice(notes);
    Ok(report)
}

/// The concavity cells beside a grounded margin (`lambda2_lower_bound`), when they apply;
/// a note either way.
pub(crate) fn lambda2_beside(
    scenario: &Scenario,
    notes: &mut Vec<String>,
) -> Option<cells::CellsBound> {
    let case = match cells::AffineCase::of(scenario) {
        Ok(case) => case,
        Err(why) => {
            notes.push(format!(
                "lambda_2 by concavity does not apply ({why}): lambda2_lower_bound from interlacing"
            ));
            return None;
        }
    };
    let t = Instant::now();
    let b = cells::lambda2_by_cells(&case, cells::DEFAULT_REL_GAP)?;
    notes.push(format!(
        "lambda_2 beside the grounded margin, by concavity: >= {:.6e} (vertices up to {:.6e}; {} vertices, {} cells, {:.3} s)",
        b.lower,
        b.upper,
        b.vertices,
        b.cells,
        t.elapsed().as_secs_f64()
    ));
    Some(b)
}

pub(crate) fn cells_report(
    scenario: &Scenario,
    options: &CertifyOptions,
    b: cells::CellsBound,
    seconds: f64,
    cpu: f64,
) -> CertificateReport {
    let notes = vec![format!(
        "no SDP and no sampling: concavity of lambda_2 in theta (affine weights) puts its minimum on Omega's vertices or sphere; {} vertices checked (largest payment {:.1e}), {} cells (largest loss delta {:.1e})",
        b.vertices, b.max_check_slack, b.cells, b.max_delta
    )];
    CertificateReport {
        certified: true,
        verdict: Verdict::Certified,
        certified_by: "lambda_2 by concavity (module cells): verified lower bound on lambda_2 > tol".to_string(),
        formulation: "cells".to_string(),
        basis: "none: L(theta) at the cells' vertices".to_string(),
        structure: b.description,
        c_star_verified: Some(b.lower),
        lambda_lower_bound: Some(b.lower),
        lambda_upper_bound: b.upper,
        gap: Some(b.upper - b.lower),
        lambda_upper_theta: b.upper_theta,
        margin_quantity: "min over Omega of the smallest eigenvalue of L on the complement of 1 (lambda_2), by concavity".to_string(),
        lambda2_lower_bound: Some(b.lower),
        lambda2_source: "the margin itself (concavity cells)".to_string(),
        solve_seconds: seconds,
        solve_cpu_seconds: cpu,
        notes,
        ..report_without_sdp(scenario, options)
    }
}

/// The fields of a report that no SDP answered (cells, floors, a refutation at scale).
fn report_without_sdp(scenario: &Scenario, options: &CertifyOptions) -> CertificateReport {
    CertificateReport {
        scenario: scenario.name.clone(),
        n_agents: scenario.n_agents(),
        n_params: scenario.n_params(),
        certified: false,
        verdict: Verdict::Inconclusive,
        certified_by: String::new(),
        formulation: String::new(),
        basis: String::new(),
        c_subtracted: "none (no SDP)".to_string(),
        structure: String::new(),
        ground_node: None,
        c_star: None,
        c_star_verified: None,
        lambda_lower_bound: None,
        lambda_upper_bound: f64::NAN,
        gap: None,
        lambda_upper_theta: Vec::new(),
        margin_quantity: String::new(),
        lambda2_lower_bound: None,
        lambda2_upper_bound: None,
        lambda2_source: String::new(),
        witness_theta: None,
        witness_lambda: None,
        witness_lambda_bound: None,
        solver_status: "none (no SDP)".to_string(),
        margin_solver_status: "none (no SDP)".to_string(),
        sdp_size: SdpSize::default(),
        margin_sdp_size: None,
        solve_seconds: 0.0,
        solve_cpu_seconds: 0.0,
        sampling_seconds: 0.0,
        iterations: 0,
        p_degree: 0,
        r_degree: 0,
        margin_r_degree: 0,
        gram_half_degree: 0,
        verification: None,
        margin_verification: None,
        hierarchy: Vec::new(),
        tolerances: Tolerances::of(options),
        normalisation: None,
        notes: Vec::new(),
    }
}

/// Level 0's estimated peak memory (module [`memory`]) for the plan of `setup`, before it
/// is built: the dense Gram block of the paper formulation, the grounded margin's cliques,
/// or the lifted lambda_2 program's blocks.
fn level0_estimate(setup: &Setup) -> u64 {
    let Setup {
        scenario,
        options,
        plan,
        ground,
    } = *setup;
    let dims = match (plan.formulation, options.structured_margin) {
        (Formulation::Structured, StructuredMargin::Grounded) => {
            let lg = reduced_laplacian(scenario, BasisKind::Grounded { node: ground });
            grounded_level0_dims(&lg, scenario, options, plan.d_r)
        }
        (Formulation::Structured, StructuredMargin::Lambda2) => {
            let laplacian = basis::laplacian_poly(scenario);
            let order: Vec<usize> = (0..scenario.n_agents()).collect();
            let tree = lifted::MeanLift::balanced(&order);
            lifted::lifted_dims(&laplacian, &tree, &scenario.constraints, plan.d_r)
        }
        _ => vec![(scenario.n_agents() - 1) * plan.basis_len],
    };
    memory::estimated_bytes(&dims)
}

/// Where level 0 would need more than [`CELLS_FIRST_BYTES`], what answers without it: a
/// proven witness refutes on its own (the SDP could only say how negative the margin is),
/// and the weights' floors (module [`floors`]) certify when they suffice. `None`: level 0
/// runs (its memory guard refuses what the machine cannot hold).
fn instead_of_a_large_level0(
    setup: &Setup,
    sampled: &Sampled,
    stage: &dyn Fn(&str),
    notes: &mut Vec<String>,
) -> Option<CertificateReport> {
    let need = level0_estimate(setup);
    if need <= CELLS_FIRST_BYTES {
        return None;
    }
    let level0 = format!("level 0's SDP, estimated at {}", memory::human(need));
    if let Some(w) = &sampled.witness {
        notes.push(format!(
            "{level0}, is not solved: the witness proves the refutation, the SDP would only bound how negative the margin is"
        ));
        return Some(refuted_without_sdp(setup, sampled, w, notes));
    }
    if !setup.options.lambda2_cells {
        return None;
    }
    stage("lambda_2 from the weights' floors over the bounds");
    match floors_report(setup, sampled, notes) {
        Ok(report) => Some(report),
        Err(why) => {
            notes.push(format!("{why}; {level0}, runs"));
            None
        }
    }
}

fn refuted_without_sdp(
    setup: &Setup,
    sampled: &Sampled,
    w: &Witness,
    notes: &[String],
) -> CertificateReport {
    CertificateReport {
        verdict: Verdict::Refuted,
        formulation: setup.plan.formulation.name().to_string(),
        lambda_upper_bound: sampled.lambda2.value,
        lambda_upper_theta: sampled.lambda2.theta.clone(),
        margin_quantity: "min over Omega of the smallest eigenvalue of L on the complement of 1 (lambda_2), sampled".to_string(),
        lambda2_source: "none (refuted: lambda_2 <= 0 at the witness)".to_string(),
        witness_theta: Some(w.min.theta.clone()),
        witness_lambda: Some(w.min.value),
        witness_lambda_bound: Some(w.proof.lambda_bound),
        sampling_seconds: sampled.seconds,
        notes: notes.to_vec(),
        ..report_without_sdp(setup.scenario, setup.options)
    }
}

/// The floors' certificate (module [`floors`]) with the sampled upper bound, or why not.
fn floors_report(
    setup: &Setup,
    sampled: &Sampled,
    notes: &[String],
) -> Result<CertificateReport, String> {
    let (scenario, tol) = (setup.scenario, setup.tol());
    let start = Instant::now();
    let cpu_start = sdp::thread_cpu_seconds();
    let (b, smallest) = floors::lambda2_by_floors(scenario)
        .map_err(|why| format!("lambda_2 from the weights' floors does not apply ({why})"))?
        .ok_or("lambda_2 from the weights' floors: L(floors) has no positive lambda_2")?;
    if b.lower <= tol {
        return Err(format!(
            "lambda_2 from the weights' floors gave {:.6e} (smallest floor {smallest:.6e}): not a certificate",
            b.lower
        ));
    }
    let upper = &sampled.lambda2;
    let mut all_notes = notes.to_vec();
    all_notes.push(format!(
        "no SDP: every weight is at least its interval floor over the bounds (exact rationals, smallest {smallest:.6e}), so L(theta) >= L(floors) on Omega and lambda_2(L(theta)) >= lambda_2(L(floors)), checked by a Cholesky factorisation (payment {:.1e})",
        b.max_check_slack
    ));
    Ok(CertificateReport {
        certified: true,
        verdict: Verdict::Certified,
        certified_by: "lambda_2 from the weights' floors (module floors): verified lower bound on lambda_2 > tol".to_string(),
        formulation: "floors".to_string(),
        basis: "none: L at the weights' floors".to_string(),
        structure: "one fixed Laplacian, the weights at their floors over uncertainty.bounds".to_string(),
        c_star_verified: Some(b.lower),
        lambda_lower_bound: Some(b.lower),
        lambda_upper_bound: upper.value,
        gap: Some(upper.value - b.lower),
        lambda_upper_theta: upper.theta.clone(),
        margin_quantity: "min over Omega of the smallest eigenvalue of L on the complement of 1 (lambda_2), bounded by the weights' floors".to_string(),
        lambda2_lower_bound: Some(b.lower),
        lambda2_source: "the margin itself (the weights' floors)".to_string(),
        solve_seconds: start.elapsed().as_secs_f64(),
        solve_cpu_seconds: sdp::thread_cpu_seconds() - cpu_start,
        sampling_seconds: sampled.seconds,
        notes: all_notes,
        ..report_without_sdp(scenario, setup.options)
    })
}

/// Samples Omega twice when the margin is the grounded one: the witness search minimises the
/// quantity the verdict is about (lambda_min of L on the complement of 1; minimising
/// lambda_min(L_g) instead has the same sign everywhere but another landscape, and its local
/// search can stop short of a negative region), and the upper bound minimises the margin's own
/// quantity. Returns (verdict quantity's minimum, margin quantity's minimum).
pub(crate) fn sample_omega(
    scenario: &Scenario,
    budget: SearchBudget,
    grounded: Option<&SymMatPoly>,
    ground: usize,
) -> (sampling::Minimum, sampling::Minimum) {
    if scenario.n_agents() >= sampling::SPARSE_SAMPLING_MIN_N {
        return sample_omega_sparse(scenario, budget, grounded.zip(Some(ground)));
    }
    let f = |t: &[f64]| restricted_lambda(scenario, t);
    let g = grounded.map(|lg| move |t: &[f64]| grounded_lambda(lg, t));
    search_both(scenario, budget, &f, g.as_ref().map(|g| g as Objective))
}

pub(crate) type Objective<'a> = &'a dyn Fn(&[f64]) -> f64;

/// The verdict's search with `f`, and the margin's with `g` when it is another quantity.
pub(crate) fn search_both(
    scenario: &Scenario,
    budget: SearchBudget,
    f: Objective,
    g: Option<Objective>,
) -> (sampling::Minimum, sampling::Minimum) {
    let verdict_min = minimise_over_omega(scenario, f, budget);
    let upper = match g {
        None => verdict_min.clone(),
        Some(g) => minimise_over_omega(scenario, g, budget),
    };
    (verdict_min, upper)
}

/// [`sample_omega`] for large N (module `sparse_eig`): one Cholesky factor of L_g(theta)
/// (ground node `ground`) and a Lanczos iteration on its inverse per point, O(N) for the
/// ring family, where the dense eigenvalue problems were O(N^3). Each value is >= the true
/// one at that theta (a Ritz value), so the minimum stays an upper bound. Where the factor
/// fails (L_g not positive definite, so both quantities are <= 0 up to rounding) the value
/// comes from the dense eigenvalue problem up to [`sampling::DENSE_FALLBACK_MAX_N`] agents;
/// above, the verdict's quantity from the core's sparse Lanczos (a Rayleigh quotient, so a
/// value <= 0 is still a genuine witness) and the grounded one as 0 (the bound the failed
/// factor proves).
/// `grounded`: L_g's polynomial matrix and its ground node (0-based).
pub(crate) fn sample_omega_sparse(
    scenario: &Scenario,
    budget: SearchBudget,
    grounded: Option<(&SymMatPoly, usize)>,
) -> (sampling::Minimum, sampling::Minimum) {
    let n = scenario.n_agents();
    let ground = grounded.map_or_else(|| basis::default_ground_node(scenario), |(_, g)| g);
    let pairs: Vec<(usize, usize)> = scenario.edges.iter().map(|e| (e.i, e.j)).collect();
    let plan = GroundedPlan::new(n, &pairs, ground);
    let dense_ok = n <= sampling::DENSE_FALLBACK_MAX_N;
    let f = |t: &[f64]| {
        let w = scenario.weights_at(t);
        match plan.factor(&w) {
            Some(c) => c.restricted_min(),
            None if dense_ok => restricted_lambda(scenario, t),
            None => formation_core::graph::restricted_min_eigenvalue_sparse(n, &w),
        }
    };
    let g = grounded.map(|(lg, _)| {
        let plan = &plan;
        move |t: &[f64]| match plan.factor(&scenario.weights_at(t)) {
            Some(c) => c.grounded_min(),
            None if dense_ok => grounded_lambda(lg, t),
            None => 0.0,
        }
    });
    search_both(scenario, budget, &f, g.as_ref().map(|g| g as Objective))
}

/// A refutation's witness: the point the search found and what exact arithmetic proves.
#[derive(Clone, Debug)]
pub(crate) struct Witness {
    min: sampling::Minimum,
    proof: proof::Proof,
}

/// The search's candidate witness, kept only with a proof (module [`proof`]).
pub(crate) fn witness_of(
    scenario: &Scenario,
    m: &sampling::Minimum,
    witness_tol: f64,
    notes: &mut Vec<String>,
) -> Option<Witness> {
    let candidate = computed_witness(scenario, m, witness_tol, notes)?;
    proven_witness(scenario, candidate, notes)
}

/// Fractions of the way from the search's point (moved into `bounds`) to the realised theta
/// (inside Omega) at which a witness that fails its proof is tried again: a minimiser on the
/// boundary is often a rounding error outside it (the double nearest 47.98 is below 47.98),
/// and where the constraint cancels in f64 the search strays further (1e-7 below that box).
pub(crate) const WITNESS_PULLS: [f64; 7] = [0.0, 1e-9, 1e-6, 1e-3, 0.01, 0.1, 0.5];

/// The first of the candidate and its pulls towards the realised theta that has a proof;
/// else a note saying why the candidate is no proof.
pub(crate) fn proven_witness(
    scenario: &Scenario,
    candidate: sampling::Minimum,
    notes: &mut Vec<String>,
) -> Option<Witness> {
    let why = match proof::prove_witness(scenario, &candidate.theta) {
        Ok(proof) => {
            let min = candidate;
            return Some(Witness { min, proof });
        }
        Err(why) => why,
    };
    let inside = into_bounds(scenario, &candidate.theta);
    let mut tried = vec![candidate.theta.clone()];
    for f in WITNESS_PULLS {
        let theta: Vec<f64> = inside
            .iter()
            .zip(&scenario.theta)
            .map(|(w, c)| w + f * (c - w))
            .collect();
        if tried.contains(&theta) {
            continue;
        }
        tried.push(theta.clone());
        if let Ok(proof) = proof::prove_witness(scenario, &theta) {
            notes.push(format!(
                "the search's witness theta = {:?} is no proof ({why}); moved into the bounds and {f:e} of the way to the realised theta, theta = {theta:?} is",
                candidate.theta
            ));
            let min = sampling::Minimum {
                value: restricted_lambda(scenario, &theta),
                theta,
                ..candidate
            };
            return Some(Witness { min, proof });
        }
    }
    notes.push(format!(
        "the search found lambda = {:.3e} at theta = {:?}, but that is no proof ({why}), nor is any point between it and the realised theta: dropped, so the answer is not refuted",
        candidate.value, candidate.theta
    ));
    None
}

/// `theta` moved into `uncertainty.bounds` as written (each coordinate clamped to the
/// doubles within its exact interval).
pub(crate) fn into_bounds(scenario: &Scenario, theta: &[f64]) -> Vec<f64> {
    use formation_core::exact::{down, up};
    scenario
        .exact_bounds()
        .iter()
        .zip(theta)
        .map(|((lo, hi), &t)| t.clamp(up(lo), down(hi)))
        .collect()
}

/// A refutation needs a non-positive eigenvalue: a computed value in (0, witness_tol] is
/// numerically singular, not disconnected, and is reported as such (inconclusive) unless a
/// round theta next to it is exactly disconnected ([`snap_to_zero`]).
pub(crate) fn computed_witness(
    scenario: &Scenario,
    m: &sampling::Minimum,
    witness_tol: f64,
    notes: &mut Vec<String>,
) -> Option<sampling::Minimum> {
    // The sampled value is re-evaluated with the dense eigenvalue problem (one, at the
    // point found) whenever the sparse evaluation of large scenarios produced it.
    let n = scenario.n_agents();
    let recheck = (sampling::SPARSE_SAMPLING_MIN_N..=sampling::DENSE_FALLBACK_MAX_N).contains(&n)
        && m.value <= witness_tol;
    let m = &if recheck {
        sampling::Minimum {
            value: restricted_lambda(scenario, &m.theta),
            ..m.clone()
        }
    } else {
        m.clone()
    };
    if m.value <= 0.0 {
        return Some(m.clone());
    }
    if m.value <= witness_tol {
        if let Some(w) = snap_to_zero(scenario, m) {
            notes.push(format!(
                "the search ended at lambda = {:.3e}; at the round theta = {:?} next to it the weights are >= 0 and the positive ones leave the graph disconnected: lambda = 0 exactly",
                m.value, w.theta
            ));
            return Some(w);
        }
        notes.push(format!(
            "numerically singular: at theta = {:?} the smallest eigenvalue of L on the complement of 1 is {:.3e}, positive but <= witness_tol {:e}; not a refutation",
            m.theta, m.value, witness_tol
        ));
    }
    None
}

/// A theta where the search stopped at a tiny positive eigenvalue often sits a rounding
/// error away from a zero weight (a corner of a box where 1 - t1 t2 = 0, reached by
/// bisection to 1 - 1e-16): rounded to 12, 9 or 6 decimals, is it in Omega with every
/// weight non-negative and the positive-weight graph disconnected, in exact arithmetic? Then
/// lambda_2 = 0 exactly there.
pub(crate) fn snap_to_zero(
    scenario: &Scenario,
    m: &sampling::Minimum,
) -> Option<sampling::Minimum> {
    [12, 9, 6].into_iter().find_map(|digits| {
        let scale = 10f64.powi(digits);
        let theta: Vec<f64> = m
            .theta
            .iter()
            .map(|x| (x * scale).round() / scale)
            .collect();
        let exact = proof::prove_witness(scenario, &theta).is_ok_and(|p| p.disconnected);
        exact.then_some(sampling::Minimum {
            theta,
            value: 0.0,
            evaluations: m.evaluations,
        })
    })
}

pub(crate) fn decide(
    certified_sdp: bool,
    witness: &Option<Witness>,
    notes: &mut Vec<String>,
) -> (bool, Verdict) {
    match (certified_sdp, witness) {
        (true, None) => (true, Verdict::Certified),
        (false, Some(_)) => (false, Verdict::Refuted),
        (true, Some(w)) => {
            notes.push(format!(
                "contradiction: the SDP certifies but theta = {:?} gives lambda = {}; reported as inconclusive",
                w.min.theta, w.min.value
            ));
            (false, Verdict::Inconclusive)
        }
        (false, None) => (false, Verdict::Inconclusive),
    }
}

/// The verified margin of a solve, when it is a valid bound: Solved, or AlmostSolved with a
/// Gram matrix above -[`GRAM_EIGENVALUE_SLACK`] (the verification pays for the rest).
pub(crate) fn margin_bound(s: &Solved, notes: &mut Vec<String>) -> Option<f64> {
    let ok = match s.sol.status {
        SolverStatus::Solved => true,
        SolverStatus::AlmostSolved => s
            .ver
            .as_ref()
            .is_some_and(|v| v.gram_min_eigenvalue > -GRAM_EIGENVALUE_SLACK),
        _ => false,
    };
    if !ok {
        notes.push(format!(
            "margin SDP returned {:?}: no certified lower bound",
            s.sol.status
        ));
        return None;
    }
    if s.sol.status == SolverStatus::AlmostSolved {
        notes.push(
            "margin SDP ended AlmostSolved; its bound is the verified (eigenvalue-corrected) value"
                .to_string(),
        );
    }
    s.ver.as_ref().map(|v| v.verified)
}

/// The candidate with the largest verified bound (the first when none has one).
pub(crate) fn best_margin<'a>(
    candidates: &[(&'a Solved, escalation::Rung)],
) -> (&'a Solved, escalation::Rung) {
    let value = |s: &Solved| margin_bound(s, &mut Vec::new()).unwrap_or(f64::NEG_INFINITY);
    candidates.iter().copied().fold(candidates[0], |best, c| {
        if value(c.0) > value(best.0) {
            c
        } else {
            best
        }
    })
}

/// Absolute and relative slack of "the bounds meet" (the ring family meets to 1e-9).
pub const GAP_ATOL: f64 = 1e-6;
pub const GAP_RTOL: f64 = 1e-4;

pub(crate) fn gap_is_loose(lower: Option<f64>, upper: f64) -> bool {
    lower.is_none_or(|lb| upper - lb > GAP_ATOL + GAP_RTOL * upper.abs())
}

pub(crate) fn hierarchy_note(
    rung0: escalation::Rung,
    rungs: &[escalation::Rung],
    reports: &[escalation::RungReport],
) -> String {
    let tried: Vec<String> = reports
        .iter()
        .zip(rungs)
        .map(|(rep, rung)| {
            let value = rep
                .verified
                .map_or("no bound".to_string(), |v| format!("verified {v:.6}"));
            format!(
                "{}: {} ({value}, {:.2} s)",
                rung.describe(),
                rep.outcome,
                rep.seconds
            )
        })
        .collect();
    format!(
        "level 0 ({}) left it open, the hierarchy tried: {}",
        rung0.describe(),
        tried.join("; ")
    )
}

pub(crate) fn structure_text(
    formulation: Formulation,
    options: &CertifyOptions,
    g: &sos::GramInfo,
) -> String {
    if formulation == Formulation::Paper {
        return format!(
            "dense P_bar, R_bar_i and Gram matrix ({} rows), one PSD cone each",
            g.dim
        );
    }
    let layout = match options.sparsity {
        _ if options.structured_margin == StructuredMargin::Lambda2 => format!(
            "R_i restricted to the lifted pattern (L's and one triangle per mean-tree node); S = sum of {} clique blocks (largest {} rows) over a minimum-degree chordal extension of the lifted node graph, each node clique's block split by the Gram entries it uses (--sparsity does not apply)",
            g.clique_dims.len(),
            g.clique_dims.iter().copied().max().unwrap_or(0),
        ),
        Sparsity::Dense => "dense R_i and S".to_string(),
        Sparsity::Pattern => "R_i and S restricted to L_g's pattern, one sparse cone each (Clarabel's chordal decomposition)".to_string(),
        Sparsity::ChordalPattern => "R_i and S on a node-aligned chordal extension of L_g's pattern, one sparse cone each".to_string(),
        Sparsity::GramChordal | Sparsity::Cliques => format!(
            "R_i restricted to L_g's pattern; S = sum of {} clique blocks (largest {} rows){}",
            g.clique_dims.len(),
            g.clique_dims.iter().copied().max().unwrap_or(0),
            if options.sparsity == Sparsity::Cliques {
                " over a minimum-degree chordal extension of L_g's node graph, each node clique's block split by the Gram entries it uses"
            } else {
                " over a chordal extension of the Gram rows' graph"
            }
        ),
    };
    format!(
        "{layout}; term sparsity {} (level 0)",
        if options.term_sparsity {
            "on (vanishing coefficients get no free Gram entries)"
        } else {
            "off"
        }
    )
}
