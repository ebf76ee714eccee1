//! lambda_2's robust margin by concavity (issue 13): no SDP, for affine weights on a ball or
//! a box, verified vertex by vertex.
//!
//! **Why it is exact.** With weights affine in theta, L(theta) is affine and
//! f(theta) = lambda_min(L(theta) on the complement of 1) = min over unit x orthogonal to 1
//! of x^T L(theta) x is a minimum of affine functions: concave. On any polytope its minimum
//! is at a vertex, so on the box Omega = [lo, hi]^r the minimum over the 2^r corners *is*
//! min over Omega (no gap beyond the rounding of the corner checks).
//!
//! **The ball** (s(theta) = rho^2 - |theta - c|^2, the ring family and Examples 2 and 3) has
//! no vertices; its minimum is on the sphere (concavity again). An ellipsoid (alpha + b .
//! theta - theta^T A theta, A positive definite) is the unit ball of phi under
//! theta = c + R phi, R = (alpha + c^T A c)^(1/2) A^(-1/2), with the weights still affine
//! (gradient R^T a_e, written rho a_e below for a ball); the cells live on phi's sphere. The sphere is cut into cells,
//! geodesic simplices with vertices theta_i on it (r = 2: arcs of the circle from 8; r = 3:
//! triangles from the icosahedron, each split in 4 at its normalised edge midpoints). A point
//! theta of a cell is t^-1 times (relative to c) a point p of the flat simplex conv(theta_i),
//! t in [t_min, 1], t_min the distance of that simplex's affine hull to c over rho. Then
//! - f(p) >= min_i f(theta_i) (concavity on the flat simplex), and
//! - L(theta) >= (1 - delta) L(p) with delta = (1 - t_min) max_e rho |a_e| / w_e_min, since
//!   every weight w_e = w0_e + a_e . theta is positive on Omega (w_e_min = w0_e(c) - rho
//!   |a_e| > 0, the case's condition) and w_e(theta) - w_e(p) >= -rho (1 - t) |a_e|: each
//!   weight loses at most that fraction, so the Laplacian (a positive sum of edge terms) does.
//!
//! So f >= (1 - delta_T) min_i f(theta_i) on cell T: a multiplicative loss of order
//! rho^2 h^2 / 8 for cells of angular size h, independent of N. The cells are refined where
//! that bound is lowest until it is within `rel_gap` of the smallest vertex value (the upper
//! bound), which concentrates them at the minimiser: 150-300 vertices for the ring at any N.
//!
//! **Verification.** A vertex value counts only as checked, at mu = 1e-9 below it. Below
//! [`HAAR_MIN_N`] agents: lambda_2(L(theta_i)) >= mu iff L - mu I + (2 mu / N) 1 1^T >= 0 (1
//! gets eigenvalue mu, the rest lambda_k - mu), and [`psd_lower_bound`] bounds that matrix's
//! smallest eigenvalue from below by a dense Cholesky factorisation with Higham's
//! backward-error slack; the rounding of the matrix's own entries is paid for too. From
//! there on, the same question for Q^T L Q - mu I in the Haar basis Q (module [`crate::haar`],
//! sparse: 1.4-2.5 s instead of 9.1 s for the ring at N = 1,000, a payment of 1e-12 instead of
//! 4.5e-9). The approximate values that steer the refinement (from N = 64 on a block
//! subspace iteration on L^+, [`crate::sparse_eig::GroundedFactor::restricted_min_block`], which resolves the
//! ring's near-degenerate lambda_2, lambda_3 pair where single-vector Lanczos returned
//! lambda_3) never enter the bound.

use std::cell::RefCell;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use formation_core::graph::{laplacian, restricted_min_eigenvalue};
use formation_core::{ExactPoly, Scenario};
use nalgebra::DMatrix;
use num_traits::ToPrimitive;

use crate::haar::{Haar, HaarCheck};
use crate::omega::{Ellipsoid, Univariate};
use crate::sdp::psd_lower_bound;
#[cfg(doc)]
use crate::sparse_eig::GroundedFactor;
use crate::sparse_eig::GroundedPlan;

/// Refinement stops when the bound is within this fraction of the smallest vertex value.
pub const DEFAULT_REL_GAP: f64 = 1e-5;

/// Most vertices evaluated on a ball (the bound is valid whenever it stops).
pub const MAX_VERTICES: usize = 20_000;

/// Most parameters of a box (its 2^r corners are all checked).
pub const MAX_BOX_PARAMS: usize = 12;

/// Most agents (the ring generator's limit).
pub const MAX_AGENTS: usize = 10_000;

/// Agents from which the vertex checks use the Haar basis and a sparse Cholesky
/// ([`crate::haar`]) instead of a dense factorisation (N^3 / 3 flops each: 68 ms at 1,000;
/// its slack grows like N^2, 5.8e-10 at N = 400 against 9e-12 for the Haar check). Below, the
/// dense check is the faster one (ring N = 200: 0.07-0.12 s for the whole bound against 0.25
/// s) and its slack negligible (2e-8 of lambda_2 at N = 200).
pub const HAAR_MIN_N: usize = 400;

/// Most agents for the dense check when the Haar one fails (an N x N matrix and N^3 / 3
/// flops).
const DENSE_CHECK_MAX_N: usize = 3_000;

/// Vectors and most rounds of the block iteration for the approximate values. lambda_2 and
/// lambda_3 of the ring are a near-degenerate pair, lambda_4 and lambda_5 the next one: three
/// vectors hold the first pair and converge at the rate lambda_2 / lambda_5, about 1/4 on the
/// ring; a fourth (rate lambda_2 / lambda_6, about 1/9) saved 5% of the rounds but cost a
/// third more per round (Example 3's re-certification 25% slower, docs/performance.md).
const BLOCK: usize = 3;
const MAX_ROUNDS: usize = 200;

/// The block iteration's stopping change, relative: a value this close above lambda_2 leaves
/// the check at mu = value (1 - 1e-9) below it, and the cells refine to 1e-5 at most
/// (Example 3's 200 seeded events: the same gaps as with 1e-13, median 7.9e-6, in 25% fewer
/// rounds).
const APPROX_RITZ_TOL: f64 = 1e-10;

/// The shape of Omega the method handles.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// An ellipsoid {center + map phi : |phi| <= 1} (a ball when `map` is radius I), 2 or 3
    /// parameters; `map` by rows.
    Ball {
        center: Vec<f64>,
        map: Vec<Vec<f64>>,
    },
    /// [lo_k, hi_k] per parameter.
    Box { lo: Vec<f64>, hi: Vec<f64> },
}

/// A scenario the method applies to: every weight affine, Omega a ball or a box.
#[derive(Clone, Debug)]
pub struct AffineCase {
    pub n: usize,
    /// (i, j, w0, a): w_ij(theta) = w0 + a . theta.
    pub edges: Vec<(usize, usize, f64, Vec<f64>)>,
    pub shape: Shape,
}

/// What the cells give.
#[derive(Clone, Debug)]
pub struct CellsBound {
    /// Verified: min over Omega of the smallest eigenvalue of L on the complement of 1 is >=.
    pub lower: f64,
    /// The smallest (approximate) vertex value and its theta.
    pub upper: f64,
    pub upper_theta: Vec<f64>,
    pub vertices: usize,
    pub cells: usize,
    /// Largest loss delta of a final cell (0 for a box).
    pub max_delta: f64,
    /// Largest payment of a vertex check (Cholesky slack and shift, entry rounding).
    pub max_check_slack: f64,
    /// Whether the refinement reached `rel_gap` (false: stopped at [`MAX_VERTICES`]).
    pub converged: bool,
    pub description: String,
}

impl AffineCase {
    /// The case of `s`, or why the method does not apply.
    pub fn of(s: &Scenario) -> Result<Self, String> {
        let r = s.n_params();
        if s.n_agents() > MAX_AGENTS {
            return Err(format!("{} agents: more than {MAX_AGENTS}", s.n_agents()));
        }
        let mut edges = Vec::with_capacity(s.edges.len());
        // Coefficients from the exact texts, each rounded once (a text that cancels in f64,
        // `(1 + 1e-17) - 1`, cannot hide an error larger than the check pays for).
        for (e, w) in s.edges.iter().zip(s.exact_weights()?) {
            let (w0, a) = affine_parts(&w, r).ok_or_else(|| {
                format!("weight of edge ({}, {}) is not affine", e.i + 1, e.j + 1)
            })?;
            edges.push((e.i, e.j, w0, a));
        }
        let shape = shape_of(&s.exact_constraints()?, r)?;
        if let Shape::Ball { center, map } = &shape {
            for (i, j, w0, a) in &edges {
                if weight_min_on_ball(*w0, a, center, map) <= 0.0 {
                    return Err(format!(
                        "weight of edge ({}, {}) is not positive on the ball",
                        i + 1,
                        j + 1
                    ));
                }
            }
        }
        Ok(AffineCase {
            n: s.n_agents(),
            edges,
            shape,
        })
    }

    pub(crate) fn weights_at(&self, theta: &[f64]) -> Vec<(usize, usize, f64)> {
        self.edges
            .iter()
            .map(|(i, j, w0, a)| (*i, *j, w0 + dot(a, theta)))
            .collect()
    }

    /// kappa = max_e rho |a_e| / w_e_min on the ball (delta = (1 - t_min) kappa).
    pub(crate) fn kappa(&self, center: &[f64], map: &[Vec<f64>]) -> f64 {
        self.edges
            .iter()
            .map(|(_, _, w0, a)| norm(&map_t(map, a)) / weight_min_on_ball(*w0, a, center, map))
            .fold(0.0, f64::max)
    }
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// min over the ellipsoid of w0 + a . theta = w0 + a . c - |R^T a|.
fn weight_min_on_ball(w0: f64, a: &[f64], center: &[f64], map: &[Vec<f64>]) -> f64 {
    w0 + dot(a, center) - norm(&map_t(map, a))
}

/// R^T a for R by rows.
fn map_t(map: &[Vec<f64>], a: &[f64]) -> Vec<f64> {
    (0..a.len())
        .map(|l| map.iter().zip(a).map(|(row, ak)| row[l] * ak).sum())
        .collect()
}

/// (w0, a) of a polynomial of degree <= 1, each coefficient rounded to the nearest double.
fn affine_parts(p: &ExactPoly, r: usize) -> Option<(f64, Vec<f64>)> {
    let mut w0 = 0.0;
    let mut a = vec![0.0; r];
    for (m, c) in p.terms() {
        let c = c.to_f64()?;
        match m.iter().sum::<u32>() {
            0 => w0 = c,
            1 => a[m.iter().position(|&d| d == 1)?] = c,
            _ => return None,
        }
    }
    Some((w0, a))
}

/// An ellipsoid (a ball) from one constraint alpha + b . theta - theta^T A theta (A positive
/// definite) with a map proven to cover it, or a box from constraints that each bound one
/// parameter to an interval (degree 1, or degree 2 with a negative leading coefficient),
/// every parameter bounded, its ends rounded outward (module [`crate::omega`]).
fn shape_of(constraints: &[ExactPoly], r: usize) -> Result<Shape, String> {
    if r == 0 {
        return Err("no parameters".into());
    }
    // One parameter: an interval, handled as a box below.
    if let ([s], true) = (constraints, r >= 2) {
        if let Some(e) = Ellipsoid::of(s, r)? {
            return if (2..=3).contains(&r) {
                Ok(Shape::Ball {
                    center: e.center,
                    map: e.map,
                })
            } else {
                Err(format!(
                    "a ball of {r} parameters (cells are arcs or triangles: 2 or 3)"
                ))
            };
        }
    }
    let mut lo = vec![f64::NEG_INFINITY; r];
    let mut hi = vec![f64::INFINITY; r];
    for s in constraints {
        let u = Univariate::of(s, r).ok_or("Omega is neither a ball nor a box")?;
        let (l, h) = u.enclosure().ok_or("Omega is empty")?;
        lo[u.param] = lo[u.param].max(l);
        hi[u.param] = hi[u.param].min(h);
    }
    if lo.iter().chain(&hi).any(|v| !v.is_finite()) || lo.iter().zip(&hi).any(|(l, h)| l > h) {
        return Err("Omega is a box that is unbounded or empty".into());
    }
    if r > MAX_BOX_PARAMS {
        return Err(format!("a box of {r} parameters has too many corners"));
    }
    Ok(Shape::Box { lo, hi })
}

/// Approximate values (for steering) and verified ones (for the bound).
pub(crate) struct Evaluator<'a> {
    case: &'a AffineCase,
    plan: Option<GroundedPlan>,
    haar: Option<HaarCheck>,
    /// The block iteration's last basis, the start of the next one (the next vertex is
    /// usually a neighbour of the last: a split cell's midpoints).
    block_start: RefCell<Vec<Vec<f64>>>,
}

impl<'a> Evaluator<'a> {
    pub(crate) fn new(case: &'a AffineCase) -> Self {
        Self::with_sparse_from(case, crate::sampling::SPARSE_SAMPLING_MIN_N)
    }

    /// [`Self::new`], with the sparse factor's approximate values from `sparse_min_n`
    /// agents on (dense eigenvalues below).
    pub(crate) fn with_sparse_from(case: &'a AffineCase, sparse_min_n: usize) -> Self {
        let pairs: Vec<(usize, usize)> = case.edges.iter().map(|e| (e.0, e.1)).collect();
        let plan = (case.n >= sparse_min_n).then(|| {
            let mut degree = vec![0usize; case.n];
            for &(i, j) in &pairs {
                degree[i] += 1;
                degree[j] += 1;
            }
            let ground = (0..case.n).max_by_key(|&v| degree[v]).unwrap_or(0);
            GroundedPlan::new(case.n, &pairs, ground)
        });
        let haar = plan
            .as_ref()
            .filter(|_| case.n >= HAAR_MIN_N)
            .and_then(|p| Haar::new(&p.order()).check(&pairs));
        Evaluator {
            case,
            plan,
            haar,
            block_start: RefCell::new(Vec::new()),
        }
    }

    /// f(theta) up to rounding (never below it in exact arithmetic: a Ritz value).
    pub(crate) fn approx(&self, theta: &[f64]) -> f64 {
        let w = self.case.weights_at(theta);
        if let Some(f) = self.plan.as_ref().and_then(|p| p.factor(&w)) {
            return f.restricted_min_block_from(
                BLOCK,
                MAX_ROUNDS,
                APPROX_RITZ_TOL,
                &mut self.block_start.borrow_mut(),
            );
        }
        // L_g is not positive definite here (the value is <= 0 up to rounding): dense where
        // that is affordable, as the sampling does.
        if self.case.n <= crate::sampling::DENSE_FALLBACK_MAX_N {
            restricted_min_eigenvalue(&laplacian(self.case.n, w))
        } else {
            formation_core::graph::restricted_min_eigenvalue_sparse(self.case.n, &w)
        }
    }

    /// A verified lower bound on f(theta) near `guess` (mu = guess (1 - 1e-9)): the Haar
    /// check of [`crate::haar`] where there is one, else [`Self::verified_dense`].
    /// Returns (bound, payment = mu - bound).
    pub(crate) fn verified(&self, theta: &[f64], guess: f64) -> (f64, f64) {
        let mu = guess * (1.0 - 1e-9);
        let w = self.case.weights_at(theta);
        if let Some(haar) = &self.haar {
            let sizes: Vec<f64> = self
                .case
                .edges
                .iter()
                .map(|e| weight_size(e, theta))
                .collect();
            let r = self.case.shape.params();
            let weights: Vec<f64> = w.iter().map(|e| e.2).collect();
            if let Some(bound) = haar.lambda2_at_least(&weights, &sizes, 2 * r + 1, mu) {
                return (bound, mu - bound);
            }
            if self.case.n > DENSE_CHECK_MAX_N {
                // Nothing verified at this vertex: its cells bound nothing.
                return (f64::NEG_INFINITY, f64::INFINITY);
            }
        }
        self.verified_dense(theta, &w, mu)
    }

    /// [`Self::verified`] by the dense Cholesky bound of L - mu I + (2 mu / N) 1 1^T, minus
    /// the rounding of that matrix's entries.
    fn verified_dense(&self, theta: &[f64], w: &[(usize, usize, f64)], mu: f64) -> (f64, f64) {
        let n = self.case.n;
        let rank_one = 2.0 * mu / n as f64;
        let mut m = DMatrix::from_element(n, n, rank_one);
        let mut row_abs = vec![0.0; n];
        for (k, &(i, j, wij)) in w.iter().enumerate() {
            m[(i, i)] += wij;
            m[(j, j)] += wij;
            m[(i, j)] -= wij;
            m[(j, i)] -= wij;
            let size = weight_size(&self.case.edges[k], theta);
            row_abs[i] += size;
            row_abs[j] += size;
        }
        for i in 0..n {
            m[(i, i)] -= mu;
        }
        // Each entry is a sum of at most deg + 2 rounded terms, each of at most r + 1
        // operations: |error| <= 2 (r + deg + 4) u (sizes); a row's sum of those bounds the
        // 2-norm of the error matrix (Gershgorin). Doubled for safety.
        let r = self.case.shape.params() as f64;
        let deg_max = w.len() as f64;
        let u = f64::EPSILON / 2.0;
        let rounding = row_abs
            .iter()
            .map(|s| 8.0 * (r + deg_max.min(n as f64) + 4.0) * u * (2.0 * s + 3.0 * mu.abs()))
            .fold(0.0, f64::max);
        let bound = mu + psd_lower_bound(m) - rounding;
        (bound, mu - bound)
    }
}

/// |w0| + sum |a_k theta_k|: a weight's evaluation error is at most a few u times this.
pub(crate) fn weight_size(edge: &(usize, usize, f64, Vec<f64>), theta: &[f64]) -> f64 {
    let (_, _, w0, a) = edge;
    w0.abs() + a.iter().zip(theta).map(|(x, t)| (x * t).abs()).sum::<f64>()
}

impl Shape {
    fn params(&self) -> usize {
        match self {
            Shape::Ball { center, .. } => center.len(),
            Shape::Box { lo, .. } => lo.len(),
        }
    }
}

/// The verified bound for `case`; `None` when some vertex value is <= 0 (then there is no
/// positive margin to certify and the caller's witness search takes over).
pub fn lambda2_by_cells(case: &AffineCase, rel_gap: f64) -> Option<CellsBound> {
    let eval = Evaluator::new(case);
    match &case.shape {
        Shape::Box { lo, hi } => box_bound(&eval, lo, hi),
        Shape::Ball { center, map } => ball_bound(&eval, center, map, rel_gap),
    }
}

fn box_bound(eval: &Evaluator, lo: &[f64], hi: &[f64]) -> Option<CellsBound> {
    let r = lo.len();
    let corners: Vec<Vec<f64>> = (0..1usize << r)
        .map(|bits| {
            (0..r)
                .map(|k| if bits >> k & 1 == 1 { hi[k] } else { lo[k] })
                .collect()
        })
        .collect();
    let values: Vec<f64> = corners.iter().map(|t| eval.approx(t)).collect();
    finish(
        eval,
        &corners,
        &values,
        &[],
        format!(
            "lambda_2 by concavity: the minimum over the box is at one of its {} corners, each checked by a Cholesky factorisation",
            corners.len()
        ),
        true,
    )
}

/// One cell: vertex indices (r of them) and its loss delta.
#[derive(Clone, Debug)]
struct Cell {
    vertices: Vec<usize>,
    delta: f64,
}

fn ball_bound(
    eval: &Evaluator,
    center: &[f64],
    map: &[Vec<f64>],
    rel_gap: f64,
) -> Option<CellsBound> {
    let r = center.len();
    let kappa = eval.case.kappa(center, map);
    // The weight ratio needs every weight positive on Omega (`AffineCase::of` checks it).
    if !(kappa >= 0.0 && kappa.is_finite()) {
        return None;
    }
    let slack = vertex_slack(center, map);
    let (mut dirs, faces) = initial_mesh(r);
    let point = |u: &[f64]| -> Vec<f64> {
        center
            .iter()
            .zip(map)
            .map(|(c, row)| c + dot(row, u))
            .collect()
    };
    let mut values: Vec<f64> = dirs.iter().map(|u| eval.approx(&point(u))).collect();
    let mut midpoints = HashMap::new();
    // Leaves by their bound (1 - delta) min_i f(theta_i), lowest first; a cell's vertices
    // exist when it is made, so its bound never changes.
    let mut leaves: BinaryHeap<Leaf> = BinaryHeap::new();
    let push =
        |vertices: Vec<usize>, dirs: &[Vec<f64>], values: &[f64], leaves: &mut BinaryHeap<Leaf>| {
            let delta = (1.0 - flat_distance(&vertices, dirs) + slack) * kappa;
            let low = vertices
                .iter()
                .map(|&v| values[v])
                .fold(f64::INFINITY, f64::min);
            leaves.push(Leaf {
                bound: (1.0 - delta) * low,
                cell: Cell { vertices, delta },
            });
        };
    for f in faces {
        push(f, &dirs, &values, &mut leaves);
    }
    let mut upper = values.iter().copied().fold(f64::INFINITY, f64::min);
    let mut converged = true;
    while let Some(worst) = leaves.peek() {
        if upper <= 0.0 {
            return None;
        }
        if worst.bound >= (1.0 - rel_gap) * upper {
            break;
        }
        if dirs.len() >= MAX_VERTICES {
            converged = false;
            break;
        }
        let worst = leaves.pop()?;
        let children = split(&worst.cell.vertices, &mut dirs, &mut midpoints);
        for u in &dirs[values.len()..] {
            let v = eval.approx(&point(u));
            upper = upper.min(v);
            values.push(v);
        }
        for child in children {
            push(child, &dirs, &values, &mut leaves);
        }
    }
    let cells: Vec<Cell> = leaves.into_iter().map(|l| l.cell).collect();
    let thetas: Vec<Vec<f64>> = dirs.iter().map(|u| point(u)).collect();
    finish(
        eval,
        &thetas,
        &values,
        &cells,
        format!(
            "lambda_2 by concavity on the ellipsoid theta = c + R phi, |phi| <= 1 (c = {center:?}, R = {map:?}): {} geodesic cells of its sphere, each bounded by (1 - delta) times its smallest vertex value (delta = (1 - t_min) max_e |R^T a_e| / w_e_min, {} vertices each checked by a Cholesky factorisation)",
            cells.len(),
            thetas.len()
        ),
        converged,
    )
}

/// How far (in phi, as a fraction of the unit radius) a vertex c + R u computed in doubles
/// may lie from the exact c + R u: (r + 1) u_round (|c_k| + |R_k|_1) per coordinate, times
/// |R^-1| (from the singular values, with 1% to spare), plus the rounding of |u| = 1. A
/// vertex off the sphere by epsilon moves the points of its cells by at most epsilon |R^T a_e|
/// per weight, so each cell's delta pays epsilon kappa more (a tiny ball far from the origin,
/// radius 2^-13 at (300, 10): epsilon about 1e-9).
pub(crate) fn vertex_slack(center: &[f64], map: &[Vec<f64>]) -> f64 {
    let r = center.len();
    let u = f64::EPSILON / 2.0;
    let coordinate = center
        .iter()
        .zip(map)
        .map(|(c, row)| (r as f64 + 1.0) * u * (c.abs() + row.iter().map(|x| x.abs()).sum::<f64>()))
        .fold(0.0, f64::max);
    let m = DMatrix::from_fn(r, r, |k, l| map[k][l]);
    let smallest = m.singular_values().min();
    let inverse_norm = if smallest > 0.0 {
        1.01 / smallest
    } else {
        f64::INFINITY
    };
    coordinate * (r as f64).sqrt() * inverse_norm + 4.0 * r as f64 * u
}

/// A cell of the refinement with its bound, ordered so that the lowest bound is on top of a
/// max-heap.
struct Leaf {
    bound: f64,
    cell: Cell,
}

impl PartialEq for Leaf {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Leaf {}

impl PartialOrd for Leaf {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Leaf {
    fn cmp(&self, other: &Self) -> Ordering {
        other.bound.total_cmp(&self.bound)
    }
}

/// The verified bound from the vertex values: every vertex checked, each cell's loss paid.
fn finish(
    eval: &Evaluator,
    thetas: &[Vec<f64>],
    values: &[f64],
    cells: &[Cell],
    description: String,
    converged: bool,
) -> Option<CellsBound> {
    let (iu, &upper) = values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    if upper <= 0.0 {
        return None;
    }
    let checked: Vec<(f64, f64)> = thetas
        .iter()
        .zip(values)
        .map(|(t, &v)| eval.verified(t, v))
        .collect();
    let max_check_slack = checked.iter().map(|c| c.1).fold(0.0, f64::max);
    let lower = if cells.is_empty() {
        checked.iter().map(|c| c.0).fold(f64::INFINITY, f64::min)
    } else {
        cells
            .iter()
            .map(|c| {
                let m = c
                    .vertices
                    .iter()
                    .map(|&v| checked[v].0)
                    .fold(f64::INFINITY, f64::min);
                // (1 - delta) m needs m >= 0; a negative checked value bounds nothing better.
                if m >= 0.0 {
                    (1.0 - c.delta) * m
                } else {
                    f64::NEG_INFINITY
                }
            })
            .fold(f64::INFINITY, f64::min)
    };
    Some(CellsBound {
        lower,
        upper,
        upper_theta: thetas[iu].clone(),
        vertices: thetas.len(),
        cells: cells.len(),
        max_delta: cells.iter().map(|c| c.delta).fold(0.0, f64::max),
        max_check_slack,
        converged,
        description,
    })
}

/// Unit directions and cells covering the sphere S^(r-1): r = 2, 8 arcs; r = 3, the
/// icosahedron's 20 triangles.
pub(crate) fn initial_mesh(r: usize) -> (Vec<Vec<f64>>, Vec<Vec<usize>>) {
    if r == 2 {
        let dirs = (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                vec![a.cos(), a.sin()]
            })
            .collect();
        let arcs = (0..8).map(|k| vec![k, (k + 1) % 8]).collect();
        return (dirs, arcs);
    }
    let p = (1.0 + 5f64.sqrt()) / 2.0;
    let raw = [
        [-1.0, p, 0.0],
        [1.0, p, 0.0],
        [-1.0, -p, 0.0],
        [1.0, -p, 0.0],
        [0.0, -1.0, p],
        [0.0, 1.0, p],
        [0.0, -1.0, -p],
        [0.0, 1.0, -p],
        [p, 0.0, -1.0],
        [p, 0.0, 1.0],
        [-p, 0.0, -1.0],
        [-p, 0.0, 1.0],
    ];
    let dirs = raw.iter().map(|v| unit(v)).collect();
    let faces = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    (dirs, faces.iter().map(|f| f.to_vec()).collect())
}

fn unit(v: &[f64]) -> Vec<f64> {
    let l = norm(v);
    v.iter().map(|x| x / l).collect()
}

/// The children of a cell at its normalised edge midpoints (2 for an arc, 4 for a triangle).
pub(crate) fn split(
    cell: &[usize],
    dirs: &mut Vec<Vec<f64>>,
    midpoints: &mut HashMap<(usize, usize), usize>,
) -> Vec<Vec<usize>> {
    let mut mid = |a: usize, b: usize| -> usize {
        *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
            let m: Vec<f64> = dirs[a].iter().zip(&dirs[b]).map(|(x, y)| x + y).collect();
            dirs.push(unit(&m));
            dirs.len() - 1
        })
    };
    match *cell {
        [a, b] => {
            let ab = mid(a, b);
            vec![vec![a, ab], vec![ab, b]]
        }
        [a, b, c] => {
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            vec![
                vec![a, ab, ca],
                vec![ab, b, bc],
                vec![ca, bc, c],
                vec![ab, bc, ca],
            ]
        }
        _ => unreachable!("cells are arcs or triangles"),
    }
}

/// A lower bound on the distance from the origin to the flat simplex of the unit directions
/// `vs` (the distance to its affine hull, less a rounding margin).
pub(crate) fn flat_distance(vs: &[usize], dirs: &[Vec<f64>]) -> f64 {
    let d = match *vs {
        [a, b] => {
            let m: Vec<f64> = dirs[a]
                .iter()
                .zip(&dirs[b])
                .map(|(x, y)| (x + y) / 2.0)
                .collect();
            norm(&m)
        }
        [a, b, c] => {
            let (u, v, w) = (&dirs[a], &dirs[b], &dirs[c]);
            let e1: Vec<f64> = (0..3).map(|k| v[k] - u[k]).collect();
            let e2: Vec<f64> = (0..3).map(|k| w[k] - u[k]).collect();
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            dot(&n, u).abs() / norm(&n)
        }
        _ => unreachable!("cells are arcs or triangles"),
    };
    d - 1e-14
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense_min(case: &AffineCase, theta: &[f64]) -> f64 {
        restricted_min_eigenvalue(&laplacian(case.n, case.weights_at(theta)))
    }

    /// Two agents joined by one edge: lambda_2 = 2 w, so min over the unit ball is
    /// 2 (w0 - |a|), attained on the sphere, for r = 2 (arcs) and r = 3 (triangles).
    #[test]
    fn a_single_edge_meets_its_exact_minimum_on_the_disc_and_the_ball() {
        for a in [vec![0.5, -0.8], vec![0.5, 0.3, 0.2]] {
            let w0 = 2.0;
            let case = AffineCase {
                n: 2,
                edges: vec![(0, 1, w0, a.clone())],
                shape: Shape::Ball {
                    center: vec![0.0; a.len()],
                    map: (0..a.len())
                        .map(|k| (0..a.len()).map(|l| f64::from(k == l)).collect())
                        .collect(),
                },
            };
            let exact = 2.0 * (w0 - norm(&a));
            let b = lambda2_by_cells(&case, DEFAULT_REL_GAP).expect("positive");
            assert!(b.lower <= exact, "{} > {exact}", b.lower);
            assert!(b.lower >= exact * (1.0 - 2e-5), "{} vs {exact}", b.lower);
            assert!(b.converged && b.upper >= exact - 1e-12 && b.upper <= exact * (1.0 + 1e-4));
            let at = b.upper_theta.clone();
            assert!((dense_min(&case, &at) - b.upper).abs() < 1e-12);
        }
    }

    /// One edge 3 + t1 + t2 on the ellipse t1^2 / 4 + t2^2 <= 1: lambda_2 = 2 w, whose
    /// minimum is 2 (3 - |(2, 1)|) = 2 (3 - sqrt 5).
    #[test]
    fn a_single_edge_meets_its_exact_minimum_on_an_ellipse() {
        let names: Vec<String> = vec!["t1".into(), "t2".into()];
        let s = ExactPoly::parse("1 - 0.25 * t1^2 - t2^2", &names).unwrap();
        let case = AffineCase {
            n: 2,
            edges: vec![(0, 1, 3.0, vec![1.0, 1.0])],
            shape: shape_of(&[s], 2).unwrap(),
        };
        let exact = 2.0 * (3.0 - 5f64.sqrt());
        let b = lambda2_by_cells(&case, DEFAULT_REL_GAP).expect("positive");
        assert!(
            b.lower <= exact && b.lower >= exact * (1.0 - 2e-5),
            "{} vs {exact}",
            b.lower
        );
        assert!(
            b.upper >= exact - 1e-12 && b.upper <= exact * (1.0 + 1e-4),
            "{}",
            b.upper
        );
    }

    /// The Haar check (from [`HAAR_MIN_N`] agents) and the dense one agree on the ring of
    /// 400 at a few thetas, both below the dense eigenvalue, within 1e-8 and 1e-6 of it.
    #[test]
    fn the_haar_and_the_dense_vertex_checks_agree() {
        let text = crate::ring::ring_scenario_toml(400).unwrap();
        let case = AffineCase::of(&Scenario::from_toml_str(&text).unwrap()).unwrap();
        let eval = Evaluator::new(&case);
        assert!(eval.haar.is_some());
        for theta in [[0.0, 0.0, 0.0], [0.6, -0.8, 0.0], [-0.3, -0.4, -0.866]] {
            let exact = dense_min(&case, &theta);
            let (haar, _) = eval.verified(&theta, eval.approx(&theta));
            let w = case.weights_at(&theta);
            let (dense, _) = eval.verified_dense(&theta, &w, exact * (1.0 - 1e-9));
            // The dense slack grows like N^2 (5.8e-10 here), the Haar one much slower.
            for (b, close) in [(haar, 1e-8), (dense, 1e-6)] {
                assert!(b <= exact && b >= exact * (1.0 - close), "{b} vs {exact}");
            }
        }
    }

    /// Soundness on 60 random small cases (deterministic): random graphs (a spanning path plus
    /// chords), affine weights, Omega a ball, an ellipse or a box (a case with a weight not
    /// positive on the ellipsoid must give no bound, and is not counted). The bound
    /// is never above the minimum over a dense sample of Omega's boundary (every corner of a
    /// box) and within 1e-3 of it.
    #[test]
    fn random_cases_are_sound_against_dense_sampling() {
        let mut state: u64 = 7;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = 0;
        for case_no in 0..60 {
            let n = 3 + (next() * 9.0) as usize;
            let r = 2 + (case_no % 2);
            let mut pairs: Vec<(usize, usize)> = (1..n).map(|i| (i - 1, i)).collect();
            for _ in 0..n / 2 {
                let (i, j) = ((next() * n as f64) as usize, (next() * n as f64) as usize);
                if i != j && !pairs.contains(&(i.min(j), i.max(j))) {
                    pairs.push((i.min(j), i.max(j)));
                }
            }
            let shape = match case_no % 3 {
                0 => Shape::Ball {
                    center: (0..r).map(|_| next() - 0.5).collect(),
                    map: (0..r)
                        .map(|k| {
                            (0..r)
                                .map(|l| if k == l { 0.5 + next() } else { 0.0 })
                                .collect()
                        })
                        .collect(),
                },
                1 => {
                    // A rotated ellipse in the (t1, t2) plane.
                    let (a, b, phi) = (0.3 + next(), 0.3 + next(), 3.0 * next());
                    let mut map: Vec<Vec<f64>> = (0..r)
                        .map(|k| (0..r).map(|l| f64::from(k == l) * 0.7).collect())
                        .collect();
                    map[0][0] = a * phi.cos();
                    map[0][1] = -b * phi.sin();
                    map[1][0] = a * phi.sin();
                    map[1][1] = b * phi.cos();
                    Shape::Ball {
                        center: vec![0.1; r],
                        map,
                    }
                }
                _ => Shape::Box {
                    lo: (0..r).map(|_| -0.5 - next()).collect(),
                    hi: (0..r).map(|_| 0.5 * next()).collect(),
                },
            };
            let edges: Vec<(usize, usize, f64, Vec<f64>)> = pairs
                .iter()
                .map(|&(i, j)| (i, j, 2.0 + next(), (0..r).map(|_| next() - 0.5).collect()))
                .collect();
            let case = AffineCase { n, edges, shape };
            if let Shape::Ball { center, map } = &case.shape {
                let positive = |e: &(usize, usize, f64, Vec<f64>)| {
                    weight_min_on_ball(e.2, &e.3, center, map) > 0.0
                };
                if !case.edges.iter().all(positive) {
                    assert!(lambda2_by_cells(&case, DEFAULT_REL_GAP).is_none());
                    continue;
                }
            }
            checked += 1;
            let truth = boundary_minimum(&case, &mut next);
            let b = lambda2_by_cells(&case, DEFAULT_REL_GAP).expect("positive");
            assert!(b.lower <= truth, "case {case_no}: {} > {truth}", b.lower);
            assert!(
                truth - b.lower <= 1e-3 * truth,
                "case {case_no}: {} vs {truth}",
                b.lower
            );
        }
        assert!(checked >= 40, "{checked} cases");
    }

    /// min of lambda_2 over Omega's corners (box) or 4,000 points of its boundary (ellipsoid).
    fn boundary_minimum(case: &AffineCase, next: &mut impl FnMut() -> f64) -> f64 {
        match &case.shape {
            Shape::Box { lo, hi } => (0..1usize << lo.len())
                .map(|bits| {
                    let t: Vec<f64> = (0..lo.len())
                        .map(|k| if bits >> k & 1 == 1 { hi[k] } else { lo[k] })
                        .collect();
                    dense_min(case, &t)
                })
                .fold(f64::INFINITY, f64::min),
            Shape::Ball { center, map } => (0..4000)
                .map(|_| {
                    let g: Vec<f64> = (0..center.len()).map(|_| next() - 0.5).collect();
                    let u = unit(&g);
                    let t: Vec<f64> = center
                        .iter()
                        .zip(map)
                        .map(|(c, row)| c + dot(row, &u))
                        .collect();
                    dense_min(case, &t)
                })
                .fold(f64::INFINITY, f64::min),
        }
    }

    #[test]
    fn shapes_are_recognised() {
        let names: Vec<String> = vec!["t1".into(), "t2".into()];
        let p = |t: &str| ExactPoly::parse(t, &names).unwrap();
        assert_eq!(
            shape_of(&[p("4 - (t1 - 1)^2 - t2^2")], 2),
            Ok(Shape::Ball {
                center: vec![1.0, 0.0],
                map: vec![vec![2.0, 0.0], vec![0.0, 2.0]]
            })
        );
        assert_eq!(
            shape_of(&[p("1 - t1"), p("1 + t1"), p("(1 - t2) * (t2 + 3)")], 2),
            Ok(Shape::Box {
                lo: vec![-1.0, -3.0],
                hi: vec![1.0, 1.0]
            })
        );
        // An ellipse: theta = c + R phi with R = A^(-1/2) for A = diag(1, 2).
        match shape_of(&[p("1 - t1^2 - 2 * t2^2")], 2) {
            Ok(Shape::Ball { center, map }) => {
                assert!(center.iter().all(|c| c.abs() < 1e-15));
                let want = [[1.0, 0.0], [0.0, 0.5f64.sqrt()]];
                for k in 0..2 {
                    for l in 0..2 {
                        assert!((map[k][l] - want[k][l]).abs() < 1e-15, "{map:?}");
                    }
                }
            }
            other => panic!("{other:?}"),
        }
        assert!(shape_of(&[p("1 - t1^2 + t2^2")], 2).is_err());
        assert!(shape_of(&[p("1 - t1")], 2).is_err());
        assert!(affine_parts(&p("1 + t1 * t2"), 2).is_none());
        let four: Vec<String> = (1..=4).map(|k| format!("t{k}")).collect();
        let ball4 = ExactPoly::parse("1 - t1^2 - t2^2 - t3^2 - t4^2", &four).unwrap();
        assert_eq!(
            shape_of(&[ball4], 4),
            Err("a ball of 4 parameters (cells are arcs or triangles: 2 or 3)".to_string())
        );
    }
}
