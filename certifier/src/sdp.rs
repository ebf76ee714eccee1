//! A small SDP modelling layer on Clarabel: affine expressions in the decision variables,
//! equality rows, and symmetric blocks that must be positive semidefinite.
//!
//! Clarabel solves `min q^T x  s.t.  A x + s = b, s in K`. An equality `e(x) = 0` is a row of
//! the zero cone; a PSD block `S(x) >= 0` is one `PSDTriangleConeT(d)` whose slack is
//! `svec(S)`: the upper triangle stacked column by column (for col in 0..d, for row in
//! 0..=col) with the off-diagonal entries multiplied by sqrt(2) (see `svec_index`; tested on
//! an SDP with a known optimum in the tests below). Entries absent from a block are
//! structural zeros: their rows of `A` are empty and `b` is 0, which is what Clarabel's
//! chordal decomposition reads as sparsity. Explicit zeros are never stored in `A`.

use std::collections::BTreeMap;
use std::time::Instant;

use crate::sparse_chol::{psd_lower_bound_sparse, SparseSym};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverError, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

/// `constant + sum coef * x[var]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinExpr {
    pub terms: Vec<(usize, f64)>,
    pub constant: f64,
}

impl LinExpr {
    pub fn zero() -> Self {
        LinExpr::default()
    }
    pub fn constant(c: f64) -> Self {
        LinExpr {
            terms: Vec::new(),
            constant: c,
        }
    }
    pub fn var(index: usize, coef: f64) -> Self {
        LinExpr {
            terms: vec![(index, coef)],
            constant: 0.0,
        }
    }
    /// `self += k * other`.
    pub fn add_scaled(&mut self, other: &LinExpr, k: f64) {
        if k == 0.0 {
            return;
        }
        self.constant += k * other.constant;
        self.terms
            .extend(other.terms.iter().map(|&(v, c)| (v, c * k)));
    }
    pub fn add_var(&mut self, index: usize, coef: f64) {
        if coef != 0.0 {
            self.terms.push((index, coef));
        }
    }
    pub fn scaled(&self, k: f64) -> LinExpr {
        let mut e = LinExpr::zero();
        e.add_scaled(self, k);
        e
    }
    /// Merges repeated variables and drops exact zeros.
    pub fn normalize(&mut self) {
        if self.terms.len() > 1 {
            self.terms.sort_unstable_by_key(|t| t.0);
            let mut out: Vec<(usize, f64)> = Vec::with_capacity(self.terms.len());
            for &(v, c) in &self.terms {
                match out.last_mut() {
                    Some(last) if last.0 == v => last.1 += c,
                    _ => out.push((v, c)),
                }
            }
            self.terms = out;
        }
        self.terms.retain(|t| t.1 != 0.0);
    }
    /// True when the expression is identically zero (after `normalize`).
    pub fn is_zero(&self) -> bool {
        self.constant == 0.0 && self.terms.iter().all(|t| t.1 == 0.0)
    }
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.constant + self.terms.iter().map(|&(v, c)| c * x[v]).sum::<f64>()
    }
}

/// A symmetric `dim x dim` matrix of affine expressions; `entries` holds the upper triangle
/// `(row, col)` with `row <= col`; absent entries are structural zeros.
#[derive(Clone, Debug, Default)]
pub struct PsdBlock {
    pub name: String,
    pub dim: usize,
    pub entries: BTreeMap<(usize, usize), LinExpr>,
    /// False when the block's PSD-ness is implied by another block (it is then not sent
    /// to the solver, but still checked by the verification).
    pub implied: bool,
    /// True for a clique block of a decomposition made here (`sos::gram_constraint`): its
    /// structural zeros need no further decomposition by Clarabel.
    pub presplit: bool,
}

impl PsdBlock {
    pub fn new(name: impl Into<String>, dim: usize) -> Self {
        PsdBlock {
            name: name.into(),
            dim,
            entries: BTreeMap::new(),
            implied: false,
            presplit: false,
        }
    }
    /// The block's value at `x`, as a dense symmetric matrix.
    pub fn eval(&self, x: &[f64]) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(self.dim, self.dim);
        for (&(i, j), e) in &self.entries {
            let v = e.eval(x);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
        m
    }
    /// Smallest eigenvalue of the block at `x` (+inf for an empty block); above
    /// `EXACT_EIGEN_LIMIT` rows a certified lower bound from a sparse Cholesky instead
    /// ([`psd_lower_bound_sparse`]: its backward-error slack grows with the factor's row
    /// lengths, the dense [`psd_lower_bound`]'s with n^2, 5e-9 for the lifted program's
    /// 1,999-row multiplier at N = 1,000), which is all the verification needs.
    pub fn min_eigenvalue(&self, x: &[f64]) -> f64 {
        if self.dim == 0 {
            return f64::INFINITY;
        }
        if self.dim > EXACT_EIGEN_LIMIT {
            let mut sparse = SparseSym::new(self.dim);
            for (&(i, j), e) in &self.entries {
                sparse.add(i, j, e.eval(x));
            }
            if let Some(bound) = psd_lower_bound_sparse(&sparse) {
                return bound;
            }
            return psd_lower_bound(self.eval(x));
        }
        min_symmetric_eigenvalue(self.eval(x))
    }
}

impl PsdBlock {
    /// A proven lower bound on lambda_min of the block's `f64` value at x, for the
    /// verification: [`certified_min_eigenvalue`] up to [`EXACT_EIGEN_LIMIT`], above it
    /// [`PsdBlock::min_eigenvalue`]'s Cholesky bounds (already proven).
    pub fn certified_min_eigenvalue(&self, x: &[f64]) -> f64 {
        if self.dim == 0 || self.dim > EXACT_EIGEN_LIMIT {
            return self.min_eigenvalue(x);
        }
        certified_min_eigenvalue(self.eval(x))
    }
}

/// A proven lower bound on lambda_min(m), near the computed eigenvalue lam: the first
/// sigma (the one whose bound is 0 when lam is clearly positive, then min(lam, 0) - k base,
/// k = 1, 4, 16, 256, base = the slack at sigma = 0) for which the Cholesky factorisation of
/// m - sigma I succeeds gives lambda_min >= sigma - slack, slack = (4 n (n + 1) + 1) u
/// (max|m_ii| + |sigma|) (the backward error of [`psd_lower_bound`], plus the rounding of the
/// shifted diagonal). The computed eigenvalue alone is not a bound: its error is of the order
/// n u |m| (1e-7 for the Gram entries of 1e8 of `num_mixed_scale`). Falls back to
/// [`psd_lower_bound`].
pub fn certified_min_eigenvalue(m: DMatrix<f64>) -> f64 {
    let n = m.nrows();
    if n == 0 {
        return f64::INFINITY;
    }
    let lam = min_symmetric_eigenvalue(m.clone());
    let d = (0..n).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
    let rel = (4 * n * (n + 1) + 1) as f64 * f64::EPSILON * 0.5;
    let base = rel * d.max(f64::MIN_POSITIVE);
    // A clearly positive definite m first tries the sigma whose bound is exactly 0.
    let zero_bound = (lam > 2.0 * base).then_some(rel * d / (1.0 - rel));
    let shifts = [1.0, 4.0, 16.0, 256.0].map(|k| lam.min(0.0) - k * base);
    for sigma in zero_bound.into_iter().chain(shifts) {
        // Rounded up (the 1e-9 pays for computing it in f64).
        let slack = rel * (d + sigma.abs()) * (1.0 + 1e-9);
        let mut shifted = m.clone();
        for i in 0..n {
            shifted[(i, i)] -= sigma;
        }
        if nalgebra::Cholesky::new(shifted).is_some() {
            return (sigma - slack).min(lam);
        }
    }
    psd_lower_bound(m)
}

/// Blocks up to this size get their exact smallest eigenvalue.
pub const EXACT_EIGEN_LIMIT: usize = 200;

/// A lower bound on lambda_min(m) that is <= 0 whenever it is not exact: the smallest shift
/// tau in {0, 1e-14, ..., 1e-4} * max|m_ii| for which the Cholesky factorisation of m + tau I
/// succeeds, minus a backward-error slack 4 n (n + 1) u max|m_ii| (u = 2^-53), so that
/// m + (tau + slack) I is positive semidefinite. Falls back to the exact eigenvalue.
pub fn psd_lower_bound(m: DMatrix<f64>) -> f64 {
    let n = m.nrows();
    let d = (0..n)
        .map(|i| m[(i, i)].abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let slack = 4.0 * (n * (n + 1)) as f64 * f64::EPSILON * 0.5 * d;
    for k in [
        None,
        Some(-14),
        Some(-12),
        Some(-10),
        Some(-8),
        Some(-6),
        Some(-4),
    ] {
        let tau = k.map_or(0.0, |e| d * 10f64.powi(e));
        let mut shifted = m.clone();
        for i in 0..n {
            shifted[(i, i)] += tau;
        }
        if nalgebra::Cholesky::new(shifted).is_some() {
            return -(tau + slack);
        }
    }
    min_symmetric_eigenvalue(m)
}

/// Smallest eigenvalue of a dense symmetric matrix.
pub fn min_symmetric_eigenvalue(m: DMatrix<f64>) -> f64 {
    m.symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// Position of the upper-triangle entry (row, col), row <= col, in the column-stacked
/// svec of a PSD triangle cone.
pub fn svec_index(row: usize, col: usize) -> usize {
    debug_assert!(row <= col);
    col * (col + 1) / 2 + row
}

/// `minimise objective^T x` subject to equalities and PSD blocks.
#[derive(Clone, Debug, Default)]
pub struct SdpProblem {
    pub nvars: usize,
    pub var_names: Vec<String>,
    pub objective: Vec<(usize, f64)>,
    pub equalities: Vec<LinExpr>,
    pub blocks: Vec<PsdBlock>,
}

/// Size of an assembled problem, as reported (`sdp_size`).
#[derive(Clone, Debug, Default, serde::Serialize, PartialEq)]
pub struct SdpSize {
    /// Dimensions of the PSD blocks sent to Clarabel, in model order.
    pub psd_dims: Vec<usize>,
    /// Dimension of the Gram matrix of the main SOS constraint.
    pub gram_dim: usize,
    /// Decision variables.
    pub variables: usize,
    /// Constraint rows (equalities plus svec entries of every PSD block).
    pub constraints: usize,
    /// Equality rows.
    pub equalities: usize,
    /// Non-zeros of the constraint matrix A.
    pub nonzeros: usize,
    /// svec entries that are structural zeros (rows with A = 0 and b = 0).
    pub structural_zeros: usize,
}

/// Solver settings that matter here.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SolveSettings {
    pub equilibrate: bool,
    /// Clarabel's chordal decomposition of sparse PSD cones.
    pub chordal: bool,
    pub max_iter: u32,
    /// Clarabel's tol_feas, tol_gap_abs and tol_gap_rel.
    pub tol: f64,
    pub verbose: bool,
    /// Iterative refinement of the KKT solves. Off by default: it cost a third of the
    /// solve time on the ring family and the a-posteriori verification is what the verdict
    /// relies on. [`crate::certify()`] retries with it on when a solve does not end `Solved`.
    pub refinement: bool,
}

impl Default for SolveSettings {
    fn default() -> Self {
        SolveSettings {
            equilibrate: true,
            chordal: true,
            max_iter: 200,
            tol: 1e-8,
            verbose: false,
            refinement: false,
        }
    }
}

/// What Clarabel returned.
#[derive(Clone, Debug)]
pub struct SdpSolution {
    pub status: SolverStatus,
    pub x: Vec<f64>,
    pub objective: f64,
    pub iterations: u32,
    pub seconds: f64,
    /// CPU time of the solving thread.
    pub cpu_seconds: f64,
    pub size: SdpSize,
}

impl SdpSolution {
    /// `Solved` or `AlmostSolved`: a primal point worth verifying.
    pub fn has_point(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
    pub fn status_text(&self) -> String {
        format!("{:?}", self.status)
    }
}

impl SdpProblem {
    pub fn new_var(&mut self, name: impl Into<String>) -> usize {
        self.nvars += 1;
        self.var_names.push(name.into());
        self.nvars - 1
    }

    /// Dimensions of the PSD blocks Clarabel will see, in model order: implied blocks
    /// ([`PsdBlock::implied`]) and empty ones are never sent, so they cost no memory.
    pub fn solver_psd_dims(&self) -> Vec<usize> {
        self.blocks
            .iter()
            .filter(|b| b.dim > 0 && !b.implied)
            .map(|b| b.dim)
            .collect()
    }

    /// Whether Clarabel's chordal decomposition has work to do: a block it gets has
    /// structural zeros and is not [`PsdBlock::presplit`]. Its set-up loops over every
    /// variable for every clique it finds, so it is off when nothing needs it.
    pub fn needs_solver_decomposition(&self) -> bool {
        self.blocks.iter().any(|b| {
            b.dim > 0 && !b.implied && !b.presplit && b.entries.len() < b.dim * (b.dim + 1) / 2
        })
    }

    /// Builds `(A, b, cones)` for Clarabel. Public for the packing tests.
    pub fn assemble(&self) -> (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>, SdpSize) {
        let sqrt2 = std::f64::consts::SQRT_2;
        // Column-wise triplets.
        let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); self.nvars];
        let mut b = Vec::new();
        let mut cones = Vec::new();
        let mut structural_zeros = 0;
        let push_row =
            |e: &LinExpr, scale: f64, b: &mut Vec<f64>, cols: &mut Vec<Vec<(usize, f64)>>| {
                let row = b.len();
                let mut e = e.clone();
                e.normalize();
                // Equality: a.x + const = 0  ->  A = a, b = -const, s = 0.
                // PSD slack: s = scale * (const + a.x) = b - A x  ->  A = -scale a, b = scale const.
                let sign = if scale == 0.0 { 1.0 } else { -scale };
                for &(v, c) in &e.terms {
                    cols[v].push((row, sign * c));
                }
                b.push(if scale == 0.0 {
                    -e.constant
                } else {
                    scale * e.constant
                });
            };
        for e in &self.equalities {
            push_row(e, 0.0, &mut b, &mut cols);
        }
        if !self.equalities.is_empty() {
            cones.push(SupportedConeT::ZeroConeT(self.equalities.len()));
        }
        let empty = LinExpr::zero();
        for block in &self.blocks {
            if block.dim == 0 || block.implied {
                continue;
            }
            for col in 0..block.dim {
                for row in 0..=col {
                    let scale = if row == col { 1.0 } else { sqrt2 };
                    match block.entries.get(&(row, col)) {
                        Some(e) => push_row(e, scale, &mut b, &mut cols),
                        None => {
                            structural_zeros += 1;
                            push_row(&empty, scale, &mut b, &mut cols)
                        }
                    }
                }
            }
            cones.push(SupportedConeT::PSDTriangleConeT(block.dim));
        }
        let m = b.len();
        let mut colptr = Vec::with_capacity(self.nvars + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for col in cols.iter_mut() {
            col.sort_unstable_by_key(|t| t.0);
            let mut last: Option<usize> = None;
            for &(r, v) in col.iter() {
                if last == Some(r) {
                    *nzval.last_mut().unwrap() += v;
                } else {
                    rowval.push(r);
                    nzval.push(v);
                    last = Some(r);
                }
            }
            colptr.push(rowval.len());
        }
        // Drop zeros created by cancellation (rebuild).
        let a = drop_zeros(CscMatrix::new(m, self.nvars, colptr, rowval, nzval));
        let size = SdpSize {
            psd_dims: self.solver_psd_dims(),
            gram_dim: 0,
            variables: self.nvars,
            constraints: m,
            equalities: self.equalities.len(),
            nonzeros: a.nzval.len(),
            structural_zeros,
        };
        (a, b, cones, size)
    }

    /// Solves with Clarabel. Clarabel rejecting the problem data is an error (a bug in the
    /// assembly, not a numerical outcome of the solve).
    pub fn solve(&self, settings: &SolveSettings) -> Result<SdpSolution, SolverError> {
        single_threaded_blas();
        let start = Instant::now();
        let cpu_start = thread_cpu_seconds();
        let (a, b, cones, size) = self.assemble();
        let mut q = vec![0.0; self.nvars];
        for &(v, c) in &self.objective {
            q[v] += c;
        }
        let p = CscMatrix::zeros((self.nvars, self.nvars));
        let s = DefaultSettingsBuilder::default()
            .verbose(settings.verbose)
            .equilibrate_enable(settings.equilibrate)
            .chordal_decomposition_enable(settings.chordal && self.needs_solver_decomposition())
            .max_iter(settings.max_iter)
            .tol_gap_abs(settings.tol)
            .tol_gap_rel(settings.tol)
            .tol_feas(settings.tol)
            .max_threads(1)
            .iterative_refinement_enable(settings.refinement)
            .build()
            .expect("valid Clarabel settings");
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, s)?;
        solver.solve();
        if settings.verbose {
            if let Some(t) = &solver.timers {
                t.print();
            }
        }
        let sol = &solver.solution;
        Ok(SdpSolution {
            status: sol.status,
            x: sol.x.clone(),
            objective: sol.obj_val,
            iterations: sol.iterations,
            seconds: start.elapsed().as_secs_f64(),
            cpu_seconds: thread_cpu_seconds() - cpu_start,
            size,
        })
    }
}

extern "C" {
    fn openblas_set_num_threads(num_threads: std::os::raw::c_int);
}

/// The PSD cones' BLAS/LAPACK calls are on blocks of a few dozen rows, where OpenBLAS's
/// threads only spin (measured: sched_yield in the profile); one thread is faster.
fn single_threaded_blas() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: a plain setter of OpenBLAS's global thread count, called once before use.
    ONCE.call_once(|| unsafe { openblas_set_num_threads(1) });
}

/// CPU time of the calling thread (Linux /proc/thread-self/schedstat; 0 elsewhere), so
/// that measurements are meaningful on a shared machine.
pub fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|t| {
            t.split_whitespace()
                .next()
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map_or(0.0, |ns| ns * 1e-9)
}

fn drop_zeros(a: CscMatrix<f64>) -> CscMatrix<f64> {
    if a.nzval.iter().all(|v| *v != 0.0) {
        return a;
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..a.n {
        for k in a.colptr[c]..a.colptr[c + 1] {
            if a.nzval[k] != 0.0 {
                rowval.push(a.rowval[k]);
                nzval.push(a.nzval[k]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(a.m, a.n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Entries of 1e8 with lambda_min = 5e-5 exactly to 1e-13: the proven bound is at most
    /// that and about 0 (its slack is 2.8e-7 of the diagonal's 1e8, paid only below zero); a
    /// negative eigenvalue is bounded below, within its slack.
    #[test]
    fn certified_eigenvalue_bounds_are_below_the_truth() {
        let m = DMatrix::from_row_slice(2, 2, &[1e8, 1e8, 1e8, 1e8 + 1e-4]);
        let b = certified_min_eigenvalue(m);
        assert!((-1e-12..=0.0).contains(&b), "{b} (the truth is 5e-5)");
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1e-3]);
        let b = certified_min_eigenvalue(m);
        assert!(b <= -1e-3 && b > -1.000001e-3, "{b}");
    }

    #[test]
    fn svec_is_column_stacked_upper_triangle() {
        assert_eq!(svec_index(0, 0), 0);
        assert_eq!(svec_index(0, 1), 1);
        assert_eq!(svec_index(1, 1), 2);
        assert_eq!(svec_index(0, 2), 3);
        assert_eq!(svec_index(2, 2), 5);
    }

    #[test]
    fn cholesky_lower_bound_brackets_the_eigenvalue() {
        let n = 40;
        let mut m = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            m[(i, i)] = 2.0;
            if i + 1 < n {
                m[(i, i + 1)] = -1.0;
                m[(i + 1, i)] = -1.0;
            }
        }
        let exact = min_symmetric_eigenvalue(m.clone()); // 2 - 2 cos(pi / 41) > 0
        let lb = psd_lower_bound(m.clone());
        assert!(lb <= exact && lb > -1e-10, "{lb} {exact}");
        // Indefinite: shift by -0.5 gives a negative eigenvalue; the bound must stay below it.
        for i in 0..n {
            m[(i, i)] -= 0.5;
        }
        let exact = min_symmetric_eigenvalue(m.clone());
        assert!(psd_lower_bound(m) <= exact);
    }

    #[test]
    fn linexpr_normalize_and_eval() {
        let mut e = LinExpr::var(2, 1.0);
        e.add_var(0, 3.0);
        e.add_var(2, -1.0);
        e.constant = 0.5;
        e.normalize();
        assert_eq!(e.terms, vec![(0, 3.0)]);
        assert_eq!(e.eval(&[2.0, 0.0, 7.0]), 6.5);
    }

    /// min t s.t. [[t, 1], [1, t]] >= 0: optimum t = 1 (eigenvalues t - 1, t + 1).
    /// The off-diagonal 1 must be packed as sqrt(2) * 1; packing it as 1 would give
    /// t = 1/sqrt(2), and a transposed (lower) packing would make no difference here,
    /// so the next test breaks that symmetry.
    #[test]
    fn psd_packing_known_optimum_2x2() {
        let mut p = SdpProblem::default();
        let t = p.new_var("t");
        p.objective = vec![(t, 1.0)];
        let mut blk = PsdBlock::new("S", 2);
        blk.entries.insert((0, 0), LinExpr::var(t, 1.0));
        blk.entries.insert((0, 1), LinExpr::constant(1.0));
        blk.entries.insert((1, 1), LinExpr::var(t, 1.0));
        p.blocks.push(blk);
        let sol = p.solve(&SolveSettings::default()).expect("valid problem");
        assert_eq!(sol.status, SolverStatus::Solved);
        assert!((sol.x[t] - 1.0).abs() < 1e-6, "t = {}", sol.x[t]);
    }

    /// max c s.t. [[2, 1, 0], [1, 2, 1], [0, 1, 2]] - c I >= 0 with a 3x3 block that has a
    /// structural zero at (0, 2): the optimum is lambda_min = 2 - sqrt(2). Any mistake in
    /// the order of the svec (row/col swapped, column vs row stacking) or the sqrt(2)
    /// scaling moves the answer.
    #[test]
    fn psd_packing_known_optimum_3x3_with_structural_zero() {
        let mut p = SdpProblem::default();
        let c = p.new_var("c");
        p.objective = vec![(c, -1.0)];
        let mut blk = PsdBlock::new("S", 3);
        for i in 0..3 {
            let mut e = LinExpr::constant(2.0);
            e.add_var(c, -1.0);
            blk.entries.insert((i, i), e);
        }
        blk.entries.insert((0, 1), LinExpr::constant(1.0));
        blk.entries.insert((1, 2), LinExpr::constant(1.0));
        p.blocks.push(blk);
        let (_, b, _, size) = p.assemble();
        assert_eq!(size.structural_zeros, 1);
        assert_eq!(b[svec_index(0, 2)], 0.0);
        assert!((b[svec_index(0, 1)] - std::f64::consts::SQRT_2).abs() < 1e-15);
        let sol = p.solve(&SolveSettings::default()).expect("valid problem");
        assert_eq!(sol.status, SolverStatus::Solved);
        assert!(
            (sol.x[c] - (2.0 - 2f64.sqrt())).abs() < 1e-6,
            "c = {}",
            sol.x[c]
        );
    }

    /// An asymmetric off-diagonal pattern: max c s.t. [[1, 0, 0.5], [0, 3, 0], [0.5, 0, 1]]
    /// - c I >= 0, optimum 0.5. Swapping the packing of (0,2) with (1,1) would change it.
    #[test]
    fn psd_packing_far_corner() {
        let mut p = SdpProblem::default();
        let c = p.new_var("c");
        p.objective = vec![(c, -1.0)];
        let mut blk = PsdBlock::new("S", 3);
        for (i, d) in [1.0, 3.0, 1.0].into_iter().enumerate() {
            let mut e = LinExpr::constant(d);
            e.add_var(c, -1.0);
            blk.entries.insert((i, i), e);
        }
        blk.entries.insert((0, 2), LinExpr::constant(0.5));
        p.blocks.push(blk);
        let sol = p.solve(&SolveSettings::default()).expect("valid problem");
        assert_eq!(sol.status, SolverStatus::Solved);
        assert!((sol.x[c] - 0.5).abs() < 1e-6, "c = {}", sol.x[c]);
    }
}
