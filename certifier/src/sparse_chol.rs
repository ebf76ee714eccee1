//! A certified lower bound on the smallest eigenvalue of a sparse symmetric matrix: a sparse
//! Cholesky factorisation of A + tau I with a backward-error slack, for the assembled Gram
//! matrix of a clique decomposition and for the Haar vertex checks of module `haar`.
//!
//! Why: S = sum_C E_C^T X_C E_C is what must be PSD for the SOS identity, not every X_C (the
//! split of a shared entry across cliques is arbitrary); bounding S by the negative parts of
//! the X_C paid for each clique's share of the solver's residual on its own (the lifted
//! lambda_2 program at N = 1,000: X_C down to -1.6e-8, 3.5e-3 of its bound).
//!
//! **Symbolic once, numeric many times.** The fill-reducing ordering (faer's approximate
//! minimum degree) and the factor's pattern depend on A's pattern only; [`SymbolicChol`] finds
//! them once, and each factorisation of a matrix of that pattern (every shift of the bisection
//! below, every vertex of one graph's cells) is numeric only (faer's simplicial up-looking
//! Cholesky). The minimum-degree elimination on ordered maps this replaces found both again
//! for every factorisation: 69% of a 1,000-agent margin event (docs/performance.md).
//!
//! Soundness (Higham, Accuracy and Stability of Numerical Algorithms, Thm 10.3, which holds
//! for any order of the inner products and so for any symmetric permutation P): the computed
//! factor satisfies L L^T = P (A + tau I) P^T + dA with |dA| <= gamma_(c+1) |L| |L^T|
//! entrywise, c the most nonzeros in a row of L, gamma_k = k u / (1 - k u). So ||dA||_2 <=
//! gamma_(c+1) max_i sum_k |L_ik| sum_j |L_jk| (|L| |L^T| is symmetric and nonnegative), and
//! A >= -(tau + ||dA||_2 + u (max |A_ii| + tau)) I (the last term for rounding the shift into
//! the diagonal). The simplicial factor is forced: the supernodal one's dense blocks would be
//! factored by blocked kernels this bound was not checked for.

use std::collections::BTreeMap;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Par, Side};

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

    /// The upper triangle by columns, each column's diagonal last: (pattern, values).
    fn upper_by_columns(&self) -> (UpperPattern, Vec<f64>) {
        let n = self.diag.len();
        let mut pattern = UpperPattern {
            col_ptr: Vec::with_capacity(n + 1),
            row_idx: Vec::new(),
        };
        let mut values = Vec::new();
        pattern.col_ptr.push(0);
        for (j, row) in self.rows.iter().enumerate() {
            for (&i, &v) in row.range(..j) {
                pattern.row_idx.push(i);
                values.push(v);
            }
            pattern.row_idx.push(j);
            values.push(self.diag[j]);
            pattern.col_ptr.push(pattern.row_idx.len());
        }
        (pattern, values)
    }
}

/// The pattern of a symmetric matrix's upper triangle by columns (compressed sparse columns,
/// row indices ascending, every diagonal entry present).
#[derive(Clone, Debug, PartialEq)]
pub struct UpperPattern {
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
}

impl UpperPattern {
    /// The pattern of the entries `(i, j)` (either triangle, repeats allowed) and every
    /// diagonal of an n x n matrix.
    pub fn from_entries(n: usize, entries: impl IntoIterator<Item = (usize, usize)>) -> Self {
        let mut columns: Vec<Vec<usize>> = (0..n).map(|j| vec![j]).collect();
        for (i, j) in entries {
            columns[i.max(j)].push(i.min(j));
        }
        let mut pattern = UpperPattern {
            col_ptr: vec![0],
            row_idx: Vec::new(),
        };
        for mut column in columns {
            column.sort_unstable();
            column.dedup();
            pattern.row_idx.extend(column);
            pattern.col_ptr.push(pattern.row_idx.len());
        }
        pattern
    }

    pub fn dim(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// The position of entry (i, j) (either triangle) in the values, if it is in the pattern.
    pub fn slot(&self, i: usize, j: usize) -> Option<usize> {
        let (row, col) = (i.min(j), i.max(j));
        let start = self.col_ptr[col];
        self.row_idx[start..self.col_ptr[col + 1]]
            .binary_search(&row)
            .ok()
            .map(|k| start + k)
    }
}

/// The symbolic analysis of one pattern, for numeric factorisations of any matrix that has it
/// (module docs).
pub struct SymbolicChol {
    pattern: UpperPattern,
    /// The diagonal's positions in the values (where a shift goes).
    diag_slots: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    /// The factor's pattern: column k of L holds rows `l_row_idx[l_col_ptr[k]..l_col_ptr[k +
    /// 1]]`, its diagonal first.
    l_col_ptr: Vec<usize>,
    l_row_idx: Vec<usize>,
    /// c of the slack: the most nonzeros in a row of L.
    max_row_len: usize,
}

impl SymbolicChol {
    /// The ordering and the factor's pattern for `pattern`; None if a column does not end
    /// with its diagonal (the pattern's rule) or faer cannot allocate them.
    pub fn analyse(pattern: UpperPattern) -> Option<Self> {
        let n = pattern.dim();
        let diag_slots: Vec<usize> = (0..n).map(|j| pattern.col_ptr[j + 1] - 1).collect();
        if diag_slots
            .iter()
            .enumerate()
            .any(|(j, &k)| pattern.row_idx.get(k) != Some(&j))
        {
            return None;
        }
        let symbolic = factorize_symbolic_cholesky(
            SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx),
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold:
                    faer::sparse::linalg::SupernodalThreshold::FORCE_SIMPLICIAL,
                ..Default::default()
            },
        )
        .ok()?;
        let SymbolicCholeskyRaw::Simplicial(simplicial) = symbolic.raw() else {
            return None;
        };
        let (l_col_ptr, l_row_idx) = (simplicial.col_ptr().to_vec(), simplicial.row_idx().to_vec());
        let mut row_len = vec![0usize; n];
        for &i in &l_row_idx {
            row_len[i] += 1;
        }
        let max_row_len = row_len.into_iter().max().unwrap_or(1);
        Some(SymbolicChol {
            pattern,
            diag_slots,
            symbolic,
            l_col_ptr,
            l_row_idx,
            max_row_len,
        })
    }

    pub fn pattern(&self) -> &UpperPattern {
        &self.pattern
    }

    /// The diagonal's positions in the values.
    pub fn diag_slots(&self) -> &[usize] {
        &self.diag_slots
    }

    /// A lower bound on lambda_min of the matrix with these `values` (in the pattern's order)
    /// that is <= 0: minus the smallest shift tau for which the factorisation of a + tau I
    /// succeeds (0, else the first decade in 1e-14..1e-4 * max|a_ii| that works, refined by
    /// ten bisections of its logarithm), minus its backward-error slack (module docs). None
    /// when no shift up to 1e-4 max|a_ii| works.
    pub fn psd_lower_bound(&self, values: &[f64]) -> Option<f64> {
        let d = self
            .diag_slots
            .iter()
            .map(|&k| values[k].abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let bound = |tau: f64, slack: f64| -(tau + slack + f64::EPSILON * (d + tau));
        let mut work = Workspace::new(self, values);
        if let Some(slack) = work.factor_slack(self, 0.0) {
            return Some(bound(0.0, slack));
        }
        let mut failed = -16.0;
        for e in [-14.0, -12.0, -10.0, -8.0, -6.0, -4.0] {
            let Some(mut slack) = work.factor_slack(self, d * 10f64.powf(e)) else {
                failed = e;
                continue;
            };
            let mut works = e;
            for _ in 0..10 {
                let mid = 0.5 * (failed + works);
                match work.factor_slack(self, d * 10f64.powf(mid)) {
                    Some(s) => (works, slack) = (mid, s),
                    None => failed = mid,
                }
            }
            return Some(bound(d * 10f64.powf(works), slack));
        }
        None
    }
}

/// The buffers of one bound: the shifted values, the factor and faer's scratch memory.
struct Workspace<'v> {
    values: &'v [f64],
    shifted: Vec<f64>,
    l_values: Vec<f64>,
    memory: MemBuffer,
}

impl<'v> Workspace<'v> {
    fn new(chol: &SymbolicChol, values: &'v [f64]) -> Self {
        let scratch = chol
            .symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
        Workspace {
            values,
            shifted: values.to_vec(),
            l_values: vec![0.0; chol.symbolic.len_val()],
            memory: MemBuffer::new(scratch),
        }
    }

    /// Factors a + tau I; the slack bound on ||dA||_2, or None if a pivot is not positive (a
    /// NaN pivot fails too).
    fn factor_slack(&mut self, chol: &SymbolicChol, tau: f64) -> Option<f64> {
        let n = chol.pattern.dim();
        self.shifted.copy_from_slice(self.values);
        for &k in &chol.diag_slots {
            self.shifted[k] += tau;
        }
        let pattern = &chol.pattern;
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx),
            &self.shifted,
        );
        chol.symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                Side::Upper,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.memory),
                Default::default(),
            )
            .ok()?;
        // The column sums of |L|, then each row's sum_k |L_ik| colsum_k.
        let col_sum: Vec<f64> = chol
            .l_col_ptr
            .windows(2)
            .map(|w| self.l_values[w[0]..w[1]].iter().map(|x| x.abs()).sum())
            .collect();
        let mut row_sum = vec![0.0; n];
        for (k, w) in chol.l_col_ptr.windows(2).enumerate() {
            for p in w[0]..w[1] {
                row_sum[chol.l_row_idx[p]] += self.l_values[p].abs() * col_sum[k];
            }
        }
        let ku = (chol.max_row_len + 1) as f64 * f64::EPSILON * 0.5;
        let gamma = ku / (1.0 - ku);
        Some(gamma * row_sum.into_iter().fold(0.0, f64::max))
    }
}

/// [`SymbolicChol::psd_lower_bound`] of one matrix (its pattern analysed for it alone).
pub fn psd_lower_bound_sparse(a: &SparseSym) -> Option<f64> {
    let (pattern, values) = a.upper_by_columns();
    SymbolicChol::analyse(pattern)?.psd_lower_bound(&values)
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

    /// One analysis serves every matrix of its pattern: the bounds of differently shifted
    /// rings through one [`SymbolicChol`] equal those of a fresh analysis each, and a NaN
    /// fails the factorisation rather than passing it.
    #[test]
    fn one_analysis_serves_every_matrix_of_its_pattern() {
        let (s, _) = ring_matrix(80, 0.0);
        let (pattern, _) = s.upper_by_columns();
        let entries = (0..80).flat_map(|i| [(i, (i + 1) % 80), ((i + 2) % 80, i)]);
        assert_eq!(UpperPattern::from_entries(80, entries), pattern);
        let chol = SymbolicChol::analyse(pattern.clone()).expect("analysed");
        for shift in [1e-2, 0.0, -1e-8, -1e-5] {
            let (s, dense) = ring_matrix(80, shift);
            let (_, values) = s.upper_by_columns();
            let reused = chol.psd_lower_bound(&values).expect("a shift works");
            assert_eq!(Some(reused), psd_lower_bound_sparse(&s));
            assert!(reused <= dense.symmetric_eigenvalues().min());
        }
        let (s, _) = ring_matrix(80, 1.0);
        let (_, mut values) = s.upper_by_columns();
        values[pattern.slot(3, 4).expect("in the ring")] = f64::NAN;
        assert_eq!(chol.psd_lower_bound(&values), None);
        assert_eq!(pattern.slot(0, 40), None);
        // A column without its diagonal last breaks the pattern's rule: refused.
        let mut broken = pattern.clone();
        let (a, b) = (broken.col_ptr[1], broken.col_ptr[2] - 1);
        broken.row_idx.swap(a, b);
        assert!(SymbolicChol::analyse(broken).is_none());
    }
}
