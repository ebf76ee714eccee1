//! `swarmbench hub|spoke`: the transport's own limit on Example 3's traffic (issue 11,
//! `launch_scripts/bench_transport.sh`), over DDS (ros2-client on the patched RustDDS, the
//! nodes' transport) and over Zenoh (the protocol of `rmw_zenoh`), so that the two can be
//! compared before Zenoh becomes a transport of the nodes.
//!
//! The hub plays the world, the spokes the agents, without the controller and the world's
//! bookkeeping: step k, the hub publishes one `AgentState` per spoke (n = 2); spoke i waits for
//! its own sample and those of the `--neighbors` spokes after it (i + 1, ..., cyclically: the
//! neighbour states an agent reads), then publishes its `ControlInput`; the hub waits for every
//! spoke's input of step k, then publishes step k + 1. The hub prints one JSON line: steps/s
//! and the step times' median and p99 over the timed steps.
//!
//! - DDS: the topics of `formation_ros::topics::bench_state` / `bench_cmd`, with the QoS of the
//!   agents' state and command topics (reliable, transient-local, keep-last 1); like the
//!   agents, the spokes do not discover each other (`formation_ros::Peers`).
//! - Zenoh (the `zenoh` feature; `zenoh_net.rs`): the hub is a router listening on `--endpoint`, the spokes are clients connected to
//!   it (a star, as the data flow of the nodes is); multicast scouting off; every publisher
//!   reliable (TCP) with `CongestionControl::Block` (a full queue waits, never drops) and
//!   express (not batched: one step is a round trip, batching only delays it).
//!
//! Step 0 is discovery, not timed: the hub publishes it again every 200 ms until every spoke
//! answered it (a spoke answers every complete step 0 it sees); from step 1 on each step is
//! published once and a spoke answers it once.

use std::collections::BTreeSet;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand, ValueEnum};
use formation_msgs::topic_names::BENCH_NAMESPACE;
use formation_msgs::{AgentState, ControlInput};
use formation_ros::security::Security;
use formation_ros::{self as ros, topics, Peers, RosError, RosNode};
use tokio::sync::mpsc;

#[cfg(feature = "zenoh")]
mod zenoh_net;

#[derive(Parser)]
#[command(name = "swarmbench", about = "Example 3's traffic over DDS or Zenoh")]
struct Cli {
    /// dds (the nodes' transport) or zenoh.
    #[arg(long, value_enum, default_value_t = Transport::Dds)]
    transport: Transport,
    /// Zenoh: the hub's endpoint (the spokes connect to it).
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    endpoint: String,
    /// Number of spokes (agents).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..=1000))]
    spokes: u32,
    /// Neighbour states each spoke reads besides its own.
    #[arg(long, default_value_t = 2)]
    neighbors: u32,
    #[command(subcommand)]
    role: Role,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Transport {
    Dds,
    Zenoh,
}

#[derive(Subcommand)]
enum Role {
    /// Publish the states, time the steps.
    Hub {
        /// Steps timed after step 0 (at least 1).
        #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
        steps: u64,
        /// Seconds to wait for one step's inputs (step 0: for every spoke to be there).
        #[arg(long, default_value_t = 60.0)]
        timeout: f64,
    },
    /// Answer the steps of spoke `--id` (0-based).
    Spoke {
        #[arg(long)]
        id: u32,
        /// Seconds to wait for the next step.
        #[arg(long, default_value_t = 90.0)]
        timeout: f64,
    },
}

/// The step that ends the run.
const LAST: u64 = u64::MAX;

/// How often the hub publishes step 0 again while a spoke has not answered it.
const DISCOVERY_REPEAT: Duration = Duration::from_millis(200);

fn main() -> ExitCode {
    ros::init_node_process();
    let cli: Cli = formation_ros::ros_args::node_args(|_| "swarmbench".to_string());
    if cli.neighbors >= cli.spokes {
        eprintln!(
            "swarmbench: --neighbors: {} is not below --spokes ({})",
            cli.neighbors, cli.spokes
        );
        return ExitCode::from(2);
    }
    if cli.transport == Transport::Zenoh && !cfg!(feature = "zenoh") {
        eprintln!("swarmbench: {WITHOUT_ZENOH}");
        return ExitCode::from(2);
    }
    if let Role::Spoke { id, .. } = cli.role {
        if id >= cli.spokes {
            eprintln!("swarmbench: --id: {id} is not a spoke (0..{})", cli.spokes);
            return ExitCode::from(2);
        }
    }
    let transport = cli.transport;
    let outcome = runtime(transport).map(|rt| match transport {
        Transport::Dds => tokio::task::LocalSet::new().block_on(&rt, run(cli)),
        Transport::Zenoh => rt.block_on(run(cli)),
    });
    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("swarmbench: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("swarmbench: runtime: {e}");
            ExitCode::FAILURE
        }
    }
}

/// ros2-client wants a `LocalSet` (its streams are not `Send`), which a current-thread
/// runtime serves (as in the nodes, [`ros::run_local`]); Zenoh refuses a current-thread
/// runtime and a `LocalSet` (it blocks in place), so it gets a multi-thread one with one
/// worker and none.
fn runtime(transport: Transport) -> std::io::Result<tokio::runtime::Runtime> {
    match transport {
        Transport::Dds => tokio::runtime::Builder::new_current_thread(),
        Transport::Zenoh => {
            let mut b = tokio::runtime::Builder::new_multi_thread();
            b.worker_threads(1);
            b
        }
    }
    .enable_all()
    .build()
}

async fn run(cli: Cli) -> Result<(), RosError> {
    let n = cli.spokes as usize;
    match cli.role {
        Role::Hub { steps, timeout } => {
            let (mut net, rx) = Net::hub(cli.transport, &cli.endpoint, n).await?;
            let timed = hub(&mut net, rx, n, steps, Duration::from_secs_f64(timeout)).await;
            net.close().await;
            println!("{}", summary(&mut timed?));
            Ok(())
        }
        Role::Spoke { id, timeout } => {
            let reads = reads(id as usize, cli.neighbors as usize, n);
            let (mut net, rx) =
                Net::spoke(cli.transport, &cli.endpoint, id as usize, &reads).await?;
            let answered = spoke(&mut net, rx, id, &reads, Duration::from_secs_f64(timeout)).await;
            net.close().await;
            answered
        }
    }
}

/// The states spoke `id` reads: its own, then its `k` successors (cyclically).
fn reads(id: usize, k: usize, n: usize) -> Vec<usize> {
    (0..=k).map(|d| (id + d) % n).collect()
}

fn state(id: usize, step: u64) -> AgentState {
    AgentState {
        step,
        id: id as u32 + 1,
        position: vec![step as f64, id as f64],
        velocity: vec![0.0, 0.0],
        ..Default::default()
    }
}

fn input(id: u32, step: u64) -> ControlInput {
    ControlInput {
        step,
        id: id + 1,
        u: vec![0.0, 0.0],
        ..Default::default()
    }
}

/// Publishes every spoke's state of each step and waits for every input; the step times of
/// steps 1..=steps, in microseconds.
async fn hub(
    net: &mut Net,
    mut inputs: mpsc::UnboundedReceiver<(usize, u64)>,
    n: usize,
    steps: u64,
    timeout: Duration,
) -> Result<Vec<f64>, RosError> {
    let mut times = Vec::with_capacity(steps as usize);
    for k in 0..=steps {
        let started = Instant::now();
        let deadline = tokio::time::Instant::now() + timeout;
        let mut missing: BTreeSet<usize> = (0..n).collect();
        net.publish_states(n, k).await?;
        while !missing.is_empty() {
            let wait = if k == 0 {
                (tokio::time::Instant::now() + DISCOVERY_REPEAT).min(deadline)
            } else {
                deadline
            };
            match tokio::time::timeout_at(wait, inputs.recv()).await {
                Ok(Some((i, step))) if step == k => {
                    missing.remove(&i);
                }
                Ok(Some(_)) => {} // step 0 answered again
                Ok(None) => return Err(RosError("the input channel closed".into())),
                Err(_) if tokio::time::Instant::now() >= deadline => {
                    return Err(RosError(format!(
                        "step {k}: no input from {} spokes (first: {:?}) in {timeout:?}",
                        missing.len(),
                        missing.first()
                    )))
                }
                Err(_) => net.publish_states(n, 0).await?, // discovery
            }
        }
        if k > 0 {
            times.push(started.elapsed().as_secs_f64() * 1e6);
        }
    }
    net.publish_states(n, LAST).await?;
    Ok(times)
}

/// Answers every complete step until the last one.
async fn spoke(
    net: &mut Net,
    mut states: mpsc::UnboundedReceiver<(usize, u64)>,
    id: u32,
    reads: &[usize],
    timeout: Duration,
) -> Result<(), RosError> {
    let mut held: Vec<Option<u64>> = vec![None; reads.len()];
    let mut answered: Option<u64> = None;
    loop {
        let (j, step) = match tokio::time::timeout(timeout, states.recv()).await {
            Err(_) => return Err(RosError(format!("spoke {id}: no state in {timeout:?}"))),
            Ok(None) => return Err(RosError("the state channel closed".into())),
            Ok(Some(s)) => s,
        };
        if step == LAST {
            return Ok(());
        }
        let Some(slot) = reads.iter().position(|&r| r == j) else {
            continue;
        };
        held[slot] = Some(step);
        let complete = held.iter().all(|&h| h == Some(step));
        if complete && (step == 0 || answered < Some(step)) {
            answered = Some(step);
            net.publish_input(id, step).await?;
        }
    }
}

/// Median, p99 and mean of the step times and the steps per second, one JSON line.
fn summary(times_us: &mut [f64]) -> serde_json::Value {
    let total: f64 = times_us.iter().sum();
    times_us.sort_by(f64::total_cmp);
    let at = |q: f64| times_us[((times_us.len() - 1) as f64 * q).round() as usize];
    serde_json::json!({
        "steps": times_us.len(),
        "steps_per_second": times_us.len() as f64 / (total * 1e-6),
        "median_us": at(0.5),
        "p99_us": at(0.99),
    })
}

/// One side's endpoints on one transport. Received samples go to the channel `Net::hub` and
/// `Net::spoke` return, as (spoke, step). (One per process: the DDS variant's size does not
/// matter.)
#[allow(clippy::large_enum_variant)]
enum Net {
    Dds {
        node: RosNode,
        states: Vec<ros2_client::Publisher<AgentState>>,
        inputs: Vec<ros2_client::Publisher<ControlInput>>,
        tasks: Vec<tokio::task::JoinHandle<()>>,
    },
    #[cfg(feature = "zenoh")]
    Zenoh(zenoh_net::Side),
}

type Received = mpsc::UnboundedReceiver<(usize, u64)>;

impl Net {
    async fn hub(
        transport: Transport,
        endpoint: &str,
        n: usize,
    ) -> Result<(Net, Received), RosError> {
        let (tx, rx) = mpsc::unbounded_channel();
        let net = match transport {
            Transport::Dds => {
                let mut node = RosNode::start(BENCH_NAMESPACE, "hub")?;
                let mut states = Vec::with_capacity(n);
                let mut tasks = Vec::with_capacity(n);
                for i in 0..n {
                    states.push(node.publisher(&topics::bench_state(i + 1))?);
                    let sub = node.subscription(&topics::bench_cmd(i + 1))?;
                    tasks.push(ros::forward(sub, tx.clone(), move |m: ControlInput| {
                        (i, m.step)
                    }));
                }
                Net::Dds {
                    node,
                    states,
                    inputs: Vec::new(),
                    tasks,
                }
            }
            #[cfg(feature = "zenoh")]
            Transport::Zenoh => Net::Zenoh(zenoh_net::Side::hub(endpoint, n, tx).await?),
            #[cfg(not(feature = "zenoh"))]
            Transport::Zenoh => return Err(without_zenoh(endpoint)),
        };
        Ok((net, rx))
    }

    async fn spoke(
        transport: Transport,
        endpoint: &str,
        id: usize,
        reads: &[usize],
    ) -> Result<(Net, Received), RosError> {
        let (tx, rx) = mpsc::unbounded_channel();
        let net = match transport {
            Transport::Dds => {
                // Like the agents, a spoke does not discover the other spokes.
                let (ns, name) = (BENCH_NAMESPACE, format!("agent_{}", id + 1));
                let peers = Peers::NotAgentsIn(BENCH_NAMESPACE);
                let mut node = RosNode::start_with(ns, &name, &Security::Off, peers)?;
                let mut tasks = Vec::with_capacity(reads.len());
                for &j in reads {
                    let sub = node.subscription(&topics::bench_state(j + 1))?;
                    tasks.push(ros::forward(sub, tx.clone(), move |m: AgentState| {
                        (j, m.step)
                    }));
                }
                let inputs = vec![node.publisher(&topics::bench_cmd(id + 1))?];
                Net::Dds {
                    node,
                    states: Vec::new(),
                    inputs,
                    tasks,
                }
            }
            #[cfg(feature = "zenoh")]
            Transport::Zenoh => Net::Zenoh(zenoh_net::Side::spoke(endpoint, id, reads, tx).await?),
            #[cfg(not(feature = "zenoh"))]
            Transport::Zenoh => return Err(without_zenoh(endpoint)),
        };
        Ok((net, rx))
    }

    /// Every spoke's state of step `k`.
    async fn publish_states(&self, n: usize, k: u64) -> Result<(), RosError> {
        for i in 0..n {
            match self {
                Net::Dds { states, .. } => ros::publish(&states[i], state(i, k)).await?,
                #[cfg(feature = "zenoh")]
                Net::Zenoh(side) => side.publish_state(i, &state(i, k)).await?,
            }
        }
        Ok(())
    }

    /// Spoke `id`'s input of step `k`.
    async fn publish_input(&self, id: u32, k: u64) -> Result<(), RosError> {
        match self {
            Net::Dds { inputs, .. } => ros::publish(&inputs[0], input(id, k)).await,
            #[cfg(feature = "zenoh")]
            Net::Zenoh(side) => side.publish_input(&input(id, k)).await,
        }
    }

    async fn close(self) {
        match self {
            Net::Dds {
                node,
                states,
                inputs,
                tasks,
            } => {
                // Reliable samples still in flight (the last step) reach the other side.
                ros::linger(Duration::from_secs(2), || {
                    states.iter().any(|p| node.subscription_count(p) > 0)
                        || inputs.iter().any(|p| node.subscription_count(p) > 0)
                })
                .await;
                ros::stop_tasks(tasks).await;
                drop((states, inputs));
                node.shutdown().await;
            }
            #[cfg(feature = "zenoh")]
            Net::Zenoh(side) => side.close().await,
        }
    }
}

#[cfg(not(feature = "zenoh"))]
fn without_zenoh(_endpoint: &str) -> RosError {
    RosError(WITHOUT_ZENOH.into())
}

const WITHOUT_ZENOH: &str = "--transport: zenoh: this swarmbench was built without Zenoh \
(cargo build --release -p formation_nodes --features zenoh --bin swarmbench, as \
launch_scripts/bench_transport.sh does)";
