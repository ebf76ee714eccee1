//! `agent_node --scenario FILE --id I`: agent I (1-based) as the ROS 2 node
//! `/formation/agent_I`, one OS process per agent.
//!
//! Subscribes to its own state and neighbour set (published by the world, which models the
//! sensing/link layer), to `/formation/certificate` and `/formation/status` (the run status:
//! finished, aborted, refused), and to the state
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
//! `--allow-uncertified`). All of that is `formation_agent::AgentNode` (events in, actions out,
//! unit-tested in `agent/src/node.rs`); this file only turns DDS samples into its events
//! and its actions into subscriptions, publications and the exit code
//! ([`formation_core::exit::Process::Agent`], in `--help`).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use formation_agent::{Action, AgentNode, Event, Mode, Outcome};
use formation_core::exit::{Exit, Process};
use formation_core::Scenario;
use formation_ros::cli::{self, BadInput};
use formation_ros::sched::Scheduling;
use formation_ros::security::Security;
use formation_ros::{self as ros, topics, Peers, RosError, RosNode, NAMESPACE};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

#[derive(Parser, Debug)]
#[command(
    name = "agent_node",
    version,
    about = "One agent of the formation as a ROS 2 node",
    after_help = Process::Agent.help()
)]
struct Args {
    /// Scenario file (TOML, see scenarios/): the design data (tau, E^f, radii, mu).
    #[arg(long)]
    scenario: PathBuf,
    /// Agent id, 1-based as in the paper.
    #[arg(long)]
    id: i64,
    /// lockstep (wait for all step-k data) or realtime (latest data).
    #[arg(long, default_value_t = Mode::Lockstep)]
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
    /// DDS Security enclave directory (SROS2 layout, launch_scripts/keystore.sh); without
    /// it the ROS_SECURITY_* variables decide (formation_ros::security).
    #[arg(long)]
    enclave: Option<PathBuf>,
    #[command(flatten)]
    sched: Scheduling,
}

/// What reaches the agent's loop: an input of the node logic, or a stop signal. (Moving a
/// 216-byte event once per sample costs nothing next to its deserialisation: not boxed.)
#[allow(clippy::large_enum_variant)]
enum Input {
    Node(Event),
    Signal(Exit),
}

/// How long the last command's reliable delivery may take before the participant goes away.
const LINGER: Duration = Duration::from_millis(200);

fn main() -> ExitCode {
    ros::init_node_process();
    let args: Args =
        ros::ros_args::node_args(|m| match m.try_get_one::<i64>("id").ok().flatten() {
            Some(&id) => format!("agent_{id}"),
            None => "agent".to_string(),
        });
    match check(&args) {
        Ok((scenario, me, security)) => {
            if args.allow_uncertified {
                eprintln!(
                    "WARNING: agent {}: --allow-uncertified: control WITHOUT a connectivity certificate",
                    me + 1
                );
            }
            cli::run_node(run(args, scenario, me, security))
        }
        Err(e) => e.report(),
    }
}

/// The scenario, the agent's 0-based index and its security, or the flag at fault.
fn check(args: &Args) -> Result<(Scenario, usize, Security), BadInput> {
    let scenario = cli::scenario(&args.scenario)?;
    let n = scenario.n_agents();
    if args.id < 1 || args.id > n as i64 {
        let reason = format!("{} is not an agent of the scenario (1..={n})", args.id);
        return Err(BadInput::new("--id", reason));
    }
    cli::positive("--idle-timeout", args.idle_timeout)?;
    cli::positive("--certificate-timeout", args.certificate_timeout)?;
    // Before the runtime's threads exist, so that they inherit it (formation_ros::sched).
    args.sched.apply(args.mode == Mode::Realtime)?;
    let name =
        ros::ros_args::current().node_fqn(NAMESPACE, &ros::agent_node_name(args.id as usize));
    let security = cli::security(args.enclave.as_deref(), &name)?;
    Ok((scenario, args.id as usize - 1, security))
}

fn exit_code(outcome: Outcome) -> Exit {
    match outcome {
        Outcome::Finished => Exit::Ok,
        Outcome::Refused(verdict) => verdict.exit(),
        Outcome::Lost => Exit::Lost,
    }
}

/// The agent's DDS side: its node, its command publisher and the forwarding tasks.
struct Shell {
    ros: RosNode,
    tx: mpsc::UnboundedSender<Input>,
    cmd: ros2_client::Publisher<formation_msgs::ControlInput>,
    fixed: Vec<JoinHandle<()>>,
    /// Forwarding tasks of the neighbours' state topics (0-based ids).
    others: BTreeMap<usize, JoinHandle<()>>,
}

impl Shell {
    fn start(
        id: usize,
        security: &Security,
    ) -> Result<(Shell, mpsc::UnboundedReceiver<Input>), RosError> {
        // Everything read is the world's (the certificate too, relayed): the other agents
        // and the certifier are not discovered (formation_ros::Peers).
        let name = ros::agent_node_name(id);
        let peers = Peers::NotAgentsNorCertifierIn(NAMESPACE);
        let mut ros = RosNode::start_with(NAMESPACE, &name, security, peers)?;
        let (tx, rx) = mpsc::unbounded_channel();
        let own = ros.subscription(&topics::agent_state(id))?;
        let nbrs = ros.subscription(&topics::neighbor_set(id))?;
        let cert = ros.subscription(&topics::certificate())?;
        let status = ros.subscription(&topics::run_status())?;
        let cmd = ros.publisher(&topics::control_input(id))?;
        let fixed = vec![
            ros::forward(own, tx.clone(), |m| Input::Node(Event::OwnState(m))),
            ros::forward(nbrs, tx.clone(), |m| Input::Node(Event::NeighborSet(m))),
            ros::forward(cert, tx.clone(), |m| Input::Node(Event::Certificate(m))),
            ros::forward(status, tx.clone(), |m| Input::Node(Event::RunStatus(m))),
        ];
        let signals = tx.clone();
        tokio::task::spawn_local(async move {
            let code = ros::shutdown_signal().await;
            let _ = signals.send(Input::Signal(code));
        });
        let shell = Shell {
            ros,
            tx,
            cmd,
            fixed,
            others: BTreeMap::new(),
        };
        Ok((shell, rx))
    }

    /// Carries out the node's actions; `Some(code)` when the agent is to stop.
    async fn act(&mut self, id: usize, actions: Vec<Action>) -> Option<Exit> {
        for action in actions {
            match action {
                Action::Subscribe(j) => {
                    let topic = topics::agent_state(j + 1);
                    match self.ros.subscription(&topic) {
                        Ok(sub) => {
                            let task = ros::forward(sub, self.tx.clone(), move |m| {
                                Input::Node(Event::NeighborState(j, m))
                            });
                            self.others.insert(j, task);
                        }
                        Err(e) => tracing::warn!("agent {id}: cannot subscribe to {topic}: {e}"),
                    }
                }
                Action::Unsubscribe(j) => {
                    if let Some(task) = self.others.remove(&j) {
                        task.abort(); // drops the subscription
                    }
                }
                Action::Publish(msg) => {
                    let step = msg.step;
                    if let Err(e) = ros::publish(&self.cmd, msg).await {
                        tracing::error!(
                            "agent {id}: cannot publish the command of step {step}: {e}"
                        );
                        return Some(Exit::Failure);
                    }
                }
                Action::Info(text) => tracing::info!("{text}"),
                Action::Warn(text) => tracing::warn!("{text}"),
                Action::Exit(outcome) => return Some(exit_code(outcome)),
            }
        }
        None
    }

    async fn shutdown(self) {
        tokio::time::sleep(LINGER).await;
        ros::stop_tasks(self.fixed).await;
        ros::stop_tasks(self.others.into_values()).await;
        drop(self.cmd);
        self.ros.shutdown().await;
    }
}

async fn run(args: Args, scenario: Scenario, me: usize, security: Security) -> Exit {
    let id = me + 1;
    let (mut shell, mut rx) = match Shell::start(id, &security) {
        Ok(x) => x,
        Err(e) => {
            tracing::error!("agent {id}: {e}");
            return Exit::Failure;
        }
    };
    let mut agent = AgentNode::new(scenario, me, args.mode, args.allow_uncertified);
    let code = loop {
        let timeout = if agent.certified() {
            args.idle_timeout
        } else {
            args.certificate_timeout
        };
        let actions = match tokio::time::timeout(Duration::from_secs_f64(timeout), rx.recv()).await
        {
            Ok(Some(Input::Node(event))) => {
                tracing::trace!("agent {id}: {}", describe(&event));
                agent.handle(event)
            }
            Ok(Some(Input::Signal(code))) => break code,
            Ok(None) => break Exit::Failure,
            Err(_) => agent.on_timeout(timeout),
        };
        if let Some(code) = shell.act(id, actions).await {
            break code;
        }
    };
    let st = agent.stats();
    tracing::info!(
        "agent {id}: {} commands sent; state subscriptions: {} opened, {} closed; {} waits for a neighbour's first state",
        st.commands_sent, st.opened, st.closed, st.waits_for_new_neighbor
    );
    shell.shutdown().await;
    code
}

/// An event in a few words, for the trace log (`RUST_LOG=agent_node=trace`).
fn describe(event: &Event) -> String {
    match event {
        Event::OwnState(s) => format!("own state ({}, {})", s.incarnation, s.step),
        Event::NeighborSet(s) => format!("neighbour set ({}, {})", s.incarnation, s.step),
        Event::NeighborState(j, s) => {
            format!("state of agent {} ({}, {})", j + 1, s.incarnation, s.step)
        }
        Event::Certificate(c) => format!("certificate ({})", c.verdict),
        Event::RunStatus(s) => format!("run status {} at step {}", s.status, s.step),
    }
}
