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

use formation_core::{Monomial, Poly};

use crate::basis::SymMatPoly;
use crate::problems::Built;
use crate::sparse_chol::{psd_lower_bound_sparse, SparseSym};

/// Smallest eigenvalues found and the verified objective.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Verification {
    /// The solver's value of c (or gamma).
    pub raw: f64,
    /// The value the checks below guarantee.
    pub verified: f64,
    /// lambda_min of the Gram matrix S (with -c I for Theorem 1).
    pub gram_min_eigenvalue: f64,
    pub p_min_eigenvalue: Option<f64>,
    pub r_min_eigenvalues: Vec<f64>,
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
        .map(|&b| built.problem.blocks[b].min_eigenvalue(x))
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
    let assembled = psd_lower_bound_sparse(&assembled_gram(built, x)).unwrap_or(f64::NEG_INFINITY);
    assembled.max(-negative)
}

/// S = sum_C E_C^T X_C E_C at x, over the rows some block holds (the others are 0).
fn assembled_gram(built: &Built, x: &[f64]) -> SparseSym {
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
    for (&b, rows) in gram.blocks.iter().zip(&gram.block_rows) {
        for (&(i, j), e) in &built.problem.blocks[b].entries {
            let v = e.eval(x);
            if v != 0.0 {
                s.add(index[rows[i]], index[rows[j]], v);
            }
        }
    }
    s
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
        let e = built.problem.blocks[blk].min_eigenvalue(x);
        eigs.push(e);
        total += (-e).max(0.0) * w_r * poly_abs_max(s, bounds);
    }
    (eigs, total)
}

/// Verification of the margin program.
pub fn verify_margin(
    built: &Built,
    x: &[f64],
    constraints: &[Poly],
    bounds: &[(f64, f64)],
) -> Verification {
    let raw = x[built.objective_var];
    let gram = gram_min_eigenvalue(built, x);
    let (r_eigs, r_corr) = r_correction(built, x, constraints, bounds);
    let w_h = basis_weight_max(&built.gram_monos, bounds);
    let verified = raw - ((-gram).max(0.0) * w_h + r_corr) / built.metric_min_eigenvalue;
    Verification {
        raw,
        verified,
        gram_min_eigenvalue: gram,
        p_min_eigenvalue: None,
        r_min_eigenvalues: r_eigs,
    }
}

/// Verification of Theorem 1's program.
pub fn verify_theorem1(
    built: &Built,
    x: &[f64],
    lhat: &SymMatPoly,
    constraints: &[Poly],
    bounds: &[(f64, f64)],
) -> Verification {
    let raw = x[built.objective_var];
    let gram = gram_min_eigenvalue(built, x);
    let (r_eigs, r_corr) = r_correction(built, x, constraints, bounds);
    let p_eig = built
        .p_block
        .map(|b| built.problem.blocks[b].min_eigenvalue(x));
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
    let verified = raw - (-gram).max(0.0) * w_h - p_corr - r_corr;
    Verification {
        raw,
        verified,
        gram_min_eigenvalue: gram,
        p_min_eigenvalue: p_eig,
        r_min_eigenvalues: r_eigs,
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
}
