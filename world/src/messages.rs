//! The messages the world publishes, built from its state: one definition for the ROS node
//! (`world_node run` publishes them) and for `simulate --mcap` (which records the same
//! messages a distributed run carries, [`crate::mcap`]).

use formation_msgs::builtin_interfaces::Time;
use formation_msgs::rosgraph_msgs::Clock;
use formation_msgs::std_msgs::Header;
use formation_msgs::{AgentState, ControlInput, GraphState, NeighborSet, RunStatus};

use crate::metrics::{connectivity, CONNECTIVITY_TOLERANCE};
use crate::world::World;

/// The stamp and frame of everything the world publishes: sim time `t`, frame `world`.
pub fn header(t: f64) -> Header {
    Header {
        stamp: Time::from_secs_f64(t),
        frame_id: "world".into(),
    }
}

/// Agent `i`'s (0-based) state at the world's current step.
pub fn agent_state(world: &World, i: usize, incarnation: u32) -> AgentState {
    AgentState {
        header: header(world.time()),
        step: world.step_index(),
        incarnation,
        id: (i + 1) as u32,
        position: world.position(i).to_vec(),
        velocity: world.velocity(i).to_vec(),
    }
}

/// Agent `i`'s neighbour set (ids and realised weights) and prefetch list (the agents within
/// `prefetch_radius`, and the neighbours); `within` is scratch space.
pub fn neighbor_set(
    world: &World,
    i: usize,
    prefetch_radius: f64,
    incarnation: u32,
    within: &mut Vec<usize>,
) -> NeighborSet {
    let links = world.neighbors(i);
    world.agents_within(i, prefetch_radius, within);
    let mut prefetch: Vec<u32> = within.iter().map(|&j| (j + 1) as u32).collect();
    prefetch.extend(links.iter().map(|l| (l.j + 1) as u32));
    prefetch.sort_unstable();
    prefetch.dedup();
    NeighborSet {
        header: header(world.time()),
        step: world.step_index(),
        incarnation,
        id: (i + 1) as u32,
        neighbors: links.iter().map(|l| (l.j + 1) as u32).collect(),
        weights: links.iter().map(|l| l.weight).collect(),
        prefetch,
    }
}

/// Agent `i`'s command `u` of the world's current step, as the agent publishes it.
pub fn command(world: &World, i: usize, u: &[f64], incarnation: u32) -> ControlInput {
    ControlInput {
        header: header(world.time()),
        step: world.step_index(),
        incarnation,
        id: (i + 1) as u32,
        u: u.to_vec(),
    }
}

/// `/formation/graph`: the edges with their weights, the run status and metrics (minimum
/// pairwise distance, the largest formation error over E^f `formation`, 0-based pairs).
pub fn graph_state(
    world: &World,
    status: u8,
    reason: &str,
    formation: &[(usize, usize)],
) -> GraphState {
    let mut g = GraphState {
        header: header(world.time()),
        step: world.step_index(),
        t: world.time(),
        status,
        reason: reason.to_string(),
        n_agents: world.n_agents() as u32,
        connected: connectivity(world) > CONNECTIVITY_TOLERANCE,
        min_distance: f64::INFINITY,
        formation_error: 0.0,
        ..GraphState::default()
    };
    for (i, j, w) in world.edges().edges() {
        g.edge_i.push((i + 1) as u32);
        g.edge_j.push((j + 1) as u32);
        g.edge_weight.push(w);
        g.edge_uncertain.push(world.is_uncertain(i, j));
    }
    let n = world.n_agents();
    for i in 0..n {
        for j in i + 1..n {
            g.min_distance = g.min_distance.min(world.distance(i, j));
        }
    }
    for &(i, j) in formation {
        let e: f64 = (0..world.dimension())
            .map(|d| {
                let v = world.position(i)[d]
                    - world.position(j)[d]
                    - (world.offset(i)[d] - world.offset(j)[d]);
                v * v
            })
            .sum::<f64>()
            .sqrt();
        g.formation_error = g.formation_error.max(e);
    }
    g
}

/// `/formation/status` with the graph message's step and status.
pub fn run_status(g: &GraphState, verdict: &str, margin_not_positive: bool) -> RunStatus {
    RunStatus {
        header: g.header.clone(),
        step: g.step,
        status: g.status,
        reason: g.reason.clone(),
        verdict: verdict.to_string(),
        margin_not_positive,
    }
}

/// `/clock` at sim time `t`.
pub fn clock(t: f64) -> Clock {
    Clock {
        clock: Time::from_secs_f64(t),
    }
}
