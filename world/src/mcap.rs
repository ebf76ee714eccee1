//! `world_node simulate --mcap FILE`: the in-process run recorded as the messages a
//! distributed lockstep run carries (`formation_record`, the recorder node's format): per
//! recorded step each agent's state, neighbour set and command, `/formation/graph`,
//! `/formation/markers` and `/clock` every [`GRAPH_EVERY`] steps (the world node's defaults),
//! the run status at the start and the end. Log and publish times are the wall-clock time the
//! recording began plus the simulated time: tools show the date of the run (not 1970), and the
//! file plays back at the run's own pace; the messages' stamps and `/clock` carry the
//! simulated time, as in a distributed run. Each channel offers the QoS of the world node's
//! writers (`offered_qos_profiles`: latched topics replay transient-local). There is no
//! certificate in it (simulate does not certify), and no `/rosout` (no node runs).

use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use formation_msgs::rosgraph_msgs::Clock;
use formation_msgs::topic_names::{self as names, agent_namespace, NAMESPACE};
use formation_msgs::visualization_msgs::MarkerArray;
use formation_msgs::{AgentState, ControlInput, GraphState, NeighborSet, RosMessage, RunStatus};
use formation_record::{Channel, OfferedQos, RecordCounts, Recording};

use crate::error::SimError;
use crate::markers::{markers, MarkerScene};
use crate::messages;
use crate::world::World;

/// `/formation/graph` and `/clock` every this many steps (`world_node run`'s defaults).
pub const GRAPH_EVERY: u64 = 10;

/// The recording of an in-process run.
pub struct McapLog {
    rec: Recording,
    states: Vec<Channel>,
    neighbors: Vec<Channel>,
    commands: Vec<Channel>,
    graph: Channel,
    status: Channel,
    clock: Channel,
    markers: Channel,
    scene: MarkerScene,
    prefetch_radius: f64,
    formation: Vec<(usize, usize)>,
    within: Vec<usize>,
    last_status: Option<u8>,
    /// Nanoseconds since the Unix epoch at simulated time 0 (the recording's start).
    epoch: u64,
}

/// The file name in the run's output folder (as `launch.sh --record` names it).
pub const MCAP_FILE: &str = "run.mcap";

fn record_error(e: formation_record::RecordError) -> SimError {
    SimError::Output {
        path: MCAP_FILE.into(),
        source: std::io::Error::other(e.to_string()),
    }
}

impl McapLog {
    /// A new recording at `path` of `scenario`'s agents; `prefetch_radius` as the world node
    /// reports it in neighbour sets.
    pub fn create(
        path: &Path,
        scenario: &formation_core::Scenario,
        prefetch_radius: f64,
    ) -> Result<McapLog, SimError> {
        let n = scenario.n_agents();
        let mut rec = Recording::create(path).map_err(record_error)?;
        let states = per_agent::<AgentState>(&mut rec, n, names::STATE)?;
        let neighbors = per_agent::<NeighborSet>(&mut rec, n, names::NEIGHBORS)?;
        let commands = per_agent::<ControlInput>(&mut rec, n, names::CMD)?;
        let latched = OfferedQos::LATCHED;
        let graph = channel::<GraphState>(&mut rec, NAMESPACE, names::GRAPH, &latched)?;
        let status = channel::<RunStatus>(&mut rec, NAMESPACE, names::STATUS, &latched)?;
        let clock = channel::<Clock>(&mut rec, "/", names::CLOCK, &OfferedQos::CLOCK)?;
        let markers = channel::<MarkerArray>(&mut rec, NAMESPACE, names::MARKERS, &latched)?;
        Ok(McapLog {
            rec,
            states,
            neighbors,
            commands,
            graph,
            status,
            clock,
            markers,
            scene: MarkerScene::new(scenario, false),
            prefetch_radius,
            formation: scenario.formation_edges.clone(),
            within: Vec::new(),
            last_status: None,
            epoch: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)),
        })
    }

    /// The world's current step: every agent's state, neighbour set and command `inputs`
    /// (agent-major), and the clock when due.
    pub fn step(&mut self, world: &World, inputs: &[f64]) -> Result<(), SimError> {
        let t = nanos(world.time());
        let dim = world.dimension();
        for i in 0..world.n_agents() {
            let set = messages::neighbor_set(world, i, self.prefetch_radius, 0, &mut self.within);
            self.write(self.neighbors[i], &set, t)?;
            self.write(self.states[i], &messages::agent_state(world, i, 0), t)?;
            let u = &inputs[i * dim..(i + 1) * dim];
            self.write(self.commands[i], &messages::command(world, i, u, 0), t)?;
        }
        if world.step_index().is_multiple_of(GRAPH_EVERY) {
            self.write(self.clock, &messages::clock(world.time()), t)?;
        }
        Ok(())
    }

    /// `/formation/graph` with `status`, `/formation/status` when it changed, and the
    /// markers (the first array clears the view, as the world node's does).
    pub fn graph(&mut self, world: &World, status: u8, reason: &str) -> Result<(), SimError> {
        let t = nanos(world.time());
        let first = self.last_status.is_none();
        self.write(self.markers, &markers(world, &self.scene, first), t)?;
        let g = messages::graph_state(world, status, reason, &self.formation);
        if self.last_status != Some(status) {
            self.write(self.status, &messages::run_status(&g, "", false), t)?;
            self.last_status = Some(status);
        }
        self.write(self.graph, &g, t)
    }

    fn write<M: serde::Serialize + RosMessage>(
        &mut self,
        channel: Channel,
        message: &M,
        t: u64,
    ) -> Result<(), SimError> {
        let at = self.epoch.saturating_add(t);
        self.rec
            .write(channel, message, at, at)
            .map_err(record_error)
    }

    /// Writes the summary section and closes the file.
    pub fn finish(self) -> Result<RecordCounts, SimError> {
        self.rec.finish().map_err(record_error)
    }
}

/// The channel of topic `namespace/name` carrying `M`, offered with `qos`.
fn channel<M: RosMessage>(
    rec: &mut Recording,
    namespace: &str,
    name: &str,
    qos: &OfferedQos,
) -> Result<Channel, SimError> {
    rec.channel::<M>(&names::full(namespace, name), qos)
        .map_err(record_error)
}

/// One channel per agent (ids 1..=n) of topic `agent_I/leaf` carrying `M`.
fn per_agent<M: RosMessage>(
    rec: &mut Recording,
    n: usize,
    leaf: &str,
) -> Result<Vec<Channel>, SimError> {
    (1..=n)
        .map(|id| channel::<M>(rec, &agent_namespace(id), leaf, &OfferedQos::LATCHED))
        .collect()
}

/// Simulated seconds as nanoseconds (MCAP's time unit).
fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}
