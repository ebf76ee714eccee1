//! `agent_node --scenario FILE --id I`: agent I (1-based) as the ROS 2 node
//! `/formation/agent_I`, one OS process per agent.
//!
//! Subscribes to its own state and neighbour set (published by the world, which models the
//! sensing/link layer), to `/formation/certificate` and `/formation/graph` (of which it reads
//! only the run status: finished, aborted, refused), and to the state
//! topics of the agents in its neighbour set's prefetch list only (agents within
//! r_s + margin, neighbours included): subscriptions follow that list as it changes, ahead of
//! the links themselves, and transient-local durability hands a new subscription the latest
//! state at once. It computes u_i of (16) with the library's `control_input` from local
//! information only (its own state, its neighbours' states and link weights, and the
//! scenario's design data tau, E^f, radii, mu) and publishes it on `/formation/agent_I/cmd`.
//!
//! - lockstep: u_i(k) once its own state, its neighbour set and every neighbour's state of
//!   step k have arrived;
//! - realtime: u_i on every new own state, from the latest neighbour states.
//!
//! No command is published before a certificate with `certified = true` has arrived (unless
//! `--allow-uncertified`). Exit codes as `world_node run`: 0 the world finished, 2 bad input,
//! 4 certificate refused, 5 the world was lost or aborted the run (the message says why),
//! 130/143 SIGINT/SIGTERM.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use agent_node::{control_input, ControllerParams, Neighbor, OwnState};
use clap::Parser;
use formation_core::Scenario;
use formation_msgs::std_msgs::Header;
use formation_msgs::{AgentState, Certificate, ControlInput, GraphState, NeighborSet};
use formation_ros::{self as ros, exit, topics, RosNode, NAMESPACE};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Mode {
    Lockstep,
    Realtime,
}

#[derive(Parser, Debug)]
#[command(
    name = "agent_node",
    version,
    about = "One agent of the formation as a ROS 2 node"
)]
struct Args {
    /// Scenario file (TOML, see scenarios/): the design data (tau, E^f, radii, mu).
    #[arg(long)]
    scenario: PathBuf,
    /// Agent id, 1-based as in the paper.
    #[arg(long)]
    id: i64,
    /// lockstep (wait for all step-k data) or realtime (latest data).
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    mode: Mode,
    /// Compute and publish commands without a certificate (or against a refusal).
    #[arg(long)]
    allow_uncertified: bool,
    /// Seconds without a new own state (once certified) before the agent gives up.
    #[arg(long, default_value_t = 60.0)]
    idle_timeout: f64,
    /// Seconds to wait for the certificate.
    #[arg(long, default_value_t = 900.0)]
    certificate_timeout: f64,
}

enum Event {
    Own(AgentState),
    Neighbors(NeighborSet),
    Other(usize, AgentState),
    Cert(Certificate),
    Graph(GraphState),
    Signal(u8),
}

fn main() -> ExitCode {
    ros::init_node_process();
    let args = Args::parse();
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: --scenario: {e}");
            return ExitCode::from(exit::BAD_INPUT);
        }
    };
    let n = scenario.n_agents();
    if args.id < 1 || args.id > n as i64 {
        eprintln!(
            "error: --id: {} is not an agent of the scenario (1..={n})",
            args.id
        );
        return ExitCode::from(exit::BAD_INPUT);
    }
    for (flag, v) in [
        ("--idle-timeout", args.idle_timeout),
        ("--certificate-timeout", args.certificate_timeout),
    ] {
        if !(v.is_finite() && v > 0.0) {
            eprintln!("error: {flag}: must be a positive number, got {v}");
            return ExitCode::from(exit::BAD_INPUT);
        }
    }
    if args.allow_uncertified {
        eprintln!(
            "WARNING: agent {}: --allow-uncertified: control WITHOUT a connectivity certificate",
            args.id
        );
    }
    let id = args.id as usize;
    match ros::run_local(run(args, scenario, id - 1)) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("error: tokio runtime: {e}");
            ExitCode::from(exit::FAILURE)
        }
    }
}

/// The agent's view: its own state, its neighbour set and the states it subscribed to.
struct Agent {
    me: usize,
    n: usize,
    dim: usize,
    params: ControllerParams,
    scenario: Scenario,
    own: Option<AgentState>,
    neighbors: Option<NeighborSet>,
    /// Subscriptions to other agents' states (0-based id) and the latest state of each.
    others: BTreeMap<usize, (JoinHandle<()>, Option<AgentState>)>,
    last_sent: Option<u64>,
    u: Vec<f64>,
    stats: Stats,
}

/// How the state subscriptions followed the prefetch list.
#[derive(Default, Debug)]
struct Stats {
    opened: u64,
    closed: u64,
    /// Times u_i had to wait because a neighbour's state had not arrived at all yet (the
    /// prefetch horizon was too short for that link).
    waits_for_new_neighbor: u64,
}

/// A message that cannot be used, with the reason.
fn invalid(what: &str, reason: String) -> String {
    format!("ignored a malformed {what}: {reason}")
}

impl Agent {
    fn check_state(&self, s: &AgentState, expect_id: usize) -> Result<(), String> {
        if s.id as usize != expect_id + 1 {
            return Err(invalid(
                "state",
                format!("id {} on agent {}'s topic", s.id, expect_id + 1),
            ));
        }
        if s.position.len() != self.dim || s.velocity.len() != self.dim {
            return Err(invalid(
                "state",
                format!(
                    "agent {}: {} / {} components, expected {}",
                    s.id,
                    s.position.len(),
                    s.velocity.len(),
                    self.dim
                ),
            ));
        }
        Ok(())
    }

    fn check_neighbors(&self, m: &NeighborSet) -> Result<(), String> {
        if m.id as usize != self.me + 1 {
            return Err(invalid(
                "neighbour set",
                format!("id {} on agent {}'s topic", m.id, self.me + 1),
            ));
        }
        if m.weights.len() != m.neighbors.len() {
            return Err(invalid(
                "neighbour set",
                format!(
                    "{} neighbours but {} weights",
                    m.neighbors.len(),
                    m.weights.len()
                ),
            ));
        }
        for list in [&m.neighbors, &m.prefetch] {
            if let Some(w) = list.windows(2).find(|w| w[0] >= w[1]) {
                return Err(invalid(
                    "neighbour set",
                    format!("ids not increasing: {} then {}", w[0], w[1]),
                ));
            }
            if let Some(j) = list
                .iter()
                .find(|&&j| j < 1 || j as usize > self.n || j as usize == self.me + 1)
            {
                return Err(invalid(
                    "neighbour set",
                    format!("id {j} is not another agent of 1..={}", self.n),
                ));
            }
        }
        if let Some(j) = m
            .neighbors
            .iter()
            .find(|j| m.prefetch.binary_search(j).is_err())
        {
            return Err(invalid(
                "neighbour set",
                format!("neighbour {j} missing from the prefetch list"),
            ));
        }
        Ok(())
    }

    /// Makes the state subscriptions follow the prefetch list.
    fn follow(&mut self, ros: &mut RosNode, tx: &mpsc::UnboundedSender<Event>) {
        let Some(set) = &self.neighbors else { return };
        let want: Vec<usize> = set.prefetch.iter().map(|&j| j as usize - 1).collect();
        let stale: Vec<usize> = self
            .others
            .keys()
            .copied()
            .filter(|j| want.binary_search(j).is_err())
            .collect();
        for j in stale {
            if let Some((task, _)) = self.others.remove(&j) {
                task.abort(); // drops the subscription
                self.stats.closed += 1;
            }
        }
        for j in want {
            if self.others.contains_key(&j) {
                continue;
            }
            let topic = topics::agent_state(j + 1);
            match ros.subscription(&topic) {
                Ok(sub) => {
                    let task = ros::forward(sub, tx.clone(), move |m| Event::Other(j, m));
                    self.others.insert(j, (task, None));
                    self.stats.opened += 1;
                }
                Err(e) => {
                    tracing::warn!("agent {}: cannot subscribe to {topic}: {e}", self.me + 1)
                }
            }
        }
    }

    /// u_i if the data for it is complete; `None` otherwise.
    fn compute(&mut self, mode: Mode) -> Option<(u64, f64)> {
        let own = self.own.as_ref()?;
        let set = self.neighbors.as_ref()?;
        let k = own.step;
        if self.last_sent.is_some_and(|s| s >= k) {
            return None;
        }
        if mode == Mode::Lockstep && set.step != k {
            return None;
        }
        let mut list = Vec::with_capacity(set.neighbors.len());
        for (&j1, &w) in set.neighbors.iter().zip(&set.weights) {
            let j = j1 as usize - 1;
            // Not yet received (a subscription that is still being matched): wait.
            let Some(state) = self.others.get(&j).and_then(|(_, s)| s.as_ref()) else {
                self.stats.waits_for_new_neighbor += 1;
                return None;
            };
            if mode == Mode::Lockstep && state.step != k {
                return None;
            }
            list.push(Neighbor {
                id: j,
                position: &state.position,
                velocity: &state.velocity,
                offset: &self.scenario.agents[j].offset,
                weight: w,
                formation: self.scenario.is_formation_edge(self.me, j),
            });
        }
        let me = OwnState {
            position: &own.position,
            velocity: &own.velocity,
            offset: &self.scenario.agents[self.me].offset,
        };
        control_input(&self.params, &me, list.iter(), &mut self.u);
        Some((k, own.header.stamp.as_secs_f64()))
    }
}

async fn run(args: Args, scenario: Scenario, me: usize) -> u8 {
    let id = me + 1;
    let mut ros = match RosNode::start(NAMESPACE, &ros::agent_node_name(id)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: agent {id}: {e}");
            return exit::FAILURE;
        }
    };
    let (tx, mut rx) = mpsc::unbounded_channel();
    let started = (|| -> Result<_, ros::RosError> {
        let own = ros.subscription(&topics::agent_state(id))?;
        let nbrs = ros.subscription(&topics::neighbor_set(id))?;
        let cert = ros.subscription(&topics::certificate())?;
        let graph = ros.subscription(&topics::graph())?;
        let cmd = ros.publisher(&topics::control_input(id))?;
        Ok((own, nbrs, cert, graph, cmd))
    })();
    let (own, nbrs, cert, graph, cmd) = match started {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: agent {id}: {e}");
            return exit::FAILURE;
        }
    };
    let tasks = [
        ros::forward(own, tx.clone(), Event::Own),
        ros::forward(nbrs, tx.clone(), Event::Neighbors),
        ros::forward(cert, tx.clone(), Event::Cert),
        ros::forward(graph, tx.clone(), Event::Graph),
    ];
    {
        let tx = tx.clone();
        tokio::task::spawn_local(async move {
            let code = ros::shutdown_signal().await;
            let _ = tx.send(Event::Signal(code));
        });
    }
    let dim = scenario.dimension;
    let mut agent = Agent {
        me,
        n: scenario.n_agents(),
        dim,
        params: ControllerParams::from_scenario(&scenario),
        scenario,
        own: None,
        neighbors: None,
        others: BTreeMap::new(),
        last_sent: None,
        u: vec![0.0; dim],
        stats: Stats::default(),
    };
    let mut certified = args.allow_uncertified;
    let mut sent = 0u64;
    let code = loop {
        let timeout = if certified {
            args.idle_timeout
        } else {
            args.certificate_timeout
        };
        let event = match tokio::time::timeout(Duration::from_secs_f64(timeout), rx.recv()).await {
            Ok(Some(e)) => e,
            Ok(None) => break exit::FAILURE,
            Err(_) => {
                let at = agent
                    .own
                    .as_ref()
                    .map_or("none yet".to_string(), |s| format!("step {}", s.step));
                if certified {
                    eprintln!("agent {id}: LOST: no new state from the world for {timeout} s (last: {at})");
                } else {
                    eprintln!(
                        "agent {id}: LOST: no certificate within {timeout} s (last state: {at})"
                    );
                }
                break exit::LOST;
            }
        };
        match event {
            Event::Signal(code) => break code,
            Event::Own(s) => match agent.check_state(&s, me) {
                Ok(()) if agent.own.as_ref().is_none_or(|o| s.step >= o.step) => {
                    agent.own = Some(s)
                }
                Ok(()) => {}
                Err(e) => tracing::warn!("agent {id}: {e}"),
            },
            Event::Neighbors(m) => match agent.check_neighbors(&m) {
                Ok(()) => {
                    if agent.neighbors.as_ref().is_none_or(|o| m.step >= o.step) {
                        agent.neighbors = Some(m);
                        agent.follow(&mut ros, &tx);
                    }
                }
                Err(e) => tracing::warn!("agent {id}: {e}"),
            },
            Event::Other(j, s) => match agent.check_state(&s, j) {
                Ok(()) => {
                    if let Some((_, slot)) = agent.others.get_mut(&j) {
                        if slot.as_ref().is_none_or(|o| s.step >= o.step) {
                            *slot = Some(s);
                        }
                    }
                }
                Err(e) => tracing::warn!("agent {id}: {e}"),
            },
            Event::Cert(c) => {
                if c.certified {
                    if !certified {
                        eprintln!(
                            "agent {id}: certificate received ({}), control enabled",
                            c.verdict
                        );
                    }
                    certified = true;
                } else if args.allow_uncertified {
                    eprintln!(
                        "WARNING: agent {id}: certificate REFUSED but --allow-uncertified: {}",
                        c.reason
                    );
                } else {
                    eprintln!(
                        "agent {id}: certificate REFUSED ({}): {}; witness theta = {:?} (lambda_2 = {}); no control applied",
                        c.verdict, c.reason, c.witness_theta, c.witness_lambda
                    );
                    break exit::REFUSED;
                }
            }
            Event::Graph(g) => match g.status {
                GraphState::STATUS_FINISHED => {
                    eprintln!(
                        "agent {id}: the world finished at step {}; {sent} commands sent",
                        g.step
                    );
                    break exit::OK;
                }
                GraphState::STATUS_ABORTED => {
                    eprintln!(
                        "agent {id}: the world aborted the run at step {} ({sent} commands sent, last for step {:?}): {}",
                        g.step, agent.last_sent, g.reason
                    );
                    break exit::LOST;
                }
                GraphState::STATUS_REFUSED if !args.allow_uncertified => {
                    eprintln!("agent {id}: the world reports the refusal: {}", g.reason);
                    break exit::REFUSED;
                }
                _ => {}
            },
        }
        if !certified {
            continue;
        }
        if let Some((k, t)) = agent.compute(args.mode) {
            let msg = ControlInput {
                header: Header {
                    stamp: formation_msgs::builtin_interfaces::Time::from_secs_f64(t),
                    frame_id: "world".into(),
                },
                step: k,
                id: id as u32,
                u: agent.u.clone(),
            };
            if let Err(e) = ros::publish(&cmd, msg).await {
                eprintln!("agent {id}: cannot publish the command of step {k}: {e}");
                break exit::FAILURE;
            }
            agent.last_sent = Some(k);
            sent += 1;
        }
    };
    eprintln!(
        "agent {id}: state subscriptions: {} opened, {} closed; {} waits for a neighbour's first state",
        agent.stats.opened, agent.stats.closed, agent.stats.waits_for_new_neighbor
    );
    // Let the last command's reliable delivery finish before the participant goes away.
    tokio::time::sleep(Duration::from_millis(200)).await;
    ros::stop_tasks(tasks).await;
    ros::stop_tasks(
        std::mem::take(&mut agent.others)
            .into_values()
            .map(|(t, _)| t),
    )
    .await;
    drop(cmd);
    ros.shutdown().await;
    code
}
