//! A certified lower bound on the smallest eigenvalue of a sparse symmetric matrix: a sparse
//! Cholesky factorisation (minimum-degree elimination, fill allowed) of A + tau I with a
//! backward-error slack, for the assembled Gram matrix of a clique decomposition.
//!
//! Why: S = sum_C E_C^T X_C E_C is what must be PSD for the SOS identity, not every X_C (the
//! split of a shared entry across cliques is arbitrary); bounding S by the negative parts of
//! the X_C paid for each clique's share of the solver's residual on its own (the lifted
//! lambda_2 program at N = 1,000: X_C down to -1.6e-8, 3.5e-3 of its bound).
//!
//! Soundness (Higham, Accuracy and Stability of Numerical Algorithms, Thm 10.3): the computed
//! factor satisfies L L^T = A + tau I + dA with |dA| <= gamma_(c+1) |L| |L^T| entrywise, c the
//! most nonzeros in a row of L, gamma_k = k u / (1 - k u). So ||dA||_2 <= gamma_(c+1) max_i
//! sum_k |L_ik| sum_j |L_jk|, and A >= -(tau + ||dA||_2 + u (max |A_ii| + tau)) I (the last
//! term for rounding the shift into the diagonal).

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

/// A symmetric matrix by rows: `rows[i]` holds the entries (j, A_ij) of row i, j != i, and
/// `diag[i]` = A_ii.
#[derive(Clone, Debug, Default)]
pub struct SparseSym {
    pub diag: Vec<f64>,
    pub rows: Vec<BTreeMap<usize, f64>>,
}

impl SparseSym {
    pub fn new(n: usize) -> Self {
        SparseSym {
            diag: vec![0.0; n],
            rows: vec![BTreeMap::new(); n],
        }
    }

    /// A_ij += v (and A_ji).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        if i == j {
            self.diag[i] += v;
        } else {
            *self.rows[i].entry(j).or_default() += v;
            *self.rows[j].entry(i).or_default() += v;
        }
    }
}

/// A lower bound on lambda_min(a) that is <= 0: minus the smallest shift tau for which the
/// factorisation of a + tau I succeeds (0, else the first decade in 1e-14..1e-4 * max|a_ii|
/// that works, refined by ten bisections of its logarithm), minus its backward-error slack
/// (module docs). None when no shift up to 1e-4 max|a_ii| works.
pub fn psd_lower_bound_sparse(a: &SparseSym) -> Option<f64> {
    let d = a
        .diag
        .iter()
        .map(|x| x.abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let bound = |tau: f64, slack: f64| -(tau + slack + f64::EPSILON * (d + tau));
    if let Some(slack) = factor_slack(a, 0.0) {
        return Some(bound(0.0, slack));
    }
    let mut failed = -16.0;
    for e in [-14.0, -12.0, -10.0, -8.0, -6.0, -4.0] {
        let Some(mut slack) = factor_slack(a, d * 10f64.powf(e)) else {
            failed = e;
            continue;
        };
        let mut works = e;
        for _ in 0..10 {
            let mid = 0.5 * (failed + works);
            match factor_slack(a, d * 10f64.powf(mid)) {
                Some(s) => (works, slack) = (mid, s),
                None => failed = mid,
            }
        }
        return Some(bound(d * 10f64.powf(works), slack));
    }
    None
}

/// Factors a + tau I by minimum-degree elimination; the slack bound on ||dA||_2, or None if
/// a pivot is not positive.
fn factor_slack(a: &SparseSym, tau: f64) -> Option<f64> {
    let n = a.diag.len();
    let mut diag: Vec<f64> = a.diag.iter().map(|x| x + tau).collect();
    let mut rows = a.rows.clone();
    let mut eliminated = vec![false; n];
    // |L| by rows (k, |L_ik|) and the column sums of |L|.
    let mut l_rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    let mut col_sum = vec![0.0; n];
    // The node of smallest (degree, index) next: a heap with stale entries skipped (an entry
    // is current when the node is not eliminated and its degree is what was pushed).
    let mut queue: BinaryHeap<Reverse<(usize, usize)>> =
        (0..n).map(|v| Reverse((rows[v].len(), v))).collect();
    for _ in 0..n {
        let v = loop {
            let Reverse((degree, v)) = queue.pop()?;
            if !eliminated[v] && rows[v].len() == degree {
                break v;
            }
        };
        let pivot = diag[v];
        // A NaN pivot fails too.
        if pivot.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let lvv = pivot.sqrt();
        let column: Vec<(usize, f64)> = std::mem::take(&mut rows[v])
            .into_iter()
            .map(|(i, x)| (i, x / lvv))
            .collect();
        eliminated[v] = true;
        l_rows[v].push((v, lvv));
        col_sum[v] = lvv + column.iter().map(|&(_, x)| x.abs()).sum::<f64>();
        for (x, &(i, li)) in column.iter().enumerate() {
            l_rows[i].push((v, li.abs()));
            rows[i].remove(&v);
            diag[i] -= li * li;
            for &(j, lj) in &column[x + 1..] {
                *rows[i].entry(j).or_default() -= li * lj;
                *rows[j].entry(i).or_default() -= li * lj;
            }
        }
        for &(i, _) in &column {
            queue.push(Reverse((rows[i].len(), i)));
        }
    }
    let c = l_rows.iter().map(Vec::len).max().unwrap_or(1);
    let ku = (c + 1) as f64 * f64::EPSILON * 0.5;
    let gamma = ku / (1.0 - ku);
    let worst = l_rows
        .iter()
        .map(|r| r.iter().map(|&(k, x)| x * col_sum[k]).sum::<f64>())
        .fold(0.0, f64::max);
    Some(gamma * worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// A banded matrix with wrap-around (a ring's pattern) shifted to a chosen lambda_min.
    fn ring_matrix(n: usize, shift_to: f64) -> (SparseSym, DMatrix<f64>) {
        let mut dense = DMatrix::zeros(n, n);
        for i in 0..n {
            for off in [1, 2] {
                let j = (i + off) % n;
                let w = 1.0 + 0.1 * ((i * 7 + off) % 5) as f64;
                dense[(i, i)] += w;
                dense[(j, j)] += w;
                dense[(i, j)] -= w;
                dense[(j, i)] -= w;
            }
        }
        // The Laplacian has lambda_min = 0; shift it.
        for i in 0..n {
            dense[(i, i)] += shift_to;
        }
        let mut s = SparseSym::new(n);
        for i in 0..n {
            for j in i..n {
                if dense[(i, j)] != 0.0 {
                    s.add(i, j, dense[(i, j)]);
                }
            }
        }
        (s, dense)
    }

    #[test]
    fn the_bound_is_below_the_smallest_eigenvalue_and_close_to_it() {
        for shift in [1e-3, 0.0, -1e-9, -1e-6] {
            let (s, dense) = ring_matrix(60, shift);
            let exact = dense.symmetric_eigenvalues().min();
            let bound = psd_lower_bound_sparse(&s).expect("a shift up to 1e-4 works");
            assert!(bound <= exact, "{bound} > {exact} (shift {shift})");
            // Within 1% of a negative lambda_min (the bisected shift), or the slack when PSD.
            assert!(bound >= exact.min(0.0) * 1.01 - 1e-12, "{bound} vs {exact}");
        }
        let (s, _) = ring_matrix(10, -1.0);
        assert_eq!(psd_lower_bound_sparse(&s), None);
    }
}
