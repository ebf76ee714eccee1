//! Connectivity certifier for the initial uncertain graph G(t0, theta), theta in Omega
//! (Section III.A of Han & Panagou: Lemma 2, Lemma 3, Theorem 1, eq. 5-12), on Clarabel.
//!
//! [`certify`] answers three questions for a scenario:
//! 1. the paper's certificate (Theorem 1's c*, `Formulation::Paper`), or its structured,
//!    sparse equivalent (`Formulation::Structured`, grounded Laplacian);
//! 2. a certified lower bound on the robust connectivity margin;
//! 3. a sampled upper bound on that margin and, when the graph is not robustly connected, a
//!    witness theta in Omega with its eigenvalue.
//!
//! The verdict is `certified` only from a solved SDP whose a-posteriori verified objective
//! exceeds `certify_tol`; `refuted` only with a witness; `inconclusive` otherwise. Sampling
//! never certifies. See `certifier_node/README.md` for the decisions (choice of M, where c I
//! is subtracted, the structured form) and the meaning of every reported number.
//!
//! Before anything is built, [`normalise`] rewrites the data exactly (bounds onto [-1, 1]^r,
//! weights by a power of two) so that the absolute tolerances below meet every scenario at
//! the same scale; the report is mapped back to the scenario's units.
//!
//! Pipeline modules: [`basis`] (M and L_hat, eq. 5), [`monomials`] (phi(r, d), eq. 10),
//! [`sos`] (SMR / Gram assembly with D(delta), eq. 10-11), [`problems`] (eq. 12 and the
//! margin program), [`sdp`] (cone packing and the Clarabel call), [`verify`] (a-posteriori
//! Gram eigenvalues), [`sampling`] (upper bound and witness), [`ring`] (synthetic family).
//! The library has no ROS dependency.

use openblas_src as _;

pub mod basis;
pub mod bench;
pub mod cells;
pub mod escalation;
pub mod haar;
pub mod lifted;
pub mod margin;
pub mod memory;
pub mod monomials;
pub mod normalise;
pub mod omega;
pub mod problems;
pub mod proof;
pub mod ring;
pub mod rounding;
pub mod sampling;
pub mod sdp;
pub mod sos;
pub mod sparse_chol;
pub mod sparse_eig;
pub mod verify;
pub mod warm;

use std::time::Instant;

use clarabel::solver::SolverStatus;
use formation_core::graph::{laplacian, restricted_min_eigenvalue};
use formation_core::Scenario;
use nalgebra::DMatrix;

use basis::{default_ground_node, reduced_laplacian, BasisKind, SymMatPoly};
use monomials::{half_degree, power_vector_len};
use problems::{build_margin, build_theorem1_in, Built, CSpace, Sparsity};
use rounding::DataRounding;
use sampling::{minimise_over_omega, SearchBudget};
use sdp::{min_symmetric_eigenvalue, SdpSize, SdpSolution, SolveSettings};
use sparse_eig::GroundedPlan;
use verify::{verify_margin, verify_theorem1, Verification};

pub use formation_core::Verdict;

/// Which SDP decides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// Paper if its dense Gram matrix has at most `CertifyOptions::auto_dense_limit` rows,
    /// else structured.
    Auto,
    /// Theorem 1 as printed (dense P, R_i, S), plus the dense orthonormal-M margin program.
    Paper,
    /// The grounded-Laplacian margin program with sparse R and S (scales to N = 200+).
    Structured,
}

impl Formulation {
    pub fn name(&self) -> &'static str {
        match self {
            Formulation::Auto => "auto",
            Formulation::Paper => "paper",
            Formulation::Structured => "structured",
        }
    }
}

/// What the structured formulation bounds (and certifies with).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StructuredMargin {
    /// lambda_min(L_g), the grounded Laplacian (default; robust, a weak lambda_2 bound).
    Grounded,
    /// lambda_2 itself: by concavity over Omega's boundary cells (module [`cells`], no SDP)
    /// when every weight is affine and Omega a ball or a box, else through the lifted
    /// program of module [`lifted`] (the mean of x as tree variables of its own, so that the
    /// certificate stays sparse and well-conditioned).
    Lambda2,
}

/// Options of [`certify`].
#[derive(Clone, Debug, PartialEq)]
pub struct CertifyOptions {
    pub formulation: Formulation,
    /// M of Lemma 2 for Theorem 1 in the paper formulation (the margin always uses the
    /// orthonormal M in the paper formulation, and the grounded one in the structured one).
    pub basis: BasisKind,
    /// Degree of P(theta) (rounded up to even: P = Phi(P_bar, ceil(deg/2))). Paper: constant.
    pub p_degree: u32,
    /// Degree of the multipliers R_i(theta) (rounded up to even). Paper: constant.
    pub r_degree: u32,
    /// Node removed for the grounded Laplacian (0-based); default: the highest-degree node.
    pub ground_node: Option<usize>,
    /// Certified iff the verified c* exceeds this.
    pub certify_tol: f64,
    /// A sampled theta with restricted lambda_min <= this is a witness (0 up to rounding).
    pub witness_tol: f64,
    pub solver: SolveSettings,
    /// Auto picks the paper formulation up to this dense Gram dimension.
    pub auto_dense_limit: usize,
    /// The paper formulation refuses larger dense Gram matrices (memory grows like dim^4).
    pub max_dense_gram: usize,
    /// Sampling effort; `None` = [`SearchBudget::for_size`].
    pub search: Option<SearchBudget>,
    /// How the structured formulation exploits sparsity.
    pub sparsity: Sparsity,
    /// Structured formulation: coefficients that must vanish get no free Gram entries
    /// (see `sos::gram_constraint`); a restriction that shrinks the cliques.
    pub term_sparsity: bool,
    /// Where Theorem 1's c I is subtracted (default: Gram space, as eq. 12 prints it).
    pub c_space: CSpace,
    /// What the structured formulation bounds.
    pub structured_margin: StructuredMargin,
    /// Wall-clock budget (seconds, from the start of the SDPs) of the hierarchy that raises
    /// the multiplier degree and drops term sparsity before answering `inconclusive`
    /// ([`escalation`]); 0 turns it off.
    pub escalation_seconds: f64,
    /// The concavity cells (module [`cells`]) where they apply: `--margin lambda2` tries
    /// them before the lifted program, and beside a grounded margin they give
    /// `lambda2_lower_bound` (false: `--no-cells`).
    pub lambda2_cells: bool,
}

/// The most monomials per Gram row (the SOS basis of half the certificate's degree) the
/// certifier builds: above it, a weight of degree 64 in two parameters (561) used to make it
/// try to allocate terabytes.
pub const MAX_BASIS_LEN: usize = 200;

/// A grounded margin program estimated above this (module [`memory`]) is not the first
/// thing tried when the concavity cells apply: they answer in seconds and megabytes (the
/// ring of 3,000 took 128 s and 1.86 GB by the SDP, 4 s and 39 MB by the cells; K70's
/// single clique asks for gigabytes). Below it (the ring of 300 and less) the SDP runs as
/// before, with the cells beside it.
pub const CELLS_FIRST_BYTES: u64 = 1 << 30;

/// Default time budget of the hierarchy ([`CertifyOptions::escalation_seconds`]).
pub const DEFAULT_ESCALATION_SECONDS: f64 = 60.0;

/// Default certification tolerance: certified needs a verified margin c* above it.
pub const DEFAULT_CERTIFY_TOL: f64 = 1e-6;

/// An AlmostSolved Gram matrix counts only if its smallest eigenvalue is above minus this
/// (the verified value already pays for any negative eigenvalue; this keeps grossly
/// infeasible points out).
pub const GRAM_EIGENVALUE_SLACK: f64 = 1e-6;

/// Relative slack of the check "certified lower bound <= sampled value" (numerical trouble).
pub const BOUND_CONSISTENCY_RTOL: f64 = 1e-6;

impl Default for CertifyOptions {
    fn default() -> Self {
        CertifyOptions {
            formulation: Formulation::Auto,
            basis: BasisKind::Orthonormal,
            p_degree: 0,
            r_degree: 0,
            ground_node: None,
            certify_tol: DEFAULT_CERTIFY_TOL,
            witness_tol: 1e-9,
            solver: SolveSettings::default(),
            auto_dense_limit: 40,
            max_dense_gram: 160,
            search: None,
            sparsity: Sparsity::Cliques,
            term_sparsity: true,
            c_space: CSpace::Gram,
            structured_margin: StructuredMargin::Grounded,
            escalation_seconds: DEFAULT_ESCALATION_SECONDS,
            lambda2_cells: true,
        }
    }
}

/// Why [`certify`] could not run.
#[derive(Debug, thiserror::Error)]
pub enum CertifyError {
    /// An option or the scenario does not fit: `field: reason`.
    #[error("{field}: {reason}")]
    BadInput { field: String, reason: String },
    /// Clarabel rejected the assembled problem (a defect, not a verdict).
    #[error("the SDP solver rejected the problem: {0}")]
    Solver(#[from] clarabel::solver::SolverError),
}

impl CertifyError {
    fn bad(field: &str, reason: impl Into<String>) -> Self {
        CertifyError::BadInput {
            field: field.to_string(),
            reason: reason.into(),
        }
    }
}

/// Tolerances used for the verdict.
#[derive(Clone, Debug, serde::Serialize, PartialEq)]
pub struct Tolerances {
    pub certify_tol: f64,
    pub witness_tol: f64,
    pub solver_tol: f64,
    /// AlmostSolved counts only if the verified value exceeds this (10 x certify_tol) and
    /// the Gram matrix's smallest eigenvalue is > -[`GRAM_EIGENVALUE_SLACK`].
    pub almost_solved_tol: f64,
}

impl Tolerances {
    fn of(options: &CertifyOptions) -> Self {
        Tolerances {
            certify_tol: options.certify_tol,
            witness_tol: options.witness_tol,
            solver_tol: options.solver.tol,
            almost_solved_tol: 10.0 * options.certify_tol,
        }
    }
}

/// The answer of [`certify`]; `serde_json` of this is the `--json` output.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CertificateReport {
    pub scenario: String,
    pub n_agents: usize,
    pub n_params: usize,
    pub certified: bool,
    /// Serialised as "certified", "refuted" or "inconclusive".
    pub verdict: Verdict,
    /// Which verified SDP certified (Theorem 1's c* or a margin program, with its degree and
    /// term sparsity); empty when not certified.
    pub certified_by: String,
    /// "paper" or "structured" (what actually ran), or "cells" (`--margin lambda2` answered
    /// by the concavity bound of module [`cells`], no SDP).
    pub formulation: String,
    /// The M of the deciding SDP.
    pub basis: String,
    /// Where c I is subtracted.
    pub c_subtracted: String,
    /// How the deciding SDP's PSD blocks are laid out (dense, sparsity, cliques).
    pub structure: String,
    /// The grounded node (1-based) when the margin is lambda_min(L_g), else null.
    pub ground_node: Option<usize>,
    /// The deciding SDP's optimum as returned (paper: Theorem 1's c*; structured: the
    /// grounded margin gamma*), null if the solver returned no point.
    pub c_star: Option<f64>,
    /// c* after the a-posteriori eigenvalue checks (what the verdict uses).
    pub c_star_verified: Option<f64>,
    /// Certified lower bound on the margin (see `margin_quantity`), null if unsolved.
    pub lambda_lower_bound: Option<f64>,
    /// Sampled upper bound on the same quantity (min over the sampled/refined thetas).
    pub lambda_upper_bound: f64,
    /// lambda_upper_bound - lambda_lower_bound: how much of the margin is not known.
    pub gap: Option<f64>,
    /// Where the upper bound was found.
    pub lambda_upper_theta: Vec<f64>,
    /// What lambda_lower_bound / lambda_upper_bound bound.
    pub margin_quantity: String,
    /// Lower bound on min over Omega of lambda_2 (smallest eigenvalue of L on the complement
    /// of 1); `lambda2_source` says where it comes from (in the structured formulation the
    /// concavity cells when they apply, else interlacing with a positive grounded margin).
    pub lambda2_lower_bound: Option<f64>,
    /// An upper bound on the same minimum when it is known apart from `lambda_upper_bound`
    /// (the cells' smallest vertex value beside a grounded margin), else null.
    pub lambda2_upper_bound: Option<f64>,
    /// What `lambda2_lower_bound` is: the margin itself, interlacing, or the cells.
    pub lambda2_source: String,
    pub witness_theta: Option<Vec<f64>>,
    /// Smallest eigenvalue of L(witness) on the complement of 1 (computed).
    pub witness_lambda: Option<f64>,
    /// What exact arithmetic proves of it (module [`proof`]): lambda <= this (< 0), or
    /// exactly 0 for a disconnected graph. A witness without a proof is dropped.
    pub witness_lambda_bound: Option<f64>,
    /// Clarabel status of the deciding SDP.
    pub solver_status: String,
    /// Clarabel status of the margin SDP (paper formulation: a second SDP).
    pub margin_solver_status: String,
    pub sdp_size: SdpSize,
    pub margin_sdp_size: Option<SdpSize>,
    /// Build + solve + verification time of the SDPs (wall clock).
    pub solve_seconds: f64,
    /// The same, CPU time of the certifying thread (robust to a busy machine).
    pub solve_cpu_seconds: f64,
    pub sampling_seconds: f64,
    pub iterations: u32,
    pub p_degree: u32,
    pub r_degree: u32,
    /// Multiplier degree of the margin program whose bound is reported.
    pub margin_r_degree: u32,
    /// Half degree d_H of the Gram basis phi(r, d_H).
    pub gram_half_degree: u32,
    pub verification: Option<Verification>,
    pub margin_verification: Option<Verification>,
    /// The rungs the hierarchy tried after level 0 (empty when level 0 decided).
    pub hierarchy: Vec<escalation::RungReport>,
    pub tolerances: Tolerances,
    /// How the data was normalised before the certificate (module [`normalise`]): every
    /// bound and theta above is in the scenario's own units; the tolerances, `verification`,
    /// `margin_verification` and `hierarchy` are the normalised data's. Null: as written.
    pub normalisation: Option<normalise::NormalisationSummary>,
    pub notes: Vec<String>,
}

impl CertificateReport {
    /// The exit status of the verdict (bad input is decided before a report).
    pub fn exit(&self) -> formation_core::Exit {
        self.verdict.exit()
    }

    /// A few lines for humans.
    pub fn summary(&self) -> String {
        let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.6}"));
        let mut s = String::new();
        s.push_str(&format!(
            "scenario {} (N = {}, r = {}): {}\n",
            self.scenario,
            self.n_agents,
            self.n_params,
            self.verdict.as_str().to_uppercase()
        ));
        s.push_str(&format!(
            "  formulation   {} ({})\n",
            self.formulation, self.basis
        ));
        s.push_str(&format!(
            "  c*            {} (verified {}; {}; certified iff > {:e})\n",
            f(self.c_star),
            f(self.c_star_verified),
            self.c_subtracted,
            self.tolerances.certify_tol
        ));
        s.push_str(&format!("  structure     {}\n", self.structure));
        s.push_str(&format!("  margin        {}\n", self.margin_quantity));
        s.push_str(&format!(
            "                certified lower bound {}, sampled upper bound {:.6} at theta = {:?}, gap {}\n",
            f(self.lambda_lower_bound),
            self.lambda_upper_bound,
            round_vec(&self.lambda_upper_theta),
            self.gap.map_or("n/a".to_string(), |g| format!("{g:.3e}"))
        ));
        if !self.certified_by.is_empty() {
            s.push_str(&format!("  certified by  {}\n", self.certified_by));
        }
        if let Some(l2) = self.lambda2_lower_bound {
            s.push_str(&format!("  lambda_2      >= {l2:.6} on all of Omega\n"));
        }
        match (&self.witness_theta, self.witness_lambda) {
            (Some(t), Some(l)) => s.push_str(&format!(
                "  witness       theta = {:?}: smallest eigenvalue of L on 1-perp = {l:.6}\n",
                round_vec(t)
            )),
            _ => s.push_str("  witness       none found\n"),
        }
        s.push_str(&format!(
            "  solver        {} (margin SDP: {}), Gram {} x {}, {} variables, {} constraint rows, {:.3} s\n",
            self.solver_status,
            self.margin_solver_status,
            self.sdp_size.gram_dim,
            self.sdp_size.gram_dim,
            self.sdp_size.variables,
            self.sdp_size.constraints,
            self.solve_seconds
        ));
        for n in &self.notes {
            s.push_str(&format!("  note: {n}\n"));
        }
        s
    }
}

fn round_vec(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 1e4).round() / 1e4).collect()
}

/// Smallest eigenvalue of L(theta) on the complement of 1 (Lemma 1's lambda_2 when the
/// weights are non-negative).
pub fn restricted_lambda(s: &Scenario, theta: &[f64]) -> f64 {
    restricted_min_eigenvalue(&laplacian(s.n_agents(), s.weights_at(theta)))
}

fn grounded_lambda(lg: &SymMatPoly, theta: &[f64]) -> f64 {
    let m: DMatrix<f64> = lg.eval(theta);
    min_symmetric_eigenvalue(m)
}

pub(crate) struct Solved {
    built: Built,
    sol: SdpSolution,
    ver: Option<Verification>,
}

/// Refuses, before Clarabel allocates anything (module `memory`), a program whose cones do
/// not fit in `available` bytes. Only the cones Clarabel gets count: an implied multiplier
/// block (the ring's R, N - 1 rows, see `problems::mark_implied_multipliers`) is never sent,
/// and counting it refused the ring at N = 1,000 (12083.9 GiB for a 999 x 999 block).
fn memory_check(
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
fn settled(sol: &SdpSolution, ver: &Option<Verification>, tol: f64) -> bool {
    sol.status == SolverStatus::Solved || accepted(sol, ver, tol)
}

/// Accepts a verified solution for the verdict: Solved with verified > tol, or
/// AlmostSolved with verified > 10 tol and a Gram matrix whose smallest eigenvalue is above
/// -[`GRAM_EIGENVALUE_SLACK`] (the verified value already pays for any negative eigenvalue,
/// see [`verify`]).
fn accepted(sol: &SdpSolution, ver: &Option<Verification>, tol: f64) -> bool {
    let Some(v) = ver else { return false };
    match sol.status {
        SolverStatus::Solved => v.verified > tol,
        SolverStatus::AlmostSolved => {
            v.verified > 10.0 * tol && v.gram_min_eigenvalue > -GRAM_EIGENVALUE_SLACK
        }
        _ => false,
    }
}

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
pub fn certify_observed(
    scenario: &Scenario,
    options: &CertifyOptions,
    stage: &dyn Fn(&str),
) -> Result<CertificateReport, CertifyError> {
    check_input(scenario, options)?;
    let mut notes: Vec<String> = omega_in_bounds(scenario)?.into_iter().collect();
    let normalised = normalise::Normalised::of(scenario).unwrap_or_else(|why| {
        notes.push(format!(
            "the data could not be normalised ({why}): the tolerances are absolute"
        ));
        None
    });
    match normalised {
        None => certify_as_given(scenario, options, stage, notes),
        Some(norm) => {
            let scaled = 2f64.powi(norm.tolerance_exponent);
            let relative = CertifyOptions {
                certify_tol: options.certify_tol * scaled,
                witness_tol: options.witness_tol * scaled,
                ..options.clone()
            };
            let mut report = certify_as_given(&norm.scenario, &relative, stage, notes)?;
            report.tolerances = Tolerances::of(options);
            Ok(in_scenario_units(scenario, &norm, report))
        }
    }
}

/// The report of the normalised scenario in the scenario's own units (module
/// [`normalise`]): bounds times 2^e (lower bounds rounded down), thetas mapped back, and the
/// witness proven again on the scenario's texts at the point reported (else the answer is
/// not a refutation).
fn in_scenario_units(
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

/// [`certify_observed`] on the data as it is (normalised or not), after the checks.
fn certify_as_given(
    scenario: &Scenario,
    options: &CertifyOptions,
    stage: &dyn Fn(&str),
    mut notes: Vec<String>,
) -> Result<CertificateReport, CertifyError> {
    let InputPlan {
        formulation,
        d_p,
        d_r,
        lhat_deg,
        basis_len,
    } = check_input(scenario, options)?;
    let (n, r) = (scenario.n_agents(), scenario.n_params());
    let dense_gram = (n - 1) * basis_len;
    let (constraints, bounds) = (&scenario.constraints, &scenario.bounds);
    let top_from_p = lhat_deg + 2 * d_p;
    let top_from_r = constraints
        .iter()
        .map(|s| 2 * d_r + s.degree())
        .max()
        .unwrap_or(0);
    if formulation == Formulation::Paper
        && options.c_space == CSpace::Gram
        && top_from_p % 2 == 1
        && top_from_p > top_from_r
    {
        notes.push(format!(
            "deg H = {top_from_p} is odd and comes from P L_hat alone: its degree-{} Gram diagonal \
             is forced to 0, so the Gram-space c* cannot exceed 0; raise r_degree to {}",
            top_from_p + 1,
            top_from_p + 1 - constraints.iter().map(|s| s.degree()).min().unwrap_or(0)
        ));
    }
    let tol = options.certify_tol;
    if formulation == Formulation::Structured
        && options.structured_margin == StructuredMargin::Lambda2
        && options.lambda2_cells
    {
        match cells_first(scenario, options, stage, &notes) {
            Ok(report) => return Ok(report),
            Err(why) => notes.push(why),
        }
    }
    let ground = options
        .ground_node
        .unwrap_or_else(|| default_ground_node(scenario));
    let grounded = formulation == Formulation::Structured
        && options.structured_margin == StructuredMargin::Grounded;
    if grounded && options.lambda2_cells {
        let lg = reduced_laplacian(scenario, BasisKind::Grounded { node: ground });
        let need = memory::estimated_bytes(&grounded_level0_dims(&lg, scenario, options, d_r));
        if need > CELLS_FIRST_BYTES {
            match cells_first(scenario, options, stage, &notes) {
                Ok(mut report) => {
                    report.notes.push(format!(
                        "the grounded margin SDP would need about {} (estimate, module memory): lambda_2 by concavity answered first, no SDP",
                        memory::human(need)
                    ));
                    return Ok(report);
                }
                Err(why) => notes.push(format!(
                    "the grounded margin SDP, estimated at {}, runs: {why}",
                    memory::human(need)
                )),
            }
        }
    }

    // ---- Sampling first: the hierarchy below runs only when no witness exists.
    let t_sample = Instant::now();
    let lhat_grounded =
        grounded.then(|| reduced_laplacian(scenario, BasisKind::Grounded { node: ground }));
    let budget = options.search.unwrap_or_else(|| SearchBudget::for_size(n));
    stage(&format!(
        "sampling Omega ({} points, {} refined)",
        budget.samples, budget.starts
    ));
    let (verdict_min, upper) = sample_omega(scenario, budget, lhat_grounded.as_ref(), ground);
    let sampling_seconds = t_sample.elapsed().as_secs_f64();
    let witness = witness_of(scenario, &verdict_min, options.witness_tol, &mut notes);

    // ---- Level 0: the SDPs as configured.
    let start = Instant::now();
    let cpu_start = sdp::thread_cpu_seconds();
    stage(&format!("level 0: the {} SDPs", formulation.name()));
    let level0 = solve_level0(scenario, options, formulation, ground, d_p, d_r)?;
    let theorem1 =
        formulation == Formulation::Paper && accepted(&level0.main.sol, &level0.main.ver, tol);
    let margin0 = level0.margin.as_ref().unwrap_or(&level0.main);

    // ---- The hierarchy (module `escalation`): only while the answer is open.
    let term0 = formulation == Formulation::Structured && options.term_sparsity;
    let certified0 = theorem1 || accepted(&margin0.sol, &margin0.ver, tol);
    let loose = gap_is_loose(margin_bound(margin0, &mut Vec::new()), upper.value);
    let rung0 = escalation::Rung {
        half_r: d_r,
        term_sparsity: term0,
        structured: formulation == Formulation::Structured,
        layout: match formulation {
            Formulation::Paper => Sparsity::Dense,
            _ => options.sparsity,
        },
    };
    // The lifted program has one layout (cliques).
    let dense_ok = dense_gram <= options.auto_dense_limit && level0.tree.is_none();
    let mut rungs = escalation::rungs(rung0, dense_ok);
    if witness.is_some() || options.escalation_seconds <= 0.0 {
        rungs.clear();
    } else if certified0 || upper.value <= tol {
        // Decided, or no certificate can exist (the bound is below the sampled value): only
        // the same-degree rungs, and only when the bound may be a sparsity restriction's loss.
        rungs.retain(|r| r.half_r == d_r && loose);
    }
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
        constraints,
        bounds,
        solver: &options.solver,
        tol,
        max_dense_gram: options.max_dense_gram,
    };
    let (hierarchy, climbed) = escalation::climb(
        &program,
        &rungs,
        (margin0.sol.seconds, rung0),
        start,
        options.escalation_seconds,
        // Stop at a certificate whose bound meets the sampled value, or at the last rung of
        // level 0's degree (raising it for a tighter bound alone is not worth the time).
        |k, s| {
            accepted(&s.sol, &s.ver, tol)
                && (!gap_is_loose(margin_bound(s, &mut Vec::new()), upper.value)
                    || rungs.get(k + 1).is_none_or(|next| next.half_r > d_r))
        },
    )?;
    if !hierarchy.is_empty() {
        notes.push(hierarchy_note(rung0, &rungs, &hierarchy));
    }
    // ---- lambda_2 itself beside a grounded margin, where the concavity cells apply.
    let beside = (grounded && options.lambda2_cells && witness.is_none())
        .then(|| lambda2_beside(scenario, &mut notes))
        .flatten();
    let solve_seconds = start.elapsed().as_secs_f64();
    let solve_cpu_seconds = sdp::thread_cpu_seconds() - cpu_start;

    // ---- The best margin program (every one is a valid bound) and the verdict.
    let mut candidates: Vec<(&Solved, escalation::Rung)> = vec![(margin0, rung0)];
    candidates.extend(climbed.iter().zip(&rungs).map(|(s, r)| (s, *r)));
    let (best, best_rung) = best_margin(&candidates);
    // Name the best bound's program when it certifies, else the first that does.
    let best_pair = (best, best_rung);
    let by_margin = std::iter::once(&best_pair)
        .chain(&candidates)
        .find(|(s, _)| accepted(&s.sol, &s.ver, tol));
    let certified_by =
        match (theorem1, by_margin) {
            (true, _) => "Theorem 1 (eq. 12): verified c* > tol".to_string(),
            (false, Some((_, rung))) => {
                format!(
            "the margin program (Lemma 3 with P = I/2): verified lower bound on {} > tol, {}{}",
            level0.margin_symbol,
            rung.describe(),
            if *rung == rung0 { "" } else { " (raised by the hierarchy)" }
        )
            }
            (false, None) => match &beside {
                Some(b) if b.lower > tol => {
                    "lambda_2 by concavity (module cells): verified lower bound on lambda_2 > tol, beside a grounded margin that did not certify".to_string()
                }
                _ => String::new(),
            },
        };
    let certified_sdp = !certified_by.is_empty();
    if formulation == Formulation::Paper && !theorem1 && certified_sdp {
        notes.push(
            "Theorem 1's c* did not certify, the verified margin did: lambda_min(M^T L M) > 0 on Omega is (6) with P = I/2 (Lemma 3)"
                .to_string(),
        );
    }
    let (certified, verdict) = decide(certified_sdp, &witness, &mut notes);
    let lambda_lower_bound = margin_bound(best, &mut notes);
    // Cauchy interlacing: lambda_1(L_g) <= lambda_2(L) whenever lambda_2 >= 0.
    let interlaced = lambda_lower_bound.filter(|v| grounded && *v > 0.0);
    let (lambda2_lower_bound, lambda2_source) = match (&beside, interlaced) {
        (Some(b), i) if i.is_none_or(|i| b.lower >= i) => {
            (Some(b.lower), "concavity cells (module cells)")
        }
        (_, Some(i)) => (Some(i), "interlacing: lambda_min(L_g) <= lambda_2"),
        _ if grounded => (None, "none (the grounded margin is not positive)"),
        _ => (lambda_lower_bound, "the margin itself"),
    };
    if let Some(lb) = lambda_lower_bound {
        if lb > upper.value + BOUND_CONSISTENCY_RTOL * (1.0 + upper.value.abs()) {
            notes.push(format!(
                "inconsistent: certified lower bound {lb} exceeds sampled value {} (numerical trouble)",
                upper.value
            ));
        }
    }
    // The deciding SDP: Theorem 1 in the paper formulation, the best margin program otherwise.
    let main = match formulation {
        Formulation::Paper => &level0.main,
        _ => best,
    };
    if !main.sol.has_point() {
        notes.push(format!("deciding SDP returned {:?}", main.sol.status));
    } else if !certified_sdp {
        if let Some(v) = &main.ver {
            notes.push(format!(
                "not certified: verified c* = {:.3e} <= {:e} (status {:?})",
                v.verified, tol, main.sol.status
            ));
            if let Some(why) = rounding_note(v, tol) {
                notes.push(why);
            }
        }
    }
    if grounded && lambda_lower_bound.is_some_and(|v| v > 0.0) {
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
    let structure = structure_text(formulation, options, &level0.main.built.gram);
    let margin_report = level0.margin.is_some().then_some(best);

    Ok(CertificateReport {
        scenario: scenario.name.clone(),
        n_agents: n,
        n_params: r,
        certified,
        verdict,
        certified_by,
        formulation: formulation.name().to_string(),
        basis: level0.basis_text,
        c_subtracted: level0.c_text,
        structure,
        ground_node: grounded.then_some(ground + 1),
        c_star: main.ver.as_ref().map(|v| v.raw),
        c_star_verified: main.ver.as_ref().map(|v| v.verified),
        lambda_lower_bound,
        lambda_upper_bound: upper.value,
        gap: lambda_lower_bound.map(|lb| upper.value - lb),
        lambda_upper_theta: upper.theta.clone(),
        margin_quantity: level0.margin_quantity,
        lambda2_lower_bound,
        lambda2_upper_bound: beside.as_ref().map(|b| b.upper),
        lambda2_source: lambda2_source.to_string(),
        witness_theta: witness.as_ref().map(|w| w.min.theta.clone()),
        witness_lambda: witness.as_ref().map(|w| w.min.value),
        witness_lambda_bound: witness.as_ref().map(|w| w.proof.lambda_bound),
        solver_status: main.sol.status_text(),
        margin_solver_status: best.sol.status_text(),
        sdp_size: main.sol.size.clone(),
        margin_sdp_size: margin_report.map(|g| g.sol.size.clone()),
        solve_seconds,
        solve_cpu_seconds,
        sampling_seconds,
        iterations: main.sol.iterations,
        p_degree: 2 * d_p,
        r_degree: 2 * d_r,
        margin_r_degree: 2 * best_rung.half_r,
        gram_half_degree: main.built.d_h,
        verification: main.ver.clone(),
        margin_verification: margin_report.and_then(|g| g.ver.clone()),
        hierarchy,
        tolerances: Tolerances::of(options),
        normalisation: None,
        notes,
    })
}

/// Every check of the certifier (the sampling, the SDP verification's bounds on the box,
/// the witness's membership) assumes Omega inside `uncertainty.bounds` (module [`omega`]):
/// a scenario whose Omega provably leaves the box is refused, naming the constraints; one
/// where it is neither proven nor refuted gets a note (its answers are about Omega within
/// the bounds).
fn omega_in_bounds(scenario: &Scenario) -> Result<Option<String>, CertifyError> {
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
fn cells_first(
    scenario: &Scenario,
    options: &CertifyOptions,
    stage: &dyn Fn(&str),
    notes: &[String],
) -> Result<CertificateReport, String> {
    let case = cells::AffineCase::of(scenario).map_err(|why| {
        format!("lambda_2 by concavity does not apply ({why}): the lifted program")
    })?;
    stage("lambda_2 by concavity over Omega's boundary cells");
    let start = Instant::now();
    let cpu_start = sdp::thread_cpu_seconds();
    let b = cells::lambda2_by_cells(&case, cells::DEFAULT_REL_GAP).ok_or_else(|| {
        "lambda_2 by concavity: a vertex value is <= 0 (no positive margin): the lifted program and the witness search".to_string()
    })?;
    let tol = options.certify_tol;
    if !(b.converged && b.lower > tol) {
        return Err(format!(
            "lambda_2 by concavity gave {:.6e} (upper {:.6e}, {} vertices{}): not a certificate, the lifted program",
            b.lower,
            b.upper,
            b.vertices,
            if b.converged { "" } else { ", stopped at the vertex limit" }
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
fn lambda2_beside(scenario: &Scenario, notes: &mut Vec<String>) -> Option<cells::CellsBound> {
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

fn cells_report(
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
        scenario: scenario.name.clone(),
        n_agents: scenario.n_agents(),
        n_params: scenario.n_params(),
        certified: true,
        verdict: Verdict::Certified,
        certified_by: "lambda_2 by concavity (module cells): verified lower bound on lambda_2 > tol".to_string(),
        formulation: "cells".to_string(),
        basis: "none: L(theta) at the cells' vertices".to_string(),
        c_subtracted: "none (no SDP)".to_string(),
        structure: b.description,
        ground_node: None,
        c_star: None,
        c_star_verified: Some(b.lower),
        lambda_lower_bound: Some(b.lower),
        lambda_upper_bound: b.upper,
        gap: Some(b.upper - b.lower),
        lambda_upper_theta: b.upper_theta,
        margin_quantity: "min over Omega of the smallest eigenvalue of L on the complement of 1 (lambda_2), by concavity".to_string(),
        lambda2_lower_bound: Some(b.lower),
        lambda2_upper_bound: None,
        lambda2_source: "the margin itself (concavity cells)".to_string(),
        witness_theta: None,
        witness_lambda: None,
        witness_lambda_bound: None,
        solver_status: "none (no SDP)".to_string(),
        margin_solver_status: "none (no SDP)".to_string(),
        sdp_size: SdpSize::default(),
        margin_sdp_size: None,
        solve_seconds: seconds,
        solve_cpu_seconds: cpu,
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
        notes,
    }
}

/// The level-0 SDPs and what they are about.
struct Level0 {
    /// Theorem 1 (paper) or the margin program (structured).
    main: Solved,
    /// The paper formulation's separate margin SDP (orthonormal M).
    margin: Option<Solved>,
    /// The matrix the margin program bounds (L itself for the lifted program), and the
    /// lifted program's mean tree.
    margin_lhat: SymMatPoly,
    /// The proven rounding of `margin_lhat`'s data (None: the exact data could not be
    /// formed; then nothing is certified, see `verify`).
    margin_rounding: Option<DataRounding>,
    tree: Option<lifted::MeanLift>,
    basis_text: String,
    c_text: String,
    margin_quantity: String,
    /// Short name of the bounded quantity, for messages.
    margin_symbol: &'static str,
}

fn solve_level0(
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
            (&options.solver, memory::Advice::Paper),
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
            (&options.solver, memory::Advice::Paper),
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
        memory::Advice::Structured,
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
    let m = solve_margin(built, scenario, options, rounding.as_ref())?;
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
fn grounded_level0_dims(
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
fn solve_margin(
    built: Built,
    scenario: &Scenario,
    options: &CertifyOptions,
    rounding: Option<&DataRounding>,
) -> Result<Solved, CertifyError> {
    let (constraints, bounds) = (&scenario.constraints, &scenario.bounds);
    let settings = (&options.solver, memory::Advice::Structured);
    solve_built(built, settings, options.certify_tol, &|b, x| {
        verify_margin(b, x, constraints, bounds, rounding)
    })
}

/// Why a solver value above tol did not verify, when the rounding is what it lost to.
fn rounding_note(v: &Verification, tol: f64) -> Option<String> {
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
fn rounding_of(scenario: &Scenario, kind: BasisKind, lhat: &SymMatPoly) -> Option<DataRounding> {
    let rows = basis::basis_rows(kind, scenario.n_agents());
    let inexact = kind == BasisKind::Orthonormal;
    rounding::data_rounding(scenario, &rows, lhat, inexact).ok()
}

/// Level 0 of `--margin lambda2`: the lifted program (module [`lifted`]) over a balanced
/// mean tree whose leaves are the agents in id order.
fn solve_lifted_level0(
    scenario: &Scenario,
    options: &CertifyOptions,
    d_r: u32,
) -> Result<Level0, CertifyError> {
    let n = scenario.n_agents();
    let constraints = &scenario.constraints;
    let laplacian = basis::laplacian_poly(scenario);
    let order: Vec<usize> = (0..n).collect();
    let tree = lifted::MeanLift::balanced(&order);
    let built =
        lifted::build_lifted_margin(&laplacian, &tree, constraints, d_r, options.term_sparsity);
    // L itself: M = I, whose rows are exact.
    let rows: Vec<Vec<(usize, f64)>> = (0..n).map(|v| vec![(v, 1.0)]).collect();
    let rounding = rounding::data_rounding(scenario, &rows, &laplacian, false).ok();
    let m = solve_margin(built, scenario, options, rounding.as_ref())?;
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

/// Samples Omega twice when the margin is the grounded one: the witness search minimises the
/// quantity the verdict is about (lambda_min of L on the complement of 1; minimising
/// lambda_min(L_g) instead has the same sign everywhere but another landscape, and its local
/// search can stop short of a negative region), and the upper bound minimises the margin's own
/// quantity. Returns (verdict quantity's minimum, margin quantity's minimum).
fn sample_omega(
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

type Objective<'a> = &'a dyn Fn(&[f64]) -> f64;

/// The verdict's search with `f`, and the margin's with `g` when it is another quantity.
fn search_both(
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
fn sample_omega_sparse(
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
struct Witness {
    min: sampling::Minimum,
    proof: proof::Proof,
}

/// The search's candidate witness, kept only with a proof (module [`proof`]).
fn witness_of(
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
const WITNESS_PULLS: [f64; 7] = [0.0, 1e-9, 1e-6, 1e-3, 0.01, 0.1, 0.5];

/// The first of the candidate and its pulls towards the realised theta that has a proof;
/// else a note saying why the candidate is no proof.
fn proven_witness(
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
fn into_bounds(scenario: &Scenario, theta: &[f64]) -> Vec<f64> {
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
fn computed_witness(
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
fn snap_to_zero(scenario: &Scenario, m: &sampling::Minimum) -> Option<sampling::Minimum> {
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

fn decide(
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
fn margin_bound(s: &Solved, notes: &mut Vec<String>) -> Option<f64> {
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
fn best_margin<'a>(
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

fn gap_is_loose(lower: Option<f64>, upper: f64) -> bool {
    lower.is_none_or(|lb| upper - lb > GAP_ATOL + GAP_RTOL * upper.abs())
}

fn hierarchy_note(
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

fn structure_text(formulation: Formulation, options: &CertifyOptions, g: &sos::GramInfo) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;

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
            assert!(memory_check(&built, Some(1 << 30), memory::Advice::Structured).is_ok());
            // The estimate before building counts the cliques of 4 nodes x 4 monomials
            // before term sparsity splits them: larger (about 1 GiB at N = 1,000), still small.
            let lg = reduced_laplacian(
                &Scenario::from_toml_str(&ring::ring_scenario_toml(n).unwrap()).unwrap(),
                BasisKind::Grounded { node: 0 },
            );
            let before = memory::margin_dims(&lg, 4, Sparsity::Cliques);
            assert!(before.iter().all(|&d| d <= 16), "N = {n}: {before:?}");
            assert!(memory::estimated_bytes(&before) < 5 << 29, "N = {n}");
            assert!(memory::check(&before, Some(2 << 30), memory::Advice::Structured).is_ok());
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
