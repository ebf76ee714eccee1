//! `world_node run`: the world as the ROS 2 node `/formation/world`, a thin shell around
//! [`formation_world::node::WorldNode`], where every rule of the run lives (certificate wait,
//! lockstep collection with stall grace, real time, checkpoints and resume, the final status)
//! and is unit-tested. This file sets up DDS, turns samples, signals and the timer into the
//! node's events, and carries out its actions: publications, files, log lines, the heartbeat.
//!
//! The world publishes every agent's state and neighbour set (the sensing/link layer),
//! `/clock`, `/formation/graph` and the live view `/formation/markers` with the agents' frames
//! on `/tf` and `/tf_static` ([`formation_world::markers`], [`formation_world::tf`], every
//! `--markers-every` steps and at the end; they only read the world, so the run is
//! unchanged), and collects every agent's command.
//!
//! - **lockstep** (default): publish step k; wait until every agent's command for step k has
//!   arrived (timeout `--step-timeout`, `--startup-timeout` for step 0); integrate. The inputs
//!   are the very numbers `world_node simulate` computes (same function, same inputs, same
//!   order), so the run is bit-identical to it. After the last step the agents answer step K
//!   too: that is the trajectory's last row, as in `simulate`.
//! - **realtime**: after every agent's first command, integrate at `--realtime-factor` times
//!   wall-clock speed with the latest command of each agent held (zero-order hold). An agent
//!   silent for `--step-timeout` seconds ends the run.
//!
//! Nothing is integrated before a connectivity certificate with `certified = true` arrives
//! on `/formation/certificate`, unless `--allow-uncertified`. Exit codes:
//! [`formation_core::exit::Process::WorldRun`].
//!
//! Every `--checkpoint-every` steps (and at step 0 once certified) the world writes a
//! checkpoint, OUT/checkpoint.0 or .1 ([`formation_world::checkpoint`]). `--resume` (launch.sh
//! passes it when it restarts a crashed world) goes on from it as the next incarnation: the
//! states it publishes carry the new incarnation, so the agents answer its step even though
//! they saw later ones, and in lockstep the run's files are those of an uninterrupted run.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use formation_core::heartbeat::Pulse;
use formation_core::{Exit, Scenario};
use formation_msgs::visualization_msgs::MarkerArray;
use formation_msgs::Certificate;
use formation_ros::cli::{self, BadInput};
use formation_ros::sched::Scheduling;
use formation_ros::security::Security;
use formation_ros::{self as ros, NAMESPACE};
use formation_world::checkpoint::DEFAULT_CHECKPOINT_EVERY;
use formation_world::checkpoint::{Checkpoint, CheckpointWriter};
use formation_world::markers::{markers, MarkerScene};
use formation_world::node::{Action, Config, Event, Finish, Level, Resumed, WorldNode};
use formation_world::realtime;
use formation_world::recorder::write_atomically;
use formation_world::sim::{write_summary, Overrides, Recorder};
use formation_world::tf;
use formation_world::{RunSettings, World};

mod io;
use io::Io;

/// How the world advances: lockstep waits for every agent's command of step k before
/// integrating (deterministic); real time integrates at a factor with the latest commands held.
pub use formation_agent::Mode;

/// `world_node run` flags.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Serve the node's settings read-only as ROS 2 parameters (rcl_interfaces' list, get,
    /// types and describe services, for `ros2 param list` and rclpy clients). Off by default:
    /// they are twelve more endpoints for every participant to discover.
    #[arg(long)]
    parameter_services: bool,
    /// Scenario file (TOML, see scenarios/).
    #[arg(long)]
    scenario: PathBuf,
    /// DDS Security enclave directory (SROS2 layout, launch_scripts/keystore.sh); without
    /// it the ROS_SECURITY_* variables decide (formation_ros::security).
    #[arg(long)]
    enclave: Option<PathBuf>,
    #[command(flatten)]
    sched: Scheduling,
    /// Output folder for summary.json and trajectory.csv (created if needed).
    #[arg(long)]
    out: PathBuf,
    /// lockstep (deterministic, equals `simulate`) or realtime.
    #[arg(long, default_value_t = Mode::Lockstep)]
    mode: Mode,
    /// Run even without a certificate (or against a refusal). For experiments only.
    #[arg(long)]
    allow_uncertified: bool,
    #[command(flatten)]
    overrides: Overrides,
    /// Seconds to wait for a command of one step (lockstep) or between two commands of one
    /// agent (realtime) before the run ends naming the agent and the step.
    #[arg(long, default_value_t = 10.0)]
    step_timeout: f64,
    /// Lockstep: step timeouts granted per run while a supervisor restarts the agents that
    /// missed one. At a timeout with grace left, the world names the step and the agents in
    /// its heartbeat (--heartbeat) and waits another step timeout; the supervisor kills and
    /// restarts those agents.
    /// 0 (the default): the first timeout ends the run, naming the agents.
    #[arg(long, default_value_t = 0)]
    stall_grace: u32,
    /// Seconds to wait for every agent's first command (processes start, discovery).
    #[arg(long, default_value_t = 120.0)]
    startup_timeout: f64,
    /// Seconds to wait for the certificate.
    #[arg(long, default_value_t = 900.0)]
    certificate_timeout: f64,
    /// Real-time factor of the realtime mode (simulated seconds per wall second).
    #[arg(long, default_value_t = 1.0)]
    realtime_factor: f64,
    /// Real time: a held command for a step more than this many steps behind the world's is
    /// overdue, and the agent is braked instead (`formation_world::realtime`); a world itself
    /// this many periods late does not catch up (it skips the lost time).
    #[arg(long, default_value_t = realtime::DEFAULT_COMMAND_DEADLINE)]
    command_deadline: u64,
    /// Real time: time constant tau of the braking fallback u_i = -v_i / tau, seconds.
    #[arg(long, default_value_t = realtime::DEFAULT_BRAKE_TIME)]
    brake_time: f64,
    /// Agents within r_s + this distance are reported in each neighbour set's prefetch list,
    /// so agents subscribe to them before a link appears (default: r_s / 2).
    #[arg(long)]
    prefetch_margin: Option<f64>,
    /// Publish /formation/graph every K steps.
    #[arg(long, default_value_t = 10)]
    graph_every: u64,
    /// Publish the graph on /formation/edge_events at the first step and after every step
    /// that changed E(t), with each edge's `edge_uncertain` (what `certifier_node run
    /// --margin` follows; launch.sh --margin).
    #[arg(long)]
    edge_events: bool,
    /// Publish /clock every K steps (for ROS tools: no node of the system reads it; 10 gives
    /// 10 Hz of sim time at dt = 0.01).
    #[arg(long, default_value_t = 10)]
    clock_every: u64,
    /// Publish the live view /formation/markers (visualization_msgs/MarkerArray, frame
    /// `world`) and the agents' frames on /tf (world -> agent_I; map -> world on /tf_static)
    /// every K steps and at the end (0: never).
    #[arg(long, default_value_t = DEFAULT_MARKERS_EVERY, allow_hyphen_values = true)]
    markers_every: u64,
    /// Also draw the sensing circles r_s in the markers.
    #[arg(long)]
    markers_sensing: bool,
    /// Write a checkpoint (OUT/checkpoint.0, .1) every K steps (0: never).
    #[arg(long, default_value_t = DEFAULT_CHECKPOINT_EVERY)]
    checkpoint_every: u64,
    /// Go on from the newest checkpoint in OUT when there is one (a restarted world); without
    /// one, start from the beginning.
    #[arg(long)]
    resume: bool,
    /// A recorder (recorder_node, launch.sh --record) records the run: in lockstep, wait
    /// before each step until it reports the previous one recorded (at most --step-timeout),
    /// so the recording misses no sample.
    #[arg(long)]
    record: bool,
    /// Rewrite this file about every 0.5 s while the process runs (waits included) with the
    /// step, the phase, the overdue agents (real time) and a lockstep stall
    /// (formation_core::heartbeat): the supervisor's watchdog and stall notice.
    #[arg(long)]
    heartbeat: Option<PathBuf>,
}

/// `--markers-every`: 10 Hz of sim time at dt = 0.01, a few percent of a lockstep step's cost.
const DEFAULT_MARKERS_EVERY: u64 = 10;

/// Entry point of `world_node run`.
pub fn main(args: RunArgs) -> ExitCode {
    ros::init_node_process();
    let (scenario, settings, resume, security) = match check(&args) {
        Ok(x) => x,
        Err(e) => return e.report(),
    };
    for w in &scenario.warnings {
        eprintln!("warning: {w}");
    }
    if args.allow_uncertified {
        eprintln!(
            "WARNING: --allow-uncertified: the world will integrate WITHOUT a connectivity \
             certificate; results say nothing about the paper's guarantees"
        );
    }
    cli::run_node(run(args, scenario, settings, resume, security))
}

/// The scenario, the run's settings, what to resume from (`--resume`) and the node's
/// security, or the flag at fault; creates `--out`.
fn check(args: &RunArgs) -> Result<(Scenario, RunSettings, Option<Resumed>, Security), BadInput> {
    let scenario = cli::scenario(&args.scenario)?;
    let options = args.overrides.options(Some(args.out.clone()));
    let settings = RunSettings::resolve(&scenario, &options).map_err(|e| match e {
        formation_world::SimError::Setting { flag, reason } => BadInput::new(flag, reason),
        formation_world::SimError::Theta(e) => BadInput::new("--theta", e.0),
        other => BadInput::new("--out", other),
    })?;
    cli::positive("--step-timeout", args.step_timeout)?;
    cli::positive("--startup-timeout", args.startup_timeout)?;
    cli::positive("--certificate-timeout", args.certificate_timeout)?;
    cli::positive("--realtime-factor", args.realtime_factor)?;
    cli::positive("--brake-time", args.brake_time)?;
    if let Some(m) = args.prefetch_margin {
        cli::non_negative("--prefetch-margin", m)?;
    }
    cli::at_least_one("--graph-every", args.graph_every)?;
    cli::at_least_one("--clock-every", args.clock_every)?;
    if args.markers_sensing && args.markers_every == 0 {
        return Err(BadInput::new(
            "--markers-sensing",
            "draws into the markers, which --markers-every 0 turns off",
        ));
    }
    // Before --out is created: a refused enclave leaves nothing behind.
    let security = cli::security(
        args.enclave.as_deref(),
        &ros::ros_args::current().node_fqn(NAMESPACE, "world"),
    )?;
    // Before the runtime's threads exist, so that they inherit it (formation_ros::sched).
    args.sched.apply(args.mode == Mode::Realtime)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| BadInput::new("--out", format!("{}: {e}", args.out.display())))?;
    let checkpoint = if args.resume {
        Checkpoint::load(&args.out, &scenario, &settings)
            .map_err(|e| BadInput::new("--resume", e))?
    } else {
        None
    };
    let resume = checkpoint.map(|c| resume_from(c, &scenario)).transpose()?;
    Ok((scenario, settings, resume, security))
}

fn resume_from(checkpoint: Checkpoint, scenario: &Scenario) -> Result<Resumed, BadInput> {
    let bad = |what: String| BadInput::new("--resume", format!("the checkpoint: {what}"));
    let world = checkpoint.world(scenario).map_err(bad)?;
    let certificate = match checkpoint.certificate.as_str() {
        "" => None,
        hex => Some(
            ros::wire::from_hex::<Certificate>(hex)
                .map_err(|e| bad(format!("the certificate: {e}")))?,
        ),
    };
    Ok(Resumed {
        checkpoint,
        world,
        certificate,
    })
}

/// The world's logic ([`WorldNode`]) driven by the network: every event goes in, its actions
/// are carried out, and [`Event::Performed`] follows every batch that asked for something
/// (timeouts count from there).
async fn run(
    args: RunArgs,
    scenario: Scenario,
    settings: RunSettings,
    resume: Option<Resumed>,
    security: Security,
) -> Exit {
    let started = Instant::now();
    // The heartbeat beats from the start, before DDS: under --secure, creating the world's
    // endpoints while 51 participants authenticate with it took over 10 s at Example 3, and
    // the supervisor's watchdog (5 s after its first-beat allowance) killed a world that had
    // not beaten yet, mid-authentication.
    let pulse = Pulse::start(args.heartbeat.clone(), "start");
    let record = args.record && args.mode == Mode::Lockstep;
    let io = match Io::start(
        scenario.n_agents(),
        &security,
        record,
        (args.parameter_services, args.edge_events),
    ) {
        Ok(io) => io,
        Err(e) => {
            tracing::error!("{e}");
            return Exit::Failure;
        }
    };
    let (recorder, writer) = match open_outputs(&args, &scenario, &settings, resume.as_ref()) {
        Ok(x) => x,
        Err(e) => {
            tracing::error!("{e}");
            return Exit::Failure;
        }
    };
    let config = node_config(&args, &scenario, record);
    let mut node = WorldNode::new(&scenario, &settings, config, recorder, resume, started);
    let mut shell = Shell {
        io,
        args: &args,
        checkpoints: CheckpointLog::new(writer),
        scene: MarkerScene::new(&scenario, args.markers_sensing),
        marker_log: MarkerLog::default(),
        pulse,
    };
    let mut event = Event::Start;
    let finish = loop {
        let actions = node.handle(Instant::now(), event);
        let performed = !actions.is_empty();
        event = match shell.perform(&node, actions).await {
            After::Finish(finish) => break finish,
            After::Lost(why) => Event::Lost(why),
            After::CheckpointNotWritten => Event::CheckpointNotWritten,
            After::Next if performed => Event::Performed,
            After::Next => shell.io.next_event(node.deadline()).await,
        };
    };
    shell.close(*finish, started).await
}

/// The node's settings from the flags.
fn node_config(args: &RunArgs, scenario: &Scenario, record: bool) -> Config {
    let margin = args.prefetch_margin.unwrap_or(0.5 * scenario.radii.r_s);
    Config {
        mode: args.mode,
        allow_uncertified: args.allow_uncertified,
        step_timeout: args.step_timeout,
        stall_grace: args.stall_grace,
        startup_timeout: args.startup_timeout,
        certificate_timeout: args.certificate_timeout,
        realtime_factor: args.realtime_factor,
        command_deadline: args.command_deadline,
        brake_time: args.brake_time,
        prefetch_radius: scenario.radii.r_s + margin,
        graph_every: args.graph_every,
        edge_events: args.edge_events,
        clock_every: args.clock_every,
        markers_every: args.markers_every,
        checkpoint_every: args.checkpoint_every,
        record,
        certificate_topic: ros::topics::certificate().resolved_name(),
        out: args.out.clone(),
    }
}

/// The checkpoint slots, and the run's logs: new, or reopened at the checkpoint resumed.
fn open_outputs(
    args: &RunArgs,
    scenario: &Scenario,
    settings: &RunSettings,
    resume: Option<&Resumed>,
) -> Result<(Recorder, CheckpointWriter), formation_world::SimError> {
    let writer =
        CheckpointWriter::open(&args.out).map_err(|source| formation_world::SimError::Output {
            path: args.out.join("checkpoint.*").display().to_string(),
            source,
        })?;
    let every = settings.record_every;
    let recorder = match resume {
        Some(r) => Recorder::resume(&args.out, every, r.checkpoint.trajectory_bytes)?,
        None => {
            let (n, dim) = (scenario.n_agents(), scenario.dimension);
            Recorder::new(Some(&args.out), n, dim, every)?
        }
    };
    Ok((recorder, writer))
}

/// What [`Shell::perform`] leaves to do.
enum After {
    /// Wait for the next event (after [`Event::Performed`] if anything was done).
    Next,
    /// A publication failed: report [`Event::Lost`] to the node.
    Lost(String),
    /// Report [`Event::CheckpointNotWritten`] to the node.
    CheckpointNotWritten,
    /// The run is over.
    Finish(Box<Finish>),
}

/// Carries out the node's actions: publications, files, logs, the heartbeat.
struct Shell<'a> {
    io: Io,
    args: &'a RunArgs,
    checkpoints: CheckpointLog,
    /// What the live view draws besides the world.
    scene: MarkerScene,
    marker_log: MarkerLog,
    /// What the heartbeat says (`--heartbeat`).
    pulse: Pulse,
}

impl Shell<'_> {
    /// One batch, in order. A failed publication ends the batch and is reported
    /// ([`Event::Lost`]); a checkpoint not written is reported after the batch.
    async fn perform(&mut self, node: &WorldNode, actions: Vec<Action>) -> After {
        let mut after = After::Next;
        for action in actions {
            let sent = match action {
                Action::PublishStep {
                    sets,
                    states,
                    clock,
                } => self.io.publish_step(sets, states, clock).await,
                Action::PublishGraph { status, graph } => {
                    self.io.publish_graph(status, graph).await
                }
                Action::PublishEdgeEvent(graph) => {
                    self.io.publish_edge_event(graph).await;
                    Ok(())
                }
                Action::RelayCertificate { certificate } => {
                    ros::publish(&self.io.certificate, *certificate).await
                }
                Action::WriteCertificateReport(text) => {
                    let _ = write_atomically(&self.args.out.join("certificate.json"), &text);
                    Ok(())
                }
                Action::PublishMarkers { last } => {
                    if self.args.edge_events {
                        // The latest margin's critical links (none drawn before it arrives).
                        let links = node.critical_links().cloned().unwrap_or_default();
                        self.scene.critical = Some(links);
                    }
                    let array = self.publish_markers(node.world()).await;
                    if last {
                        self.marker_log.final_bytes =
                            ros::wire::to_hex(&array).ok().map(|h| h.len() / 2);
                    }
                    Ok(())
                }
                Action::WriteCheckpoint { step, checkpoint } => {
                    if let Err(e) = self.checkpoints.write(&checkpoint) {
                        tracing::warn!("world: checkpoint at step {step} not written: {e}");
                        after = After::CheckpointNotWritten;
                    }
                    Ok(())
                }
                Action::RemoveCheckpoints => {
                    Checkpoint::remove(&self.args.out);
                    Ok(())
                }
                Action::Heartbeat(beat) => {
                    self.pulse.set(|b| {
                        b.step = beat.step;
                        b.phase = beat.phase;
                        b.overdue_agents = beat.overdue_agents;
                        b.stalled = beat.stalled;
                    });
                    Ok(())
                }
                Action::Log(level, line) => {
                    log(level, &line);
                    Ok(())
                }
                Action::Finish(finish) => return After::Finish(finish),
            };
            if let Err(e) = sent {
                return After::Lost(e.to_string());
            }
        }
        after
    }

    /// The markers of the world now (the first of this incarnation clears the view), and
    /// the agents' frames on `/tf` (the first also `map -> world` on `/tf_static`); a sample
    /// the send window has no room for is dropped and counted, never waited for.
    async fn publish_markers(&mut self, world: &World) -> MarkerArray {
        let started = Instant::now();
        let log = &mut self.marker_log;
        let first = log.attempts == 0;
        let array = markers(world, &self.scene, first);
        let frames = tf::agent_transforms(world);
        log.build_seconds += started.elapsed().as_secs_f64();
        if self.io.markers.async_publish(array.clone()).await.is_err() {
            log.dropped += 1;
        }
        if first {
            let fixed = tf::static_transforms();
            if self.io.tf_static.async_publish(fixed).await.is_err() {
                log.tf_dropped += 1;
            }
        }
        if self.io.tf.async_publish(frames).await.is_err() {
            log.tf_dropped += 1;
        }
        log.attempts += 1;
        log.seconds += started.elapsed().as_secs_f64();
        array
    }

    /// The end: `summary.json` and `world_run.json` (a failure to write them makes the exit
    /// status 1), the final status, the last log line; then the node goes.
    async fn close(self, finish: Finish, started: Instant) -> Exit {
        let Finish {
            mut code,
            summary,
            status,
            graph,
            record: r,
            closing,
        } = finish;
        let startup = startup_report(started, r.first_step_done, r.steps - r.first_step);
        let out = &self.args.out;
        if let Err(e) = write_summary(out, &summary) {
            tracing::error!("{e}");
            code = Exit::Failure;
        }
        // The mode as launch.sh's processes.json spells it (lockstep / realtime).
        let run_record = serde_json::json!({
            "mode": r.mode.to_string(),
            "processes_expected": r.processes_expected,
            "steps": r.steps,
            "run_wall_seconds": r.run_wall_seconds,
            "steps_per_second": r.steps_per_second,
            "exit_code": code.code(),
            "incarnation": r.incarnation,
            "resumed_at_step": (r.incarnation > 0).then_some(r.first_step),
            "checkpoints": self.checkpoints.report(),
            "markers": self.marker_log.report(self.args.markers_every),
            "realtime": r.realtime,
            "startup": startup,
        });
        let text = format!("{run_record:#}\n");
        if let Err(e) = write_atomically(&out.join("world_run.json"), &text) {
            tracing::error!("world_run.json not written: {e}");
            code = Exit::Failure;
        }
        // The margin monitor's end of the series, before the status that ends the run.
        self.io.publish_edge_event(graph.clone()).await;
        if let Err(e) = self.io.publish_graph(status, graph).await {
            tracing::warn!("final graph status not published: {e}");
        }
        log(closing.0, &closing.1);
        self.io.shutdown().await;
        code
    }
}

fn log(level: Level, line: &str) {
    match level {
        Level::Info => tracing::info!("{line}"),
        Level::Warn => tracing::warn!("{line}"),
        Level::Error => tracing::error!("{line}"),
    }
}

/// Start-up and steady rate (the runtime benchmark's): when the first step's commands were
/// all in, as seconds since the world started and as a UNIX time (launch_scripts/
/// bench_runtime.sh subtracts its launch time), and the rate of the steps after it (discovery
/// excluded).
fn startup_report(
    world_started: Instant,
    first_step_done: Option<Instant>,
    steps: u64,
) -> serde_json::Value {
    let Some(done) = first_step_done else {
        return serde_json::Value::Null;
    };
    let after = done.elapsed().as_secs_f64();
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() - after);
    let steady = if steps > 0 && after > 0.0 {
        steps as f64 / after
    } else {
        0.0
    };
    serde_json::json!({
        "first_step_seconds": done.duration_since(world_started).as_secs_f64(),
        "first_step_unix": unix,
        "steady_steps_per_second": steady,
    })
}

/// The marker arrays of this incarnation: how many, their cost, the last one's size.
#[derive(Default)]
struct MarkerLog {
    attempts: u64,
    /// Not sent: the send window was full ([`ros::qos::markers`] never waits).
    dropped: u64,
    /// `/tf` and `/tf_static` samples not sent (full send window; they never wait either).
    tf_dropped: u64,
    seconds: f64,
    /// Of `seconds`, building the arrays (the rest is the publish, which may also run other
    /// tasks while it awaits).
    build_seconds: f64,
    /// CDR size of the final array.
    final_bytes: Option<usize>,
}

impl MarkerLog {
    fn report(&self, every: u64) -> serde_json::Value {
        let mean_us = |s: f64| 1e6 * s / self.attempts.max(1) as f64;
        serde_json::json!({
            "every": every,
            "published": self.attempts - self.dropped,
            "dropped": self.dropped,
            "tf_dropped": self.tf_dropped,
            "mean_microseconds": mean_us(self.seconds),
            "mean_build_microseconds": mean_us(self.build_seconds),
            "final_bytes": self.final_bytes,
        })
    }
}

/// The checkpoints of this incarnation: where they go, how many, their cost.
struct CheckpointLog {
    writer: CheckpointWriter,
    written: u64,
    seconds: f64,
}

impl CheckpointLog {
    fn new(writer: CheckpointWriter) -> CheckpointLog {
        CheckpointLog {
            writer,
            written: 0,
            seconds: 0.0,
        }
    }

    fn write(&mut self, c: &Checkpoint) -> std::io::Result<()> {
        let started = Instant::now();
        self.writer.write(c)?;
        self.written += 1;
        self.seconds += started.elapsed().as_secs_f64();
        Ok(())
    }

    fn report(&self) -> serde_json::Value {
        let mean_us = if self.written > 0 {
            1e6 * self.seconds / self.written as f64
        } else {
            0.0
        };
        serde_json::json!({"written": self.written, "mean_microseconds": mean_us})
    }
}
