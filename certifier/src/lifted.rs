//! The lifted lambda_2 program: a sparse, well-conditioned SOS certificate of
//! min over Omega of lambda_2(L(theta)) (issue 13).
//!
//! **Why a lift.** lambda_2(L) >= gamma iff x^T L x - gamma |x|^2 + (gamma / N) (1^T x)^2 >= 0
//! for every x in R^N: the projection onto ker(1^T) puts a dense rank-one term into any
//! formulation on x, and a sparse basis M of ker(1^T) (the path incidence of `--margin
//! lambda2` before) has M^T M with smallest eigenvalue ~ pi^2 / N^2, so a Gram residual of
//! 1e-9 cost 1e-9 N^2 / pi^2 in the bound (AlmostSolved and rejected at N = 50). The mean is
//! what is dense, so it gets variables of its own: a balanced binary tree over the agents
//! whose internal node p holds y_p = (sum of x over p's leaves) / sqrt(|p|), tied to its two
//! children by the local linear constraint
//!
//!   y_p - sqrt(|a| / |p|) v_a - sqrt(|b| / |p|) v_b = 0        (B v = 0, v = (x, y)),
//!
//! so that y_root^2 = (1^T x)^2 / N. On ker B the quadratic form
//!
//!   Q(v) = x^T (L(theta) - gamma I) x + beta y_root^2
//!
//! is x^T L x - gamma |x|^2 + (beta / N) (1^T x)^2, which for x orthogonal to 1 is
//! x^T L x - gamma |x|^2 whatever beta is (beta is free). The certificate is a Finsler-type
//! multiplier Lambda(theta) for B (each row supported on its own three variables, so it keeps
//! the tree's locality) and SOS multipliers R_i for Omega:
//!
//!   Q(theta) + B^T Lambda(theta) + Lambda(theta)^T B - sum_i R_i(theta) s_i(theta) = Phi(S),
//!   S >= 0, R_i >= 0.
//!
//! For v in ker B the Lambda term vanishes, so x^T L x >= gamma |x|^2 on ker(1^T) for every
//! theta in Omega: gamma <= lambda_2. The Gram pattern is L's plus one triangle per tree node,
//! and the lift is well-conditioned: on ker B the nodes of one level hold disjoint agents, so
//! their sum of y_c^2 is <= |x|^2 (Cauchy-Schwarz), |v|^2 <= (1 + depth) |x|^2, and a Gram
//! eigenvalue of -eps costs eps w (1 + depth) in the bound
//! ([`Built::metric_min_eigenvalue`] = 1 / (1 + kappa), kappa = depth): log N, not N^2.
//!
//! Measured (certifier/README.md, "lambda_2 itself: the lifted program", for the
//! figures): exact on the ring in a dense cvxpy prototype (N = 8, 12, 16, the orthonormal SOS
//! bound to 1e-7) and here. Tried and not kept: a chain of partial means
//! y_k = y_(k-1) + x_k / N (treewidth 5 against 7-8, kappa 1/2, but beta ~ gamma N and
//! multipliers in the hundreds: Gram eigenvalues of -1e-5, bound 4e-4 low, 4x slower);
//! unnormalised sums S_c / N in the tree (the same trouble); Lambda on the node's own
//! variable only (no certificate at all); a Finsler Lambda = mu B (as tight, slower);
//! Lambda of degree 2 d_h (R then a (2N-1)-row cone of its own, the bound no better).

use std::collections::BTreeSet;

use formation_core::Poly;

use crate::basis::SymMatPoly;
use crate::monomials::{power_vector, power_vector_len};
use crate::problems::{
    add_multipliers, margin_half_degree, mark_implied_multipliers, pattern_of, Built,
};
use crate::sdp::{LinExpr, SdpProblem};
use crate::sos::{chordal_extension, gram_constraint, AffMat, GramLayout};

/// The mean lift over N agents: variables 0..N are the agents' x, N + c the node c, with
/// y_c = k_a v_a + k_b v_b over its two children (agents or earlier nodes), so that on
/// ker B every y_c is a weighted sum of the agents under it.
#[derive(Clone, Debug, PartialEq)]
pub struct MeanLift {
    pub agents: usize,
    /// Node c: [(child variable, coefficient); 2].
    pub nodes: Vec<[(usize, f64); 2]>,
    /// Variable of the root (1^T x / sqrt(N) on ker B).
    pub root: usize,
}

impl MeanLift {
    /// A balanced binary tree over the agents in `order` (contiguous runs under each node),
    /// y_c = (sum of x under c) / sqrt(|c|), so every y is of the size of x (the root is
    /// 1^T x / sqrt(N)); kappa = its depth.
    pub fn balanced(order: &[usize]) -> Self {
        let n = order.len();
        assert!(n >= 2, "a mean lift needs two agents");
        // y_c = (sum of x under c) / sqrt(|c|): returns (variable, |c|).
        fn build(n: usize, leaves: &[usize], nodes: &mut Vec<[(usize, f64); 2]>) -> (usize, usize) {
            if leaves.len() == 1 {
                return (leaves[0], 1);
            }
            let (left, right) = leaves.split_at(leaves.len() / 2);
            let (a, sa) = build(n, left, nodes);
            let (b, sb) = build(n, right, nodes);
            let size = (sa + sb) as f64;
            nodes.push([
                (a, (sa as f64 / size).sqrt()),
                (b, (sb as f64 / size).sqrt()),
            ]);
            (n + nodes.len() - 1, sa + sb)
        }
        let mut nodes = Vec::with_capacity(n - 1);
        let (root, _) = build(n, order, &mut nodes);
        MeanLift {
            agents: n,
            nodes,
            root,
        }
    }

    /// A kappa with |y|^2 <= kappa |x|^2 for v = (x, y) in ker B: y_c = sum over the agents
    /// i under c of w_ci x_i, so y_c^2 <= W_c sum_(i under c) x_i^2 (Cauchy-Schwarz) with
    /// W_c = sum_i w_ci^2 = sum over children of k^2 W_child (W = 1 for an agent), and
    /// |y|^2 <= max_i (sum over the nodes above i of W_c) |x|^2.
    /// (For this tree every W_c is 1, so kappa is its depth.)
    pub fn kappa(&self) -> f64 {
        let n = self.agents;
        let mut w = vec![1.0; self.vars()];
        for (c, children) in self.nodes.iter().enumerate() {
            w[n + c] = children.iter().map(|&(v, k)| k * k * w[v]).sum();
        }
        // Top-down: above[v] = sum of W over the nodes strictly above v.
        let mut above = vec![0.0; self.vars()];
        for (c, children) in self.nodes.iter().enumerate().rev() {
            for &(v, _) in children {
                above[v] = above[n + c] + w[n + c];
            }
        }
        above[..n].iter().copied().fold(0.0, f64::max)
    }

    /// An upper bound on |w - m 1|^2 for the exact weights w of y_root = w^T x on ker B (the
    /// product of the `f64` coefficients on the path from the root to each agent) and m the
    /// mean of their `f64` values: for x orthogonal to 1, y_root^2 <= this |x|^2. It would be
    /// 0 with the irrational coefficients 1 / sqrt(|c|) the tree stands for; the rounding of
    /// a path of d products is at most gamma_(d+1) |w_i| (Higham).
    pub fn root_leakage(&self) -> f64 {
        let n = self.agents;
        let mut weight = vec![0.0; self.vars()];
        let mut depth = vec![0usize; self.vars()];
        weight[self.root] = 1.0;
        for (c, children) in self.nodes.iter().enumerate().rev() {
            for &(v, k) in children {
                weight[v] = weight[n + c] * k;
                depth[v] = depth[n + c] + 1;
            }
        }
        let w = &weight[..n];
        let mean = w.iter().sum::<f64>() / n as f64;
        let dev = w.iter().map(|x| (x - mean).powi(2)).sum::<f64>().sqrt();
        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        let d = depth[..n].iter().copied().max().unwrap_or(0) + 1;
        let u = f64::EPSILON / 2.0;
        let gamma = d as f64 * u / (1.0 - d as f64 * u);
        // Sums of n <= 10^6 terms and a square root: 1e-9 relative pays for their rounding.
        ((dev + gamma * norm) * (1.0 + 1e-9)).powi(2) * (1.0 + 1e-9)
    }

    /// Number of variables of v = (x, y).
    pub fn vars(&self) -> usize {
        self.agents + self.nodes.len()
    }

    /// Row c of B: (variable, coefficient) for the node and its two children.
    pub fn row(&self, c: usize) -> [(usize, f64); 3] {
        let [(a, ka), (b, kb)] = self.nodes[c];
        [(self.agents + c, 1.0), (a, -ka), (b, -kb)]
    }
}

/// The PSD block sizes of [`build_lifted_margin`] before it is built (module `memory`): the
/// maximal cliques of the chordal extension of the lifted pattern times the monomials per
/// variable. Term sparsity may split a block further, so this bounds what is built.
pub fn lifted_dims(
    laplacian: &SymMatPoly,
    tree: &MeanLift,
    constraints: &[Poly],
    d_r: u32,
) -> Vec<usize> {
    let l = power_vector_len(
        laplacian.nvars,
        margin_half_degree(laplacian, constraints, d_r),
    );
    let (_, cliques) = chordal_extension(tree.vars(), &lifted_pattern(laplacian, tree));
    cliques.iter().map(|c| c.len() * l).collect()
}

/// The lifted program: maximise gamma s.t. the identity of the module docs with S >= 0
/// and R_i >= 0. `laplacian` is L(theta), N x N.
pub fn build_lifted_margin(
    laplacian: &SymMatPoly,
    tree: &MeanLift,
    constraints: &[Poly],
    d_r: u32,
    term_sparse: bool,
) -> Built {
    let n = laplacian.dim;
    assert_eq!(n, tree.agents);
    let r = laplacian.nvars;
    let dim = tree.vars();
    let (pattern, cliques) = chordal_extension(dim, &lifted_pattern(laplacian, tree));
    let mut problem = SdpProblem::default();
    let gamma = problem.new_var("gamma");
    let beta = problem.new_var("beta");
    problem.objective = vec![(gamma, -1.0)];
    let constant = vec![0; r];
    let mut target = AffMat::new(dim);
    target.add_data(laplacian, 1.0);
    for a in 0..n {
        add_var_at(&mut target, (a, a), &constant, gamma, -1.0);
    }
    add_var_at(&mut target, (tree.root, tree.root), &constant, beta, 1.0);
    let d_h = margin_half_degree(laplacian, constraints, d_r);
    // Lambda of degree 2 d_h - 1, not 2 d_h: the top-degree coefficients of the target are
    // then R's alone, so S >= 0 implies R >= 0 (`mark_implied_multipliers`); with them R was
    // a (2N - 1)-row cone of its own and the bound no better (ring N = 50).
    let lambda_degree = (2 * d_h).saturating_sub(1);
    add_tree_multiplier(
        &mut problem,
        &mut target,
        tree,
        &power_vector(r, lambda_degree),
    );
    let (r_blocks, r_monos) = add_multipliers(
        &mut problem,
        &mut target,
        r,
        (constraints, d_r),
        Some(&pattern),
    );
    target.normalize();
    let gram_monos = power_vector(r, d_h);
    mark_implied_multipliers(&mut problem, &target, &r_blocks, &r_monos, &gram_monos);
    let gram = gram_constraint(
        &mut problem,
        "S",
        &target,
        &gram_monos,
        GramLayout::Cliques {
            pattern: &pattern,
            cliques: &cliques,
        },
        None,
        term_sparse,
    );
    let metric = 1.0 / (1.0 + tree.kappa());
    let mut built = Built::margin(
        problem,
        gamma,
        (gram, target),
        gram_monos,
        (r_blocks, r_monos),
        d_h,
        metric,
    );
    // + beta y_root^2 in the identity costs beta |w - m 1|^2 |x|^2 for x orthogonal to 1.
    built.leakage = Some((beta, tree.root_leakage()));
    built
}

fn add_var_at(target: &mut AffMat, key: (usize, usize), m: &[u32], var: usize, k: f64) {
    target
        .entries
        .entry(key)
        .or_default()
        .entry(m.to_vec())
        .or_default()
        .add_var(var, k);
}

/// `target += B^T Lambda + Lambda^T B` with Lambda(theta) free on each row's own three
/// variables, one coefficient per monomial of `monos`.
fn add_tree_multiplier(
    problem: &mut SdpProblem,
    target: &mut AffMat,
    tree: &MeanLift,
    monos: &[Vec<u32>],
) {
    for c in 0..tree.nodes.len() {
        let row = tree.row(c);
        for m in monos {
            let lambda: Vec<LinExpr> = row
                .iter()
                .map(|&(v, _)| LinExpr::var(problem.new_var(format!("Lambda[{c},{v}]")), 1.0))
                .collect();
            // (B^T Lambda + Lambda^T B)_(a,b) = B_ca Lambda_cb + B_cb Lambda_ca.
            for (x, &(a, ka)) in row.iter().enumerate() {
                for (y, &(b, kb)) in row.iter().enumerate() {
                    if a > b {
                        continue;
                    }
                    let mut e = lambda[y].scaled(ka);
                    e.add_scaled(&lambda[x], kb);
                    e.normalize();
                    if e.is_zero() {
                        continue;
                    }
                    let slot = target.entries.entry((a, b)).or_default();
                    slot.entry(m.clone()).or_default().add_scaled(&e, 1.0);
                }
            }
        }
    }
}

/// L's pattern and one triangle (node, child, child) per constraint: the pairs the lifted
/// Gram matrix uses before its chordal extension.
pub fn lifted_pattern(laplacian: &SymMatPoly, tree: &MeanLift) -> BTreeSet<(usize, usize)> {
    let mut pattern = pattern_of(laplacian);
    for c in 0..tree.nodes.len() {
        let row = tree.row(c);
        for (x, &(a, _)) in row.iter().enumerate() {
            for &(b, _) in &row[x + 1..] {
                pattern.insert((a.min(b), a.max(b)));
            }
        }
    }
    pattern
}

#[cfg(test)]
mod tests {
    use super::*;

    /// v = (x, y) on ker B for the agents' x.
    fn lifted(lift: &MeanLift, x: &[f64]) -> Vec<f64> {
        let mut v = x.to_vec();
        for children in &lift.nodes {
            let y = children.iter().map(|&(u, k)| k * v[u]).sum();
            v.push(y);
        }
        v
    }

    fn check_lift(lift: &MeanLift) {
        let n = lift.agents;
        assert_eq!(lift.nodes.len(), n - 1);
        for x in [
            (0..n)
                .map(|i| (i as f64 * 0.7).sin() - 0.1)
                .collect::<Vec<_>>(),
            (0..n).map(|i| if i == 0 { 1.0 } else { 0.0 }).collect(),
            vec![1.0; n],
        ] {
            let v = lifted(lift, &x);
            let sum: f64 = x.iter().sum();
            let root = sum / (n as f64).sqrt();
            assert!((v[lift.root] - root).abs() < 1e-12);
            for c in 0..lift.nodes.len() {
                let r: f64 = lift.row(c).iter().map(|&(u, k)| k * v[u]).sum();
                assert!(r.abs() < 1e-12, "B v = 0");
            }
            let x2: f64 = x.iter().map(|t| t * t).sum();
            let y2: f64 = v[n..].iter().map(|t| t * t).sum();
            let kappa = lift.kappa();
            assert!(y2 <= kappa * x2 * (1.0 + 1e-12), "{y2} > {kappa} {x2}");
        }
    }

    #[test]
    fn lifts_sum_to_the_mean_and_kappa_bounds_the_lift() {
        for n in [2, 3, 11, 64] {
            let order: Vec<usize> = (0..n).rev().collect();
            let tree = MeanLift::balanced(&order);
            check_lift(&tree);
            assert!(
                tree.kappa() <= (n as f64).log2().ceil() + 1e-12,
                "{}",
                tree.kappa()
            );
        }
    }

    /// The root's weights are 1 / sqrt(N) up to rounding: the leak the verification pays is
    /// of the size of that rounding (|w - m 1| of about a hundred u at N = 1,000), not 0,
    /// and far below anything a bound could notice.
    #[test]
    fn the_root_leaks_only_rounding() {
        for n in [2usize, 3, 11, 64, 1000] {
            let tree = MeanLift::balanced(&(0..n).collect::<Vec<_>>());
            let leak = tree.root_leakage();
            assert!(leak > 0.0 && leak < 1e-25, "N = {n}: {leak}");
        }
    }
}
