//! The basis M of Lemma 2 and the reduced Laplacian L_hat(theta) = M^T L(theta) M (eq. 5).
//!
//! L(theta) = sum_e G_e(theta) (e_i - e_j)(e_i - e_j)^T (eq. 2), so
//! L_hat(theta) = sum_e G_e(theta) m_e m_e^T with m_e = M^T (e_i - e_j) = row_i(M) - row_j(M).
//!
//! Choices of M (Lemma 2 only asks img(M) = ker(1^T); the paper does not say which, and c*
//! of Theorem 1 depends on it, see the README):
//! - [`BasisKind::Orthonormal`]: the Helmert basis, column k = (1, .., 1, -(k+1), 0, ..) /
//!   sqrt((k+1)(k+2)) with k+1 ones. M^T M = I, so the eigenvalues of L_hat are exactly those of
//!   L on the complement of 1: the robust margin is read off directly. Every orthonormal M
//!   gives the same c* (an orthogonal change of basis preserves trace P and the Gram identity).
//! - [`BasisKind::Incidence`]: M = [I; -1^T] (node N is expressed through the others).
//! - [`BasisKind::Grounded`]: E = [I; 0] with node g's row removed, i.e. L_hat = the grounded
//!   Laplacian L_g (L without row and column g). img(E) is not ker(1^T), but it is a
//!   complement of span(1), and since L 1 = 0, v^T L v = (v - v_g 1)^T L (v - v_g 1): L is
//!   positive definite on ker(1^T) iff L_g is positive definite. L_g keeps the graph's
//!   sparsity; this is the structured formulation's basis.

use std::collections::BTreeMap;

use formation_core::{Poly, Scenario};
use nalgebra::DMatrix;

/// Which M (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BasisKind {
    Orthonormal,
    Incidence,
    Grounded { node: usize },
}

impl BasisKind {
    pub fn describe(&self, n: usize) -> String {
        match self {
            BasisKind::Orthonormal => {
                "orthonormal Helmert basis of ker(1^T) (M^T M = I)".to_string()
            }
            BasisKind::Incidence => format!("M = [I_{}; -1^T] (node {n} eliminated)", n - 1),
            BasisKind::Grounded { node } => {
                format!(
                    "grounded Laplacian: node {} removed (E = [I; 0], not orthonormal to 1)",
                    node + 1
                )
            }
        }
    }
}

/// A symmetric matrix polynomial; `entries` holds the upper triangle (a <= b).
#[derive(Clone, Debug, PartialEq)]
pub struct SymMatPoly {
    pub dim: usize,
    pub nvars: usize,
    pub entries: BTreeMap<(usize, usize), Poly>,
}

impl SymMatPoly {
    pub fn get(&self, a: usize, b: usize) -> Option<&Poly> {
        self.entries.get(&(a.min(b), a.max(b)))
    }
    /// Value at theta.
    pub fn eval(&self, theta: &[f64]) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(self.dim, self.dim);
        for (&(a, b), p) in &self.entries {
            let v = p.eval(theta);
            m[(a, b)] = v;
            m[(b, a)] = v;
        }
        m
    }
    /// Largest total degree of an entry.
    pub fn degree(&self) -> u32 {
        self.entries.values().map(Poly::degree).max().unwrap_or(0)
    }
}

/// The rows of M, each a sparse vector of length N - 1.
pub fn basis_rows(kind: BasisKind, n: usize) -> Vec<Vec<(usize, f64)>> {
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    match kind {
        BasisKind::Orthonormal => {
            for k in 0..n - 1 {
                let norm = (((k + 1) * (k + 2)) as f64).sqrt();
                for (v, row) in rows.iter_mut().enumerate().take(k + 1) {
                    let _ = v;
                    row.push((k, 1.0 / norm));
                }
                rows[k + 1].push((k, -((k + 1) as f64) / norm));
            }
        }
        BasisKind::Incidence => {
            for (v, row) in rows.iter_mut().enumerate().take(n - 1) {
                row.push((v, 1.0));
            }
            rows[n - 1] = (0..n - 1).map(|k| (k, -1.0)).collect();
        }
        BasisKind::Grounded { node } => {
            for (v, row) in rows.iter_mut().enumerate() {
                if v < node {
                    row.push((v, 1.0));
                } else if v > node {
                    row.push((v - 1, 1.0));
                }
            }
        }
    }
    for row in rows.iter_mut() {
        row.sort_by_key(|t| t.0);
    }
    rows
}

/// M as a dense N x (N-1) matrix.
pub fn basis_matrix(kind: BasisKind, n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n - 1);
    for (v, row) in basis_rows(kind, n).into_iter().enumerate() {
        for (k, x) in row {
            m[(v, k)] = x;
        }
    }
    m
}

/// L_hat(theta) = M^T L(theta) M (eq. 5) for the scenario's initial uncertain graph.
pub fn reduced_laplacian(s: &Scenario, kind: BasisKind) -> SymMatPoly {
    laplacian_through(s, &basis_rows(kind, s.n_agents()), s.n_agents() - 1)
}

/// L(theta) itself, N x N (the lifted lambda_2 program, module `lifted`).
pub fn laplacian_poly(s: &Scenario) -> SymMatPoly {
    let rows: Vec<Vec<(usize, f64)>> = (0..s.n_agents()).map(|v| vec![(v, 1.0)]).collect();
    laplacian_through(s, &rows, s.n_agents())
}

/// sum_e G_e(theta) m_e m_e^T with m_e = rows[i] - rows[j], a `dim`-square matrix.
fn laplacian_through(s: &Scenario, rows: &[Vec<(usize, f64)>], dim: usize) -> SymMatPoly {
    let r = s.n_params();
    let mut entries: BTreeMap<(usize, usize), Poly> = BTreeMap::new();
    for e in &s.edges {
        // m_e = row_i - row_j.
        let mut m: BTreeMap<usize, f64> = BTreeMap::new();
        for &(k, x) in &rows[e.i] {
            *m.entry(k).or_default() += x;
        }
        for &(k, x) in &rows[e.j] {
            *m.entry(k).or_default() -= x;
        }
        let m: Vec<(usize, f64)> = m.into_iter().filter(|t| t.1 != 0.0).collect();
        for (ia, &(a, xa)) in m.iter().enumerate() {
            for &(b, xb) in &m[ia..] {
                let add = e.weight.scale(xa * xb);
                let slot = entries.entry((a, b)).or_insert_with(|| Poly::zero(r));
                *slot = &*slot + &add;
            }
        }
    }
    entries.retain(|_, p| !p.is_zero());
    SymMatPoly {
        dim,
        nvars: r,
        entries,
    }
}

/// The default node to ground: the one of largest degree in the initial graph (ties: lowest
/// index). Removing it removes the most edges from L_g.
pub fn default_ground_node(s: &Scenario) -> usize {
    let mut degree = vec![0usize; s.n_agents()];
    for e in &s.edges {
        degree[e.i] += 1;
        degree[e.j] += 1;
    }
    let best = degree.iter().copied().max().unwrap_or(0);
    degree.iter().position(|&d| d == best).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation_core::graph::laplacian;

    fn check_kernel(kind: BasisKind, n: usize) {
        let m = basis_matrix(kind, n);
        let ones = DMatrix::from_element(1, n, 1.0);
        assert!((ones * &m).abs().max() < 1e-12, "{kind:?}: 1^T M != 0");
        assert_eq!(m.rank(1e-10), n - 1);
    }

    #[test]
    fn bases_span_the_complement_of_one() {
        for n in [2, 3, 6, 11] {
            check_kernel(BasisKind::Orthonormal, n);
            check_kernel(BasisKind::Incidence, n);
            let m = basis_matrix(BasisKind::Orthonormal, n);
            let gram = m.transpose() * &m;
            assert!((gram - DMatrix::identity(n - 1, n - 1)).abs().max() < 1e-12);
        }
    }

    #[test]
    fn reduced_laplacian_matches_dense_product() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/example2.toml"
        ))
        .unwrap();
        let s = Scenario::from_toml_str(&text).unwrap();
        let theta = [0.3, -0.6];
        let l = laplacian(6, s.weights_at(&theta));
        for kind in [
            BasisKind::Orthonormal,
            BasisKind::Incidence,
            BasisKind::Grounded { node: 2 },
        ] {
            let m = basis_matrix(kind, 6);
            let want = m.transpose() * &l * &m;
            let got = reduced_laplacian(&s, kind).eval(&theta);
            assert!((want - got).abs().max() < 1e-12, "{kind:?}");
        }
        // The grounded Laplacian is L without row/column 3 and keeps its sparsity.
        let lg = reduced_laplacian(&s, BasisKind::Grounded { node: 2 });
        assert_eq!(lg.entries.len(), 5 + 2); // 5 diagonal entries + edges 1-2, 5-6
        assert_eq!(default_ground_node(&s), 2);
    }
}
