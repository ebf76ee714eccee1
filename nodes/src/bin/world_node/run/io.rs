//! The world node's DDS side: its publishers, the subscriptions that forward samples as the
//! node's events, the publications of a step and of the graph, and the linger and shutdown
//! after the final status.

use std::time::{Duration, Instant};

use formation_msgs::rosgraph_msgs::Clock;
use formation_msgs::tf2_msgs::TFMessage;
use formation_msgs::visualization_msgs::MarkerArray;
use formation_msgs::{
    AgentState, Certificate, GraphState, NeighborSet, RecorderProgress, RunStatus,
};
use formation_record::Progress;
use formation_ros::security::Security;
use formation_ros::{self as ros, topics, RosNode, NAMESPACE};
use formation_world::node::Event;
use ros2_client::Publisher;
use tokio::sync::mpsc;

/// After the final status, how long the world waits for the agents to leave (so that reliable
/// samples still in flight reach them) before its participant goes away.
const FINAL_STATUS_LINGER: Duration = Duration::from_secs(3);

/// Before that, how long it waits for agents it has not met yet (see [`Io::linger`]).
const FINAL_STATUS_ARRIVAL: Duration = Duration::from_secs(30);

/// The DDS side of the world: its endpoints, and the events its subscriptions forward.
pub(super) struct Io {
    ros: RosNode,
    states: Vec<Publisher<AgentState>>,
    neighbors: Vec<Publisher<NeighborSet>>,
    graph: Publisher<GraphState>,
    /// `/formation/edge_events` (`--edge-events`).
    edge_events: Option<Publisher<GraphState>>,
    /// The certificate the world accepted, republished (latched): a process that starts or
    /// restarts after the certifier left still gets it.
    pub(super) certificate: Publisher<Certificate>,
    status: Publisher<RunStatus>,
    clock: Publisher<Clock>,
    pub(super) markers: Publisher<MarkerArray>,
    pub(super) tf: Publisher<TFMessage>,
    pub(super) tf_static: Publisher<TFMessage>,
    cmd_subs: Vec<tokio::task::JoinHandle<()>>,
    rx: mpsc::UnboundedReceiver<Event>,
}

impl Io {
    pub(super) fn start(
        n: usize,
        security: &Security,
        record: bool,
        (parameter_services, edge_events): (bool, bool),
    ) -> Result<Io, ros::RosError> {
        let mut ros = RosNode::start_secured(NAMESPACE, "world", security)?;
        if parameter_services {
            ros.serve_parameters()?;
        }
        let (tx, rx) = mpsc::unbounded_channel();
        let mut states = Vec::with_capacity(n);
        let mut neighbors = Vec::with_capacity(n);
        let mut cmd_subs = Vec::with_capacity(n);
        for i in 0..n {
            states.push(ros.publisher(&topics::agent_state(i + 1))?);
            neighbors.push(ros.publisher(&topics::neighbor_set(i + 1))?);
            let sub = ros.subscription(&topics::control_input(i + 1))?;
            cmd_subs.push(ros::forward(sub, tx.clone(), move |m| Event::Command(i, m)));
        }
        let cert = ros.subscription(&topics::certificate())?;
        cmd_subs.push(ros::forward(cert, tx.clone(), Event::Certificate));
        if record {
            let sub = ros.subscription(&topics::recorder_progress())?;
            cmd_subs.push(ros::forward(sub, tx.clone(), |m: RecorderProgress| {
                Event::Recorded(Progress::from_message(&m))
            }));
        }
        let graph = ros.publisher(&topics::graph())?;
        let edge_events = match edge_events {
            true => {
                let sub = ros.subscription(&topics::margin())?;
                cmd_subs.push(ros::forward(sub, tx.clone(), Event::Margin));
                Some(ros.publisher(&topics::edge_events())?)
            }
            false => None,
        };
        let certificate = ros.publisher(&topics::certificate())?;
        let status = ros.publisher(&topics::run_status())?;
        let clock = ros.publisher(&topics::clock())?;
        let markers = ros.publisher(&topics::markers())?;
        let tf = ros.publisher(&topics::tf())?;
        let tf_static = ros.publisher(&topics::tf_static())?;
        tokio::task::spawn_local(async move {
            let code = ros::shutdown_signal().await;
            let _ = tx.send(Event::Signal(code));
        });
        Ok(Io {
            ros,
            states,
            neighbors,
            graph,
            edge_events,
            certificate,
            status,
            clock,
            markers,
            tf,
            tf_static,
            cmd_subs,
            rx,
        })
    }

    /// The next event from the network, or [`Event::Tick`] at `deadline`.
    pub(super) async fn next_event(&mut self, deadline: Option<Instant>) -> Event {
        let next = match deadline {
            Some(d) => match tokio::time::timeout_at(d.into(), self.rx.recv()).await {
                Err(_) => return Event::Tick,
                Ok(next) => next,
            },
            None => self.rx.recv().await,
        };
        next.unwrap_or_else(|| Event::Lost("event channel closed".into()))
    }

    /// Every agent's neighbour set and state (neighbour set first: the agent then knows
    /// whose states to wait for), then `/clock`.
    pub(super) async fn publish_step(
        &self,
        sets: Vec<NeighborSet>,
        states: Vec<AgentState>,
        clock: Option<Clock>,
    ) -> Result<(), ros::RosError> {
        for (i, (set, state)) in sets.into_iter().zip(states).enumerate() {
            ros::publish(&self.neighbors[i], set).await?;
            ros::publish(&self.states[i], state).await?;
        }
        if let Some(clock) = clock {
            // Best effort: a lost clock sample is harmless.
            let _ = self.clock.async_publish(clock).await;
        }
        Ok(())
    }

    /// `/formation/status` (when it changed), then `/formation/graph`.
    pub(super) async fn publish_graph(
        &self,
        status: Option<RunStatus>,
        graph: GraphState,
    ) -> Result<(), ros::RosError> {
        if let Some(status) = status {
            ros::publish(&self.status, status).await?;
        }
        ros::publish(&self.graph, graph).await
    }

    /// `/formation/edge_events`: a full send window loses the event (a warning), never
    /// holds the world back (the margin monitor beside the team must not slow it).
    pub(super) async fn publish_edge_event(&self, graph: GraphState) {
        if let Some(p) = &self.edge_events {
            let step = graph.step;
            if let Err(e) = p.async_publish(graph).await {
                tracing::warn!("world: edge event of step {step} not published: {e:?}");
            }
        }
    }

    /// After the final status: lingers for the agents ([`FINAL_STATUS_LINGER`]), stops the
    /// forwarding tasks, drops the endpoints, then the node.
    pub(super) async fn shutdown(mut self) {
        self.linger(FINAL_STATUS_LINGER).await;
        ros::stop_tasks(std::mem::take(&mut self.cmd_subs)).await;
        let Io {
            ros,
            states,
            neighbors,
            graph,
            edge_events,
            certificate,
            status,
            clock,
            markers,
            tf,
            tf_static,
            ..
        } = self;
        // The endpoints go before the node (a `..` field would only go at the end of scope).
        drop((states, neighbors, graph, edge_events, certificate));
        drop((status, clock, markers, tf, tf_static));
        ros.shutdown().await;
    }

    /// After the final status: wait until every agent has been there (a subscriber of its
    /// neighbour-set topic, which no other agent reads, unlike its state, which the agents
    /// near it read; at most [`FINAL_STATUS_ARRIVAL`]), then (up to `limit`) until the agents
    /// have left, so that the final status and reliable samples still in flight reach them.
    /// The first wait is for a run refused at once: under DDS Security the refutation comes
    /// about a second after the start, while agents are still authenticating (seen: 3 of 5
    /// secured launches of the printed Example 2 left agents that never learnt the verdict,
    /// stopped by launch.sh after the world had gone). A SIGINT/SIGTERM ends the wait: the run
    /// is over and its files are written, so the exit status stays the run's. (An agent that
    /// crashed, or that left before the world met it, makes the world wait a whole limit;
    /// launch.sh sends SIGTERM once every agent it started has exited.)
    async fn linger(&self, limit: Duration) {
        let ros = &self.ros;
        let seen = std::cell::RefCell::new(vec![false; self.neighbors.len()]);
        ros::linger(FINAL_STATUS_ARRIVAL, || {
            let mut seen = seen.borrow_mut();
            for (s, p) in seen.iter_mut().zip(&self.neighbors) {
                *s |= ros.subscription_count(p) > 0;
            }
            ros::stop_requested().is_none() && !seen.iter().all(|&s| s)
        })
        .await;

        ros::linger(limit, || {
            ros::stop_requested().is_none()
                && self.states.iter().any(|p| ros.subscription_count(p) > 0)
        })
        .await;
    }
}
