//! `recorder_node --scenario FILE --out run.mcap`: the recorder as the ROS 2 node
//! `/formation/recorder`, started by `launch.sh --record`.
//!
//! It subscribes like any other ROS tool to every topic of the run (from the topic table,
//! `formation_ros::topics`: each agent's state, neighbour set and command, the certificate,
//! the graph, the status, the markers, `/tf`, `/tf_static`, `/clock`, `/rosout`), so it also records what another
//! process (an rclpy tool) publishes there, and writes every sample into an MCAP file as
//! `ros2 bag record -s mcap` would (`formation_record`): receive time as log time, the writer's
//! source timestamp as publish time, each channel with the QoS its writers offer (the topic
//! table's) as `offered_qos_profiles`, so `ros2 bag play` replays latched topics
//! transient-local. After every sample that completes a step it publishes what it holds on
//! `/formation/recorder/progress`; a world started with `--record` waits for that before its
//! next step (lockstep), so the recording misses nothing (`formation_record`'s tracker says
//! why a start-up wait could not promise that). In real time the world does not wait: the
//! recording is what arrived.
//!
//! It leaves once the run is recorded to its end (the world's final graph and status, and
//! every sample of the last step of a finished run: samples of different writers arrive in
//! any order; at most 3 s after the final graph), on SIGINT/SIGTERM, or after
//! `--idle-timeout` seconds without a sample, and always finishes the file (index and
//! statistics). Exit codes: [`formation_core::exit::Process::Recorder`].

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use clap::Parser;
use formation_core::exit::{Exit, Process};
use formation_msgs::{RecorderProgress, RosMessage};
use formation_record::{encode_cdr, Channel, Recording, Sample, StepTracker};
use formation_ros::cli::{self, BadInput};
use formation_ros::security::Security;
use formation_ros::{self as ros, topics, RosNode, Topic, NAMESPACE};
use ros2_client::{MessageInfo, Publisher};
use serde::de::DeserializeOwned;
use serde::Serialize;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

#[derive(Parser, Debug)]
#[command(
    name = "recorder_node",
    version,
    about = "Records every topic of a run into an MCAP file (ros2msg schemas, CDR messages)",
    after_help = Process::Recorder.help()
)]
struct Args {
    /// Scenario file (TOML, see scenarios/): the number of agents, hence the topics.
    #[arg(long)]
    scenario: PathBuf,
    /// The MCAP file to write (its folder must exist; an existing file is replaced).
    #[arg(long)]
    out: PathBuf,
    /// Seconds without any sample before the recorder gives up (exit 5).
    #[arg(long, default_value_t = 900.0)]
    idle_timeout: f64,
    /// DDS Security enclave directory (SROS2 layout); without it the ROS_SECURITY_* variables
    /// decide (formation_ros::security).
    #[arg(long)]
    enclave: Option<PathBuf>,
}

/// A received sample: its channel, its bytes as they travelled, what the bookkeeping needs.
struct Received {
    channel: Channel,
    payload: Result<Vec<u8>, String>,
    sample: Option<Sample>,
    log_time: u64,
    publish_time: u64,
}

enum Input {
    Sample(Received),
    Signal(Exit),
}

/// Readers keep this many samples: one arriving while the previous is written is not lost.
const READER_DEPTH: usize = 256;

/// After the world's final graph, how long the recorder waits for what other writers still
/// have in flight (the final status, the last commands) before it leaves anyway.
const DRAIN: Duration = Duration::from_secs(3);

fn main() -> ExitCode {
    ros::init_node_process();
    let args: Args = ros::ros_args::node_args(|_| "recorder".to_string());
    match check(&args) {
        Ok((n, security)) => cli::run_node(run(args, n, security)),
        Err(e) => e.report(),
    }
}

/// The number of agents and the node's security, or the flag at fault.
fn check(args: &Args) -> Result<(usize, Security), BadInput> {
    let scenario = cli::scenario(&args.scenario)?;
    cli::positive("--idle-timeout", args.idle_timeout)?;
    let folder = match args.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !folder.is_dir() {
        return Err(BadInput::new(
            "--out",
            format!("{}: no such folder", folder.display()),
        ));
    }
    let security = cli::security(
        args.enclave.as_deref(),
        &ros::ros_args::current().node_fqn(NAMESPACE, "recorder"),
    )?;
    Ok((scenario.n_agents(), security))
}

fn now_nanos() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Subscribes to `topic` and records it on a new channel of `rec`; `sample` says what a
/// message counts for in the bookkeeping.
fn record<M, F>(
    ros: &mut RosNode,
    rec: &mut Recording,
    topic: Topic<M>,
    tx: &mpsc::UnboundedSender<Input>,
    sample: F,
) -> Result<JoinHandle<()>, String>
where
    M: RosMessage + Serialize + DeserializeOwned + 'static,
    F: Fn(&M) -> Option<Sample> + 'static,
{
    let channel = rec
        .channel::<M>(&topic.to_string(), &topic.offered_qos())
        .map_err(|e| e.to_string())?;
    let sub = ros
        .subscription(&topic.read_deep(READER_DEPTH))
        .map_err(|e| e.to_string())?;
    Ok(ros::forward_with_info(
        sub,
        tx.clone(),
        move |m: M, info: &MessageInfo| {
            let log_time = now_nanos();
            let publish_time = info
                .source_timestamp()
                .and_then(|t| u64::try_from(t.to_nanos()).ok())
                .unwrap_or(log_time);
            Input::Sample(Received {
                channel,
                payload: encode_cdr(&m).map_err(|e| e.to_string()),
                sample: sample(&m),
                log_time,
                publish_time,
            })
        },
    ))
}

/// Every topic of a run of `n` agents.
fn subscribe_all(
    ros: &mut RosNode,
    rec: &mut Recording,
    n: usize,
    tx: &mpsc::UnboundedSender<Input>,
) -> Result<Vec<JoinHandle<()>>, String> {
    let mut tasks = Vec::with_capacity(3 * n + 9);
    for agent in 0..n {
        let id = agent + 1;
        tasks.push(record(ros, rec, topics::agent_state(id), tx, move |m| {
            Some(Sample::State {
                agent,
                step: m.step,
            })
        })?);
        tasks.push(record(ros, rec, topics::neighbor_set(id), tx, move |m| {
            Some(Sample::Neighbors {
                agent,
                step: m.step,
            })
        })?);
        tasks.push(record(ros, rec, topics::control_input(id), tx, move |m| {
            Some(Sample::Command {
                agent,
                step: m.step,
            })
        })?);
    }
    tasks.push(record(ros, rec, topics::certificate(), tx, |_| None)?);
    tasks.push(record(ros, rec, topics::graph(), tx, |m| {
        Some(Sample::Graph {
            step: m.step,
            status: m.status,
        })
    })?);
    tasks.push(record(ros, rec, topics::run_status(), tx, |m| {
        Some(Sample::Status {
            step: m.step,
            status: m.status,
        })
    })?);
    tasks.push(record(ros, rec, topics::markers(), tx, |_| None)?);
    tasks.push(record(ros, rec, topics::tf(), tx, |_| None)?);
    tasks.push(record(ros, rec, topics::tf_static(), tx, |_| None)?);
    tasks.push(record(ros, rec, topics::clock(), tx, |_| None)?);
    tasks.push(record(ros, rec, topics::rosout(), tx, |_| None)?);
    Ok(tasks)
}

async fn run(args: Args, n: usize, security: Security) -> Exit {
    let mut rec = match Recording::create(&args.out) {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("recorder: {e}");
            return Exit::Failure;
        }
    };
    let mut ros = match RosNode::start_secured(NAMESPACE, "recorder", &security) {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("recorder: {e}");
            return Exit::Failure;
        }
    };
    let (tx, mut rx) = mpsc::unbounded_channel();
    let io = subscribe_all(&mut ros, &mut rec, n, &tx).and_then(|tasks| {
        let progress = ros
            .publisher(&topics::recorder_progress())
            .map_err(|e| e.to_string())?;
        Ok((tasks, progress))
    });
    let (tasks, progress) = match io {
        Ok(x) => x,
        Err(e) => {
            tracing::error!("recorder: {e}");
            return Exit::Failure;
        }
    };
    tokio::task::spawn_local(async move {
        let code = ros::shutdown_signal().await;
        let _ = tx.send(Input::Signal(code));
    });
    tracing::info!(
        "recorder: recording {} topics of {n} agents into {}",
        tasks.len(),
        args.out.display()
    );
    let idle = Duration::from_secs_f64(args.idle_timeout);
    let code = record_until_done(&mut rec, &mut rx, &progress, n, idle).await;
    ros::stop_tasks(tasks).await;
    drop(progress);
    ros.shutdown().await;
    match rec.finish() {
        Ok(counts) => {
            tracing::info!(
                "recorder: {} messages on {} topics in {}",
                counts.total(),
                counts.per_topic.len(),
                args.out.display()
            );
            code
        }
        Err(e) => {
            tracing::error!("recorder: {e}");
            Exit::Failure
        }
    }
}

/// Writes samples until the run is recorded ([`StepTracker::finished`]; at most [`DRAIN`]
/// after the world's final graph), a signal, or `idle` without a sample.
async fn record_until_done(
    rec: &mut Recording,
    rx: &mut mpsc::UnboundedReceiver<Input>,
    progress: &Publisher<RecorderProgress>,
    n: usize,
    idle: Duration,
) -> Exit {
    let mut tracker = StepTracker::new(n);
    let mut drain_until = None;
    loop {
        let wait = drain_until.map_or(idle, |d: tokio::time::Instant| {
            d.saturating_duration_since(tokio::time::Instant::now())
        });
        let received = match tokio::time::timeout(wait, rx.recv()).await {
            Err(_) if drain_until.is_some() => {
                tracing::warn!(
                    "recorder: leaving {} s after the world's final graph without all of the \
                     run: {:?}",
                    DRAIN.as_secs_f64(),
                    tracker.progress()
                );
                return Exit::Ok;
            }
            Err(_) => {
                tracing::error!("recorder: no sample for {} s; leaving", idle.as_secs_f64());
                return Exit::Lost;
            }
            Ok(None) => return Exit::Failure,
            Ok(Some(Input::Signal(code))) => return code,
            Ok(Some(Input::Sample(r))) => r,
        };
        let payload = match received.payload {
            Ok(p) => p,
            Err(e) => {
                tracing::warn!("recorder: a sample not recorded: {e}");
                continue;
            }
        };
        let written = rec.write_payload(
            received.channel,
            &payload,
            received.log_time,
            received.publish_time,
        );
        if let Err(e) = written {
            tracing::error!("recorder: {e}");
            return Exit::Failure;
        }
        let changed = received.sample.is_some_and(|s| tracker.observe(s));
        if changed {
            if let Err(e) = ros::publish(progress, tracker.progress().to_message()).await {
                tracing::warn!("recorder: progress not published: {e}");
            }
        }
        if tracker.finished() {
            tracing::info!("recorder: the run is recorded to its final status; leaving");
            return Exit::Ok;
        }
        if tracker.final_graph_seen() && drain_until.is_none() {
            drain_until = Some(tokio::time::Instant::now() + DRAIN);
        }
    }
}
