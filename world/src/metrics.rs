//! What a run is judged by (Problem 1), observed after every step: minimum pairwise
//! distance (collision avoidance), connectivity of the weighted graph (Lemma 1), whether a
//! formation edge broke, formation error, velocity disagreement, input size, edge events,
//! and the Lyapunov-like function W of (17) as a diagnostic.

use formation_agent::barrier::{psi_c, psi_e};
use formation_core::graph::{
    laplacian, restricted_min_eigenvalue, restricted_min_eigenvalue_sparse,
};

use crate::edges::EdgeChanges;
use crate::world::World;

/// The graph counts as connected while the restricted smallest Laplacian eigenvalue
/// exceeds this.
pub const CONNECTIVITY_TOLERANCE: f64 = 1e-9;

/// Up to this many agents the connectivity metric is the dense eigenvalue solve, after
/// every step that changed the edge set (Examples 2 and 3: the numbers of `summary.json`
/// do not change). Above it the dense solve (O(N^3) work, O(N^2) memory) is replaced by
/// the sparse Lanczos estimate at most every [`LARGE_CONNECTIVITY_EVERY`] steps, and by an
/// exact component count after every step that changed the edge set.
pub const DENSE_CONNECTIVITY_MAX: usize = 128;

/// Above [`DENSE_CONNECTIVITY_MAX`] agents, the eigenvalue is computed at most this often
/// (in steps; `summary.json` says so in `connectivity_every`).
pub const LARGE_CONNECTIVITY_EVERY: u64 = 100;

/// Running aggregate over a run. Serialisable for the world's checkpoint; its numbers may be
/// infinite (no pair yet, a barrier at its pole), which JSON spells as text
/// ([`crate::checkpoint::float`]). Memory O(N + |E|).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunMetrics {
    #[serde(with = "crate::checkpoint::float")]
    pub d_s: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub r_z: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub min_distance: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub min_distance_time: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub min_connectivity: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub min_connectivity_time: f64,
    pub connected_throughout: bool,
    pub formation_edges_kept: bool,
    /// First formation edge found missing: (time, i, j), 0-based.
    pub first_formation_break: Option<(f64, usize, usize)>,
    /// First pair found at distance <= d_s: (time, i, j), 0-based, i < j.
    #[serde(default)]
    pub first_collision: Option<(f64, usize, usize)>,
    /// The distance of that pair.
    #[serde(default, with = "crate::checkpoint::float")]
    first_collision_distance: f64,
    /// First time the graph was found disconnected (the restricted eigenvalue at or below
    /// the tolerance, or the edge set in pieces).
    #[serde(default)]
    pub first_disconnection: Option<f64>,
    #[serde(with = "crate::checkpoint::float")]
    pub formation_error: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub max_input_norm: f64,
    pub edges_added: usize,
    pub edges_removed: usize,
    #[serde(with = "crate::checkpoint::float")]
    pub lyapunov_initial: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub lyapunov_max: f64,
    /// Times a pair entered r_z while linked, switching Psi^c on (errata item 6).
    pub collision_barrier_activations: usize,
    #[serde(with = "crate::checkpoint::float")]
    current_connectivity: f64,
    /// W of (17) at the last observation (metrics.csv records it).
    #[serde(with = "crate::checkpoint::float")]
    current_lyapunov: f64,
    /// Linked pairs (i < j, sorted) inside r_z after the last observation.
    barrier_active: Vec<(usize, usize)>,
    /// Large N: the step of the last eigenvalue and whether the edges changed since.
    connectivity_step: u64,
    connectivity_stale: bool,
    /// Scratch buffers reused every step (no allocation per step): the next active list,
    /// the union-find parents. Empty between steps.
    #[serde(skip)]
    scratch_active: Vec<(usize, usize)>,
    #[serde(skip)]
    scratch_parent: Vec<usize>,
}

/// How the connectivity metric of an N-agent run is computed: `None` for the dense solve
/// after every edge change, else the eigenvalue's rate in steps.
pub fn connectivity_every(n: usize) -> Option<u64> {
    (n > DENSE_CONNECTIVITY_MAX).then_some(LARGE_CONNECTIVITY_EVERY)
}

impl RunMetrics {
    /// Observes the world at t0.
    pub fn new(world: &World, d_s: f64, r_z: f64) -> Self {
        let mut m = RunMetrics {
            d_s,
            r_z,
            min_distance: f64::INFINITY,
            min_distance_time: 0.0,
            min_connectivity: f64::INFINITY,
            min_connectivity_time: 0.0,
            connected_throughout: true,
            formation_edges_kept: true,
            first_formation_break: None,
            first_collision: None,
            first_collision_distance: f64::INFINITY,
            first_disconnection: None,
            formation_error: 0.0,
            max_input_norm: 0.0,
            edges_added: 0,
            edges_removed: 0,
            lyapunov_initial: 0.0,
            lyapunov_max: 0.0,
            collision_barrier_activations: 0,
            current_connectivity: connectivity(world),
            current_lyapunov: 0.0,
            barrier_active: Vec::new(),
            connectivity_step: world.step_index(),
            connectivity_stale: false,
            scratch_active: Vec::new(),
            scratch_parent: Vec::new(),
        };
        m.lyapunov_initial = lyapunov(world);
        m.observe_state(world);
        m
    }

    /// Observes the inputs applied during the coming step.
    pub fn observe_inputs(&mut self, inputs: &[f64], dim: usize) {
        for u in inputs.chunks(dim) {
            let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
            self.max_input_norm = self.max_input_norm.max(norm);
        }
    }

    /// Observes the world after a step and the edge changes it made.
    pub fn observe_step(&mut self, world: &World, changes: &EdgeChanges) {
        self.edges_added += changes.added.len();
        self.edges_removed += changes.removed.len();
        match connectivity_every(world.n_agents()) {
            None if !changes.is_empty() => self.current_connectivity = connectivity(world),
            None => {}
            Some(every) => self.observe_large_connectivity(world, changes, every),
        }
        self.observe_state(world);
    }

    /// Large N: a disconnected edge set (components counted exactly, O(N + |E|)) has a
    /// restricted eigenvalue <= 0 (a vector constant on each component and orthogonal to 1
    /// gives 0), so it is caught at the step it happens; the eigenvalue itself (negative
    /// weights can make a connected edge set's negative) every `every` steps at most.
    fn observe_large_connectivity(&mut self, world: &World, changes: &EdgeChanges, every: u64) {
        if !changes.is_empty() {
            self.connectivity_stale = true;
            if !edges_connected(world, &mut self.scratch_parent) {
                self.note_disconnection(world.time());
            }
            self.scratch_parent.clear();
        }
        if self.connectivity_stale && world.step_index() >= self.connectivity_step + every {
            self.current_connectivity = connectivity(world);
            self.connectivity_step = world.step_index();
            self.connectivity_stale = false;
        }
    }

    /// The connectivity metric of the last observed edge set (the restricted smallest
    /// Laplacian eigenvalue, lambda_2 for nonnegative weights; above
    /// [`DENSE_CONNECTIVITY_MAX`] agents as stale as [`LARGE_CONNECTIVITY_EVERY`] steps).
    pub fn current_connectivity(&self) -> f64 {
        self.current_connectivity
    }

    /// W of (17) at the last observed state.
    pub fn current_lyapunov(&self) -> f64 {
        self.current_lyapunov
    }

    pub fn edge_events(&self) -> usize {
        self.edges_added + self.edges_removed
    }

    pub fn collision(&self) -> bool {
        self.min_distance <= self.d_s
    }

    fn observe_state(&mut self, world: &World) {
        let t = world.time();
        if self.current_connectivity < self.min_connectivity {
            self.min_connectivity = self.current_connectivity;
            self.min_connectivity_time = t;
        }
        if self.current_connectivity <= CONNECTIVITY_TOLERANCE {
            self.note_disconnection(t);
        }
        self.observe_distances(world, t);
        self.observe_barriers(world);
        self.observe_formation(world, t);
        self.current_lyapunov = lyapunov(world);
        self.lyapunov_max = self.lyapunov_max.max(self.current_lyapunov);
    }

    fn note_disconnection(&mut self, t: f64) {
        self.connected_throughout = false;
        self.first_disconnection.get_or_insert(t);
    }

    /// The first collision: of the pairs at distance <= d_s at the first step that has one,
    /// the closest (then the lowest ids), whatever order the pairs come in.
    fn note_distance(&mut self, i: usize, j: usize, d: f64, t: f64) {
        if d < self.min_distance {
            self.min_distance = d;
            self.min_distance_time = t;
        }
        if d > self.d_s {
            return;
        }
        let pair = (i.min(j), i.max(j));
        let closer = match self.first_collision {
            None => true,
            Some((t0, a, b)) => t0 == t && (d, pair) < (self.first_collision_distance, (a, b)),
        };
        if closer {
            self.first_collision = Some((t, pair.0, pair.1));
            self.first_collision_distance = d;
        }
    }

    /// The minimum pairwise distance: a pair can lower it below r_s only if it is closer
    /// than r_s, and those pairs are the world's near pairs; only while the minimum so far
    /// is above r_s (no pair was ever that close) must every pair be looked at. The same
    /// distances and the same strict comparison as over all pairs: the same bits.
    fn observe_distances(&mut self, world: &World, t: f64) {
        for &(i, j, d) in world.near_pairs() {
            self.note_distance(i, j, d, t);
        }
        if self.min_distance > world.params().r_s {
            let n = world.n_agents();
            for i in 0..n {
                for j in i + 1..n {
                    self.note_distance(i, j, world.distance(i, j), t);
                }
            }
        }
    }

    /// Counts the linked pairs that entered r_z since the last observation (Psi^c switched
    /// on, errata item 6). Only linked pairs can be active: O(|E|).
    fn observe_barriers(&mut self, world: &World) {
        let mut active = std::mem::take(&mut self.scratch_active);
        let mut previous = self.barrier_active.iter().peekable();
        for (i, j, _) in world.edges().edges() {
            if world.distance(i, j) < self.r_z {
                while previous.next_if(|&&p| p < (i, j)).is_some() {}
                if previous.next_if(|&&p| p == (i, j)).is_none() {
                    self.collision_barrier_activations += 1;
                }
                active.push((i, j));
            }
        }
        // The old list becomes the next step's (cleared) buffer.
        std::mem::swap(&mut self.barrier_active, &mut active);
        active.clear();
        self.scratch_active = active;
    }

    /// The formation error max |y_ij| over E^f and the first formation edge seen broken,
    /// in (i, j) order: O(|E^f|).
    fn observe_formation(&mut self, world: &World, t: f64) {
        let mut formation_error: f64 = 0.0;
        for &(i, j) in world.formation_edges() {
            formation_error = formation_error.max(y_norm(world, i, j));
            if self.formation_edges_kept && !world.edges().contains(i, j) {
                self.formation_edges_kept = false;
                self.first_formation_break = Some((t, i, j));
            }
        }
        self.formation_error = formation_error;
    }
}

/// The largest velocity disagreement max over pairs |rho_i - rho_j| (Problem 1), of the
/// world now. Only its final value is reported, so it is computed once, at the end, over
/// all pairs (O(N^2) once, where it used to be every step).
pub fn velocity_disagreement(world: &World) -> f64 {
    let n = world.n_agents();
    let mut spread: f64 = 0.0;
    for i in 0..n {
        for j in i + 1..n {
            spread = spread.max(diff_norm(world.velocity(i), world.velocity(j)));
        }
    }
    spread
}

/// Whether the current edge set joins every agent (in `parent`, no allocation).
fn edges_connected(world: &World, parent: &mut Vec<usize>) -> bool {
    let edges = world.edges().edges().map(|(i, j, _)| (i, j));
    formation_core::graph::is_connected(world.n_agents(), edges, parent)
}

fn diff_norm(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q) * (p - q))
        .sum::<f64>()
        .sqrt()
}

fn tau_norm(world: &World, i: usize, j: usize) -> f64 {
    diff_norm(world.offset(i), world.offset(j))
}

/// |y_ij| = |(x_i - tau_i) - (x_j - tau_j)|.
fn y_norm(world: &World, i: usize, j: usize) -> f64 {
    let (xi, xj, ti, tj) = (
        world.position(i),
        world.position(j),
        world.offset(i),
        world.offset(j),
    );
    (0..xi.len())
        .map(|k| (xi[k] - ti[k] - xj[k] + tj[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Restricted smallest eigenvalue of the current weighted Laplacian: the dense solve up to
/// [`DENSE_CONNECTIVITY_MAX`] agents, the sparse Lanczos estimate above.
pub fn connectivity(world: &World) -> f64 {
    let n = world.n_agents();
    if n <= DENSE_CONNECTIVITY_MAX {
        restricted_min_eigenvalue(&laplacian(n, world.edges().edges()))
    } else {
        let edges: Vec<_> = world.edges().edges().collect();
        restricted_min_eigenvalue_sparse(n, &edges)
    }
}

/// W of (17): each linked pair counted once, formation pairs with Psi^e, pairs inside r_z
/// with Psi^c, plus y^T (L (x) I) y / 2 and the kinetic term.
pub fn lyapunov(world: &World) -> f64 {
    let p = world.params();
    let mut w = 0.0;
    for (i, j, g) in world.edges().edges() {
        let y = y_norm(world, i, j);
        let t = tau_norm(world, i, j);
        if world.is_formation_pair(i, j) {
            w += psi_e(y, p.r_s - t, p.mu1);
        }
        let d = world.distance(i, j);
        if d < p.r_z {
            w += psi_c(d, t, p.d_s, p.mu2);
        }
        w += 0.5 * g * y * y;
    }
    let kinetic: f64 = world.velocities().iter().map(|v| v * v).sum();
    w + 0.5 * kinetic
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation_core::Scenario;

    fn example2_metrics() -> RunMetrics {
        let s = Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap();
        let world = World::new(&s, &[0.5, 0.3]);
        RunMetrics::new(&world, s.radii.d_s, s.radii.r_z)
    }

    #[test]
    fn the_first_collision_is_the_closest_pair_of_its_step_in_any_order() {
        for order in [[(4, 1, 1.5), (2, 3, 1.2)], [(3, 2, 1.2), (1, 4, 1.5)]] {
            let mut m = example2_metrics();
            assert_eq!(m.first_collision, None, "example 2 starts apart");
            m.note_distance(0, 5, 3.0, 1.0); // apart: no collision
            for (i, j, d) in order {
                m.note_distance(i, j, d, 2.0);
            }
            // A closer pair later does not replace the first.
            m.note_distance(0, 1, 0.5, 2.5);
            assert_eq!(m.first_collision, Some((2.0, 2, 3)));
            assert!(m.collision());
            assert_eq!(m.min_distance, 0.5);
        }
    }

    #[test]
    fn the_first_disconnection_keeps_its_time() {
        let mut m = example2_metrics();
        assert!(m.connected_throughout);
        m.note_disconnection(1.5);
        m.note_disconnection(2.5);
        assert!(!m.connected_throughout);
        assert_eq!(m.first_disconnection, Some(1.5));
    }
}
