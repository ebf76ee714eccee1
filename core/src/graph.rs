//! Graph algebra: the weighted Laplacian (2) and its smallest eigenvalue on the complement
//! of 1 (Lemma 1: the graph is connected iff it is positive).

use nalgebra::DMatrix;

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

#[cfg(test)]
mod tests {
    use super::*;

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
