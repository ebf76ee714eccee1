//! A posteriori verification of a returned solution.
//!
//! With the SMR parameterisation of [`crate::sos`] every coefficient identity holds exactly
//! for any x, so what remains to check is the positive semidefiniteness of the Gram
//! matrices at the returned x. We compute their smallest eigenvalues and, when some are
//! slightly negative, shift them to PSD and account for the shift with bounds valid on the
//! box `bounds` (which contains Omega):
//!
//! - Margin: L_hat - gamma I - sum R_i s_i = Phi(S). If S >= -eps_S I and R_bar_i >= -eps_i I,
//!   then on Omega  L_hat >= (gamma - eps_S w_H - sum_i eps_i w_R s_i^max) I, with
//!   w(theta) = phi^T phi <= w^max. That value is the verified lower bound.
//! - Theorem 1: H - c w_H I = Phi(S) with S >= -eps_S I gives H >= (c - eps_S) w_H I; replacing
//!   P_bar by P_bar + eps_P I and R_bar_i by R_bar_i + eps_i I (now PSD) changes H by at most
//!   2 eps_P w_P^max |L_hat|^max + sum eps_i w_R^max s_i^max, so
//!   c_verified = c - eps_S - 2 eps_P w_P^max |L_hat|^max - sum eps_i w_R^max s_i^max, and
//!   c_verified > 0 proves (6) for the shifted P (w_H >= 1 since phi contains 1).
//!   A PSD P with P L_hat + L_hat P > 0 is automatically non-singular (P v = 0 would give
//!   v^T (P L_hat + L_hat P) v = 0), so P > 0 as Lemma 2 needs.
//!
//! **Rounding** (every floating-point step between the weights as written and the bound).
//! "Holds exactly for any x" is true of the program's `f64` data in real arithmetic; the
//! claim is about the exact data. Two more terms are paid, both as spectral-norm bounds over
//! the box (Gershgorin on coefficient bounds times max |theta^alpha|):
//! - the SMR residual E = target(x) - Phi(S(x)) of eq. (11), with S(x) the very `f64` matrix
//!   whose eigenvalues were checked, summed per coefficient in `f64` with Higham's bound
//!   |fl(sum of k products) - sum| <= gamma_k sum |terms|, gamma_k = k u / (1 - k u)
//!   ([`smr_residual_norm`]);
//! - the data's rounding ([`crate::rounding`]): L_hat_exact - L_hat_f (eq. 5) and
//!   s_i,exact - s_i,f (eq. 3), which enter through P (Theorem 1: 2 |P| |dL_hat|) and the
//!   multipliers (|R_i| |ds_i|), with |P(theta)| <= |P_bar| w_P^max, |R_i| <= |R_bar_i| w_R^max.
//!
//! - the lifted program's + beta y_root^2 term (module `lifted`), whose `f64` tree makes
//!   y_root slightly off 1^T x / sqrt(N): beta^+ |w - m 1|^2 (`Built::leakage`).
//!
//! Without the exact data (a number text too long to expand) the bound is -inf: nothing
//! is certified.

use formation_core::{Monomial, Poly};

use std::collections::BTreeMap;

use crate::basis::SymMatPoly;
use crate::monomials::mono_add;
use crate::problems::Built;
use crate::rounding::{Bounds, DataRounding};
use crate::sdp::PsdBlock;
use crate::sparse_chol::{psd_lower_bound_sparse, SparseSym};

/// Smallest eigenvalues found and the verified objective.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Verification {
    /// The solver's value of c (or gamma).
    pub raw: f64,
    /// The value the checks below guarantee.
    pub verified: f64,
    /// A proven lower bound on lambda_min of the Gram matrix S (with -c I for Theorem 1),
    /// as the others below ([`crate::sdp::certified_min_eigenvalue`]: the computed
    /// eigenvalue less a Cholesky backward-error slack, so rarely positive).
    pub gram_min_eigenvalue: f64,
    pub p_min_eigenvalue: Option<f64>,
    pub r_min_eigenvalues: Vec<f64>,
    /// What the rounding cost the bound (the SMR residual and the data's rounding, see the
    /// module docs), already subtracted from `verified`.
    pub rounding_cost: f64,
}

/// Unit roundoff of `f64`.
const U: f64 = f64::EPSILON / 2.0;

/// Higham's gamma_k = k u / (1 - k u).
fn gamma(k: usize) -> f64 {
    let ku = k as f64 * U;
    if ku >= 0.5 {
        f64::INFINITY
    } else {
        ku / (1.0 - ku)
    }
}

/// A bound computed in `f64` from fewer than 10^6 non-negative terms, rounded up: their
/// summation's relative error is below 10^6 u < 10^-9.
fn inflate(x: f64) -> f64 {
    x * (1.0 + 1e-9)
}

/// An upper bound on sum_alpha b_alpha |theta^alpha| over the box.
pub fn bounds_abs_max(b: &Bounds, bounds: &[(f64, f64)]) -> f64 {
    inflate(b.iter().map(|(m, c)| c * max_abs_over_box(m, bounds)).sum())
}

/// An upper bound on the spectral norm over the box of a symmetric matrix polynomial whose
/// coefficients are bounded by `m` (upper triangle; Gershgorin).
pub fn bounds_norm_max(m: &BTreeMap<(usize, usize), Bounds>, bounds: &[(f64, f64)]) -> f64 {
    let mut rows: BTreeMap<usize, f64> = BTreeMap::new();
    for (&(a, b), p) in m {
        let v = bounds_abs_max(p, bounds);
        *rows.entry(a).or_default() += v;
        if a != b {
            *rows.entry(b).or_default() += v;
        }
    }
    inflate(rows.into_values().fold(0.0, f64::max))
}

/// max_row sum |entries| of a block at x: >= its spectral norm.
fn block_norm(block: &PsdBlock, x: &[f64]) -> f64 {
    let mut rows = vec![0.0; block.dim];
    for (&(i, j), e) in &block.entries {
        let v = e.eval(x).abs();
        rows[i] += v;
        if i != j {
            rows[j] += v;
        }
    }
    inflate(rows.into_iter().fold(0.0, f64::max))
}

/// Per coefficient (a, b, alpha) of the identity: the `f64` sum, the sum of the terms'
/// absolute values, and how many roundings went in.
type Residual = BTreeMap<(usize, usize, formation_core::Monomial), (f64, f64, usize)>;

fn add_term(res: &mut Residual, key: (usize, usize, formation_core::Monomial), v: f64, k: usize) {
    let slot = res.entry(key).or_insert((0.0, 0.0, 0));
    slot.0 += v;
    slot.1 += v.abs();
    slot.2 += k;
}

/// A proven bound on max over the box of |E(theta)|, E = target(x) - Phi(S(x)) (eq. 11),
/// S(x) the `f64` blocks whose eigenvalues were checked (with the Gram-space c, S - c I is
/// the block and c phi^T phi I is added back). Each target coefficient is a constant plus
/// products c_k x_k whose c_k carry at most one rounding of their own (two contributions
/// merged by `LinExpr::normalize`, as P_ab L_bb + P_ba L_aa in P L_hat + L_hat P): counted
/// as two roundings per product.
pub fn smr_residual_norm(built: &Built, x: &[f64], bounds: &[(f64, f64)]) -> f64 {
    let mut res = Residual::new();
    for (&(a, b), poly) in &built.target.entries {
        for (m, e) in poly {
            let key = (a, b, m.clone());
            add_term(&mut res, key.clone(), e.constant, 1);
            for &(v, c) in &e.terms {
                add_term(&mut res, key.clone(), c * x[v], 3);
            }
        }
    }
    let monos = &built.gram_monos;
    let l = monos.len();
    for (&blk, rows) in built.gram.blocks.iter().zip(&built.gram.block_rows) {
        for (&(i, j), e) in &built.problem.blocks[blk].entries {
            let (r, c) = (rows[i].min(rows[j]), rows[i].max(rows[j]));
            let (a, mi, b, mj) = (r / l, r % l, c / l, c % l);
            // Phi(S)_ab = sum_ij phi_i S[(a,i),(b,j)] phi_j: an off-diagonal entry of a
            // diagonal node block appears with its mirror.
            let mult = if a == b && mi != mj { 2.0 } else { 1.0 };
            let key = (a, b, mono_add(&monos[mi], &monos[mj]));
            add_term(&mut res, key.clone(), -mult * e.eval(x), 1);
            if built.c_in_gram && r == c {
                add_term(&mut res, key, -x[built.objective_var], 1);
            }
        }
    }
    let mut m: BTreeMap<(usize, usize), Bounds> = BTreeMap::new();
    for ((a, b, mono), (sum, abs, k)) in res {
        let bound = inflate(sum.abs() + gamma(k + 1) * abs);
        if bound > 0.0 {
            m.entry((a, b)).or_default().insert(mono, bound);
        }
    }
    bounds_norm_max(&m, bounds)
}

/// What the data's rounding can move the identity by: |dL_hat| times `lhat_weight` (1, or
/// 2 |P| for P L_hat + L_hat P) plus sum_i |R_i| |ds_i|, over the box.
/// `r_eigs`: lambda_min of each R_bar_i; the shift to R_bar_i + eps_i I (and the
/// eps_i s_i^max the shift costs, bounded with s_f where s_exact is meant) makes the factor
/// |R_bar_i| + eps_i.
fn data_rounding_cost(
    built: &Built,
    (x, r_eigs): (&[f64], &[f64]),
    rounding: Option<&DataRounding>,
    bounds: &[(f64, f64)],
    lhat_weight: f64,
) -> f64 {
    let Some(d) = rounding else {
        return f64::INFINITY;
    };
    let w_r = basis_weight_max(&built.r_monos, bounds);
    let mut total = lhat_weight * bounds_norm_max(&d.lhat, bounds);
    for ((&blk, ds), e) in built.r_blocks.iter().zip(&d.constraints).zip(r_eigs) {
        let r_norm = block_norm(&built.problem.blocks[blk], x) + (-e).max(0.0);
        total += r_norm * w_r * bounds_abs_max(ds, bounds);
    }
    inflate(total)
}

fn max_abs_over_box(m: &[u32], bounds: &[(f64, f64)]) -> f64 {
    m.iter()
        .zip(bounds)
        .map(|(&e, &(lo, hi))| lo.abs().max(hi.abs()).powi(e as i32))
        .product()
}

/// max over the box of phi^T phi = sum over the basis of theta^(2 beta).
pub fn basis_weight_max(monos: &[Monomial], bounds: &[(f64, f64)]) -> f64 {
    monos
        .iter()
        .map(|m| max_abs_over_box(m, bounds).powi(2))
        .sum()
}

/// An upper bound on |p| over the box.
pub fn poly_abs_max(p: &Poly, bounds: &[(f64, f64)]) -> f64 {
    p.terms()
        .map(|(m, c)| c.abs() * max_abs_over_box(m, bounds))
        .sum()
}

/// An upper bound on the spectral norm of L_hat(theta) over the box (Gershgorin).
pub fn matrix_norm_max(m: &SymMatPoly, bounds: &[(f64, f64)]) -> f64 {
    let mut rows = vec![0.0; m.dim];
    for (&(a, b), p) in &m.entries {
        let v = poly_abs_max(p, bounds);
        rows[a] += v;
        if a != b {
            rows[b] += v;
        }
    }
    rows.into_iter().fold(0.0, f64::max)
}

/// lambda_min of the Gram matrix. For a clique decomposition S = sum_C E_C^T X_C E_C the
/// better of two lower bounds: v^T S v >= -sum_C eps_C |v_C|^2 >= -(max over rows r of
/// sum_(C holds r) eps_C) |v|^2 with eps_C = max(0, -lambda_min(X_C)) (summing eps_C over all
/// cliques instead cost the lifted lambda_2 program at N = 50 a hundred times its rows' own
/// share), and, when that is negative, the assembled S's own bound by sparse Cholesky
/// ([`psd_lower_bound_sparse`]: only S must be PSD, not each X_C).
pub fn gram_min_eigenvalue(built: &Built, x: &[f64]) -> f64 {
    let gram = &built.gram;
    let eigs: Vec<f64> = gram
        .blocks
        .iter()
        .map(|&b| built.problem.blocks[b].certified_min_eigenvalue(x))
        .collect();
    if eigs.len() == 1 {
        return eigs[0];
    }
    let mut per_row = vec![0.0; gram.full_dim];
    for (eps, rows) in eigs.iter().zip(&gram.block_rows) {
        for &r in rows {
            per_row[r] += (-eps).max(0.0);
        }
    }
    let negative = per_row.into_iter().fold(0.0, f64::max);
    if negative == 0.0 {
        return eigs.iter().copied().fold(f64::INFINITY, f64::min);
    }
    let (s, slack) = assembled_gram(built, x);
    let assembled = psd_lower_bound_sparse(&s).map_or(f64::NEG_INFINITY, |b| b - slack);
    assembled.max(-negative)
}

/// S = sum_C E_C^T X_C E_C at x, over the rows some block holds (the others are 0), and a
/// bound on the spectral norm of its summation's rounding (Gershgorin on gamma_k sum |terms|
/// per entry), which the assembled bound pays.
fn assembled_gram(built: &Built, x: &[f64]) -> (SparseSym, f64) {
    let gram = &built.gram;
    let mut index = vec![usize::MAX; gram.full_dim];
    let mut used = 0;
    for rows in &gram.block_rows {
        for &r in rows {
            if index[r] == usize::MAX {
                index[r] = used;
                used += 1;
            }
        }
    }
    let mut s = SparseSym::new(used);
    let mut abs: BTreeMap<(usize, usize), (f64, usize)> = BTreeMap::new();
    for (&b, rows) in gram.blocks.iter().zip(&gram.block_rows) {
        for (&(i, j), e) in &built.problem.blocks[b].entries {
            let v = e.eval(x);
            if v != 0.0 {
                let (r, c) = (index[rows[i]], index[rows[j]]);
                s.add(r, c, v);
                let slot = abs.entry((r.min(c), r.max(c))).or_insert((0.0, 0));
                slot.0 += v.abs();
                slot.1 += 1;
            }
        }
    }
    let mut rows = vec![0.0; used];
    for ((r, c), (a, k)) in abs {
        let e = gamma(k) * a;
        rows[r] += e;
        if r != c {
            rows[c] += e;
        }
    }
    (s, inflate(rows.into_iter().fold(0.0, f64::max)))
}

fn r_correction(
    built: &Built,
    x: &[f64],
    constraints: &[Poly],
    bounds: &[(f64, f64)],
) -> (Vec<f64>, f64) {
    let w_r = basis_weight_max(&built.r_monos, bounds);
    let mut eigs = Vec::new();
    let mut total = 0.0;
    for (&blk, s) in built.r_blocks.iter().zip(constraints) {
        let e = built.problem.blocks[blk].certified_min_eigenvalue(x);
        eigs.push(e);
        total += (-e).max(0.0) * w_r * poly_abs_max(s, bounds);
    }
    (eigs, total)
}

/// Verification of the margin program; `rounding` bounds the data's rounding (None: not
/// known, nothing is certified).
pub fn verify_margin(
    built: &Built,
    x: &[f64],
    constraints: &[Poly],
    bounds: &[(f64, f64)],
    rounding: Option<&DataRounding>,
) -> Verification {
    let raw = x[built.objective_var];
    let gram = gram_min_eigenvalue(built, x);
    let (r_eigs, r_corr) = r_correction(built, x, constraints, bounds);
    let w_h = basis_weight_max(&built.gram_monos, bounds);
    let leakage = built.leakage.map_or(0.0, |(v, k)| x[v].max(0.0) * k);
    let rounding_cost = smr_residual_norm(built, x, bounds)
        + data_rounding_cost(built, (x, &r_eigs), rounding, bounds, 1.0)
        + leakage;
    let penalty = inflate((-gram).max(0.0) * w_h + r_corr + rounding_cost);
    let verified = raw - penalty / built.metric_min_eigenvalue;
    Verification {
        raw,
        verified,
        gram_min_eigenvalue: gram,
        p_min_eigenvalue: None,
        r_min_eigenvalues: r_eigs,
        rounding_cost,
    }
}

/// Verification of Theorem 1's program.
pub fn verify_theorem1(
    built: &Built,
    x: &[f64],
    lhat: &SymMatPoly,
    constraints: &[Poly],
    bounds: &[(f64, f64)],
    rounding: Option<&DataRounding>,
) -> Verification {
    let raw = x[built.objective_var];
    let gram = gram_min_eigenvalue(built, x);
    let (r_eigs, r_corr) = r_correction(built, x, constraints, bounds);
    let p_eig = built
        .p_block
        .map(|b| built.problem.blocks[b].certified_min_eigenvalue(x));
    let p_corr = p_eig.map_or(0.0, |e| {
        2.0 * (-e).max(0.0)
            * basis_weight_max(&built.p_monos, bounds)
            * matrix_norm_max(lhat, bounds)
    });
    // Gram-space c: S_H - c I >= -eps I costs eps; polynomial-space c: H - c I = Phi(S) with
    // S >= -eps I costs eps w_H^max.
    let w_h = if built.c_in_gram {
        1.0
    } else {
        basis_weight_max(&built.gram_monos, bounds)
    };
    // H_exact = H_f + P dL_hat + dL_hat P - sum R_i ds_i for the shifted P_bar + eps_P I:
    // |P(theta)| <= (|P_bar| + eps_P) w_P^max (which also pays for |L_hat_exact| in p_corr).
    let p_norm = built.p_block.map_or(0.0, |b| {
        let eps = p_eig.map_or(0.0, |e| (-e).max(0.0));
        (block_norm(&built.problem.blocks[b], x) + eps) * basis_weight_max(&built.p_monos, bounds)
    });
    let rounding_cost = smr_residual_norm(built, x, bounds)
        + data_rounding_cost(built, (x, &r_eigs), rounding, bounds, 2.0 * p_norm);
    // The cost is paid on I <= phi^T phi I (w_H >= 1), so subtracting it from c is enough.
    let verified = raw - inflate((-gram).max(0.0) * w_h + p_corr + r_corr + rounding_cost);
    Verification {
        raw,
        verified,
        gram_min_eigenvalue: gram,
        p_min_eigenvalue: p_eig,
        r_min_eigenvalues: r_eigs,
        rounding_cost,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monomials::power_vector;

    #[test]
    fn box_bounds() {
        let names = vec!["a".to_string(), "b".to_string()];
        let p = Poly::parse("1 - a^2 - 3*a*b", &names).unwrap();
        let b = [(-1.0, 1.0), (-2.0, 0.5)];
        assert_eq!(poly_abs_max(&p, &b), 1.0 + 1.0 + 6.0);
        // phi = (1, a, b): 1 + 1 + 4.
        assert_eq!(basis_weight_max(&power_vector(2, 1), &b), 6.0);
    }

    #[test]
    fn gamma_grows_with_the_number_of_roundings_and_saturates() {
        assert_eq!(gamma(0), 0.0);
        assert!(gamma(2) > 2.0 * U && gamma(2) < 2.0 * U * (1.0 + 1e-15));
        assert_eq!(gamma(usize::MAX / 2), f64::INFINITY);
    }

    /// The grounded margin of the mixed-scale path (L_g = diag(a, b) at node 2, minimum of
    /// min(a, b) on the disc 9e-5 exactly; the solver says 9.001e-5): the verified bound pays a positive rounding cost
    /// and stays at most the exact minimum; without the exact data it is -inf.
    #[test]
    fn the_rounding_cost_is_paid_and_unknown_data_certify_nothing() {
        use crate::basis::{basis_rows, reduced_laplacian, BasisKind};
        use crate::problems::{build_margin, Sparsity};
        let path = format!(
            "{}/tests/cases/num_mixed_scale.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let s = formation_core::Scenario::load(std::path::Path::new(&path)).unwrap();
        let kind = BasisKind::Grounded { node: 1 };
        let lhat = reduced_laplacian(&s, kind);
        let rounding =
            crate::rounding::data_rounding(&s, &basis_rows(kind, 3), &lhat, false).unwrap();
        let built = build_margin(&lhat, &s.constraints, 0, Sparsity::Dense, false);
        let sol = built
            .problem
            .solve(&crate::sdp::SolveSettings::default())
            .unwrap();
        assert!(sol.has_point(), "{:?}", sol.status);
        let v = verify_margin(&built, &sol.x, &s.constraints, &s.bounds, Some(&rounding));
        assert!(v.rounding_cost > 0.0 && v.rounding_cost < 1e-6, "{v:?}");
        // The Gram check pays 4 n (n + 1) u of the diagonal of 1e8 (about 3e-6 here).
        assert!(v.verified <= 9e-5 && v.verified > 8e-5, "{v:?}");
        assert!(v.verified <= v.raw - v.rounding_cost, "{v:?}");
        let unknown = verify_margin(&built, &sol.x, &s.constraints, &s.bounds, None);
        assert_eq!(unknown.verified, f64::NEG_INFINITY);
    }
}
