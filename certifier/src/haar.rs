//! A verified lower bound on lambda_2 of one weighted Laplacian without an N x N matrix: its
//! restriction to the complement of 1 in the Haar basis, factored by the sparse Cholesky of
//! [`crate::sparse_chol`] (the vertex checks of module `cells` above a few hundred agents,
//! where the dense N^3 / 3 factorisation dominated: 68 ms per vertex at N = 1,000).
//!
//! **The basis.** A balanced binary tree over the agents in a locality order (reverse
//! Cuthill-McKee) has one wavelet per internal node c with children A and B (a and b agents):
//! h_c = sqrt(b / (a (a + b))) on A, -sqrt(a / (b (a + b))) on B, 0 elsewhere. They sum to 0,
//! have unit norm, and are orthogonal (a coarser one is constant on a finer one's support):
//! an orthonormal basis Q of ker(1^T), so lambda_2(L) = lambda_min(Q^T L Q). Q^T L Q is
//! sparse: (Q^T L Q)_cd = sum_e w_e (h_c(i) - h_c(j)) (h_d(i) - h_d(j)) over edges e = (i, j),
//! and h_c(i) != h_c(j) only for the wavelets from i's and j's leaves up to their lowest common
//! ancestor, so each edge adds a clique of about 2 (depth - LCA depth) wavelets.
//!
//! **Soundness.** The factorisation bounds lambda_min(M - mu I) from below for the computed
//! M = Q^T L Q (Higham's slack, [`SymbolicChol::psd_lower_bound`]); M differs from the exact
//! Q'^T L Q' of the stored basis Q' by at most gamma_K times the sums of |terms| (K the edges
//! adding to the row plus the weights' own evaluation), bounded in 2-norm by its largest row
//! sum. Q' is not exactly
//! orthonormal (each stored value within 3u of its exact one): |Q' c|^2 <= (1 + 7 u sqrt N)
//! |c|^2. And its span H is a hyperplane that does not contain 1, which is all that is needed:
//! if x^T L x >= g |x|^2 on H with g >= 0, then any y = x + s 1 (x in H) has
//! y^T L y = x^T L x >= g |x|^2 >= g |P y|^2 (P the projection on ker(1^T)), so lambda_2 >= g.

use crate::sparse_chol::{SymbolicChol, UpperPattern};

/// The Haar basis over N agents.
#[derive(Clone, Debug)]
pub struct Haar {
    n: usize,
    /// For each agent, (wavelet, value) from the root down to its leaf.
    paths: Vec<Vec<(usize, f64)>>,
}

impl Haar {
    /// The basis for agents in `order` (position -> agent), split in halves recursively.
    pub fn new(order: &[usize]) -> Self {
        let n = order.len();
        let mut paths = vec![Vec::new(); n];
        let mut next = 0;
        split(order, &mut paths, &mut next);
        Haar { n, paths }
    }

    /// Wavelets (N - 1).
    pub fn len(&self) -> usize {
        self.n.saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// (wavelet, h(i) - h(j)) for the wavelets that differ at the ends of edge (i, j).
    fn jumps(&self, i: usize, j: usize) -> Vec<(usize, f64)> {
        let (pi, pj) = (&self.paths[i], &self.paths[j]);
        // Above the lowest common ancestor both ends are in the same child: equal values.
        let common = pi.iter().zip(pj).take_while(|(a, b)| a == b).count();
        let mut out = Vec::with_capacity(pi.len() + pj.len() - 2 * common);
        match (pi.get(common), pj.get(common)) {
            (Some(&(c, vi)), Some(&(d, vj))) if c == d => {
                out.push((c, vi - vj));
                out.extend(pi[common + 1..].iter().copied());
                out.extend(pj[common + 1..].iter().map(|&(c, v)| (c, -v)));
            }
            _ => {
                out.extend(pi[common..].iter().copied());
                out.extend(pj[common..].iter().map(|&(c, v)| (c, -v)));
            }
        }
        out
    }

    /// The check of the graph with `edges` (i, j): the pattern of Q^T L Q, analysed once for
    /// every weighting of those edges (every vertex of one graph's cells).
    pub fn check(&self, edges: &[(usize, usize)]) -> Option<HaarCheck> {
        let dim = self.len();
        let jumps: Vec<Vec<(usize, f64)>> = edges.iter().map(|&(i, j)| self.jumps(i, j)).collect();
        let pairs = jumps.iter().flat_map(|js| {
            js.iter()
                .enumerate()
                .flat_map(move |(x, &(c, _))| js[x..].iter().map(move |&(d, _)| (c, d)))
        });
        let chol = SymbolicChol::analyse(UpperPattern::from_entries(dim, pairs))?;
        let mut terms = vec![0usize; dim];
        let mut offsets = vec![0];
        let mut contributions = Vec::new();
        for js in &jumps {
            for &(c, _) in js {
                terms[c] += 1;
            }
            for (x, &(c, dc)) in js.iter().enumerate() {
                for &(d, dd) in &js[x..] {
                    let slot = chol.pattern().slot(c, d)?;
                    contributions.push(Contribution {
                        slot,
                        c,
                        d,
                        coefficient: dc * dd,
                    });
                }
            }
            offsets.push(contributions.len());
        }
        Some(HaarCheck {
            n: self.n,
            contributions,
            offsets,
            terms,
            chol,
        })
    }
}

/// One edge's term w (h_c(i) - h_c(j)) (h_d(i) - h_d(j)) of (Q^T L Q)_cd, c <= d in its jumps'
/// order, without w.
#[derive(Clone, Copy, Debug)]
struct Contribution {
    slot: usize,
    c: usize,
    d: usize,
    coefficient: f64,
}

/// The Haar check of one graph (module docs): where each edge adds to Q^T L Q, and the
/// symbolic factorisation of that pattern.
pub struct HaarCheck {
    n: usize,
    contributions: Vec<Contribution>,
    /// Edge e's contributions are `contributions[offsets[e]..offsets[e + 1]]`.
    offsets: Vec<usize>,
    /// Edges adding to row c: a bound on the terms of each of its entries.
    terms: Vec<usize>,
    chol: SymbolicChol,
}

impl HaarCheck {
    /// A verified lower bound on lambda_2 of the Laplacian with `weights` (one per edge of
    /// [`Haar::check`], in its order), `sizes` bounding each weight's evaluation error by
    /// `extra_ops` u size (module docs), near `mu` > 0; None when the factorisation of
    /// Q^T L Q - mu I fails for every shift or the bound is not positive.
    pub fn lambda2_at_least(
        &self,
        weights: &[f64],
        sizes: &[f64],
        extra_ops: usize,
        mu: f64,
    ) -> Option<f64> {
        let dim = self.terms.len();
        let mut values = vec![0.0; self.chol.pattern().row_idx.len()];
        let mut abs_rows = vec![0.0; dim];
        for (e, (&w, &size)) in weights.iter().zip(sizes).enumerate() {
            for t in &self.contributions[self.offsets[e]..self.offsets[e + 1]] {
                values[t.slot] += w * t.coefficient;
                let a = size * t.coefficient.abs();
                abs_rows[t.c] += a;
                if t.c != t.d {
                    abs_rows[t.d] += a;
                }
            }
        }
        for &k in self.chol.diag_slots() {
            values[k] -= mu;
        }
        let u = f64::EPSILON / 2.0;
        let gamma = |terms: usize| {
            let k = (terms + extra_ops + 5) as f64 * u;
            k / (1.0 - k)
        };
        // Row c's entries err by at most gamma(terms of c) times their sums of |terms|; the
        // largest row sum of those bounds the error's 2-norm.
        let rounding = self
            .terms
            .iter()
            .zip(&abs_rows)
            .map(|(&t, &a)| gamma(t) * a)
            .fold(0.0, f64::max)
            + u * mu;
        let bound = mu + self.chol.psd_lower_bound(&values)? - rounding;
        // The hyperplane argument needs g >= 0 (module docs).
        (bound > 0.0).then(|| bound / (1.0 + 7.0 * u * (self.n as f64).sqrt()))
    }
}

/// Wavelets of the run `agents` (numbered from `next`), parents before children.
fn split(agents: &[usize], paths: &mut [Vec<(usize, f64)>], next: &mut usize) {
    if agents.len() < 2 {
        return;
    }
    let (left, right) = agents.split_at(agents.len() / 2);
    let (a, b) = (left.len() as f64, right.len() as f64);
    let c = *next;
    *next += 1;
    let (va, vb) = ((b / (a * (a + b))).sqrt(), -(a / (b * (a + b))).sqrt());
    for &i in left {
        paths[i].push((c, va));
    }
    for &i in right {
        paths[i].push((c, vb));
    }
    split(left, paths, next);
    split(right, paths, next);
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation_core::graph::{laplacian, restricted_min_eigenvalue};
    use nalgebra::DMatrix;

    fn dense_basis(h: &Haar) -> DMatrix<f64> {
        let mut q = DMatrix::zeros(h.n, h.len());
        for (i, path) in h.paths.iter().enumerate() {
            for &(c, v) in path {
                q[(i, c)] = v;
            }
        }
        q
    }

    #[test]
    fn the_wavelets_are_an_orthonormal_basis_of_the_complement_of_one() {
        for n in [2, 3, 7, 16, 33] {
            let order: Vec<usize> = (0..n).rev().collect();
            let q = dense_basis(&Haar::new(&order));
            let gram = q.transpose() * &q;
            assert!(
                (gram - DMatrix::identity(n - 1, n - 1)).amax() < 1e-14,
                "N {n}"
            );
            let ones = DMatrix::from_element(1, n, 1.0);
            assert!((ones * &q).amax() < 1e-14, "N {n}");
        }
    }

    /// Below lambda_2 and within 1e-9 of it, for a ring with varied weights and a graph
    /// with long chords, whatever the order.
    #[test]
    fn the_bound_is_below_lambda2_and_close_to_it() {
        let mut ring: Vec<(usize, usize, f64)> = Vec::new();
        for i in 0..40 {
            for off in [1, 2] {
                ring.push((i, (i + off) % 40, 1.0 + 0.3 * ((i * 7 + off) % 5) as f64));
            }
        }
        let mut chords = ring.clone();
        for k in 0..10 {
            chords.push((k, (7 * k + 19) % 40, 0.2));
        }
        for w in [ring, chords] {
            let exact = restricted_min_eigenvalue(&laplacian(40, w.clone()));
            // Exact weights: each one's size is its value.
            let weights: Vec<f64> = w.iter().map(|e| e.2).collect();
            for order in [
                (0..40).collect::<Vec<_>>(),
                (0..40).map(|i| (i * 17) % 40).collect(),
            ] {
                let pairs: Vec<(usize, usize)> = w.iter().map(|e| (e.0, e.1)).collect();
                let check = Haar::new(&order).check(&pairs).expect("analysed");
                let bound = check
                    .lambda2_at_least(&weights, &weights, 0, exact * (1.0 - 1e-10))
                    .unwrap();
                assert!(bound <= exact, "{bound} > {exact}");
                assert!(bound >= exact * (1.0 - 1e-9), "{bound} vs {exact}");
            }
        }
    }
}
