//! Proven bounds on the rounding of the programs' data.
//!
//! The SDPs are built from `f64` data: L_hat = M^T L M (eq. 5) assembled from the weights'
//! `f64` coefficients, and the constraints s_i (eq. 3) parsed into `f64`. The claim must hold
//! for the numbers as written, so here the same data are assembled again in exact rational
//! arithmetic from the scenario's texts ([`formation_core::exact`]) and the difference is
//! bounded coefficient by coefficient (rounded up). The verification ([`crate::verify`])
//! pays for these bounds; with weights near 1e8 they are about 1e-8 absolute.

use std::collections::BTreeMap;

use formation_core::exact::{rational, up};
use formation_core::{Monomial, Poly, Scenario};
use num_rational::BigRational;
use num_traits::{Signed, Zero};

use crate::basis::SymMatPoly;

/// Non-negative bounds per monomial.
pub type Bounds = BTreeMap<Monomial, f64>;

/// Coefficientwise upper bounds on |data_f64 - data_exact|.
#[derive(Clone, Debug, Default)]
pub struct DataRounding {
    /// |L_hat_f - L_hat_exact| (upper triangle).
    pub lhat: BTreeMap<(usize, usize), Bounds>,
    /// |s_i,f - s_i,exact|, in the order of the constraints.
    pub constraints: Vec<Bounds>,
}

/// Unit roundoff of `f64`.
const U: f64 = f64::EPSILON / 2.0;

/// Relative error of an entry of the orthonormal (Helmert) basis: 1 / fl(sqrt(n)) and
/// -(k + 1) / fl(sqrt(n)) are two correctly rounded operations, |(1 + e2) / (1 + e1) - 1| <=
/// 2u / (1 - u); rounded up.
const HELMERT_REL: f64 = 2.0001 * U;

/// |p_f - p_exact| per monomial, rounded up.
fn poly_rounding(f: &Poly, exact: &BTreeMap<Monomial, BigRational>) -> Bounds {
    let mut out: BTreeMap<Monomial, BigRational> = exact.clone();
    let mut unbounded: Vec<Monomial> = Vec::new();
    for (m, c) in f.terms() {
        // A coefficient that is not finite bounds nothing.
        let Some(q) = rational(c) else {
            unbounded.push(m.clone());
            continue;
        };
        let slot = out.entry(m.clone()).or_insert_with(Zero::zero);
        *slot = &q - &*slot;
    }
    let mut bounds: Bounds = out
        .into_iter()
        .map(|(m, d)| (m, up(&d.abs())))
        .filter(|t| t.1 != 0.0)
        .collect();
    for m in unbounded {
        bounds.insert(m, f64::INFINITY);
    }
    bounds
}

/// Bounds for L_hat = M^T L M built by [`crate::basis`] with M's rows `rows` (`dim` columns).
/// `inexact_basis`: M's `f64` entries are roundings of irrational ones (the orthonormal
/// basis), with relative error at most [`HELMERT_REL`].
///
/// The exact part compares L_hat_f with M_f^T L_exact M_f (rationals). For an inexact basis,
/// with M_exact = M_f - dM and |dM| <= d |M_f| (d = HELMERT_REL / (1 - HELMERT_REL)),
/// M_exact^T L M_exact - M_f^T L M_f = -dM^T L M_f - M_f^T L dM + dM^T L dM, whose entries are
/// at most (2 d + d^2) (|M_f|^T |L| |M_f|), and |L| <= sum_e |w_e| |m_e| |m_e|^T with
/// |m_e| <= |row_i| + |row_j|.
pub fn lhat_rounding(
    s: &Scenario,
    rows: &[Vec<(usize, f64)>],
    lhat: &SymMatPoly,
    inexact_basis: bool,
) -> Result<BTreeMap<(usize, usize), Bounds>, String> {
    let weights = s.exact_weights()?;
    type Coefs = BTreeMap<Monomial, BigRational>;
    let mut exact: BTreeMap<(usize, usize), Coefs> = BTreeMap::new();
    let mut basis_part: BTreeMap<(usize, usize), Bounds> = BTreeMap::new();
    let d = HELMERT_REL / (1.0 - HELMERT_REL);
    let factor = (2.0 * d + d * d) * (1.0 + 1e-9);
    for (e, w) in s.edges.iter().zip(&weights) {
        // m_e = row_i - row_j, exactly.
        let mut m: BTreeMap<usize, (BigRational, f64)> = BTreeMap::new();
        for (row, sign) in [(&rows[e.i], 1i32), (&rows[e.j], -1)] {
            for &(k, x) in row {
                let slot = m.entry(k).or_insert_with(|| (Zero::zero(), 0.0));
                let q = rational(x).ok_or("a basis entry is not finite")?;
                slot.0 = if sign > 0 { &slot.0 + q } else { &slot.0 - q };
                slot.1 += x.abs();
            }
        }
        let m: Vec<(usize, (BigRational, f64))> = m.into_iter().collect();
        for (ia, (a, (xa, ga))) in m.iter().enumerate() {
            for (b, (xb, gb)) in &m[ia..] {
                let xab = xa * xb;
                let slot = exact.entry((*a, *b)).or_default();
                for (mono, c) in w.terms() {
                    let t = slot.entry(mono.clone()).or_insert_with(Zero::zero);
                    *t = &*t + &c * &xab;
                }
                if inexact_basis {
                    let slot = basis_part.entry((*a, *b)).or_default();
                    for (mono, c) in w.terms() {
                        *slot.entry(mono.clone()).or_default() += up(&c.abs()) * ga * gb * factor;
                    }
                }
            }
        }
    }
    let zero = Poly::zero(s.n_params());
    let mut keys: Vec<(usize, usize)> = exact.keys().copied().collect();
    keys.extend(lhat.entries.keys().copied());
    keys.sort_unstable();
    keys.dedup();
    let mut entries = BTreeMap::new();
    for key in keys {
        let f = lhat.entries.get(&key).unwrap_or(&zero);
        let ex = exact.remove(&key).unwrap_or_default();
        let mut p = poly_rounding(f, &ex);
        if let Some(extra) = basis_part.get(&key) {
            // Sums of non-negative terms: their rounding is paid by the 1e-9 above.
            for (m, c) in extra {
                *p.entry(m.clone()).or_default() += c;
            }
        }
        if !p.is_empty() {
            entries.insert(key, p);
        }
    }
    Ok(entries)
}

/// |s_i,f - s_i,exact| for the scenario's constraints.
pub fn constraint_rounding(s: &Scenario) -> Result<Vec<Bounds>, String> {
    let exact = s.exact_constraints()?;
    Ok(s.constraints
        .iter()
        .zip(&exact)
        .map(|(f, e)| {
            let coefs: BTreeMap<Monomial, BigRational> =
                e.terms().map(|(m, c)| (m.clone(), c)).collect();
            poly_rounding(f, &coefs)
        })
        .collect())
}

/// Both bounds; when the exact data cannot be formed (a number text too long to expand,
/// [`formation_core::exact::MAX_EXACT_DIGITS`]) the error says so, and nothing can be
/// certified.
pub fn data_rounding(
    s: &Scenario,
    rows: &[Vec<(usize, f64)>],
    lhat: &SymMatPoly,
    inexact_basis: bool,
) -> Result<DataRounding, String> {
    Ok(DataRounding {
        lhat: lhat_rounding(s, rows, lhat, inexact_basis)?,
        constraints: constraint_rounding(s)?,
    })
}

/// The largest coefficient bound, for notes.
pub fn largest(d: &DataRounding) -> f64 {
    d.lhat
        .values()
        .chain(&d.constraints)
        .flat_map(|p| p.values().copied())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::{basis_rows, reduced_laplacian, BasisKind};

    fn mixed_scale() -> Scenario {
        let path = format!(
            "{}/tests/cases/num_mixed_scale.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        Scenario::load(std::path::Path::new(&path)).expect("the test case loads")
    }

    /// Path 1-2-3 with a = 1e8 + 1e7 t1 (exact in f64) and b = 1e-4 - 1e-5 t2 (not): grounded
    /// at node 2, L_g = diag(a, b), so only b's entry carries a rounding, of about an ulp.
    #[test]
    fn only_inexact_decimals_cost_in_an_exact_basis() {
        let s = mixed_scale();
        let kind = BasisKind::Grounded { node: 1 };
        let lhat = reduced_laplacian(&s, kind);
        let d = lhat_rounding(&s, &basis_rows(kind, 3), &lhat, false).unwrap();
        assert!(!d.contains_key(&(0, 0)), "{d:?}");
        let b = &d[&(1, 1)];
        let constant = b[&vec![0, 0]];
        assert!(constant > 0.0 && constant <= 1e-4 * U * 1.01, "{b:?}");
        assert!(b.len() == 2 && b[&vec![0, 1]] <= 1e-5 * U * 1.01, "{b:?}");
        // The disc's constraint 1 - t1^2 - t2^2 is exact.
        let ds = constraint_rounding(&s).unwrap();
        assert!(ds.len() == 1 && ds[0].is_empty(), "{ds:?}");
    }

    /// The orthonormal basis is irrational: its rounding is paid on the 1e8 weight, about
    /// 4u * 1e8 * |M|^2, i.e. 1e-8 to 1e-7 absolute, far above the exact part.
    #[test]
    fn the_orthonormal_basis_pays_for_its_square_roots() {
        let s = mixed_scale();
        let kind = BasisKind::Orthonormal;
        let lhat = reduced_laplacian(&s, kind);
        let d = lhat_rounding(&s, &basis_rows(kind, 3), &lhat, true).unwrap();
        let c = d[&(0, 0)][&vec![0, 0]];
        assert!((4.0 * U * 1e8..=1e-6).contains(&c), "{c}");
        let exact_only = lhat_rounding(&s, &basis_rows(kind, 3), &lhat, false).unwrap();
        assert!(exact_only[&(0, 0)][&vec![0, 0]] < c / 2.0, "{exact_only:?}");
    }
}
