//! The concavity cells of module [`crate::cells`] across edge events: what one
//! certification leaves for the next ([`WarmMesh`]), so that an event re-checks only the
//! vertices whose cells bind.
//!
//! **Why a vertex's old check still bounds something.** A vertex theta_v was checked for
//! the previous graph: lambda_2(L_old(theta_v)) >= c_v (verified, module [`crate::cells`]).
//! The event adds edges and removes edges: L_new = L_old + sum_add w_e b_e b_e^T - sum_rem
//! w_e b_e b_e^T with b_e = e_i - e_j, which lies in the complement of 1, |b_e|^2 = 2. On
//! that complement, Weyl's inequality gives
//!
//!   lambda_2(L_new(theta_v)) >= c_v - 2 sum_rem w_e(theta_v)^+ - 2 sum_add w_e(theta_v)^-,
//!
//! so an added edge with a non-negative weight (every weight is positive on Omega in the
//! cells' case, and an edge added after t0 weighs 1) costs nothing and a removed one at most
//! twice its weight (rounded up). Such *stale* values are valid lower bounds; the refinement
//! re-checks a vertex (*fresh*) only when a cell it belongs to is the lowest one, and the
//! bound of a cell is (1 - delta) times the smallest of its vertices' values, delta from the
//! new graph's kappa (kappa only involves the uncertain weights: an edge of weight 1 adds
//! 0). The cells of the previous event stay a partition of the sphere, so the cover is
//! whole. The upper bound is only ever a fresh value (a lambda_2 of the new graph at a
//! theta of Omega).
//!
//! Only an event that adds edges starts warm: a removed edge lowers every old check by
//! twice its weight, far more than lambda_2 on the examples (Example 3: weights about 2,
//! lambda_2 0.022), so every vertex would be checked again and the coarse mesh, which the
//! refinement concentrates at the new minimiser, needs fewer (measured: warm through
//! removals was 2.5 times slower than cold on Example 3, docs/margin.md). A box (the cells'
//! corners, at most 2^12) is always checked afresh.

use std::collections::{BinaryHeap, HashMap};

use crate::cells::{
    dot, flat_distance, initial_mesh, lambda2_by_cells, split, vertex_slack, weight_size,
    AffineCase, CellsBound, Evaluator, Shape, MAX_VERTICES,
};

/// Agents from which a vertex's approximate value (which only steers the refinement and
/// sets the level each check is made at) comes from the sparse factor's block iteration
/// rather than a dense eigen-decomposition: at every size here. Measured on Example 3 (200
/// seeded events, load 3.4-3.5): cold median 8.1 ms per event against 23.8 ms with the
/// dense values below 64 agents (the certifier's threshold, `sampling::SPARSE_SAMPLING_MIN_N`,
/// kept for `certify`).
pub const SPARSE_FROM_AGENTS: usize = 0;

/// Vertices beyond which the next event starts from the coarse mesh again (the mesh only
/// grows: a minimiser that wanders leaves refined cells behind).
pub const WARM_MAX_VERTICES: usize = 4_000;

/// What one certification of a ball leaves for the next one.
#[derive(Clone, Debug)]
pub struct WarmMesh {
    center: Vec<f64>,
    map: Vec<Vec<f64>>,
    /// The graph the vertices were checked for (the case's edges).
    edges: Vec<AffineEdge>,
    /// Unit directions of the sphere of phi.
    dirs: Vec<Vec<f64>>,
    midpoints: HashMap<(usize, usize), usize>,
    /// The final cells (vertex indices), a partition of the sphere.
    cells: Vec<Vec<usize>>,
    /// Per vertex: a verified lower bound on lambda_2 of `edges`'s graph there.
    checked: Vec<f64>,
    /// Vertices of the last certification from the coarse mesh: a warm mesh that grew to
    /// twice as many starts again (it only grows, and every vertex may need a check).
    cold_vertices: usize,
}

impl WarmMesh {
    pub fn vertices(&self) -> usize {
        self.dirs.len()
    }
}

/// The cells' verified bound for `case`, starting from `warm` (when it is the same ball)
/// and leaving the new state there; `None` as [`lambda2_by_cells`] (a vertex value <= 0).
pub fn lambda2(case: &AffineCase, rel_gap: f64, warm: &mut Option<WarmMesh>) -> Option<CellsBound> {
    let Shape::Ball { center, map } = &case.shape else {
        *warm = None;
        return lambda2_by_cells(case, rel_gap);
    };
    let previous = warm.take().filter(|w| {
        &w.center == center
            && &w.map == map
            && w.dirs.len() <= WARM_MAX_VERTICES.min(2 * w.cold_vertices)
            && only_additions(&w.edges, &case.edges)
    });
    let (mut mesh, cold_vertices) = match previous {
        Some(mut m) => {
            degrade(&mut m, case);
            let cold = m.cold_vertices;
            (m, cold)
        }
        None => (coarse(case, center, map), 0),
    };
    let bound = refine(case, &mut mesh, rel_gap);
    mesh.cold_vertices = if cold_vertices == 0 {
        mesh.dirs.len()
    } else {
        cold_vertices
    };
    if bound.is_some() {
        *warm = Some(mesh);
    }
    bound
}

/// The coarse mesh with nothing checked.
fn coarse(case: &AffineCase, center: &[f64], map: &[Vec<f64>]) -> WarmMesh {
    let (dirs, cells) = initial_mesh(center.len());
    WarmMesh {
        center: center.to_vec(),
        map: map.to_vec(),
        edges: case.edges.clone(),
        checked: vec![f64::NEG_INFINITY; dirs.len()],
        dirs,
        midpoints: HashMap::new(),
        cells,
        cold_vertices: 0,
    }
}

/// Whether `new` only adds edges to `old`. A removed edge lowers every vertex's old check
/// by twice its weight, which on the examples is far more than lambda_2 itself: every
/// vertex would need a check again, and the coarse mesh needs fewer.
fn only_additions(old: &[AffineEdge], new: &[AffineEdge]) -> bool {
    difference(old, new).0.is_empty()
}

/// Turns the checks of the previous graph into valid lower bounds for `case`'s (module
/// docs: Weyl's inequality per removed or added edge, rounded down).
fn degrade(m: &mut WarmMesh, case: &AffineCase) {
    let (removed, added) = difference(&m.edges, &case.edges);
    let u = f64::EPSILON / 2.0;
    let r = m.center.len() as f64;
    for (v, dir) in m.dirs.iter().enumerate() {
        let theta = point(&m.center, &m.map, dir);
        // |error of a weight| <= 2 (r + 2) u size; doubled.
        let weight = |e: &AffineEdge| {
            (
                e.2 + dot(&e.3, &theta),
                4.0 * (r + 2.0) * u * weight_size(e, &theta),
            )
        };
        let mut loss = 0.0;
        for e in &removed {
            let (w, err) = weight(e);
            loss += (w + err).max(0.0);
        }
        for e in &added {
            let (w, err) = weight(e);
            loss += (err - w).max(0.0);
        }
        let c = m.checked[v];
        m.checked[v] = if loss == 0.0 {
            c
        } else {
            let d = c - 2.0 * loss;
            d - 4.0 * u * (c.abs() + 2.0 * loss)
        };
    }
    m.edges = case.edges.clone();
}

type AffineEdge = (usize, usize, f64, Vec<f64>);

/// The edges of `old` not in `new` (removed) and of `new` not in `old` (added); an edge
/// whose weight changed is both.
fn difference<'a>(
    old: &'a [AffineEdge],
    new: &'a [AffineEdge],
) -> (Vec<&'a AffineEdge>, Vec<&'a AffineEdge>) {
    let by_pair = |edges: &'a [AffineEdge]| -> HashMap<(usize, usize), &'a AffineEdge> {
        edges.iter().map(|e| ((e.0, e.1), e)).collect()
    };
    let (old_pairs, new_pairs) = (by_pair(old), by_pair(new));
    let missing = |edges: &'a [AffineEdge], other: &HashMap<(usize, usize), &'a AffineEdge>| {
        edges
            .iter()
            .filter(|e| other.get(&(e.0, e.1)) != Some(e))
            .collect::<Vec<_>>()
    };
    (missing(old, &new_pairs), missing(new, &old_pairs))
}

fn point(center: &[f64], map: &[Vec<f64>], u: &[f64]) -> Vec<f64> {
    center
        .iter()
        .zip(map)
        .map(|(c, row)| c + dot(row, u))
        .collect()
}

/// A cell in the refinement heap, lowest key on top. The key is never above the cell's
/// current steering value (values only rise when a vertex is re-checked), so a popped key
/// is recomputed and the cell pushed back when it rose.
struct Leaf {
    key: f64,
    vertices: Vec<usize>,
}

impl PartialEq for Leaf {
    fn eq(&self, other: &Self) -> bool {
        self.key.total_cmp(&other.key).is_eq()
    }
}
impl Eq for Leaf {}
impl PartialOrd for Leaf {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Leaf {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.key.total_cmp(&self.key)
    }
}

/// The refinement state of one event.
struct Refinement<'a> {
    eval: Evaluator<'a>,
    kappa: f64,
    slack: f64,
    /// Steering value per vertex: the approximate lambda_2 when fresh, the stale bound
    /// otherwise.
    value: Vec<f64>,
    fresh: Vec<bool>,
    upper: (f64, usize),
    /// Largest payment of a check (Cholesky slack and shift, entry rounding).
    max_slack: f64,
}

impl Refinement<'_> {
    fn delta(&self, vertices: &[usize], dirs: &[Vec<f64>]) -> f64 {
        (1.0 - flat_distance(vertices, dirs) + self.slack) * self.kappa
    }

    fn key(&self, vertices: &[usize], dirs: &[Vec<f64>]) -> f64 {
        let low = vertices
            .iter()
            .map(|&v| self.value[v])
            .fold(f64::INFINITY, f64::min);
        (1.0 - self.delta(vertices, dirs)) * low
    }

    /// Checks vertex `v` of the current graph: its approximate value and verified bound.
    fn refresh(&mut self, v: usize, m: &mut WarmMesh) {
        let theta = point(&m.center, &m.map, &m.dirs[v]);
        let approx = self.eval.approx(&theta);
        let (bound, paid) = self.eval.verified(&theta, approx);
        self.max_slack = self.max_slack.max(paid);
        self.value[v] = approx;
        self.fresh[v] = true;
        m.checked[v] = bound;
        if approx < self.upper.0 {
            self.upper = (approx, v);
        }
    }
}

/// Refines `m` for `case` until the lowest cell is within `rel_gap` of the upper bound,
/// re-checking stale vertices first; the verified bound over the final cells.
fn refine(case: &AffineCase, m: &mut WarmMesh, rel_gap: f64) -> Option<CellsBound> {
    let kappa = case.kappa(&m.center, &m.map);
    if !(kappa >= 0.0 && kappa.is_finite()) {
        return None;
    }
    let mut st = Refinement {
        eval: Evaluator::with_sparse_from(case, SPARSE_FROM_AGENTS),
        kappa,
        slack: vertex_slack(&m.center, &m.map),
        value: m.checked.clone(),
        fresh: vec![false; m.dirs.len()],
        upper: (f64::INFINITY, 0),
        max_slack: 0.0,
    };
    let mut heap: BinaryHeap<Leaf> = std::mem::take(&mut m.cells)
        .into_iter()
        .map(|vertices| Leaf {
            key: st.key(&vertices, &m.dirs),
            vertices,
        })
        .collect();
    let mut converged = true;
    while let Some(leaf) = heap.pop() {
        let stale: Vec<usize> = leaf
            .vertices
            .iter()
            .copied()
            .filter(|&v| !st.fresh[v])
            .collect();
        for &v in &stale {
            st.refresh(v, m);
        }
        if st.upper.0 <= 0.0 {
            return None;
        }
        let key = st.key(&leaf.vertices, &m.dirs);
        if !stale.is_empty() || key > leaf.key {
            heap.push(Leaf { key, ..leaf });
            continue;
        }
        if key >= (1.0 - rel_gap) * st.upper.0 {
            heap.push(leaf);
            break;
        }
        if m.dirs.len() >= MAX_VERTICES {
            converged = false;
            heap.push(leaf);
            break;
        }
        let children = split(&leaf.vertices, &mut m.dirs, &mut m.midpoints);
        let first_new = st.value.len();
        for v in first_new..m.dirs.len() {
            st.value.push(f64::NEG_INFINITY);
            st.fresh.push(false);
            m.checked.push(f64::NEG_INFINITY);
            st.refresh(v, m);
        }
        if st.upper.0 <= 0.0 {
            return None;
        }
        for vertices in children {
            heap.push(Leaf {
                key: st.key(&vertices, &m.dirs),
                vertices,
            });
        }
    }
    m.cells = heap.into_iter().map(|l| l.vertices).collect();
    // Deterministic order of the cells kept for the next event.
    m.cells.sort_unstable();
    let mut max_delta: f64 = 0.0;
    let lower = m
        .cells
        .iter()
        .map(|c| {
            let delta = st.delta(c, &m.dirs);
            max_delta = max_delta.max(delta);
            let low = c
                .iter()
                .map(|&v| m.checked[v])
                .fold(f64::INFINITY, f64::min);
            // (1 - delta) low needs low >= 0: a negative value bounds nothing better.
            if low >= 0.0 {
                (1.0 - delta) * low
            } else {
                f64::NEG_INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min);
    let fresh = st.fresh.iter().filter(|&&f| f).count();
    Some(CellsBound {
        lower,
        upper: st.upper.0,
        upper_theta: point(&m.center, &m.map, &m.dirs[st.upper.1]),
        vertices: m.dirs.len(),
        cells: m.cells.len(),
        max_delta,
        max_check_slack: st.max_slack,
        converged,
        description: format!(
            "lambda_2 by concavity, warm: {} cells, {} vertices, {fresh} of them checked for this graph, the others bounded by their previous check less the removed weights (Weyl)",
            m.cells.len(),
            m.dirs.len()
        ),
    })
}
