//! `world_node run`: the world as the ROS 2 node `/formation/world`.
//!
//! It owns the physics (the library's [`World`]: exact ZOH step, realised theta on the link
//! weights, hysteresis), publishes every agent's state and neighbour set (the sensing/link
//! layer), `/clock`, `/formation/graph` and the live view `/formation/markers` with the agents'
//! frames on `/tf` and `/tf_static` ([`world_node::markers`], [`world_node::tf`], every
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
//! checkpoint, OUT/checkpoint.0 or .1 ([`world_node::checkpoint`]). `--resume` (launch.sh passes it when it
//! restarts a crashed world) goes on from it as the next incarnation: the states it publishes
//! carry the new incarnation, so the agents answer its step even though they saw later ones,
//! and in lockstep the run's files are those of an uninterrupted run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use formation_core::heartbeat::{Pulse, Stalled};
use formation_core::{Exit, Scenario, Verdict};
use formation_msgs::rosgraph_msgs::Clock;
use formation_msgs::tf2_msgs::TFMessage;
use formation_msgs::visualization_msgs::MarkerArray;
use formation_msgs::{
    AgentState, Certificate, ControlInput, GraphState, NeighborSet, RecorderProgress, RunStatus,
};
use formation_record::Progress;
use formation_ros::cli::{self, BadInput};
use formation_ros::sched::Scheduling;
use formation_ros::security::Security;
use formation_ros::{self as ros, topics, RosNode, NAMESPACE};
use ros2_client::Publisher;
use tokio::sync::mpsc;
use world_node::checkpoint::DEFAULT_CHECKPOINT_EVERY;
use world_node::checkpoint::{Checkpoint, CheckpointWriter, CHECKPOINT_VERSION};
use world_node::commands::{HeldCommands, Limits, Rejection, Rejections, StepCommands};
use world_node::markers::{markers, MarkerScene};
use world_node::metrics::RunMetrics;
use world_node::progress::{plain_line, LINE_SECONDS};
use world_node::realtime::{self, brake, overdue, Lateness, Pace};
use world_node::sim::{advance, summarize, write_atomically, write_summary, Recorder, StepError};
use world_node::sim::{Overrides, OBJECTIVE_TOLERANCE};
use world_node::tf;
use world_node::{messages, RunSettings, World};

/// How the world advances: lockstep waits for every agent's command of step k before
/// integrating (deterministic); real time integrates at a factor with the latest commands held.
pub use agent_node::Mode;

/// `world_node run` flags.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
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
    /// overdue, and the agent is braked instead (`world_node::realtime`); a world itself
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

/// After the final status, how long the world waits for the agents to leave (so that reliable
/// samples still in flight reach them) before its participant goes away.
const FINAL_STATUS_LINGER: Duration = Duration::from_secs(3);

/// Before that, how long it waits for agents it has not met yet (see [`Io::linger`]).
const FINAL_STATUS_ARRIVAL: Duration = Duration::from_secs(30);

/// Why a run ended early.
enum Stop {
    NonFinite(String),
    Lost(String),
    /// The certificate's verdict (refuted or inconclusive) and the refusal in one line.
    Refused(Verdict, String),
    Signal(Exit),
    /// An output file could not be written (a full disk): the message names it.
    Output(String),
}

enum Event {
    Cmd(usize, ControlInput),
    Cert(Certificate),
    /// The recorder's progress (`--record`); [`Io::next_event`] keeps the latest.
    Recorded(Progress),
    Signal(Exit),
}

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

/// What a resumed world goes on from, checked before the node starts.
struct Resume {
    checkpoint: Checkpoint,
    world: World,
    /// The certificate to relay again (None: the run was uncertified).
    certificate: Option<Certificate>,
}

/// The scenario, the run's settings, what to resume from (`--resume`) and the node's
/// security, or the flag at fault; creates `--out`.
fn check(args: &RunArgs) -> Result<(Scenario, RunSettings, Option<Resume>, Security), BadInput> {
    let scenario = cli::scenario(&args.scenario)?;
    let options = args.overrides.options(Some(args.out.clone()));
    let settings = RunSettings::resolve(&scenario, &options).map_err(|e| match e {
        world_node::SimError::Setting { flag, reason } => BadInput::new(flag, reason),
        world_node::SimError::Theta(e) => BadInput::new("--theta", e.0),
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
    let security = cli::security(args.enclave.as_deref(), &format!("{NAMESPACE}/world"))?;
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

fn resume_from(checkpoint: Checkpoint, scenario: &Scenario) -> Result<Resume, BadInput> {
    let bad = |what: String| BadInput::new("--resume", format!("the checkpoint: {what}"));
    let world = checkpoint.world(scenario).map_err(bad)?;
    let certificate = match checkpoint.certificate.as_str() {
        "" => None,
        hex => Some(
            ros::wire::from_hex::<Certificate>(hex)
                .map_err(|e| bad(format!("the certificate: {e}")))?,
        ),
    };
    Ok(Resume {
        checkpoint,
        world,
        certificate,
    })
}

struct Io {
    ros: RosNode,
    states: Vec<Publisher<AgentState>>,
    neighbors: Vec<Publisher<NeighborSet>>,
    graph: Publisher<GraphState>,
    /// The certificate the world accepted, republished (latched): a process that starts or
    /// restarts after the certifier left still gets it.
    certificate: Publisher<Certificate>,
    status: Publisher<RunStatus>,
    /// The status last published on `/formation/status` (it is published on changes only).
    last_status: Option<u8>,
    /// The certificate's verdict once it arrived (RunStatus.verdict).
    verdict: String,
    clock: Publisher<Clock>,
    markers: Publisher<MarkerArray>,
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    cmd_subs: Vec<tokio::task::JoinHandle<()>>,
    rx: mpsc::UnboundedReceiver<Event>,
    /// Commands that arrived while the world still waited for the certificate (agents may
    /// receive it first): kept for step 0, applied only once the world runs.
    backlog: std::collections::VecDeque<Event>,
    prefetch_radius: f64,
    within: Vec<usize>,
    /// The recorder's latest progress (`--record`).
    recorded: Progress,
    /// The steps of the latest graph and status samples published (what the recorder must
    /// hold before the next step, `--record`).
    graph_published: Option<u64>,
    status_published: Option<u64>,
}

impl Io {
    fn start(
        n: usize,
        prefetch_radius: f64,
        security: &Security,
        record: bool,
    ) -> Result<Io, ros::RosError> {
        let mut ros = RosNode::start_secured(NAMESPACE, "world", security)?;
        let (tx, rx) = mpsc::unbounded_channel();
        let mut states = Vec::with_capacity(n);
        let mut neighbors = Vec::with_capacity(n);
        let mut cmd_subs = Vec::with_capacity(n);
        for i in 0..n {
            states.push(ros.publisher(&topics::agent_state(i + 1))?);
            neighbors.push(ros.publisher(&topics::neighbor_set(i + 1))?);
            let sub = ros.subscription(&topics::control_input(i + 1))?;
            cmd_subs.push(ros::forward(sub, tx.clone(), move |m| Event::Cmd(i, m)));
        }
        let cert = ros.subscription(&topics::certificate())?;
        cmd_subs.push(ros::forward(cert, tx.clone(), Event::Cert));
        if record {
            let sub = ros.subscription(&topics::recorder_progress())?;
            cmd_subs.push(ros::forward(sub, tx.clone(), |m: RecorderProgress| {
                Event::Recorded(Progress::from_message(&m))
            }));
        }
        let graph = ros.publisher(&topics::graph())?;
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
            certificate,
            status,
            last_status: None,
            verdict: String::new(),
            clock,
            markers,
            tf,
            tf_static,
            cmd_subs,
            rx,
            backlog: std::collections::VecDeque::new(),
            prefetch_radius,
            within: Vec::new(),
            recorded: Progress::default(),
            graph_published: None,
            status_published: None,
        })
    }

    /// The next event: the backlog first, then the network, until `deadline`.
    async fn next_event(
        &mut self,
        deadline: tokio::time::Instant,
    ) -> Result<Option<Event>, tokio::time::error::Elapsed> {
        if let Some(e) = self.backlog.pop_front() {
            return Ok(Some(e));
        }
        let e = tokio::time::timeout_at(deadline, self.rx.recv()).await;
        if let Ok(Some(Event::Recorded(p))) = &e {
            self.recorded = *p;
        }
        e
    }

    /// Whether the recorder holds step `k` and the latest graph and status samples.
    fn recorder_holds(&self, k: u64) -> bool {
        let (graph, status) = (self.graph_published, self.status_published);
        self.recorded.covers(k, graph, status)
    }

    /// Publishes every agent's state and neighbour set at the world's current step.
    async fn publish_step(
        &mut self,
        world: &World,
        clock_every: u64,
        incarnation: u32,
    ) -> Result<(), ros::RosError> {
        let k = world.step_index();
        for i in 0..world.n_agents() {
            let state = messages::agent_state(world, i, incarnation);
            let set = messages::neighbor_set(
                world,
                i,
                self.prefetch_radius,
                incarnation,
                &mut self.within,
            );
            // Neighbour set first: the agent then knows whose states to wait for.
            ros::publish(&self.neighbors[i], set).await?;
            ros::publish(&self.states[i], state).await?;
        }
        if k.is_multiple_of(clock_every) {
            // Best effort: a lost clock sample is harmless.
            let _ = self
                .clock
                .async_publish(messages::clock(world.time()))
                .await;
        }
        Ok(())
    }

    /// Publishes `/formation/graph` and, when the status changed, `/formation/status`.
    async fn publish_graph(
        &mut self,
        world: &World,
        status: u8,
        reason: &str,
        formation: &[(usize, usize)],
    ) -> Result<(), ros::RosError> {
        let g = messages::graph_state(world, status, reason, formation);
        if self.last_status != Some(status) {
            ros::publish(&self.status, messages::run_status(&g, &self.verdict)).await?;
            self.last_status = Some(status);
            self.status_published = Some(g.step);
        }
        self.graph_published = Some(g.step);
        ros::publish(&self.graph, g).await
    }

    /// After the final status: lingers for the agents ([`FINAL_STATUS_LINGER`]), stops the
    /// forwarding tasks, drops the endpoints, then the node.
    async fn shutdown(mut self) {
        self.linger(FINAL_STATUS_LINGER).await;
        ros::stop_tasks(std::mem::take(&mut self.cmd_subs)).await;
        let Io {
            ros,
            states,
            neighbors,
            graph,
            certificate,
            status,
            clock,
            markers,
            tf,
            tf_static,
            ..
        } = self;
        // The endpoints go before the node (a `..` field would only go at the end of scope).
        drop((states, neighbors, graph, certificate));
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

/// Waits for a certificate: the certified one (None when allowed to run without).
async fn await_certificate(
    io: &mut Io,
    scenario: &Scenario,
    allow: bool,
    timeout: f64,
    out: &Path,
) -> Result<Option<Certificate>, Stop> {
    if allow {
        return Ok(None);
    }
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(timeout);
    tracing::info!("world: waiting for the connectivity certificate on {NAMESPACE}/certificate");
    loop {
        // Straight from the network: the backlog is only filled here.
        match tokio::time::timeout_at(deadline, io.rx.recv()).await {
            Err(_) => {
                return Err(Stop::Lost(format!(
                    "no certificate arrived on {NAMESPACE}/certificate within {timeout} s"
                )))
            }
            Ok(None) => return Err(Stop::Lost("event channel closed".into())),
            Ok(Some(Event::Signal(code))) => return Err(Stop::Signal(code)),
            // No control before the certificate; kept for step 0.
            Ok(Some(e @ Event::Cmd(..))) => io.backlog.push_back(e),
            Ok(Some(Event::Recorded(p))) => io.recorded = p,
            Ok(Some(Event::Cert(c))) => {
                if let Some(why) = scenario.foreign_certificate(&c.scenario_digest) {
                    tracing::warn!("world: ignored a certificate for '{}': {why}", c.scenario);
                    continue;
                }
                if let Err(e) = ros::publish(&io.certificate, c.clone()).await {
                    tracing::warn!("world: the certificate is not relayed: {e}");
                }
                // After the relay: launch.sh reads this file as "the certificate is safe".
                // launch.sh takes its existence for "the world has its certificate".
                let _ = write_atomically(&out.join("certificate.json"), &c.report_json);
                io.verdict = c.verdict.clone();
                if c.certified {
                    tracing::info!(
                        "world: certificate received: {} (c* = {}, lambda_2 >= {})",
                        c.verdict,
                        c.c_star,
                        c.lambda2_lower_bound
                    );
                    return Ok(Some(c));
                }
                return Err(Stop::Refused(
                    Verdict::of_refusal(&c.verdict),
                    refusal_text(&c),
                ));
            }
        }
    }
}

/// Writes `text` to `path` through a temporary file and a rename: a reader never sees half.
/// The refusal in one line: verdict, reason, witness.
pub fn refusal_text(c: &Certificate) -> String {
    let mut s = format!(
        "connectivity certificate refused ({}): {}",
        c.verdict, c.reason
    );
    if !c.witness_theta.is_empty() {
        s.push_str(&format!(
            "; witness theta = {:?} with lambda_2 = {}",
            c.witness_theta, c.witness_lambda
        ));
    }
    s
}

async fn run(
    args: RunArgs,
    scenario: Scenario,
    settings: RunSettings,
    resume: Option<Resume>,
    security: Security,
) -> Exit {
    let started = Instant::now();
    let n = scenario.n_agents();
    let margin = args.prefetch_margin.unwrap_or(0.5 * scenario.radii.r_s);
    let record = args.record && args.mode == Mode::Lockstep;
    let io = match Io::start(n, scenario.radii.r_s + margin, &security, record) {
        Ok(io) => io,
        Err(e) => {
            tracing::error!("{e}");
            return Exit::Failure;
        }
    };
    let mut run = match Run::new(io, &scenario, &args, &settings, resume) {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("{e}");
            return Exit::Failure;
        }
    };
    tracing::info!(
        "world: {} agents, {} steps of dt = {}, mode {}, theta = {:?}",
        n,
        settings.steps,
        settings.dt,
        args.mode,
        settings.theta
    );

    let mut outcome = run.start(&scenario).await;
    run.pulse.set(|b| b.phase = "stepping".into());
    let run_started = Instant::now();
    run.started = run_started;
    let first_step = run.world.step_index();
    if outcome.is_ok() {
        outcome = match args.mode {
            Mode::Lockstep => run.lockstep().await,
            Mode::Realtime => run.realtime().await,
        };
    }
    let run_wall = run_started.elapsed().as_secs_f64();
    let startup = startup_report(
        started,
        run.first_step_done,
        run.world.step_index() - first_step,
    );
    run.pulse.set(|b| {
        b.phase = "final".into();
        b.overdue_agents.clear();
    });
    run.publish_final_markers().await;
    let markers = run.marker_log.report(args.markers_every);
    let realtime = (args.mode == Mode::Realtime).then(|| run.realtime_log.report());
    let braked_steps = run.realtime_log.braked_steps();
    let checkpoints = run.checkpoints.report();
    let incarnation = run.limits.incarnation;
    let Run {
        mut io,
        world,
        mut recorder,
        metrics,
        formation,
        rejections,
        ..
    } = run;
    // The run is over, whatever its end: nothing is left to resume.
    Checkpoint::remove(&args.out);
    // The last rows not written is an output failure of the run, whatever else ended it.
    let outcome = match (outcome, recorder.finish()) {
        (Ok(()), Err(e)) => Err(Stop::Output(e.to_string())),
        (outcome, Err(e)) => {
            tracing::error!("{e}");
            outcome
        }
        (outcome, Ok(())) => outcome,
    };
    let (code, status, reason) = match &outcome {
        Ok(()) => (Exit::Ok, GraphState::STATUS_FINISHED, String::new()),
        Err(Stop::NonFinite(r)) => (Exit::Stopped, GraphState::STATUS_ABORTED, r.clone()),
        Err(Stop::Lost(r)) => (Exit::Lost, GraphState::STATUS_ABORTED, r.clone()),
        Err(Stop::Refused(v, r)) => (v.exit(), GraphState::STATUS_REFUSED, r.clone()),
        Err(Stop::Output(r)) => (Exit::Failure, GraphState::STATUS_ABORTED, r.clone()),
        Err(Stop::Signal(c)) => (
            *c,
            GraphState::STATUS_ABORTED,
            format!("world stopped by signal (exit {})", c.code()),
        ),
    };
    let stop = (!reason.is_empty()).then(|| reason.clone());
    let elapsed = started.elapsed().as_secs_f64();
    let mut summary = summarize(&scenario, &settings, &world, &metrics, stop, elapsed);
    summary.rejected_commands = rejections.by_agent();
    summary.braked_steps = braked_steps;
    // A completed run whose safety objectives failed has an exit status of its own.
    let code = match (code, summary.violation()) {
        (Exit::Ok, Some(violation)) => {
            tracing::warn!("world: VIOLATED: {violation}");
            Exit::Violated
        }
        (code, _) => code,
    };
    if rejections.total() > 0 {
        tracing::warn!(
            "world: {} commands rejected: {:?}",
            rejections.total(),
            summary.rejected_commands
        );
    }
    let mut code = code;
    if let Err(e) = write_summary(&args.out, &summary) {
        tracing::error!("{e}");
        code = Exit::Failure;
    }
    let steps = world.step_index();
    let rate = if run_wall > 0.0 {
        (steps - first_step) as f64 / run_wall
    } else {
        0.0
    };
    // The mode as launch.sh's processes.json spells it (lockstep / realtime).
    let run_record = serde_json::json!({
        "mode": args.mode.to_string(),
        "processes_expected": n + 2,
        "steps": steps,
        "run_wall_seconds": run_wall,
        "steps_per_second": rate,
        "exit_code": code.code(),
        "incarnation": incarnation,
        "resumed_at_step": (incarnation > 0).then_some(first_step),
        "checkpoints": checkpoints,
        "markers": markers,
        "realtime": realtime,
        "startup": startup,
    });
    if let Err(e) = write_atomically(
        &args.out.join("world_run.json"),
        &format!("{run_record:#}\n"),
    ) {
        tracing::error!("world_run.json not written: {e}");
        code = Exit::Failure;
    }
    if let Err(e) = io.publish_graph(&world, status, &reason, &formation).await {
        tracing::warn!("final graph status not published: {e}");
    }
    match &outcome {
        Ok(()) => tracing::info!(
            "world: finished {steps} steps (t = {:.3}) in {run_wall:.2} s: {rate:.0} steps/s; objectives met \
             (errors < {OBJECTIVE_TOLERANCE:e}): {} (formation error {:.3e}, velocity spread {:.3e})",
            world.time(),
            summary.objectives_met(OBJECTIVE_TOLERANCE),
            summary.final_formation_error,
            summary.final_velocity_disagreement
        ),
        Err(_) => tracing::warn!("world: STOPPED at step {steps} (t = {:.3}): {reason}", world.time()),
    }
    io.shutdown().await;
    code
}

/// Start-up and steady rate (issue 11's benchmark): when the first step's commands were all
/// in, as seconds since the world started and as a UNIX time (launch_scripts/bench_runtime.sh
/// subtracts its launch time), and the rate of the steps after it (discovery excluded).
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

/// A run in progress: the physics, its records and the DDS side, advanced by
/// [`Run::lockstep`] or [`Run::realtime`].
struct Run<'a> {
    io: Io,
    world: World,
    recorder: Recorder,
    metrics: RunMetrics,
    /// Every agent's input, agent-major: u_i is `inputs[i * dim..(i + 1) * dim]`.
    inputs: Vec<f64>,
    formation: Vec<(usize, usize)>,
    /// What a valid command satisfies (`model.u_max`, else `agent_node::input_bound`).
    limits: Limits,
    rejections: Rejections,
    args: &'a RunArgs,
    settings: &'a RunSettings,
    /// The step whose states were published last.
    published: Option<u64>,
    /// The first step of this incarnation (0, or the checkpoint's step): its commands get the
    /// start-up timeout (the agents discover a new world first).
    first_step: u64,
    /// The accepted certificate (wire hex) for the checkpoint; empty when uncertified.
    certificate: String,
    /// A resumed world's certificate, relayed again at its start.
    relay: Option<Certificate>,
    /// The scenario file's digest, for the checkpoint.
    digest: String,
    checkpoints: CheckpointLog,
    /// When this incarnation's run began (its first step), and the last progress line.
    started: Instant,
    last_progress: Instant,
    /// When every agent's first command was in (start-up done, `world_run.json`).
    first_step_done: Option<Instant>,
    /// What the live view draws besides the world.
    scene: MarkerScene,
    marker_log: MarkerLog,
    realtime_log: RealtimeLog,
    /// What the heartbeat says (`--heartbeat`).
    pulse: Pulse,
}

/// What the real-time mode did besides stepping (`world_run.json`'s `realtime`, and
/// `summary.json`'s `braked_steps`).
#[derive(Default)]
struct RealtimeLog {
    late_steps: u64,
    /// Agent-steps that held a command older than the current step.
    stale: u64,
    /// Steps each agent was braked (an overdue command), by 0-based agent.
    braked: std::collections::BTreeMap<usize, u64>,
    stalls: u64,
    skipped_seconds: f64,
}

impl RealtimeLog {
    fn note_braked(&mut self, i: usize, k: u64) {
        let count = self.braked.entry(i).or_insert(0);
        if *count == 0 {
            tracing::warn!(
                "world: agent {} braked at step {k}: its command is overdue",
                i + 1
            );
        }
        *count += 1;
    }

    fn log(&self, steps: u64, n: usize) {
        let braked: u64 = self.braked.values().sum();
        tracing::info!(
            "world: realtime: {} of {steps} steps behind real time; {} of {} agent-steps held a \
             command older than the current step, {braked} braked (overdue); {} stalls, {:.3} s \
             skipped",
            self.late_steps,
            self.stale,
            steps * n as u64,
            self.stalls,
            self.skipped_seconds
        );
    }

    /// `summary.json`'s `braked_steps`: agent name -> steps braked.
    fn braked_steps(&self) -> std::collections::BTreeMap<String, u64> {
        self.braked
            .iter()
            .map(|(i, c)| (format!("agent_{}", i + 1), *c))
            .collect()
    }

    fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "late_steps": self.late_steps,
            "stale_agent_steps": self.stale,
            "braked_agent_steps": self.braked.values().sum::<u64>(),
            "stalls": self.stalls,
            "skipped_seconds": self.skipped_seconds,
        })
    }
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
    /// The next checkpoint's sequence number.
    sequence: u64,
    written: u64,
    seconds: f64,
}

impl CheckpointLog {
    fn report(&self) -> serde_json::Value {
        let mean_us = if self.written > 0 {
            1e6 * self.seconds / self.written as f64
        } else {
            0.0
        };
        serde_json::json!({"written": self.written, "mean_microseconds": mean_us})
    }
}

fn lost(e: impl std::fmt::Display) -> Stop {
    Stop::Lost(e.to_string())
}

/// A run log that could not be written: the error names the file (`world_node::recorder`).
fn trajectory_error(e: std::io::Error) -> Stop {
    Stop::Output(e.to_string())
}

impl<'a> Run<'a> {
    /// A new run, or the next incarnation of the one `resume` checkpointed.
    fn new(
        io: Io,
        scenario: &Scenario,
        args: &'a RunArgs,
        settings: &'a RunSettings,
        resume: Option<Resume>,
    ) -> Result<Run<'a>, world_node::SimError> {
        let (n, dim) = (scenario.n_agents(), scenario.dimension);
        let mut checkpoints = CheckpointLog {
            writer: CheckpointWriter::open(&args.out).map_err(|source| {
                world_node::SimError::Output {
                    path: args.out.join("checkpoint.*").display().to_string(),
                    source,
                }
            })?,
            sequence: 0,
            written: 0,
            seconds: 0.0,
        };
        let mut relay = None;
        let (world, recorder, metrics, rejections, incarnation, certificate) = match resume {
            Some(Resume {
                checkpoint: c,
                world,
                certificate,
            }) => {
                relay = certificate;
                let every = settings.record_every;
                let recorder = Recorder::resume(&args.out, every, c.trajectory_bytes)?;
                tracing::info!(
                    "world: incarnation {} resumes at step {} (t = {}) from checkpoint {} in {}",
                    c.incarnation + 1,
                    world.step_index(),
                    world.time(),
                    c.sequence,
                    args.out.display()
                );
                let inc = c.incarnation + 1;
                checkpoints.sequence = c.sequence + 1;
                (
                    world,
                    recorder,
                    c.metrics,
                    c.rejected_commands,
                    inc,
                    c.certificate,
                )
            }
            None => {
                let mut world = World::new(scenario, &settings.theta);
                world.set_dt(settings.dt);
                let recorder = Recorder::new(Some(&args.out), n, dim, settings.record_every)?;
                let metrics = RunMetrics::new(&world, scenario.radii.d_s, scenario.radii.r_z);
                (
                    world,
                    recorder,
                    metrics,
                    Rejections::default(),
                    0,
                    String::new(),
                )
            }
        };
        let u_max = scenario
            .u_max
            .unwrap_or_else(|| agent_node::input_bound(scenario, &settings.theta));
        tracing::info!(
            "world: commands with |u_i| > {u_max:e} are rejected ({})",
            if scenario.u_max.is_some() {
                "model.u_max"
            } else {
                "derived bound"
            }
        );
        Ok(Run {
            io,
            first_step: world.step_index(),
            world,
            recorder,
            metrics,
            inputs: vec![0.0; n * dim],
            formation: scenario.formation_edges.clone(),
            limits: Limits {
                dim,
                u_max,
                incarnation,
            },
            rejections,
            args,
            settings,
            published: None,
            relay,
            certificate,
            digest: scenario.digest.clone(),
            checkpoints,
            started: Instant::now(),
            last_progress: Instant::now(),
            first_step_done: None,
            scene: MarkerScene::new(scenario, args.markers_sensing),
            marker_log: MarkerLog::default(),
            realtime_log: RealtimeLog::default(),
            pulse: Pulse::start(args.heartbeat.clone(), "start"),
        })
    }

    /// Step 0 for everyone to see (and inspect.py) while the certificate is pending, then the
    /// certificate. A resumed world relays the certificate of its checkpoint again (latched,
    /// for agents that restart later) and publishes its step.
    async fn start(&mut self, scenario: &Scenario) -> Result<(), Stop> {
        if self.limits.incarnation > 0 {
            return self.resume().await;
        }
        self.publish_step().await?;
        self.publish_markers_if_due().await;
        self.publish_graph(GraphState::STATUS_WAITING_FOR_CERTIFICATE)
            .await?;
        let a = self.args;
        self.pulse.set(|b| b.phase = "certificate".into());
        let accepted = await_certificate(
            &mut self.io,
            scenario,
            a.allow_uncertified,
            a.certificate_timeout,
            &a.out,
        )
        .await?;
        if let Some(c) = accepted {
            self.certificate = ros::wire::to_hex(&c).map_err(lost)?;
        }
        Ok(())
    }

    async fn resume(&mut self) -> Result<(), Stop> {
        if let Some(c) = self.relay.take() {
            self.io.verdict = c.verdict.clone();
            ros::publish(&self.io.certificate, c).await.map_err(lost)?;
        }
        self.publish_step().await?;
        self.publish_markers_if_due().await;
        self.publish_graph(GraphState::STATUS_RUNNING).await
    }

    /// The live view every `--markers-every` steps (0: never).
    async fn publish_markers_if_due(&mut self) {
        let every = self.args.markers_every;
        if every > 0 && self.world.step_index().is_multiple_of(every) {
            self.publish_markers().await;
        }
    }

    /// The markers of the world now (the first of this incarnation clears the view), and
    /// the agents' frames on `/tf` (the first also `map -> world` on `/tf_static`); a sample
    /// the send window has no room for is dropped and counted, never waited for.
    async fn publish_markers(&mut self) -> MarkerArray {
        let started = Instant::now();
        let log = &mut self.marker_log;
        let first = log.attempts == 0;
        let array = markers(&self.world, &self.scene, first);
        let frames = tf::agent_transforms(&self.world);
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

    /// The final markers, when markers are on; records their size.
    async fn publish_final_markers(&mut self) {
        if self.args.markers_every > 0 {
            let array = self.publish_markers().await;
            self.marker_log.final_bytes = ros::wire::to_hex(&array).ok().map(|h| h.len() / 2);
        }
    }

    async fn publish_step(&mut self) -> Result<(), Stop> {
        let every = self.args.clock_every;
        let incarnation = self.limits.incarnation;
        self.io
            .publish_step(&self.world, every, incarnation)
            .await
            .map_err(lost)?;
        self.published = Some(self.world.step_index());
        Ok(())
    }

    /// A checkpoint every `--checkpoint-every` steps (both loops call this once per step),
    /// written before the step's states go out, so a restart from it repeats nothing the
    /// agents have not been asked. A failed write is logged; the run goes on.
    fn checkpoint_if_due(&mut self) {
        let (k, every) = (self.world.step_index(), self.args.checkpoint_every);
        if every == 0 || !k.is_multiple_of(every) {
            return;
        }
        let started = Instant::now();
        if let Err(e) = self.write_checkpoint() {
            tracing::warn!("world: checkpoint at step {k} not written: {e}");
            return;
        }
        self.checkpoints.written += 1;
        self.checkpoints.seconds += started.elapsed().as_secs_f64();
    }

    fn write_checkpoint(&mut self) -> std::io::Result<()> {
        let s = self.settings;
        let c = Checkpoint {
            version: CHECKPOINT_VERSION,
            sequence: self.checkpoints.sequence,
            scenario_digest: self.digest.clone(),
            theta: s.theta.clone(),
            dt: s.dt,
            steps: s.steps,
            record_every: s.record_every,
            incarnation: self.limits.incarnation,
            world: self.world.snapshot(),
            metrics: self.metrics.clone(),
            rejected_commands: self.rejections.clone(),
            trajectory_bytes: self.recorder.commit()?,
            certificate: self.certificate.clone(),
        };
        self.checkpoints.writer.write(&c)?;
        self.checkpoints.sequence += 1;
        Ok(())
    }

    async fn publish_graph(&mut self, status: u8) -> Result<(), Stop> {
        let (world, formation) = (&self.world, &self.formation);
        self.io
            .publish_graph(world, status, "", formation)
            .await
            .map_err(lost)
    }

    /// `/formation/graph` every `--graph-every` steps.
    async fn publish_graph_if_due(&mut self) -> Result<(), Stop> {
        let k = self.world.step_index();
        if k > 0 && k.is_multiple_of(self.args.graph_every) {
            self.publish_graph(GraphState::STATUS_RUNNING).await?;
        }
        Ok(())
    }

    /// Collects every agent's command of the current step into `inputs` (the rules are
    /// `world_node::commands::StepCommands`); rejected commands are counted, never fatal.
    async fn collect(&mut self, commands: &mut StepCommands, timeout: f64) -> Result<(), Stop> {
        commands.begin(self.world.step_index());
        self.resume_collect(commands, timeout).await
    }

    /// [`Run::collect`], and at a timeout with `grace` left: name the missing agents in the
    /// heartbeat for the supervisor (which kills and restarts them) and wait again. The
    /// commands already in for the step stay in.
    async fn collect_with_grace(
        &mut self,
        commands: &mut StepCommands,
        timeout: f64,
        grace: &mut u32,
    ) -> Result<(), Stop> {
        let mut outcome = self.collect(commands, timeout).await;
        while let Err(Stop::Lost(report)) = &outcome {
            if *grace == 0 || commands.complete() {
                break;
            }
            *grace -= 1;
            let missing: Vec<usize> = commands.missing().iter().map(|i| i + 1).collect();
            let step = self.world.step_index();
            tracing::warn!(
                "world: {report}; asking the supervisor to restart agents {missing:?} \
                 ({} more step timeouts granted)",
                *grace
            );
            let agents = missing.iter().map(|&i| i as u32).collect();
            self.pulse.set(|b| {
                b.phase = "stall".into();
                b.stalled = Some(Stalled { step, agents });
            });
            outcome = self.resume_collect(commands, timeout).await;
        }
        self.pulse.set(|b| {
            b.phase = "stepping".into();
            b.stalled = None;
        });
        outcome
    }

    /// Goes on collecting the current step (no `begin`: what is in stays in).
    async fn resume_collect(
        &mut self,
        commands: &mut StepCommands,
        timeout: f64,
    ) -> Result<(), Stop> {
        let t = self.world.time();
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(timeout);
        while !commands.complete() {
            match self.io.next_event(deadline).await {
                Err(_) => return Err(Stop::Lost(commands.missing_report(t, timeout))),
                Ok(None) => return Err(Stop::Lost("event channel closed".into())),
                Ok(Some(Event::Signal(code))) => return Err(Stop::Signal(code)),
                Ok(Some(Event::Cert(_) | Event::Recorded(_))) => {}
                Ok(Some(Event::Cmd(i, m))) => match commands.offer(i, &m) {
                    Ok(true) => {
                        tracing::trace!("world: command of agent {} for step {}", i + 1, m.step);
                        self.apply(i, &m.u)
                    }
                    Ok(false) => {}
                    Err(r) => self.reject(&r),
                },
            }
        }
        Ok(())
    }

    fn apply(&mut self, i: usize, u: &[f64]) {
        let dim = self.limits.dim;
        self.inputs[i * dim..(i + 1) * dim].copy_from_slice(u);
    }

    /// Counts a rejected command; logs the first of each agent and reason.
    fn reject(&mut self, r: &Rejection) {
        if self.rejections.count(r) {
            tracing::warn!("world: {r} (more of this agent and reason are only counted)");
        }
    }

    /// A progress line in the log every [`LINE_SECONDS`] (launch.sh shows the latest).
    fn log_progress(&mut self) {
        let k = self.world.step_index();
        if !k.is_multiple_of(64) || self.last_progress.elapsed().as_secs_f64() < LINE_SECONDS {
            return;
        }
        self.last_progress = Instant::now();
        let done = k - self.first_step;
        let total = self.settings.steps - self.first_step;
        let elapsed = self.started.elapsed().as_secs_f64();
        tracing::info!("{}", plain_line("world", "steps", done, total, elapsed));
    }

    /// One exact ZOH step with the current inputs; a non-finite input stops the run
    /// (`sender` says whose, as the mode knows it).
    fn advance(&mut self, sender: &str) -> Result<(), Stop> {
        self.log_progress();
        let (k, t) = (self.world.step_index(), self.world.time());
        self.pulse.set(|b| b.step = k);
        advance(
            &mut self.world,
            &self.inputs,
            &mut self.recorder,
            &mut self.metrics,
        )
        .map_err(|e| match e {
            StepError::NonFinite { agent } => Stop::NonFinite(format!(
                "agent {agent} {sender} a non-finite input at step {k} (t = {t})"
            )),
            StepError::Output(e) => trajectory_error(e),
        })
    }

    /// The last row: the final state and the input it would get next (as simulate).
    fn record_last(&mut self) -> Result<(), Stop> {
        self.recorder
            .record(&self.world, &self.inputs, true)
            .map_err(trajectory_error)
    }

    /// Publish step k, wait for every agent's command of step k, integrate; bit-identical to
    /// `simulate` (module docs).
    async fn lockstep(&mut self) -> Result<(), Stop> {
        let mut commands = StepCommands::new(self.world.n_agents(), self.limits);
        let mut grace = self.args.stall_grace;
        loop {
            let k = self.world.step_index();
            self.checkpoint_if_due();
            if self.published != Some(k) {
                if self.args.record && k > self.first_step {
                    self.await_recorder(k - 1).await?;
                }
                self.publish_step().await?;
                self.publish_markers_if_due().await;
                self.publish_graph_if_due().await?;
            }
            let timeout = if k == self.first_step {
                self.args.startup_timeout
            } else {
                self.args.step_timeout
            };
            self.collect_with_grace(&mut commands, timeout, &mut grace)
                .await?;
            self.note_first_step_done();
            if k == self.settings.steps {
                return self.record_last();
            }
            self.advance("computed")?;
        }
    }

    fn note_first_step_done(&mut self) {
        if self.first_step_done.is_none() {
            self.first_step_done = Some(Instant::now());
        }
    }

    /// `--record`: waits (at most `--step-timeout`) until the recorder holds step `k` and the
    /// latest graph and status samples, so that the next samples replace none it lacks
    /// (formation_record's tracker module). Commands that arrive meanwhile wait in the
    /// backlog, in their order.
    async fn await_recorder(&mut self, k: u64) -> Result<(), Stop> {
        let timeout = self.args.step_timeout;
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(timeout);
        let mut held = Vec::new();
        let outcome = loop {
            if self.io.recorder_holds(k) {
                break Ok(());
            }
            match self.io.next_event(deadline).await {
                Err(_) => {
                    break Err(Stop::Lost(format!(
                        "the recorder did not report step {k} recorded within {timeout} s"
                    )))
                }
                Ok(None) => break Err(Stop::Lost("event channel closed".into())),
                Ok(Some(Event::Signal(code))) => break Err(Stop::Signal(code)),
                Ok(Some(Event::Recorded(_))) => {}
                Ok(Some(other)) => held.push(other),
            }
        };
        for e in held.into_iter().rev() {
            self.io.backlog.push_front(e);
        }
        outcome
    }

    /// After every agent's first command, integrate at `--realtime-factor` with the latest
    /// commands held (zero-order hold); an overdue command is replaced by braking, and a
    /// world that fell behind by a stall does not catch up (`world_node::realtime`).
    async fn realtime(&mut self) -> Result<(), Stop> {
        let n = self.world.n_agents();
        let args = self.args;
        let mut first = StepCommands::new(n, self.limits);
        self.collect(&mut first, args.startup_timeout).await?;
        self.note_first_step_done();
        let period = Duration::from_secs_f64(self.settings.dt / args.realtime_factor);
        let first_step = self.world.step_index();
        let mut pace = Pace::new(
            Instant::now(),
            first_step,
            period,
            period.mul_f64(args.command_deadline.max(1) as f64),
        );
        let mut held = HeldCommands::new(n, self.limits, Instant::now(), first_step);
        let silence = Duration::from_secs_f64(args.step_timeout);
        loop {
            self.checkpoint_if_due();
            self.take_latest_commands(&mut held)?;
            let k = self.world.step_index();
            if let Some(i) = held.silent(Instant::now(), silence) {
                return Err(Stop::Lost(format!(
                    "agent {} sent no command for {} s (last for step {}, world at step {k}, t = {})",
                    i + 1,
                    args.step_timeout,
                    held.step_of(i),
                    self.world.time()
                )));
            }
            if k == self.settings.steps {
                self.record_last()?;
                self.realtime_log.log(k - first_step, n);
                return Ok(());
            }
            self.realtime_log.stale += held.older_than(k) as u64;
            self.brake_overdue(&held, k);
            self.advance("sent")?;
            // Publish the new state at once: the agents have the whole period to answer it
            // before the next step takes the latest commands.
            self.publish_step().await?;
            self.publish_markers_if_due().await;
            self.publish_graph_if_due().await?;
            let next = self.world.step_index();
            let now = Instant::now();
            if now > pace.due(next) {
                self.realtime_log.late_steps += 1;
            }
            if let Lateness::Stalled { skipped } = pace.after_step(now, next) {
                self.realtime_log.stalls = pace.stalls();
                self.realtime_log.skipped_seconds = pace.skipped().as_secs_f64();
                tracing::warn!(
                    "world: real time: {:.3} s behind at step {next} (t = {:.3}); not caught up, \
                     the run goes on at the real-time pace from here",
                    skipped.as_secs_f64(),
                    self.world.time()
                );
            }
            tokio::time::sleep_until(pace.due(next).into()).await;
        }
    }

    /// Brakes every agent whose held command is overdue at step `k` (`--command-deadline`).
    /// The heartbeat names them (the supervisor restarts an agent overdue for long).
    fn brake_overdue(&mut self, held: &HeldCommands, k: u64) {
        let dim = self.limits.dim;
        let mut late = Vec::new();
        for i in 0..self.world.n_agents() {
            if overdue(held.step_of(i), k, self.args.command_deadline) {
                let u = &mut self.inputs[i * dim..(i + 1) * dim];
                brake(self.world.velocity(i), self.args.brake_time, u);
                self.realtime_log.note_braked(i, k);
                late.push(i as u32 + 1);
            }
        }
        self.pulse.set(|b| b.overdue_agents = late);
    }

    /// Every command that arrived since the last step, held per agent (real time).
    fn take_latest_commands(&mut self, held: &mut HeldCommands) -> Result<(), Stop> {
        loop {
            match self.io.rx.try_recv() {
                Ok(Event::Cmd(i, m)) => {
                    let k = self.world.step_index();
                    match held.offer(i, &m, k, Instant::now()) {
                        Ok(true) => self.apply(i, &m.u),
                        Ok(false) => {}
                        Err(r) => self.reject(&r),
                    }
                }
                Ok(Event::Cert(_) | Event::Recorded(_)) => {}
                Ok(Event::Signal(code)) => return Err(Stop::Signal(code)),
                Err(mpsc::error::TryRecvError::Empty) => return Ok(()),
                Err(mpsc::error::TryRecvError::Disconnected) => {
                    return Err(Stop::Lost("event channel closed".into()))
                }
            }
        }
    }
}
