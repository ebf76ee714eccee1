//! Smallest Laplacian eigenvalues for the sampling of large scenarios, without an N x N
//! eigenvalue problem: a sparse Cholesky factor of the grounded Laplacian L_g and a Lanczos
//! iteration on its inverse.
//!
//! Two quantities, both at one theta:
//! - lambda_min(L_g) (the structured margin's quantity): the largest eigenvalue of L_g^-1;
//! - the smallest eigenvalue of L on the complement of 1 (the verdict's quantity): the
//!   largest eigenvalue of the pseudo-inverse L^+ on 1-perp. For b in 1-perp, L x = b has the
//!   solution with x_g = 0 given by L_g x_(-g) = b_(-g) (row g follows from the others, since
//!   the rows of L sum to 0 and so do the entries of b), and L^+ b is its projection on 1-perp.
//!
//! L_g is positive definite iff L is positive definite on 1-perp (v^T L v is unchanged by
//! v -> v - v_g 1), so a Cholesky factorisation that meets a pivot <= 0 proves, up to
//! rounding, that both quantities are <= 0; then [`GroundedFactor::factor`] returns `None`
//! and the caller computes the value another way (the dense eigenvalue problem).
//!
//! Soundness of the upper bound: a Ritz value of a symmetric operator lies in its spectrum's
//! hull, so the largest Ritz value of the inverse is <= 1 / lambda_min and the returned
//! 1 / Ritz value is >= the true minimum (in exact arithmetic): a sampled value is never
//! below the quantity at that theta, as the sampling's upper bound needs.
//!
//! Cost: the factor is an envelope (profile) Cholesky under a reverse Cuthill-McKee
//! ordering computed once per scenario; for the ring family the envelope has about 4
//! entries per row, so one factorisation and one solve are O(N). The Lanczos iteration
//! keeps its basis fully orthogonal (at most [`MAX_LANCZOS`] vectors).

// The envelope kernels index rows and columns by position, as the algorithm is written.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, SymmetricEigen};

/// Most Lanczos vectors per evaluation.
pub const MAX_LANCZOS: usize = 60;

/// Relative change of the largest Ritz value below which the iteration stops.
const RITZ_TOL: f64 = 1e-13;

/// The structure of L_g for a given edge set and ground node: the ordering and the envelope.
#[derive(Clone, Debug)]
pub struct GroundedPlan {
    n: usize,
    ground: usize,
    /// Node -> position in the ordering (`usize::MAX` for the ground node).
    pos: Vec<usize>,
    /// Position -> node.
    node: Vec<usize>,
    /// first[r] = the first column of row r's envelope (positions), first[r] <= r.
    first: Vec<usize>,
    /// Start of row r in the packed envelope storage.
    start: Vec<usize>,
}

/// A numeric Cholesky factor L_g = C C^T in the plan's ordering.
pub struct GroundedFactor<'a> {
    plan: &'a GroundedPlan,
    /// Packed rows of C, row r holds columns first[r]..=r.
    c: Vec<f64>,
    /// 1 / C_rr: the solves multiply by it rather than divide (each row's division sat on
    /// the solve's dependency chain: Example 3's re-certification about 8% faster).
    inv_diag: Vec<f64>,
}

impl GroundedPlan {
    /// `edges`: (i, j) pairs, 0-based, i != j; `ground` < n. Needs n >= 2.
    pub fn new(n: usize, edges: &[(usize, usize)], ground: usize) -> Self {
        assert!(n >= 2 && ground < n);
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(i, j) in edges {
            if i != j && i != ground && j != ground {
                adj[i].push(j);
                adj[j].push(i);
            }
        }
        for a in &mut adj {
            a.sort_unstable();
            a.dedup();
        }
        // Reverse Cuthill-McKee over every component of the graph without the ground node.
        let mut order: Vec<usize> = Vec::with_capacity(n - 1);
        let mut visited = vec![false; n];
        visited[ground] = true;
        while let Some(seed) = (0..n)
            .filter(|&v| !visited[v])
            .min_by_key(|&v| adj[v].len())
        {
            let seed = pseudo_peripheral(&adj, seed, ground);
            let begin = order.len();
            visited[seed] = true;
            order.push(seed);
            let mut head = begin;
            while head < order.len() {
                let v = order[head];
                head += 1;
                let mut next: Vec<usize> =
                    adj[v].iter().copied().filter(|&w| !visited[w]).collect();
                next.sort_by_key(|&w| (adj[w].len(), w));
                for w in next {
                    visited[w] = true;
                    order.push(w);
                }
            }
        }
        order.reverse();
        let mut pos = vec![usize::MAX; n];
        for (p, &v) in order.iter().enumerate() {
            pos[v] = p;
        }
        let m = n - 1;
        let mut first: Vec<usize> = (0..m).collect();
        for (p, &v) in order.iter().enumerate() {
            for &w in &adj[v] {
                let q = pos[w];
                if q < p {
                    first[p] = first[p].min(q);
                }
            }
        }
        let mut start = Vec::with_capacity(m + 1);
        let mut total = 0;
        for r in 0..m {
            start.push(total);
            total += r - first[r] + 1;
        }
        start.push(total);
        GroundedPlan {
            n,
            ground,
            pos,
            node: order,
            first,
            start,
        }
    }

    /// Every agent in a locality order: the reverse Cuthill-McKee order of the others, then
    /// the ground node.
    pub fn order(&self) -> Vec<usize> {
        let mut order = self.node.clone();
        order.push(self.ground);
        order
    }

    /// Envelope entries (the factor's storage).
    pub fn envelope_len(&self) -> usize {
        *self.start.last().unwrap_or(&0)
    }

    /// Cholesky factor of L_g for the weights `(i, j, w)` (the plan's edges, any order);
    /// `None` when a pivot is <= 0 (then L_g is not positive definite, up to rounding).
    pub fn factor(&self, weights: &[(usize, usize, f64)]) -> Option<GroundedFactor<'_>> {
        let m = self.n - 1;
        let mut c = vec![0.0; self.envelope_len()];
        for &(i, j, w) in weights {
            for (a, b) in [(i, j), (j, i)] {
                if a == self.ground {
                    continue;
                }
                let p = self.pos[a];
                c[self.start[p] + (p - self.first[p])] += w;
                if b != self.ground {
                    let q = self.pos[b];
                    if q < p {
                        c[self.start[p] + (q - self.first[p])] -= w;
                    }
                }
            }
        }
        // Row-oriented (bordering) Cholesky in the envelope.
        for r in 0..m {
            let (fr, sr) = (self.first[r], self.start[r]);
            for col in fr..r {
                let (fc, sc) = (self.first[col], self.start[col]);
                let k0 = fr.max(fc);
                let mut s = c[sr + (col - fr)];
                for k in k0..col {
                    s -= c[sr + (k - fr)] * c[sc + (k - fc)];
                }
                c[sr + (col - fr)] = s / c[sc + (col - fc)];
            }
            let mut d = c[sr + (r - fr)];
            for k in fr..r {
                d -= c[sr + (k - fr)].powi(2);
            }
            if d.is_nan() || d <= 0.0 {
                return None;
            }
            c[sr + (r - fr)] = d.sqrt();
        }
        let inv_diag = (0..m)
            .map(|r| 1.0 / c[self.start[r] + (r - self.first[r])])
            .collect();
        Some(GroundedFactor {
            plan: self,
            c,
            inv_diag,
        })
    }
}

/// The end of a BFS level structure from `seed`, repeated while the depth grows.
fn pseudo_peripheral(adj: &[Vec<usize>], seed: usize, ground: usize) -> usize {
    let n = adj.len();
    let mut best = seed;
    let mut best_depth = 0;
    for _ in 0..8 {
        let mut depth = vec![usize::MAX; n];
        depth[ground] = 0;
        depth[best] = 0;
        let mut queue = vec![best];
        let mut head = 0;
        let mut last = best;
        while head < queue.len() {
            let v = queue[head];
            head += 1;
            last = v;
            for &w in &adj[v] {
                if depth[w] == usize::MAX {
                    depth[w] = depth[v] + 1;
                    queue.push(w);
                }
            }
        }
        // Among the deepest level, the node of smallest degree.
        let d = depth[last];
        let cand = queue
            .iter()
            .copied()
            .filter(|&v| depth[v] == d)
            .min_by_key(|&v| (adj[v].len(), v))
            .unwrap_or(last);
        if d <= best_depth {
            break;
        }
        best_depth = d;
        best = cand;
    }
    best
}

impl GroundedFactor<'_> {
    /// Solves L_g x = b in place (b indexed by position in the ordering).
    fn solve_in_place(&self, x: &mut [f64]) {
        let p = self.plan;
        let m = p.n - 1;
        for r in 0..m {
            let (fr, sr) = (p.first[r], p.start[r]);
            let row = &self.c[sr..sr + (r - fr)];
            let s = row.iter().zip(&x[fr..r]).fold(x[r], |s, (c, y)| s - c * y);
            x[r] = s * self.inv_diag[r];
        }
        for r in (0..m).rev() {
            let (fr, sr) = (p.first[r], p.start[r]);
            x[r] *= self.inv_diag[r];
            let xr = x[r];
            let row = &self.c[sr..sr + (r - fr)];
            x[fr..r].iter_mut().zip(row).for_each(|(y, c)| *y -= c * xr);
        }
    }

    /// lambda_min(L_g) (node g removed; the value is >= the true one, module doc).
    pub fn grounded_min(&self) -> f64 {
        let apply = |v: &[f64], out: &mut [f64]| {
            out.copy_from_slice(v);
            self.solve_in_place(out);
        };
        1.0 / lanczos_max(self.plan.n - 1, &apply, false)
    }

    /// Smallest eigenvalue of L on the complement of 1 (>= the true one, module doc).
    pub fn restricted_min(&self) -> f64 {
        let apply = |v: &[f64], out: &mut [f64]| self.pseudo_inverse(v, out);
        1.0 / lanczos_max(self.plan.n, &apply, true)
    }

    /// out = L^+ v for v in 1-perp (node indexed), module docs.
    fn pseudo_inverse(&self, v: &[f64], out: &mut [f64]) {
        self.pseudo_inverse_in(v, out, &mut vec![0.0; self.plan.n - 1]);
    }

    /// [`Self::pseudo_inverse`] with the position-ordered right-hand side in `b` (N - 1).
    fn pseudo_inverse_in(&self, v: &[f64], out: &mut [f64], b: &mut [f64]) {
        let p = self.plan;
        for (q, &node) in p.node.iter().enumerate() {
            b[q] = v[node];
        }
        self.solve_in_place(b);
        out[p.ground] = 0.0;
        for (q, &node) in p.node.iter().enumerate() {
            out[node] = b[q];
        }
        project(out);
    }

    /// The smallest eigenvalue of L on the complement of 1 by subspace iteration on L^+ with
    /// `p` vectors and a Rayleigh-Ritz step each round (>= the true one in exact arithmetic,
    /// as [`Self::restricted_min`]). Single-vector Lanczos cannot tell a near-degenerate pair
    /// apart: its Ritz value is a mixture of the two, weighted by the start vector (the ring
    /// of 400 at its minimiser has lambda_2 and lambda_3 7.6e-5 apart, and Lanczos returned
    /// lambda_3). A block holding the pair converges at the rate lambda_2 / lambda_(p+2).
    pub fn restricted_min_block(&self, p: usize, max_rounds: usize) -> f64 {
        self.restricted_min_block_from(p, max_rounds, RITZ_TOL, &mut Vec::new())
    }

    /// [`Self::restricted_min_block`] started from `basis` (node-indexed vectors) where it
    /// holds `p` vectors of the right length, else from the fixed pseudo-random start; its
    /// final basis is left there; it stops when the largest Ritz value of L^+ changes by at
    /// most `rel_tol` of itself in a round. Started from the basis of a nearby weighting (the
    /// neighbouring vertex of the cells), it needs fewer rounds: any start gives a Ritz value,
    /// so the value stays >= the true one.
    pub fn restricted_min_block_from(
        &self,
        p: usize,
        max_rounds: usize,
        rel_tol: f64,
        basis: &mut Vec<Vec<f64>>,
    ) -> f64 {
        let n = self.plan.n;
        let p = p.min(n - 1).max(1);
        if basis.len() != p || basis.iter().any(|v| v.len() != n) {
            *basis = pseudo_random_start(n, p);
        }
        orthonormalise(basis);
        let mut images = vec![vec![0.0; n]; basis.len()];
        let mut rhs = vec![0.0; n - 1];
        let mut best = f64::NEG_INFINITY;
        for _ in 0..max_rounds {
            images.truncate(basis.len());
            for (v, image) in basis.iter().zip(images.iter_mut()) {
                self.pseudo_inverse_in(v, image, &mut rhs);
            }
            let h = DMatrix::from_fn(basis.len(), basis.len(), |a, b| {
                0.5 * (dot(&basis[a], &images[b]) + dot(&basis[b], &images[a]))
            });
            let top = h
                .symmetric_eigenvalues()
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            let done = (top - best).abs() <= rel_tol * top.abs();
            best = best.max(top);
            std::mem::swap(basis, &mut images);
            orthonormalise(basis);
            if done {
                break;
            }
        }
        1.0 / best
    }
}

/// `p` vectors of a splitmix64 sequence (no structure a ring's eigenvectors could be
/// orthogonal to), projected on the complement of 1.
fn pseudo_random_start(n: usize, p: usize) -> Vec<Vec<f64>> {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..p)
        .map(|_| {
            let mut v: Vec<f64> = (0..n).map(|_| splitmix(&mut state)).collect();
            project(&mut v);
            v
        })
        .collect()
}

/// A uniform value in [-0.5, 0.5) from a splitmix64 state.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

/// Modified Gram-Schmidt, twice, in place; vectors that vanish are dropped.
fn orthonormalise(basis: &mut Vec<Vec<f64>>) {
    for _ in 0..2 {
        let mut kept = 0;
        for k in 0..basis.len() {
            let (done, rest) = basis.split_at_mut(k);
            let v = &mut rest[0];
            let before = dot(v, v).sqrt();
            for q in &done[..kept] {
                let c = dot(q, v);
                v.iter_mut().zip(q).for_each(|(x, y)| *x -= c * y);
            }
            let norm = dot(v, v).sqrt();
            // A vector that all but vanished is rounding noise, in any direction (1's too).
            if norm > 1e-10 * before {
                v.iter_mut().for_each(|x| *x /= norm);
                basis.swap(kept, k);
                kept += 1;
            }
        }
        basis.truncate(kept);
    }
}

fn project(v: &mut [f64]) {
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    for x in v.iter_mut() {
        *x -= mean;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Largest eigenvalue of a symmetric positive definite operator by Lanczos with full
/// reorthogonalisation (its largest Ritz value, <= the true one). `in_complement`: the
/// operator acts on 1-perp, so the start vector is projected on it.
fn lanczos_max(dim: usize, apply: &dyn Fn(&[f64], &mut [f64]), in_complement: bool) -> f64 {
    let mut v: Vec<f64> = (0..dim)
        .map(|i| ((i as u64).wrapping_mul(2_654_435_761) % 1000) as f64 / 1000.0 - 0.5)
        .collect();
    if in_complement {
        project(&mut v);
    }
    let norm = dot(&v, &v).sqrt();
    if norm == 0.0 {
        return f64::INFINITY;
    }
    v.iter_mut().for_each(|x| *x /= norm);
    let kmax = MAX_LANCZOS.min(dim - usize::from(in_complement)).max(1);
    let mut basis: Vec<Vec<f64>> = vec![v];
    let (mut alpha, mut beta): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut w = vec![0.0; dim];
    let mut last = 0.0;
    loop {
        let k = basis.len();
        apply(&basis[k - 1], &mut w);
        let a = dot(&basis[k - 1], &w);
        alpha.push(a);
        // Full reorthogonalisation (twice is enough).
        for _ in 0..2 {
            for q in &basis {
                let c = dot(q, &w);
                w.iter_mut().zip(q).for_each(|(x, y)| *x -= c * y);
            }
        }
        // The subtractions' rounding has a component along 1, and once w is small (a
        // complete graph's L^+ has one eigenvalue on 1-perp, so w is rounding noise after a
        // step) that component dominates the next basis vector: the Ritz value then saw
        // L^+'s action off 1-perp and overshot (K70: lambda_2 65.06 "sampled" against a true
        // 70.83). Keeping every basis vector in 1-perp keeps the Ritz value a Rayleigh
        // quotient of L^+ there, so 1 / theta stays >= lambda_2.
        if in_complement {
            project(&mut w);
        }
        let theta = ritz_max(&alpha, &beta);
        let b = dot(&w, &w).sqrt();
        let converged = k > 1 && (theta - last).abs() <= RITZ_TOL * theta.abs();
        last = theta;
        if converged || k >= kmax || b <= 1e-14 * theta.abs() {
            return theta;
        }
        beta.push(b);
        basis.push(w.iter().map(|x| x / b).collect());
    }
}

fn ritz_max(alpha: &[f64], beta: &[f64]) -> f64 {
    let k = alpha.len();
    let mut t = DMatrix::zeros(k, k);
    for i in 0..k {
        t[(i, i)] = alpha[i];
        if i + 1 < k {
            t[(i, i + 1)] = beta[i];
            t[(i + 1, i)] = beta[i];
        }
    }
    SymmetricEigen::new(t)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation_core::graph::{laplacian, restricted_min_eigenvalue};

    type Weights = Vec<(usize, usize, f64)>;

    fn ring(n: usize, theta: f64) -> Weights {
        let mut e = Vec::new();
        for i in 0..n {
            for off in [1, 2] {
                let k = e.len() as f64;
                e.push((i, (i + off) % n, 2.0 + 0.5 * (k * 0.7 + theta).sin()));
            }
        }
        e
    }

    fn grounded_dense(n: usize, w: &[(usize, usize, f64)], g: usize) -> f64 {
        let l = laplacian(n, w.to_vec());
        let keep: Vec<usize> = (0..n).filter(|&i| i != g).collect();
        let lg = DMatrix::from_fn(n - 1, n - 1, |a, b| l[(keep[a], keep[b])]);
        lg.symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }

    /// Both quantities agree with the dense eigenvalue problems to 1e-9 relative on rings
    /// with varied weights and a random-looking sparse graph, whatever node is grounded.
    #[test]
    fn sparse_minimum_matches_dense_eigenvalues() {
        let mut cases: Vec<(usize, Weights)> = vec![
            (6, ring(6, 0.3)),
            (50, ring(50, 1.1)),
            (300, ring(300, -0.4)),
        ];
        let mut extra = ring(40, 0.0);
        for k in 0..30 {
            extra.push((k, (7 * k + 13) % 40, 0.1 + 0.05 * k as f64));
        }
        extra.retain(|&(i, j, _)| i != j);
        cases.push((40, extra));
        for (n, w) in cases {
            let pairs: Vec<(usize, usize)> = w.iter().map(|&(i, j, _)| (i, j)).collect();
            for g in [0, n / 3, n - 1] {
                let plan = GroundedPlan::new(n, &pairs, g);
                let f = plan.factor(&w).expect("positive definite");
                let dense_r = restricted_min_eigenvalue(&laplacian(n, w.clone()));
                let dense_g = grounded_dense(n, &w, g);
                let (r, gr) = (f.restricted_min(), f.grounded_min());
                assert!(
                    (r - dense_r).abs() <= 1e-9 * dense_r,
                    "N {n} g {g}: {r} vs {dense_r}"
                );
                assert!(
                    (gr - dense_g).abs() <= 1e-9 * dense_g,
                    "N {n} g {g}: {gr} vs {dense_g}"
                );
            }
        }
    }

    /// A complete graph's L^+ has (nearly) one eigenvalue on 1-perp, so Lanczos meets
    /// rounding noise after a step or two: both iterations stay upper bounds (K70 with
    /// weights 1 + c t^2 at theta = (0.3927, 0.1261) gave 65.06 against a true 70.83 before
    /// the basis was kept in 1-perp), and close ones.
    #[test]
    #[allow(clippy::approx_constant)] // the sampler's point, not pi / 8
    fn complete_graphs_keep_upper_bounds() {
        let names = ["t1".to_string(), "t2".to_string()];
        let theta = [0.3927, 0.1261];
        for n in [10, 70, 120] {
            let mut w = Vec::new();
            for i in 0..n {
                for j in i + 1..n {
                    let e = w.len();
                    let text = format!("1 + 0.{}*t{}^2", 1 + e % 5, 1 + e % 2);
                    let p = formation_core::Poly::parse(&text, &names).unwrap();
                    w.push((i, j, p.eval(&theta)));
                }
            }
            let pairs: Vec<(usize, usize)> = w.iter().map(|&(i, j, _)| (i, j)).collect();
            let dense = restricted_min_eigenvalue(&laplacian(n, w.clone()));
            for g in [0, n / 2, n - 1] {
                let plan = GroundedPlan::new(n, &pairs, g);
                let f = plan.factor(&w).expect("positive definite");
                for (name, v) in [
                    ("lanczos", f.restricted_min()),
                    ("block", f.restricted_min_block(4, 200)),
                ] {
                    assert!(
                        v >= dense * (1.0 - 1e-12) && v <= dense * (1.0 + 1e-2),
                        "K{n} g {g} {name}: {v} vs {dense}"
                    );
                }
            }
        }
    }

    /// The block iteration finds lambda_2 of a near-degenerate pair, to 1e-10, where the
    /// single-vector Lanczos may return lambda_3 (a ring with a small perturbation).
    #[test]
    fn the_block_iteration_resolves_a_near_degenerate_pair() {
        for (n, eps) in [(400, 1e-4), (120, 1e-6), (50, 0.0)] {
            let mut w = ring(n, 0.0);
            for (k, e) in w.iter_mut().enumerate() {
                e.2 = 2.0 + eps * (k as f64 * 0.37).sin();
            }
            let pairs: Vec<(usize, usize)> = w.iter().map(|&(i, j, _)| (i, j)).collect();
            let plan = GroundedPlan::new(n, &pairs, 0);
            let f = plan.factor(&w).expect("positive definite");
            let dense = restricted_min_eigenvalue(&laplacian(n, w.clone()));
            let block = f.restricted_min_block(4, 200);
            assert!(block >= dense * (1.0 - 1e-12), "{block} < {dense}");
            assert!(block <= dense * (1.0 + 1e-10), "N {n}: {block} vs {dense}");
        }
    }

    /// Started from the basis of a nearby weighting (the next vertex of the cells), the block
    /// iteration gives the value of a cold start: a near-degenerate ring's lambda_2 within
    /// 1e-10, never below it.
    #[test]
    fn a_warm_started_block_iteration_gives_the_cold_value() {
        let n = 120;
        let weighted = |t: f64| -> Weights {
            let mut w = ring(n, 0.0);
            for (k, e) in w.iter_mut().enumerate() {
                e.2 = 2.0 + 1e-3 * (k as f64 * 0.37 + t).sin();
            }
            w
        };
        let pairs: Vec<(usize, usize)> = ring(n, 0.0).iter().map(|&(i, j, _)| (i, j)).collect();
        let plan = GroundedPlan::new(n, &pairs, 0);
        let mut basis = Vec::new();
        for t in [0.0, 0.01, 0.02, 1.5] {
            let w = weighted(t);
            let f = plan.factor(&w).expect("positive definite");
            let dense = restricted_min_eigenvalue(&laplacian(n, w.clone()));
            let warm = f.restricted_min_block_from(4, 200, 1e-10, &mut basis);
            assert_eq!(basis.len(), 4);
            assert!(warm >= dense * (1.0 - 1e-12), "{warm} < {dense}");
            assert!(warm <= dense * (1.0 + 1e-10), "t {t}: {warm} vs {dense}");
        }
    }

    /// A negative weight that makes L indefinite on 1-perp makes the factorisation fail
    /// (the caller then knows the value is <= 0 and computes it densely).
    #[test]
    fn indefinite_grounded_laplacian_is_detected() {
        let n = 20;
        let mut w = ring(n, 0.0);
        w[5].2 = -50.0;
        assert!(restricted_min_eigenvalue(&laplacian(n, w.clone())) < 0.0);
        let pairs: Vec<(usize, usize)> = w.iter().map(|&(i, j, _)| (i, j)).collect();
        assert!(GroundedPlan::new(n, &pairs, 0).factor(&w).is_none());
    }

    /// The ring's envelope stays O(N) (a few entries per row), so the factor is linear.
    #[test]
    fn ring_envelope_is_linear() {
        let n = 1000;
        let w = ring(n, 0.0);
        let pairs: Vec<(usize, usize)> = w.iter().map(|&(i, j, _)| (i, j)).collect();
        let plan = GroundedPlan::new(n, &pairs, 0);
        assert!(plan.envelope_len() <= 6 * n, "{}", plan.envelope_len());
    }
}
