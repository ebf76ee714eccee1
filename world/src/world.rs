//! The simulated world: every agent's state, the switching edge set and the realised link
//! weights. It integrates (1) and applies the hysteresis of Fig. 2 after each step.

use std::collections::BTreeSet;

use formation_agent::{control_input, ControllerParams, Neighbor, OwnState};
use formation_core::Scenario;

use crate::dynamics::zoh_step;
use crate::edges::{EdgeChanges, EdgeSet, Link};
use crate::grid;
use crate::verlet::NearPairs;

/// A theta given on the command line that cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("--theta: {0}")]
pub struct ThetaError(pub String);

/// Checks a realised theta against the scenario's parameters and Omega (the rule of
/// [`Scenario::theta_problem`], with the flag's name).
pub fn check_theta(s: &Scenario, theta: &[f64]) -> Result<(), ThetaError> {
    match s.theta_problem(theta) {
        Some(reason) => Err(ThetaError(reason)),
        None => Ok(()),
    }
}

/// What of a [`World`] changes as it runs, for a checkpoint: with the scenario, theta and dt
/// it gives the world back exactly. The edge set is the whole hysteresis state (Fig. 2 needs
/// only which pairs are linked now) and carries the realised weights.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorldSnapshot {
    pub step_index: u64,
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    /// (i, j, G_ij) with i < j, 0-based.
    pub edges: Vec<(usize, usize, f64)>,
    /// The edges of E(t0) that have never broken, (i, j) with i < j, sorted: the ones whose
    /// weight is still G_ij(theta) (absent in a checkpoint of an older version: then every
    /// current edge of E(t0) counts, as the world weighs them the same at that theta).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertain: Option<Vec<(usize, usize)>>,
}

/// State of all agents plus the graph, agent-major flat storage (agent i at i*n..(i+1)*n).
#[derive(Clone, Debug)]
pub struct World {
    n: usize,
    dim: usize,
    dt: f64,
    step_index: u64,
    positions: Vec<f64>,
    velocities: Vec<f64>,
    offsets: Vec<f64>,
    /// E^f as sorted adjacency lists (memory O(N + |E^f|), not an N x N table).
    formation: Vec<Vec<usize>>,
    /// E^f as (i, j) with i < j, sorted.
    formation_edges: Vec<(usize, usize)>,
    edges: EdgeSet,
    /// The edges of E(t0) that have never broken (i < j): they keep G_ij(theta); every other
    /// edge weighs 1 ([`crate::edges`]).
    uncertain: BTreeSet<(usize, usize)>,
    params: ControllerParams,
    /// The pairs closer than r_s now, (i, j, |x_ij|) with i < j, in no particular order:
    /// the candidates of the hysteresis and of the minimum distance.
    near: Vec<(usize, usize, f64)>,
    near_search: NearPairs,
}

impl World {
    /// The world at t0 with the link weights G_ij(t0, theta) at the realised `theta`.
    pub fn new(s: &Scenario, theta: &[f64]) -> World {
        let n = s.n_agents();
        let flat = |f: fn(&formation_core::AgentInit) -> &Vec<f64>| -> Vec<f64> {
            s.agents.iter().flat_map(|a| f(a).iter().copied()).collect()
        };
        let mut formation = vec![Vec::new(); n];
        let mut formation_edges = Vec::with_capacity(s.formation_edges.len());
        for &(i, j) in &s.formation_edges {
            formation[i].push(j);
            formation[j].push(i);
            formation_edges.push((i.min(j), i.max(j)));
        }
        formation.iter_mut().for_each(|f| {
            f.sort_unstable();
            f.dedup();
        });
        formation_edges.sort_unstable();
        formation_edges.dedup();
        let mut world = World {
            n,
            dim: s.dimension,
            dt: s.dt,
            step_index: 0,
            positions: flat(|a| &a.position),
            velocities: flat(|a| &a.velocity),
            offsets: flat(|a| &a.offset),
            formation,
            formation_edges,
            edges: EdgeSet::new(n, s.radii.r_s, s.radii.epsilon, &s.weights_at(theta)),
            uncertain: s
                .edges
                .iter()
                .map(|e| (e.i.min(e.j), e.i.max(e.j)))
                .collect(),
            params: ControllerParams::from_scenario(s),
            near: Vec::new(),
            near_search: NearPairs::default(),
        };
        world.find_near_pairs();
        world
    }

    /// Refreshes [`World::near_pairs`] from the positions (a Verlet list over the grid).
    fn find_near_pairs(&mut self) {
        self.near_search
            .pairs_within(&self.positions, self.dim, self.params.r_s, &mut self.near);
    }

    /// The part of the world that changes as it runs.
    pub fn snapshot(&self) -> WorldSnapshot {
        WorldSnapshot {
            step_index: self.step_index,
            positions: self.positions.clone(),
            velocities: self.velocities.clone(),
            edges: self.edges.edges().collect(),
            uncertain: Some(self.uncertain.iter().copied().collect()),
        }
    }

    /// The world of scenario `s` at `theta` with step `dt`, in the state of `snap`; the
    /// reason when `snap` does not fit the scenario.
    pub fn restore(
        s: &Scenario,
        theta: &[f64],
        dt: f64,
        snap: &WorldSnapshot,
    ) -> Result<World, String> {
        let mut world = World::new(s, theta);
        world.set_dt(dt);
        let (n, values) = (world.n, world.n * world.dim);
        for (name, v) in [
            ("positions", &snap.positions),
            ("velocities", &snap.velocities),
        ] {
            if v.len() != values {
                return Err(format!("{name}: {} values, expected {values}", v.len()));
            }
        }
        if let Some(e) = snap
            .edges
            .iter()
            .find(|&&(i, j, w)| i >= j || j >= n || !w.is_finite())
        {
            return Err(format!(
                "edge {e:?} is not a pair i < j < {n} with a finite weight"
            ));
        }
        world.step_index = snap.step_index;
        world.positions.clone_from(&snap.positions);
        world.velocities.clone_from(&snap.velocities);
        world.edges = EdgeSet::new(n, s.radii.r_s, s.radii.epsilon, &snap.edges);
        match &snap.uncertain {
            Some(pairs) => world.uncertain = pairs.iter().copied().collect(),
            None => world.uncertain.retain(|&(i, j)| world.edges.contains(i, j)),
        }
        world.find_near_pairs();
        Ok(world)
    }

    /// Overrides the integration step (for `--dt`).
    pub fn set_dt(&mut self, dt: f64) {
        self.dt = dt;
    }

    pub fn n_agents(&self) -> usize {
        self.n
    }
    pub fn dimension(&self) -> usize {
        self.dim
    }
    pub fn dt(&self) -> f64 {
        self.dt
    }
    pub fn step_index(&self) -> u64 {
        self.step_index
    }
    /// Simulated time t = t0 + k dt with t0 = 0.
    pub fn time(&self) -> f64 {
        self.step_index as f64 * self.dt
    }
    pub fn position(&self, i: usize) -> &[f64] {
        &self.positions[i * self.dim..(i + 1) * self.dim]
    }
    pub fn velocity(&self, i: usize) -> &[f64] {
        &self.velocities[i * self.dim..(i + 1) * self.dim]
    }
    pub fn offset(&self, i: usize) -> &[f64] {
        &self.offsets[i * self.dim..(i + 1) * self.dim]
    }
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }
    pub fn velocities(&self) -> &[f64] {
        &self.velocities
    }
    pub fn is_formation_pair(&self, i: usize, j: usize) -> bool {
        self.formation[i].binary_search(&j).is_ok()
    }
    /// E^f as (i, j) with i < j, sorted.
    pub fn formation_edges(&self) -> &[(usize, usize)] {
        &self.formation_edges
    }
    /// Every pair closer than r_s now: (i, j, |x_ij|) with i < j, in no particular order.
    pub fn near_pairs(&self) -> &[(usize, usize, f64)] {
        &self.near
    }
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }
    /// Current neighbours N_i^s(t) with their weights, sorted by id.
    pub fn neighbors(&self, i: usize) -> &[Link] {
        self.edges.neighbors(i)
    }
    pub fn edges(&self) -> &EdgeSet {
        &self.edges
    }

    /// |x_i - x_j|.
    pub fn distance(&self, i: usize, j: usize) -> f64 {
        grid::distance(self.position(i), self.position(j))
    }

    /// Agents other than i within `radius` of agent i (ascending ids), into `out`.
    pub fn agents_within(&self, i: usize, radius: f64, out: &mut Vec<usize>) {
        out.clear();
        out.extend((0..self.n).filter(|&j| j != i && self.distance(i, j) < radius));
    }

    /// u_i of (16) for agent i from what it senses: its state and its current neighbours
    /// (ascending ids, as the agent processes receive them).
    pub fn agent_input(&self, i: usize, out: &mut [f64]) {
        let neighbors = self.neighbors(i).iter().map(|l| Neighbor {
            id: l.j,
            position: self.position(l.j),
            velocity: self.velocity(l.j),
            offset: self.offset(l.j),
            weight: l.weight,
            formation: self.is_formation_pair(i, l.j),
        });
        let own = OwnState {
            position: self.position(i),
            velocity: self.velocity(i),
            offset: self.offset(i),
        };
        control_input(&self.params, &own, neighbors, out);
    }

    /// Every agent's input, agent-major, into `inputs` (length N n).
    pub fn all_inputs(&self, inputs: &mut [f64]) {
        for i in 0..self.n {
            self.agent_input(i, &mut inputs[i * self.dim..(i + 1) * self.dim]);
        }
    }

    /// Integrates (1) over one step with `inputs` held, then updates the edge set.
    pub fn step(&mut self, inputs: &[f64]) -> EdgeChanges {
        assert_eq!(
            inputs.len(),
            self.n * self.dim,
            "one input of dimension n per agent"
        );
        for i in 0..self.n {
            let r = i * self.dim..(i + 1) * self.dim;
            zoh_step(
                &mut self.positions[r.clone()],
                &mut self.velocities[r.clone()],
                &inputs[r],
                self.dt,
            );
        }
        self.step_index += 1;
        self.find_near_pairs();
        let (positions, dim) = (&self.positions, self.dim);
        let changes = self.edges.update_near(&self.near, |i, j| {
            grid::distance(
                &positions[i * dim..(i + 1) * dim],
                &positions[j * dim..(j + 1) * dim],
            )
        });
        for e in &changes.removed {
            self.uncertain.remove(e);
        }
        changes
    }

    /// Whether edge (i, j) (either order) is an edge of E(t0) that has never broken: its
    /// weight is G_ij(theta), uncertain; any other edge weighs 1.
    pub fn is_uncertain(&self, i: usize, j: usize) -> bool {
        self.uncertain.contains(&(i.min(j), i.max(j)))
    }
}
