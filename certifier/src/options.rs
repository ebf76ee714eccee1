//! What a certificate is asked for: the formulation, the margin, the tolerances and the
//! budgets ([`CertifyOptions`]), with their defaults and limits.

use crate::basis::BasisKind;
use crate::problems::{CSpace, Sparsity};
use crate::sampling::SearchBudget;
use crate::sdp::SolveSettings;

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
    /// The bounds without an SDP: the concavity cells (module [`cells`]) where they apply
    /// (`--margin lambda2` tries them before the lifted program, and beside a grounded
    /// margin they give `lambda2_lower_bound`), and the weights' floors (module
    /// [`crate::floors`]) where level 0 would need more than [`CELLS_FIRST_BYTES`] (false:
    /// `--no-cells`, the SDPs only).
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
