//! The two SDPs: Theorem 1's c* (eq. 12) and the robust margin.
//!
//! **Theorem 1** (faithful mode), with L_hat = M^T L M (eq. 5):
//!   maximise c over P_bar >= 0, R_bar_i >= 0, delta, c
//!   s.t. trace(P_bar) = 1,
//!        H(theta) = P L_hat + L_hat P - sum_i R_i s_i  (eq. 9)
//!        = Phi(S) with S = H_bar + D(delta) - sum Upsilon_i(R_bar_i) and S - c I >= 0 (eq. 12).
//! P(theta) = Phi(P_bar, d_P), R_i(theta) = Phi(R_bar_i, d_R) (constant by default, d = 0, as
//! in the paper's examples), H's basis phi(r, d_H) with d_H = ceil(deg H / 2). c is
//! subtracted in Gram space, as (12) prints it: c I_{(N-1) l(r, d_H)}, i.e. H(theta) -
//! c phi^T phi I is SOS (the proof of Theorem 1 spells this out).
//!
//! **Margin**: maximise gamma s.t. L_hat(theta) - gamma I - sum_i R_i s_i = Phi(S), S >= 0,
//! R_bar_i >= 0. Here gamma is subtracted in polynomial space, so with orthonormal M every
//! feasible gamma is a lower bound on min over Omega of lambda_min(M^T L M), the smallest
//! eigenvalue of L on the complement of 1 (Lemma 3 with P = I / 2, which suffices for a
//! symmetric L_hat). With the grounded basis the same program bounds lambda_min(L_g) and
//! keeps the graph's sparsity: R_i and the off-diagonal blocks of S are restricted to L_g's
//! pattern (the structured formulation).

use std::collections::BTreeSet;

use formation_core::{Monomial, Poly};

use crate::basis::SymMatPoly;
use crate::monomials::{half_degree, power_vector};
use crate::sdp::{LinExpr, SdpProblem};
use crate::sos::{
    chordal_extension, gram_constraint, gram_variable, lyapunov_product, AffMat, GramInfo,
    GramLayout,
};

/// An assembled SDP and where its parts are.
#[derive(Clone, Debug)]
pub struct Built {
    pub problem: SdpProblem,
    /// The maximised variable (c or gamma).
    pub objective_var: usize,
    pub gram: GramInfo,
    pub gram_monos: Vec<Monomial>,
    pub p_block: Option<usize>,
    pub p_monos: Vec<Monomial>,
    pub r_blocks: Vec<usize>,
    pub r_monos: Vec<Monomial>,
    /// d_H: half degree of the Gram basis.
    pub d_h: u32,
    /// The objective variable is subtracted from the Gram matrix (Theorem 1 as printed).
    pub c_in_gram: bool,
    /// A lower bound on |x|^2 / |v|^2 over the vectors the bound is about (1 when v = x; the
    /// lifted lambda_2 program's v = (x, y) has 1 / (1 + depth)): verification penalties on
    /// |v|^2 become penalties on |x|^2 after division by it.
    pub metric_min_eigenvalue: f64,
    /// The left side of the identity target(theta) = Phi(S) the Gram blocks encode (with the
    /// Gram-space c: Phi(S - c I) + c phi^T phi I), kept for the verification's residual.
    pub target: AffMat,
    /// (variable, k): the identity's claim costs k max(0, x[variable]) more (the lifted
    /// program's beta y_root^2 where the `f64` tree leaves y_root slightly off 1^T x, see
    /// `MeanLift::root_leakage`).
    pub leakage: Option<(usize, f64)>,
}

impl Built {
    /// A margin program (no P, gamma subtracted in polynomial space); `multipliers` are the
    /// R_i blocks and their basis, `metric_min_eigenvalue` as the field says.
    pub fn margin(
        problem: SdpProblem,
        gamma: usize,
        (gram, target): (GramInfo, AffMat),
        gram_monos: Vec<Monomial>,
        multipliers: (Vec<usize>, Vec<Monomial>),
        d_h: u32,
        metric_min_eigenvalue: f64,
    ) -> Self {
        Built {
            c_in_gram: false,
            metric_min_eigenvalue,
            target,
            leakage: None,
            problem,
            objective_var: gamma,
            gram,
            gram_monos,
            p_block: None,
            p_monos: Vec::new(),
            r_blocks: multipliers.0,
            r_monos: multipliers.1,
            d_h,
        }
    }
}

fn deg_h(lhat_deg: u32, extra: u32, constraints: &[Poly], d_r: u32) -> u32 {
    let mut deg = lhat_deg + extra;
    for s in constraints {
        deg = deg.max(2 * d_r + s.degree());
    }
    deg
}

/// Where Theorem 1's c I is subtracted (README: "Where c I is subtracted").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CSpace {
    /// S_H - c I >= 0 for the Gram matrix S_H of H, as eq. (12) prints it (the default):
    /// H(theta) - c phi^T phi I is SOS.
    Gram,
    /// H(theta) - c I is SOS (c subtracted from the constant coefficient only).
    Polynomial,
}

/// Theorem 1, eq. (12), with dense P_bar, R_bar_i and S, and a choice of where c I is
/// subtracted.
pub fn build_theorem1_in(
    lhat: &SymMatPoly,
    constraints: &[Poly],
    d_p: u32,
    d_r: u32,
    c_space: CSpace,
) -> Built {
    let n1 = lhat.dim;
    let r = lhat.nvars;
    let mut problem = SdpProblem::default();
    let c = problem.new_var("c");
    problem.objective = vec![(c, -1.0)];
    let p_monos = power_vector(r, d_p);
    let (pm, p_block) = gram_variable(&mut problem, "P", n1, &p_monos, None);
    // trace(P_bar) = 1.
    let mut tr = LinExpr::constant(-1.0);
    for ((i, j), e) in &problem.blocks[p_block].entries {
        if i == j {
            tr.add_scaled(e, 1.0);
        }
    }
    problem.equalities.push(tr);
    let mut h = lyapunov_product(&pm, lhat);
    let r_monos = power_vector(r, d_r);
    let mut r_blocks = Vec::new();
    for (k, s) in constraints.iter().enumerate() {
        let (rm, blk) = gram_variable(&mut problem, &format!("R{k}"), n1, &r_monos, None);
        h.add_times_poly(&rm, s, -1.0);
        r_blocks.push(blk);
    }
    if c_space == CSpace::Polynomial {
        h.add_identity_var(c, &vec![0; r], -1.0);
    }
    h.normalize();
    let d_h = half_degree(deg_h(lhat.degree(), 2 * d_p, constraints, d_r));
    let gram_monos = power_vector(r, d_h);
    let gram = gram_constraint(
        &mut problem,
        "S",
        &h,
        &gram_monos,
        GramLayout::Dense,
        (c_space == CSpace::Gram).then_some(c),
        false,
    );
    Built {
        c_in_gram: c_space == CSpace::Gram,
        metric_min_eigenvalue: 1.0,
        target: h,
        leakage: None,
        problem,
        objective_var: c,
        gram,
        gram_monos,
        p_block: Some(p_block),
        p_monos,
        r_blocks,
        r_monos,
        d_h,
    }
}

/// How the margin program exploits sparsity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sparsity {
    /// Dense R_i and S.
    Dense,
    /// R_i and the off-diagonal blocks of S restricted to L_hat's pattern, one PSD cone
    /// each; Clarabel's chordal decomposition splits them.
    Pattern,
    /// One sparse cone per PSD matrix as in `Pattern`, but on the node-aligned chordal
    /// extension of L_hat's pattern (fill pairs get free Gram entries and multiplier
    /// entries), so Clarabel's decomposition finds node-aligned cliques.
    ChordalPattern,
    /// Same restriction, S written as a sum of clique blocks over a chordal extension of
    /// the Gram rows' own sparsity graph (index level, so with term sparsity the
    /// (theta_k, theta_l) blocks between nodes never enter a clique).
    GramChordal,
    /// Same restriction, but S is written as a sum of clique blocks over a chordal
    /// extension of L_hat's pattern computed here on the node graph (minimum degree), so the
    /// cones are node-aligned (N-1 nodes, not (N-1) l Gram rows).
    Cliques,
}

/// The margin program: maximise gamma s.t. L_hat - gamma I - sum R_i s_i = Phi(S).
pub fn build_margin(
    lhat: &SymMatPoly,
    constraints: &[Poly],
    d_r: u32,
    sparsity: Sparsity,
    term_sparse: bool,
) -> Built {
    let n1 = lhat.dim;
    let r = lhat.nvars;
    let base = pattern_of(lhat);
    let (pattern, cliques) = match sparsity {
        Sparsity::Dense => (None, Vec::new()),
        Sparsity::Pattern => (Some(base), Vec::new()),
        Sparsity::ChordalPattern => (Some(chordal_extension(n1, &base).0), Vec::new()),
        Sparsity::GramChordal => (Some(base), Vec::new()),
        Sparsity::Cliques => {
            let (ext, cliques) = chordal_extension(n1, &base);
            (Some(ext), cliques)
        }
    };
    let mut problem = SdpProblem::default();
    let gamma = problem.new_var("gamma");
    problem.objective = vec![(gamma, -1.0)];
    let mut target = AffMat::new(n1);
    target.add_data(lhat, 1.0);
    target.add_identity_var(gamma, &vec![0; r], -1.0);
    let (r_blocks, r_monos) = add_multipliers(
        &mut problem,
        &mut target,
        r,
        (constraints, d_r),
        pattern.as_ref(),
    );
    target.normalize();
    let d_h = margin_half_degree(lhat, constraints, d_r);
    let gram_monos = power_vector(r, d_h);
    let layout = match (&pattern, sparsity) {
        (None, _) => GramLayout::Dense,
        (Some(p), Sparsity::GramChordal) => GramLayout::Chordal(p),
        (Some(p), Sparsity::Cliques) => GramLayout::Cliques {
            pattern: p,
            cliques: &cliques,
        },
        (Some(p), _) => GramLayout::Sparse(p),
    };
    mark_implied_multipliers(&mut problem, &target, &r_blocks, &r_monos, &gram_monos);
    let gram = gram_constraint(
        &mut problem,
        "S",
        &target,
        &gram_monos,
        layout,
        None,
        term_sparse,
    );
    Built::margin(
        problem,
        gamma,
        (gram, target),
        gram_monos,
        (r_blocks, r_monos),
        d_h,
        1.0,
    )
}

/// d_H of the margin program: half the largest of deg L_hat and 2 d_r + deg s_i.
pub fn margin_half_degree(lhat: &SymMatPoly, constraints: &[Poly], d_r: u32) -> u32 {
    half_degree(deg_h(lhat.degree(), 0, constraints, d_r))
}

/// `target -= sum_i R_i s_i` with new multipliers R_i = Phi(R_bar_i) >= 0 of degree 2 d_r on
/// `pattern` (dense without); returns their blocks and basis.
pub fn add_multipliers(
    problem: &mut SdpProblem,
    target: &mut AffMat,
    nvars: usize,
    (constraints, d_r): (&[Poly], u32),
    pattern: Option<&BTreeSet<(usize, usize)>>,
) -> (Vec<usize>, Vec<Monomial>) {
    let r_monos = power_vector(nvars, d_r);
    let mut r_blocks = Vec::new();
    for (k, s) in constraints.iter().enumerate() {
        let (rm, blk) = gram_variable(problem, &format!("R{k}"), target.dim, &r_monos, pattern);
        target.add_times_poly(&rm, s, -1.0);
        r_blocks.push(blk);
    }
    (r_blocks, r_monos)
}

/// Marks the multipliers' PSD blocks that S >= 0 implies: if for some basis monomial beta
/// (with 2 beta = beta + beta the only split in the basis) every coefficient (a, b, 2 beta) of
/// the target is exactly k * R_bar[a, b] with the same k > 0, then the rows (a, beta) of S
/// form k * R_bar, a principal submatrix, and S >= 0 gives R_bar >= 0 (constant multipliers
/// with s = 1 - |theta|^2: S's (theta_j, theta_j) block is R). Returns how many were marked.
pub fn mark_implied_multipliers(
    problem: &mut SdpProblem,
    target: &AffMat,
    r_blocks: &[usize],
    r_monos: &[Monomial],
    gram_monos: &[Monomial],
) -> usize {
    if r_monos.len() != 1 {
        return 0;
    }
    let mut marked = 0;
    for &blk in r_blocks {
        let implied = gram_monos.iter().enumerate().any(|(i, beta)| {
            if beta.iter().all(|&e| e == 0) {
                return false;
            }
            let two: Monomial = beta.iter().map(|e| 2 * e).collect();
            let splits = (0..gram_monos.len())
                .flat_map(|x| (x..gram_monos.len()).map(move |y| (x, y)))
                .filter(|&(x, y)| crate::monomials::mono_add(&gram_monos[x], &gram_monos[y]) == two)
                .count();
            if splits != 1 || i >= gram_monos.len() {
                return false;
            }
            let mut k: Option<f64> = None;
            problem.blocks[blk].entries.iter().all(|(&(a, b), e)| {
                let [(v, one)] = e.terms.as_slice() else {
                    return false;
                };
                if *one != 1.0 || e.constant != 0.0 {
                    return false;
                }
                let Some(coef) = target.entries.get(&(a, b)).and_then(|p| p.get(&two)) else {
                    return false;
                };
                let mut coef = coef.clone();
                coef.normalize();
                let [(w, c)] = coef.terms.as_slice() else {
                    return false;
                };
                if w != v || coef.constant != 0.0 || *c <= 0.0 {
                    return false;
                }
                match k {
                    None => {
                        k = Some(*c);
                        true
                    }
                    Some(k0) => (k0 - c).abs() <= 1e-15 * k0,
                }
            })
        });
        if implied {
            problem.blocks[blk].implied = true;
            marked += 1;
        }
    }
    marked
}

/// The off-diagonal sparsity pattern of a symmetric matrix polynomial.
pub fn pattern_of(m: &SymMatPoly) -> BTreeSet<(usize, usize)> {
    m.entries.keys().filter(|(a, b)| a != b).copied().collect()
}
