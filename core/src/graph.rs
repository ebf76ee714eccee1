//! Graph algebra: the weighted Laplacian (2) and its smallest eigenvalue on the complement
//! of 1 (Lemma 1: the graph is connected iff it is positive).

use nalgebra::DMatrix;

/// Whether `edges` join all `n` vertices (union-find, O(n + |E|)); `parent` is scratch space,
/// so a caller that asks every step allocates nothing.
pub fn is_connected(
    n: usize,
    edges: impl IntoIterator<Item = (usize, usize)>,
    parent: &mut Vec<usize>,
) -> bool {
    parent.clear();
    parent.extend(0..n);
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut components = n;
    for (i, j) in edges {
        let (a, b) = (root(parent, i), root(parent, j));
        if a != b {
            parent[a] = b;
            components -= 1;
        }
    }
    components <= 1
}

/// L = Delta - G for undirected weighted edges (i, j, w).
pub fn laplacian(n: usize, edges: impl IntoIterator<Item = (usize, usize, f64)>) -> DMatrix<f64> {
    let mut l = DMatrix::zeros(n, n);
    for (i, j, w) in edges {
        l[(i, j)] -= w;
        l[(j, i)] -= w;
        l[(i, i)] += w;
        l[(j, j)] += w;
    }
    l
}

/// The smallest eigenvalue of a symmetric Laplacian restricted to the complement of 1,
/// i.e. lambda_2 when all weights are non-negative; negative weights can make it negative.
///
/// 1 is an eigenvector of every Laplacian (eigenvalue 0), so adding `shift * 11^T / n`
/// moves that eigenvalue to `shift` and leaves the others; `shift` above every
/// eigenvalue's magnitude (Gershgorin) makes the smallest remaining one the answer.
pub fn restricted_min_eigenvalue(l: &DMatrix<f64>) -> f64 {
    let n = l.nrows();
    if n < 2 {
        return f64::INFINITY;
    }
    let gershgorin = (0..n)
        .map(|i| (0..n).map(|j| l[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let shift = 1.0 + 2.0 * gershgorin;
    let shifted = l + DMatrix::from_element(n, n, shift / n as f64);
    shifted
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// The most Lanczos iterations [`restricted_min_eigenvalue_sparse`] takes.
pub const LANCZOS_MAX_ITERATIONS: usize = 400;

/// The restricted smallest Laplacian eigenvalue of [`restricted_min_eigenvalue`] by the
/// Lanczos method on the sparse Laplacian: O(N + |E|) work per iteration and memory
/// O(N + |E|), where the dense solve is O(N^3) work and O(N^2) memory.
///
/// The Krylov space is kept in the complement of 1 (the start vector and every new vector
/// are projected on it; L maps it into itself), so the smallest Ritz value of the
/// tridiagonal matrix approaches the restricted minimum from above. No reorthogonalisation:
/// lost orthogonality only repeats Ritz values that have converged, it does not move the
/// extreme one. Stops when that Ritz value changed by less than 1e-12 of the spectral
/// scale (Gershgorin) over 10 iterations, at an invariant subspace, or after
/// [`LANCZOS_MAX_ITERATIONS`]: then the value is an upper estimate (slow for a long chain,
/// whose lambda_2 ~ 1/N^2 is tiny against the spread of the spectrum).
pub fn restricted_min_eigenvalue_sparse(n: usize, edges: &[(usize, usize, f64)]) -> f64 {
    if n < 2 {
        return f64::INFINITY;
    }
    let mut degree = vec![0.0; n];
    let mut scale: f64 = 0.0;
    for &(i, j, w) in edges {
        degree[i] += w;
        degree[j] += w;
    }
    let mut abs_row = vec![0.0; n];
    for &(i, j, w) in edges {
        abs_row[i] += w.abs();
        abs_row[j] += w.abs();
    }
    for i in 0..n {
        scale = scale.max(abs_row[i] + degree[i].abs());
    }
    let apply = |v: &[f64], out: &mut [f64]| {
        for i in 0..n {
            out[i] = degree[i] * v[i];
        }
        for &(i, j, w) in edges {
            out[i] -= w * v[j];
            out[j] -= w * v[i];
        }
    };
    // A deterministic start vector with components in every direction.
    let mut v: Vec<f64> = (0..n)
        .map(|i| ((i as u64).wrapping_mul(2_654_435_761) % 1000) as f64 / 1000.0 - 0.5)
        .collect();
    if !project_and_normalise(&mut v) {
        return 0.0;
    }
    let (mut prev, mut w) = (vec![0.0; n], vec![0.0; n]);
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let mut last = f64::INFINITY;
    for it in 0..LANCZOS_MAX_ITERATIONS.min(n - 1) {
        apply(&v, &mut w);
        let a = dot(&v, &w);
        let b_prev = beta.last().copied().unwrap_or(0.0);
        for k in 0..n {
            w[k] -= a * v[k] + b_prev * prev[k];
        }
        alpha.push(a);
        let b = project_norm(&mut w);
        let done = b <= 1e-14 * scale.max(1.0);
        if done || (it + 1) % 10 == 0 || it + 2 > LANCZOS_MAX_ITERATIONS.min(n - 1) {
            let theta = tridiagonal_min_eigenvalue(&alpha, &beta, scale);
            if done || (last - theta).abs() <= 1e-12 * scale.max(1.0) {
                return theta;
            }
            last = theta;
        }
        beta.push(b);
        for k in 0..n {
            prev[k] = v[k];
            v[k] = w[k] / b;
        }
    }
    tridiagonal_min_eigenvalue(&alpha, &beta[..alpha.len() - 1], scale)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Removes the mean of `v` (its component along 1) and returns the norm left.
fn project_norm(v: &mut [f64]) -> f64 {
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    v.iter_mut().for_each(|x| *x -= mean);
    dot(v, v).sqrt()
}

fn project_and_normalise(v: &mut [f64]) -> bool {
    let norm = project_norm(v);
    if norm == 0.0 {
        return false;
    }
    v.iter_mut().for_each(|x| *x /= norm);
    true
}

/// Smallest eigenvalue of the symmetric tridiagonal matrix with diagonal `alpha` and
/// off-diagonal `beta` (len alpha - 1), by bisection on the Sturm count; every eigenvalue
/// lies in [-scale, scale].
fn tridiagonal_min_eigenvalue(alpha: &[f64], beta: &[f64], scale: f64) -> f64 {
    // Number of eigenvalues below x (signs of the LDL^T pivots).
    let below = |x: f64| {
        let (mut count, mut d) = (0, 1.0);
        for k in 0..alpha.len() {
            let off = if k == 0 {
                0.0
            } else {
                beta[k - 1] * beta[k - 1]
            };
            d = alpha[k] - x - if k == 0 { 0.0 } else { off / d };
            if d == 0.0 {
                d = -1e-300;
            }
            if d < 0.0 {
                count += 1;
            }
        }
        count
    };
    let (mut lo, mut hi) = (-scale - 1.0, scale + 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if below(mid) >= 1 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense(n: usize, edges: &[(usize, usize, f64)]) -> f64 {
        restricted_min_eigenvalue(&laplacian(n, edges.iter().copied()))
    }

    #[test]
    fn sparse_lanczos_agrees_with_the_dense_solve() {
        // A ring with chords, positive weights; the same with one negative weight; two
        // components (eigenvalue 0); a path (lambda_2 = 2 - 2 cos(pi / n)).
        let n = 60;
        let mut ring: Vec<_> = (0..n)
            .map(|i| {
                (
                    i.min((i + 1) % n),
                    i.max((i + 1) % n),
                    1.0 + (i % 7) as f64 * 0.3,
                )
            })
            .collect();
        ring.extend((0..n / 2).step_by(5).map(|i| (i, i + n / 2, 0.5)));
        let mut negative = ring.clone();
        negative[3].2 = -2.0;
        let split: Vec<_> = (0..n - 1)
            .filter(|&i| i != 29)
            .map(|i| (i, i + 1, 1.0))
            .collect();
        let path: Vec<_> = (0..n - 1).map(|i| (i, i + 1, 1.0)).collect();
        for edges in [&ring, &negative, &split, &path] {
            let (d, s) = (dense(n, edges), restricted_min_eigenvalue_sparse(n, edges));
            assert!((d - s).abs() < 1e-8, "dense {d} sparse {s}");
        }
        let exact = 2.0 - 2.0 * (std::f64::consts::PI / n as f64).cos();
        assert!((restricted_min_eigenvalue_sparse(n, &path) - exact).abs() < 1e-8);
    }

    #[test]
    fn sparse_lanczos_on_small_graphs() {
        assert_eq!(restricted_min_eigenvalue_sparse(1, &[]), f64::INFINITY);
        assert!((restricted_min_eigenvalue_sparse(2, &[(0, 1, -1.0)]) + 2.0).abs() < 1e-12);
        assert!(
            (restricted_min_eigenvalue_sparse(3, &[(0, 1, 1.0), (1, 2, 1.0)]) - 1.0).abs() < 1e-12
        );
    }

    #[test]
    fn path_of_three_unit_edges_has_lambda2_one() {
        let l = laplacian(3, [(0, 1, 1.0), (1, 2, 1.0)]);
        assert!((restricted_min_eigenvalue(&l) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn complete_graph_has_lambda2_n_times_weight() {
        let n = 5;
        let edges: Vec<_> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j, 2.0)))
            .collect();
        let l = laplacian(n, edges);
        assert!((restricted_min_eigenvalue(&l) - 10.0).abs() < 1e-10);
    }

    #[test]
    fn disconnected_graph_has_zero_and_negative_weight_goes_below() {
        let l = laplacian(4, [(0, 1, 1.0), (2, 3, 1.0)]);
        assert!(restricted_min_eigenvalue(&l).abs() < 1e-12);
        // Two nodes joined by weight -1: eigenvalue 2w = -2.
        let l = laplacian(2, [(0, 1, -1.0)]);
        assert!((restricted_min_eigenvalue(&l) + 2.0).abs() < 1e-12);
    }
}
