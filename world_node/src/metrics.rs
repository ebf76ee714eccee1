//! What a run is judged by (Problem 1), observed after every step: minimum pairwise
//! distance (collision avoidance), connectivity of the weighted graph (Lemma 1), whether a
//! formation edge broke, formation error, velocity disagreement, input size, edge events,
//! and the Lyapunov-like function W of (17) as a diagnostic.

use agent_node::barrier::{psi_c, psi_e};
use formation_core::graph::{laplacian, restricted_min_eigenvalue};

use crate::edges::EdgeChanges;
use crate::world::World;

/// The graph counts as connected while the restricted smallest Laplacian eigenvalue
/// exceeds this.
pub const CONNECTIVITY_TOLERANCE: f64 = 1e-9;

/// Running aggregate over a run. Serialisable for the world's checkpoint; its numbers may be
/// infinite (no pair yet, a barrier at its pole), which JSON spells as text
/// ([`crate::checkpoint::float`]).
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
    #[serde(with = "crate::checkpoint::float")]
    pub formation_error: f64,
    #[serde(with = "crate::checkpoint::float")]
    pub velocity_disagreement: f64,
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
    barrier_active: Vec<bool>,
}

impl RunMetrics {
    /// Observes the world at t0.
    pub fn new(world: &World, d_s: f64, r_z: f64) -> Self {
        let n = world.n_agents();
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
            formation_error: 0.0,
            velocity_disagreement: 0.0,
            max_input_norm: 0.0,
            edges_added: 0,
            edges_removed: 0,
            lyapunov_initial: 0.0,
            lyapunov_max: 0.0,
            collision_barrier_activations: 0,
            current_connectivity: connectivity(world),
            barrier_active: vec![false; n * n],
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
        if !changes.is_empty() {
            self.current_connectivity = connectivity(world);
        }
        self.observe_state(world);
    }

    pub fn edge_events(&self) -> usize {
        self.edges_added + self.edges_removed
    }

    pub fn collision(&self) -> bool {
        self.min_distance <= self.d_s
    }

    fn observe_state(&mut self, world: &World) {
        let t = world.time();
        let n = world.n_agents();
        if self.current_connectivity < self.min_connectivity {
            self.min_connectivity = self.current_connectivity;
            self.min_connectivity_time = t;
        }
        if self.current_connectivity <= CONNECTIVITY_TOLERANCE {
            self.connected_throughout = false;
        }
        let mut formation_error: f64 = 0.0;
        let mut velocity_disagreement: f64 = 0.0;
        for i in 0..n {
            for j in i + 1..n {
                let d = world.distance(i, j);
                if d < self.min_distance {
                    self.min_distance = d;
                    self.min_distance_time = t;
                }
                velocity_disagreement =
                    velocity_disagreement.max(diff_norm(world.velocity(i), world.velocity(j)));
                let linked = world.edges().contains(i, j);
                let active = linked && d < self.r_z;
                if active && !self.barrier_active[i * n + j] {
                    self.collision_barrier_activations += 1;
                }
                self.barrier_active[i * n + j] = active;
                if world.is_formation_pair(i, j) {
                    formation_error = formation_error.max(y_norm(world, i, j));
                    if !linked && self.formation_edges_kept {
                        self.formation_edges_kept = false;
                        self.first_formation_break = Some((t, i, j));
                    }
                }
            }
        }
        self.formation_error = formation_error;
        self.velocity_disagreement = velocity_disagreement;
        self.lyapunov_max = self.lyapunov_max.max(lyapunov(world));
    }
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

/// Restricted smallest eigenvalue of the current weighted Laplacian.
pub fn connectivity(world: &World) -> f64 {
    restricted_min_eigenvalue(&laplacian(world.n_agents(), world.edges().edges()))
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
