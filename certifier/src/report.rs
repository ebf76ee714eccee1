//! What a certificate answers ([`CertificateReport`], with its text form) and how it fails
//! ([`CertifyError`]).

use formation_core::graph::{laplacian, restricted_min_eigenvalue};
use formation_core::Scenario;
use nalgebra::DMatrix;

use crate::basis::SymMatPoly;
use crate::normalise;
use crate::options::*;
use crate::sdp::{min_symmetric_eigenvalue, SdpSize};
use crate::verify::Verification;
use formation_core::Verdict;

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
    pub(crate) fn bad(field: &str, reason: impl Into<String>) -> Self {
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
    pub(crate) fn of(options: &CertifyOptions) -> Self {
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
    pub hierarchy: Vec<RungReport>,
    pub tolerances: Tolerances,
    /// How the data was normalised before the certificate (module [`normalise`]): every
    /// bound and theta above is in the scenario's own units; the tolerances, `verification`,
    /// `margin_verification` and `hierarchy` are the normalised data's. Null: as written.
    pub normalisation: Option<normalise::NormalisationSummary>,
    pub notes: Vec<String>,
}

/// What a rung gave, as reported (`hierarchy` in the JSON).
#[derive(Clone, Debug, serde::Serialize)]
pub struct RungReport {
    pub r_degree: u32,
    pub term_sparsity: bool,
    /// Clarabel's status, or why the rung was not run.
    pub outcome: String,
    /// Verified lower bound of this rung (null if unsolved or skipped).
    pub verified: Option<f64>,
    pub seconds: f64,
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

pub(crate) fn round_vec(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 1e4).round() / 1e4).collect()
}

/// Smallest eigenvalue of L(theta) on the complement of 1 (Lemma 1's lambda_2 when the
/// weights are non-negative).
pub fn restricted_lambda(s: &Scenario, theta: &[f64]) -> f64 {
    restricted_min_eigenvalue(&laplacian(s.n_agents(), s.weights_at(theta)))
}

pub(crate) fn grounded_lambda(lg: &SymMatPoly, theta: &[f64]) -> f64 {
    let m: DMatrix<f64> = lg.eval(theta);
    min_symmetric_eigenvalue(m)
}
