//! What the world does in `world_node run`, as a plain state machine: events in ([`Event`]),
//! actions out ([`Action`]). No DDS, no async, no clock: time comes with every event, so every
//! rule below is unit-tested without a network. The `world_node run` binary turns DDS samples,
//! signals and its timer into events, and actions into publications, files and log lines.
//!
//! **Phases.** Start: step 0 (or the resumed step) is published for everyone to see while the
//! certificate is pending. Certificate: nothing is integrated before a certificate with
//! `certified = true` (unless `allow_uncertified`); a refusal ends the run with its verdict's
//! exit status; commands that arrive meanwhile are kept for the first step. Collect
//! (lockstep): step k integrates once every agent's command for step k is in
//! ([`StepCommands`]), with the same function and inputs as `simulate`, so the run is
//! bit-identical to it; at a step timeout with stall grace left the heartbeat names the
//! missing agents and the world waits again. Recorder (`--record`): before step k is
//! published, wait until the recorder holds step k - 1. Real time: after every agent's first
//! command, a step is due every dt / factor ([`Pace`]) with the latest commands held
//! ([`HeldCommands`]); an overdue command is replaced by braking. Done: the final summary
//! ([`Finish`]).
//!
//! **Timeouts count from the end of the publications**: after carrying out a non-empty batch of
//! actions the shell reports [`Event::Performed`]; that is when the wait of the new phase
//! begins (and when a real-time step's lateness is measured), as when the publications were
//! awaited inline. Commands kept for a step are applied then too.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use formation_agent::Mode;
use formation_core::heartbeat::{Heartbeat, Stalled};
use formation_core::{Exit, Scenario, Verdict};
use formation_msgs::rosgraph_msgs::Clock;
use formation_msgs::{
    AgentState, Certificate, ControlInput, GraphState, NeighborSet, RobustMargin, RunStatus,
};
use formation_record::Progress;

use crate::checkpoint::{Checkpoint, CHECKPOINT_VERSION};
use crate::commands::{HeldCommands, Limits, Rejection, Rejections, StepCommands};
use crate::markers::CriticalHighlight;
use crate::metrics::RunMetrics;
use crate::progress::{plain_line, LINE_SECONDS};
use crate::realtime::{brake, overdue, Lateness, Pace};
use crate::sim::{advance_observed, summarize, Recorder, StepError, Summary, OBJECTIVE_TOLERANCE};
use crate::{messages, RunSettings, World};

/// The run's flags, as the world's logic needs them (`world_node run --help`).
#[derive(Clone, Debug)]
pub struct Config {
    pub mode: Mode,
    pub allow_uncertified: bool,
    /// Seconds for one step's commands (lockstep) or between two commands of one agent.
    pub step_timeout: f64,
    /// Lockstep: step timeouts granted per run while a supervisor restarts stalled agents.
    pub stall_grace: u32,
    /// Seconds for the incarnation's first step's commands.
    pub startup_timeout: f64,
    pub certificate_timeout: f64,
    pub realtime_factor: f64,
    /// Real time: steps behind the world after which a held command is overdue.
    pub command_deadline: u64,
    /// Real time: tau of the braking fallback u_i = -v_i / tau.
    pub brake_time: f64,
    /// Agents within this distance are in a neighbour set's prefetch list.
    pub prefetch_radius: f64,
    pub graph_every: u64,
    /// Publish the graph on `/formation/edge_events` at the first step and after every
    /// step that changed E(t) (the certifier's margin monitor follows it).
    pub edge_events: bool,
    pub clock_every: u64,
    /// 0: no markers.
    pub markers_every: u64,
    /// 0: no checkpoints.
    pub checkpoint_every: u64,
    /// Lockstep with a recorder: wait for it before each step.
    pub record: bool,
    /// The certificate's topic, for the log.
    pub certificate_topic: String,
    /// The output folder, for the log.
    pub out: PathBuf,
}

/// What a resumed world goes on from: the checkpoint of the run, its world, and the
/// certificate to relay again (None: the run was uncertified).
pub struct Resumed {
    pub checkpoint: Checkpoint,
    pub world: World,
    pub certificate: Option<Certificate>,
}

/// An input of the world. Agent ids are 0-based.
#[derive(Clone, Debug)]
pub enum Event {
    /// The node is up: publish the first step.
    Start,
    /// A sample of agent `i`'s command topic.
    Command(usize, ControlInput),
    Certificate(Certificate),
    /// The recorder's progress (`--record`).
    Recorded(Progress),
    /// SIGINT or SIGTERM: the run ends with this exit status.
    Signal(Exit),
    /// The deadline ([`WorldNode::deadline`]) passed with no other event.
    Tick,
    /// The shell carried out the actions of the last call.
    Performed,
    /// A publication failed, or the network side is gone: the run ends, lost.
    Lost(String),
    /// A robust margin of `/formation/margin` (the certifier's `--margin`).
    Margin(RobustMargin),
    /// The checkpoint of the last [`Action::WriteCheckpoint`] could not be written.
    CheckpointNotWritten,
}

/// Log levels of [`Action::Log`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Error,
}

/// What the world asks its shell to do, in order.
#[derive(Clone, Debug)]
pub enum Action {
    /// Every agent's neighbour set and state (in that order, agent by agent), and `/clock`.
    PublishStep {
        sets: Vec<NeighborSet>,
        states: Vec<AgentState>,
        clock: Option<Clock>,
    },
    /// `/formation/status` (when it changed) and then `/formation/graph`.
    PublishGraph {
        status: Option<RunStatus>,
        graph: GraphState,
    },
    /// `/formation/edge_events` (`Config::edge_events`): E(t) changed in the step before,
    /// or the incarnation starts.
    PublishEdgeEvent(GraphState),
    /// Relay the certificate (latched). The agents take it from the world only (they do
    /// not discover the certifier: `formation_ros::Peers`), so a failure ends the run.
    RelayCertificate {
        certificate: Box<Certificate>,
    },
    /// Write the certificate's report to `OUT/certificate.json` (after the relay).
    WriteCertificateReport(String),
    /// The live view of the world as it is now ([`WorldNode::world`]); `last` at the end.
    PublishMarkers {
        last: bool,
    },
    WriteCheckpoint {
        step: u64,
        checkpoint: Box<Checkpoint>,
    },
    /// The run is over: no checkpoint is left to resume.
    RemoveCheckpoints,
    /// What the heartbeat says from now on (its `seq` is the shell's).
    Heartbeat(Heartbeat),
    Log(Level, String),
    /// Write the summary and the run record, publish `graph`, log `closing`, exit.
    Finish(Box<Finish>),
}

/// The end of a run.
#[derive(Clone, Debug)]
pub struct Finish {
    /// The exit status before the output files are written (their failure makes it 1).
    pub code: Exit,
    pub summary: Summary,
    /// The final status (`/formation/status` when it changed) and graph.
    pub status: Option<RunStatus>,
    pub graph: GraphState,
    pub record: RunRecord,
    /// The last log line: finished, or stopped and why.
    pub closing: (Level, String),
}

/// `world_run.json`'s figures of the world's logic (the shell adds its own).
#[derive(Clone, Debug)]
pub struct RunRecord {
    pub mode: Mode,
    pub processes_expected: usize,
    pub steps: u64,
    pub run_wall_seconds: f64,
    pub steps_per_second: f64,
    pub incarnation: u32,
    /// The incarnation's first step.
    pub first_step: u64,
    pub realtime: Option<serde_json::Value>,
    /// When every agent's first command was in.
    pub first_step_done: Option<Instant>,
}

/// Why a run ended early.
#[derive(Clone, Debug)]
enum Stop {
    NonFinite(String),
    Lost(String),
    /// The certificate's verdict (refuted or inconclusive) and the refusal in one line.
    Refused(Verdict, String),
    Signal(Exit),
    /// An output file could not be written (a full disk): the message names it.
    Output(String),
}

/// Where the run is. A deadline of `None` is armed at the next [`Event::Performed`].
enum Phase {
    Start,
    Certificate {
        deadline: Option<Instant>,
    },
    /// Collecting the current step's commands within `timeout` seconds.
    Collect {
        deadline: Option<Instant>,
        timeout: f64,
    },
    /// Before publishing the current step: until the recorder holds `step`.
    Recorder {
        step: u64,
        deadline: Option<Instant>,
    },
    Realtime {
        held: HeldCommands,
        pace: Pace,
        due: Option<Instant>,
    },
    Done,
}

/// The world's logic of one incarnation.
pub struct WorldNode {
    config: Config,
    scenario: Scenario,
    settings: RunSettings,
    world: World,
    recorder: Recorder,
    metrics: RunMetrics,
    /// Every agent's input, agent-major: u_i is `inputs[i * dim..(i + 1) * dim]`.
    inputs: Vec<f64>,
    /// What a valid command satisfies (`model.u_max`, else `formation_agent::input_bound`).
    limits: Limits,
    rejections: Rejections,
    commands: StepCommands,
    phase: Phase,
    /// Step timeouts left (`stall_grace`).
    grace: u32,
    /// The first step of this incarnation: its commands get the start-up timeout.
    first_step: u64,
    /// The step whose states were published last.
    published: Option<u64>,
    /// Commands that came while the world waited (certificate, recorder), in order: applied
    /// once it collects.
    backlog: VecDeque<(usize, ControlInput)>,
    /// The accepted certificate (wire hex) for the checkpoints; empty when uncertified.
    certificate: String,
    /// A resumed world's certificate, relayed again at its start.
    relay: Option<Certificate>,
    /// The certificate's verdict once it arrived (RunStatus.verdict).
    verdict: String,
    last_status: Option<u8>,
    /// The robust margins read on `/formation/margin` (`--edge-events`): the smallest
    /// certified bound and its time, whether one was not proven positive, and whether the
    /// status published says so.
    margins: MarginWatch,
    /// The steps of the latest graph and status published, and the recorder's progress.
    graph_published: Option<u64>,
    status_published: Option<u64>,
    recorded: Progress,
    /// The next checkpoint's sequence number.
    sequence: u64,
    within: Vec<usize>,
    /// When the process started, when stepping began, the last progress line.
    started: Instant,
    run_started: Option<Instant>,
    last_progress: Instant,
    first_step_done: Option<Instant>,
    realtime_log: RealtimeLog,
    beat: Heartbeat,
    beat_changed: bool,
    /// Log lines of the start ([`Event::Start`]).
    greeting: Vec<String>,
}

impl WorldNode {
    /// The world of `scenario` with `settings` writing its logs with `recorder`: step 0 of
    /// a new run, or the next incarnation of a `resumed` one (then `recorder` goes on from
    /// its checkpoint). `started` is when the process started (the summary's wall time).
    pub fn new(
        scenario: &Scenario,
        settings: &RunSettings,
        config: Config,
        recorder: Recorder,
        resumed: Option<Resumed>,
        started: Instant,
    ) -> WorldNode {
        let (n, dim) = (scenario.n_agents(), scenario.dimension);
        let mut greeting = Vec::new();
        let (world, recorder, metrics, rejections, incarnation, certificate, relay, sequence) =
            match resumed {
                Some(Resumed {
                    checkpoint: c,
                    world,
                    certificate,
                }) => {
                    greeting.push(format!(
                        "world: incarnation {} resumes at step {} (t = {}) from checkpoint {} in {}",
                        c.incarnation + 1,
                        world.step_index(),
                        world.time(),
                        c.sequence,
                        config.out.display()
                    ));
                    let (inc, seq) = (c.incarnation + 1, c.sequence + 1);
                    let (m, r, hex) = (c.metrics, c.rejected_commands, c.certificate);
                    (world, recorder, m, r, inc, hex, certificate, seq)
                }
                None => {
                    let mut world = World::new(scenario, &settings.theta);
                    world.set_dt(settings.dt);
                    let metrics = RunMetrics::new(&world, scenario.radii.d_s, scenario.radii.r_z);
                    let r = Rejections::default();
                    (world, recorder, metrics, r, 0, String::new(), None, 0)
                }
            };
        let u_max = scenario
            .u_max
            .unwrap_or_else(|| formation_agent::input_bound(scenario, &settings.theta));
        let source = if scenario.u_max.is_some() {
            "model.u_max"
        } else {
            "derived bound"
        };
        greeting.push(format!(
            "world: commands with |u_i| > {u_max:e} are rejected ({source})"
        ));
        greeting.push(format!(
            "world: {n} agents, {} steps of dt = {}, mode {}, theta = {:?}",
            settings.steps, settings.dt, config.mode, settings.theta
        ));
        let limits = Limits {
            dim,
            u_max,
            incarnation,
        };
        WorldNode {
            grace: config.stall_grace,
            config,
            scenario: scenario.clone(),
            settings: settings.clone(),
            first_step: world.step_index(),
            world,
            recorder,
            metrics,
            inputs: vec![0.0; n * dim],
            limits,
            rejections,
            commands: StepCommands::new(n, limits),
            phase: Phase::Start,
            published: None,
            backlog: VecDeque::new(),
            certificate,
            relay,
            verdict: String::new(),
            last_status: None,
            margins: MarginWatch::default(),
            graph_published: None,
            status_published: None,
            recorded: Progress::default(),
            sequence,
            within: Vec::new(),
            started,
            run_started: None,
            last_progress: started,
            first_step_done: None,
            realtime_log: RealtimeLog::default(),
            beat: Heartbeat {
                phase: "start".into(),
                ..Heartbeat::default()
            },
            beat_changed: false,
            greeting,
        }
    }

    /// The world as it is now (what [`Action::PublishMarkers`] draws).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The critical links of the latest robust margin read (`/formation/margin`), if any.
    pub fn critical_links(&self) -> Option<&CriticalHighlight> {
        self.margins.latest.as_ref().map(|(_, links)| links)
    }

    /// The world's incarnation (0, one more after each resume).
    pub fn incarnation(&self) -> u32 {
        self.limits.incarnation
    }

    /// Whether the run is over ([`Action::Finish`] was given).
    pub fn finished(&self) -> bool {
        matches!(self.phase, Phase::Done)
    }

    /// When to report [`Event::Tick`] if nothing else happens (None: wait for events).
    pub fn deadline(&self) -> Option<Instant> {
        match &self.phase {
            Phase::Certificate { deadline }
            | Phase::Collect { deadline, .. }
            | Phase::Recorder { deadline, .. } => *deadline,
            Phase::Realtime { due, .. } => *due,
            Phase::Start | Phase::Done => None,
        }
    }

    /// Handles one input at `now`; returns what to do, in order.
    pub fn handle(&mut self, now: Instant, event: Event) -> Vec<Action> {
        let mut out = Vec::new();
        if let Event::Recorded(p) = &event {
            self.recorded = *p;
        }
        if !self.finished() {
            if let Err(stop) = self.on_event(now, event, &mut out) {
                self.finish(now, Err(stop), &mut out);
            }
        }
        self.flush_beat(&mut out);
        if out.is_empty() && self.deadline().is_none() {
            // Nothing for the shell to perform: a new wait begins now.
            if let Err(stop) = self.arm(now, &mut out) {
                self.finish(now, Err(stop), &mut out);
            }
            self.flush_beat(&mut out);
        }
        out
    }

    fn on_event(&mut self, now: Instant, event: Event, out: &mut Vec<Action>) -> Result<(), Stop> {
        match event {
            Event::Start => self.start(now, out),
            Event::Signal(code) => Err(Stop::Signal(code)),
            Event::Lost(why) => Err(Stop::Lost(why)),
            Event::CheckpointNotWritten => {
                self.sequence -= 1;
                Ok(())
            }
            Event::Performed => self.arm(now, out),
            Event::Tick if self.deadline().is_some_and(|d| now >= d) => self.on_deadline(now, out),
            Event::Tick | Event::Recorded(_) if !matches!(self.phase, Phase::Recorder { .. }) => {
                Ok(())
            }
            Event::Tick | Event::Recorded(_) => self.release_recorder(out),
            Event::Certificate(c) => match self.phase {
                Phase::Certificate { .. } => self.on_certificate(now, c, out),
                _ => Ok(()),
            },
            Event::Command(i, m) => self.on_command(now, i, m, out),
            Event::Margin(m) => {
                self.on_margin(&m, out);
                Ok(())
            }
        }
    }

    /// Step 0 for everyone to see (and inspect.py) while the certificate is pending. A
    /// resumed world relays the certificate of its checkpoint again (latched, for agents
    /// that restart later), publishes its step and goes on.
    fn start(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        for line in std::mem::take(&mut self.greeting) {
            out.push(Action::Log(Level::Info, line));
        }
        if let Some(c) = self.relay.take() {
            self.verdict = c.verdict.clone();
            out.push(Action::RelayCertificate {
                certificate: Box::new(c),
            });
        }
        let resumed = self.limits.incarnation > 0;
        self.publish_step(out);
        self.publish_markers_if_due(out);
        self.publish_edge_event(out);
        if resumed {
            self.publish_graph(GraphState::STATUS_RUNNING, "", out);
            return self.begin_run(now, out);
        }
        self.publish_graph(GraphState::STATUS_WAITING_FOR_CERTIFICATE, "", out);
        self.set_beat(|b| b.phase = "certificate".into());
        if self.config.allow_uncertified {
            return self.begin_run(now, out);
        }
        out.push(Action::Log(
            Level::Info,
            format!(
                "world: waiting for the connectivity certificate on {}",
                self.config.certificate_topic
            ),
        ));
        self.phase = Phase::Certificate { deadline: None };
        Ok(())
    }

    /// A certificate while waiting for one: one for another scenario is ignored; any other is
    /// relayed (the agents hear the verdict from the world only), then a refusal ends the run
    /// with its verdict and an accepted one begins it.
    fn on_certificate(
        &mut self,
        now: Instant,
        c: Certificate,
        out: &mut Vec<Action>,
    ) -> Result<(), Stop> {
        if let Some(why) = self.scenario.foreign_certificate(&c.scenario_digest) {
            let line = format!("world: ignored a certificate for '{}': {why}", c.scenario);
            out.push(Action::Log(Level::Warn, line));
            return Ok(());
        }
        self.verdict = c.verdict.clone();
        let report = c.report_json.clone();
        out.push(Action::RelayCertificate {
            certificate: Box::new(c.clone()),
        });
        // After the relay: launch.sh takes this file for "the world has its certificate".
        out.push(Action::WriteCertificateReport(report));
        if !c.certified {
            let verdict = Verdict::of_refusal(&c.verdict);
            return Err(Stop::Refused(verdict, refusal_text(&c)));
        }
        out.push(Action::Log(
            Level::Info,
            format!(
                "world: certificate received: {} (c* = {}, lambda_2 >= {})",
                c.verdict, c.c_star, c.lambda2_lower_bound
            ),
        ));
        self.certificate = wire_hex(&c).map_err(Stop::Lost)?;
        self.begin_run(now, out)
    }

    /// Stepping begins: lockstep goes to the first step's collection; real time collects
    /// every agent's first command first.
    fn begin_run(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        self.set_beat(|b| b.phase = "stepping".into());
        self.run_started = Some(now);
        match self.config.mode {
            Mode::Lockstep => self.enter_step(out),
            Mode::Realtime => {
                self.begin_collect();
                Ok(())
            }
        }
    }

    /// Lockstep, at the current step k: a checkpoint when due; then (unless step k is out
    /// already) wait for the recorder to hold step k - 1, publish step k, collect it.
    fn enter_step(&mut self, out: &mut Vec<Action>) -> Result<(), Stop> {
        self.checkpoint_if_due(out);
        let k = self.world.step_index();
        if self.published != Some(k) {
            if self.config.record && k > self.first_step && !self.recorder_holds(k - 1) {
                self.phase = Phase::Recorder {
                    step: k - 1,
                    deadline: None,
                };
                return Ok(());
            }
            self.publish_current(out);
        }
        self.begin_collect();
        Ok(())
    }

    /// The current step's states, markers and graph, each when due.
    fn publish_current(&mut self, out: &mut Vec<Action>) {
        self.publish_step(out);
        self.publish_markers_if_due(out);
        let k = self.world.step_index();
        if k > 0 && k.is_multiple_of(self.config.graph_every) {
            self.publish_graph(GraphState::STATUS_RUNNING, "", out);
        }
    }

    fn begin_collect(&mut self) {
        let k = self.world.step_index();
        self.commands.begin(k);
        let timeout = if k == self.first_step {
            self.config.startup_timeout
        } else {
            self.config.step_timeout
        };
        self.phase = Phase::Collect {
            deadline: None,
            timeout,
        };
    }

    /// After the shell performed a batch: the new phase's wait begins now; commands kept
    /// for the step are applied; a real-time step's lateness is measured.
    fn arm(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        let step_timeout = self.config.step_timeout;
        match &mut self.phase {
            Phase::Certificate { deadline: d @ None } => {
                *d = Some(now + seconds(self.config.certificate_timeout));
            }
            Phase::Recorder {
                deadline: d @ None, ..
            } => *d = Some(now + seconds(step_timeout)),
            Phase::Collect {
                deadline: d @ None,
                timeout,
            } => {
                *d = Some(now + seconds(*timeout));
                self.replay_backlog(now, out)?;
            }
            Phase::Realtime {
                pace,
                due: d @ None,
                ..
            } => {
                let next = self.world.step_index();
                if now > pace.due(next) {
                    self.realtime_log.late_steps += 1;
                }
                if let Lateness::Stalled { skipped } = pace.after_step(now, next) {
                    self.realtime_log.stalls = pace.stalls();
                    self.realtime_log.skipped_seconds = pace.skipped().as_secs_f64();
                    out.push(Action::Log(
                        Level::Warn,
                        format!(
                            "world: real time: {:.3} s behind at step {next} (t = {:.3}); not \
                             caught up, the run goes on at the real-time pace from here",
                            skipped.as_secs_f64(),
                            self.world.time()
                        ),
                    ));
                }
                *d = Some(pace.due(next));
            }
            _ => {}
        }
        Ok(())
    }

    /// The commands kept for the step, in their order, while the world collects (a step
    /// they complete ends the replay: the rest waits for the next step's collection).
    fn replay_backlog(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        while matches!(
            self.phase,
            Phase::Collect {
                deadline: Some(_),
                ..
            }
        ) {
            let Some((i, m)) = self.backlog.pop_front() else {
                break;
            };
            self.on_command(now, i, m, out)?;
        }
        Ok(())
    }

    fn on_deadline(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        match &self.phase {
            Phase::Certificate { .. } => Err(Stop::Lost(format!(
                "no certificate arrived on {} within {} s",
                self.config.certificate_topic, self.config.certificate_timeout
            ))),
            Phase::Recorder { step, .. } => Err(Stop::Lost(format!(
                "the recorder did not report step {step} recorded within {} s",
                self.config.step_timeout
            ))),
            &Phase::Collect { timeout, .. } => self.step_timed_out(now, timeout, out),
            Phase::Realtime { .. } => self.realtime_step(now, out),
            Phase::Start | Phase::Done => Ok(()),
        }
    }

    /// A lockstep step timeout: with grace left, name the missing agents in the heartbeat
    /// for the supervisor (which kills and restarts them) and wait again, keeping the
    /// commands already in; else the run ends, naming them.
    fn step_timed_out(
        &mut self,
        now: Instant,
        timeout: f64,
        out: &mut Vec<Action>,
    ) -> Result<(), Stop> {
        let report = self.commands.missing_report(self.world.time(), timeout);
        if self.config.mode != Mode::Lockstep || self.grace == 0 {
            return Err(Stop::Lost(report));
        }
        self.grace -= 1;
        let missing: Vec<usize> = self.commands.missing().iter().map(|i| i + 1).collect();
        out.push(Action::Log(
            Level::Warn,
            format!(
                "world: {report}; asking the supervisor to restart agents {missing:?} \
                 ({} more step timeouts granted)",
                self.grace
            ),
        ));
        let step = self.world.step_index();
        let agents = missing.iter().map(|&i| i as u32).collect();
        self.set_beat(|b| {
            b.phase = "stall".into();
            b.stalled = Some(Stalled { step, agents });
        });
        self.phase = Phase::Collect {
            deadline: Some(now + seconds(timeout)),
            timeout,
        };
        Ok(())
    }

    /// `--record`: the recorder's progress, or a tick, while waiting for it.
    fn release_recorder(&mut self, out: &mut Vec<Action>) -> Result<(), Stop> {
        let Phase::Recorder { step, .. } = self.phase else {
            return Ok(());
        };
        if !self.recorder_holds(step) {
            return Ok(());
        }
        self.publish_current(out);
        self.begin_collect();
        Ok(())
    }

    /// Whether the recorder holds step `k` and the latest graph and status samples, so that
    /// the next samples replace none it lacks (formation_record's tracker module).
    fn recorder_holds(&self, k: u64) -> bool {
        let (graph, status) = (self.graph_published, self.status_published);
        self.recorded.covers(k, graph, status)
    }

    fn on_command(
        &mut self,
        now: Instant,
        i: usize,
        m: ControlInput,
        out: &mut Vec<Action>,
    ) -> Result<(), Stop> {
        if i >= self.world.n_agents() {
            return Ok(());
        }
        match &mut self.phase {
            Phase::Certificate { .. } | Phase::Recorder { .. } | Phase::Start => {
                self.backlog.push_back((i, m));
                Ok(())
            }
            Phase::Collect { deadline: None, .. } => {
                self.backlog.push_back((i, m));
                Ok(())
            }
            Phase::Collect { .. } => {
                match self.commands.offer(i, &m) {
                    Ok(true) => self.apply(i, &m.u),
                    Ok(false) => {}
                    Err(r) => self.reject(&r, out),
                }
                if self.commands.complete() {
                    return self.step_collected(now, out);
                }
                Ok(())
            }
            Phase::Realtime { held, .. } => {
                match held.offer(i, &m, self.world.step_index(), now) {
                    Ok(true) => self.apply(i, &m.u),
                    Ok(false) => {}
                    Err(r) => self.reject(&r, out),
                }
                Ok(())
            }
            Phase::Done => Ok(()),
        }
    }

    /// Every command of the current step is in: lockstep integrates (or ends at the last
    /// step, which the agents answer too: the trajectory's last row, as in `simulate`); real
    /// time begins its pace.
    fn step_collected(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        self.set_beat(|b| {
            b.phase = "stepping".into();
            b.stalled = None;
        });
        self.first_step_done.get_or_insert(now);
        let k = self.world.step_index();
        if self.config.mode == Mode::Realtime {
            return self.begin_realtime(now, out);
        }
        if k == self.settings.steps {
            self.record_last()?;
            self.finish(now, Ok(()), out);
            return Ok(());
        }
        self.advance(now, "computed", out)?;
        self.enter_step(out)
    }

    fn begin_realtime(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        let n = self.world.n_agents();
        let period = seconds(self.settings.dt / self.config.realtime_factor);
        let k = self.world.step_index();
        let max_lag = period.mul_f64(self.config.command_deadline.max(1) as f64);
        self.phase = Phase::Realtime {
            held: HeldCommands::new(n, self.limits, now, k),
            pace: Pace::new(now, k, period, max_lag),
            due: Some(now),
        };
        self.realtime_step(now, out)
    }

    /// One real-time step: a silent agent ends the run; at the last step the run ends; an
    /// overdue command is replaced by braking; integrate and publish the new state at once
    /// (the agents have the whole period to answer it).
    fn realtime_step(&mut self, now: Instant, out: &mut Vec<Action>) -> Result<(), Stop> {
        self.checkpoint_if_due(out);
        let k = self.world.step_index();
        let Phase::Realtime { held, due, .. } = &mut self.phase else {
            return Ok(());
        };
        *due = None;
        let silence = seconds(self.config.step_timeout);
        if let Some(i) = held.silent(now, silence) {
            return Err(Stop::Lost(format!(
                "agent {} sent no command for {} s (last for step {}, world at step {k}, t = {})",
                i + 1,
                self.config.step_timeout,
                held.step_of(i),
                self.world.time()
            )));
        }
        if k == self.settings.steps {
            self.record_last()?;
            let line = self
                .realtime_log
                .line(k - self.first_step, self.world.n_agents());
            out.push(Action::Log(Level::Info, line));
            self.finish(now, Ok(()), out);
            return Ok(());
        }
        self.realtime_log.stale += held.older_than(k) as u64;
        let late: Vec<usize> = (0..self.world.n_agents())
            .filter(|&i| overdue(held.step_of(i), k, self.config.command_deadline))
            .collect();
        self.brake(&late, k, out);
        self.advance(now, "sent", out)?;
        self.publish_current(out);
        Ok(())
    }

    /// Brakes the agents in `late` (0-based) at step `k` (`command_deadline`). The heartbeat
    /// names them (the supervisor restarts an agent overdue for long).
    fn brake(&mut self, late: &[usize], k: u64, out: &mut Vec<Action>) {
        let dim = self.limits.dim;
        for &i in late {
            let u = &mut self.inputs[i * dim..(i + 1) * dim];
            brake(self.world.velocity(i), self.config.brake_time, u);
            if self.realtime_log.note_braked(i) {
                out.push(Action::Log(
                    Level::Warn,
                    format!(
                        "world: agent {} braked at step {k}: its command is overdue",
                        i + 1
                    ),
                ));
            }
        }
        let ids: Vec<u32> = late.iter().map(|&i| i as u32 + 1).collect();
        if self.beat.overdue_agents != ids {
            self.set_beat(|b| b.overdue_agents = ids);
        }
    }

    fn apply(&mut self, i: usize, u: &[f64]) {
        let dim = self.limits.dim;
        self.inputs[i * dim..(i + 1) * dim].copy_from_slice(u);
    }

    /// Counts a rejected command; logs the first of each agent and reason.
    fn reject(&mut self, r: &Rejection, out: &mut Vec<Action>) {
        if self.rejections.count(r) {
            out.push(Action::Log(
                Level::Warn,
                format!("world: {r} (more of this agent and reason are only counted)"),
            ));
        }
    }

    /// One exact ZOH step with the current inputs, as `simulate` takes it; a non-finite
    /// input stops the run (`sender` says whose, as the mode knows it).
    fn advance(&mut self, now: Instant, sender: &str, out: &mut Vec<Action>) -> Result<(), Stop> {
        self.log_progress(now, out);
        let (k, t) = (self.world.step_index(), self.world.time());
        self.set_beat(|b| b.step = k);
        let (world, recorder) = (&mut self.world, &mut self.recorder);
        let changes = advance_observed(world, &self.inputs, recorder, &mut self.metrics).map_err(
            |e| match e {
                StepError::NonFinite { agent } => Stop::NonFinite(format!(
                    "agent {agent} {sender} a non-finite input at step {k} (t = {t})"
                )),
                StepError::Output(e) => Stop::Output(e.to_string()),
            },
        )?;
        if !changes.is_empty() {
            self.publish_edge_event(out);
        }
        Ok(())
    }

    /// A margin of `/formation/margin`: kept for the summary; one not proven positive is a
    /// warning, and the first one flags the status (republished at once).
    fn on_margin(&mut self, m: &RobustMargin, out: &mut Vec<Action>) {
        if !self.margins.observe(m) {
            return;
        }
        out.push(Action::Log(
            Level::Warn,
            format!(
                "world: the robust margin of the graph of step {} (t = {}) is not proven positive (lower bound {}, {}): the theory's assumptions failed",
                m.step, m.t, m.lower, m.method
            ),
        ));
        if !self.margins.flagged {
            let status = self.last_status.unwrap_or(GraphState::STATUS_RUNNING);
            self.publish_graph(status, "", out);
        }
    }

    /// The current graph on `/formation/edge_events`, when asked for.
    fn publish_edge_event(&self, out: &mut Vec<Action>) {
        if self.config.edge_events {
            let formation = &self.scenario.formation_edges;
            let status = GraphState::STATUS_RUNNING;
            let g = messages::graph_state(&self.world, status, "", formation);
            out.push(Action::PublishEdgeEvent(g));
        }
    }

    /// The last row: the final state and the input it would get next (as simulate).
    fn record_last(&mut self) -> Result<(), Stop> {
        let (world, inputs) = (&self.world, &self.inputs);
        self.recorder
            .record(world, inputs, true)
            .map_err(|e| Stop::Output(e.to_string()))
    }

    /// A progress line in the log every [`LINE_SECONDS`] (launch.sh shows the latest).
    fn log_progress(&mut self, now: Instant, out: &mut Vec<Action>) {
        let k = self.world.step_index();
        let since = now.saturating_duration_since(self.last_progress);
        if !k.is_multiple_of(64) || since.as_secs_f64() < LINE_SECONDS {
            return;
        }
        self.last_progress = now;
        let done = k - self.first_step;
        let total = self.settings.steps - self.first_step;
        let elapsed = self.run_seconds(now);
        let line = plain_line("world", "steps", done, total, elapsed);
        out.push(Action::Log(Level::Info, line));
    }

    fn run_seconds(&self, now: Instant) -> f64 {
        self.run_started
            .map_or(0.0, |s| now.saturating_duration_since(s).as_secs_f64())
    }

    /// A checkpoint every `checkpoint_every` steps, taken before the step's states go out,
    /// so a restart from it repeats nothing the agents have not been asked. One that cannot
    /// be taken is logged; the run goes on.
    fn checkpoint_if_due(&mut self, out: &mut Vec<Action>) {
        let (k, every) = (self.world.step_index(), self.config.checkpoint_every);
        if every == 0 || !k.is_multiple_of(every) {
            return;
        }
        let trajectory_bytes = match self.recorder.commit() {
            Ok(bytes) => bytes,
            Err(e) => {
                let line = format!("world: checkpoint at step {k} not written: {e}");
                out.push(Action::Log(Level::Warn, line));
                return;
            }
        };
        let s = &self.settings;
        let checkpoint = Checkpoint {
            version: CHECKPOINT_VERSION,
            sequence: self.sequence,
            scenario_digest: self.scenario.digest.clone(),
            theta: s.theta.clone(),
            dt: s.dt,
            steps: s.steps,
            record_every: s.record_every,
            incarnation: self.limits.incarnation,
            world: self.world.snapshot(),
            metrics: self.metrics.clone(),
            rejected_commands: self.rejections.clone(),
            trajectory_bytes,
            certificate: self.certificate.clone(),
        };
        self.sequence += 1;
        out.push(Action::WriteCheckpoint {
            step: k,
            checkpoint: Box::new(checkpoint),
        });
    }

    /// Every agent's state and neighbour set at the current step (neighbour set first: the
    /// agent then knows whose states to wait for), and `/clock` every `clock_every` steps.
    fn publish_step(&mut self, out: &mut Vec<Action>) {
        let (world, inc) = (&self.world, self.limits.incarnation);
        let n = world.n_agents();
        let radius = self.config.prefetch_radius;
        let sets = (0..n)
            .map(|i| messages::neighbor_set(world, i, radius, inc, &mut self.within))
            .collect();
        let states = (0..n)
            .map(|i| messages::agent_state(world, i, inc))
            .collect();
        let k = world.step_index();
        let clock = k
            .is_multiple_of(self.config.clock_every)
            .then(|| messages::clock(world.time()));
        out.push(Action::PublishStep {
            sets,
            states,
            clock,
        });
        self.published = Some(k);
    }

    fn publish_markers_if_due(&self, out: &mut Vec<Action>) {
        let every = self.config.markers_every;
        if every > 0 && self.world.step_index().is_multiple_of(every) {
            out.push(Action::PublishMarkers { last: false });
        }
    }

    /// `/formation/graph`, and `/formation/status` when the status changed.
    fn publish_graph(&mut self, status: u8, reason: &str, out: &mut Vec<Action>) {
        let (graph, status) = self.graph_message(status, reason);
        out.push(Action::PublishGraph { status, graph });
    }

    fn graph_message(&mut self, status: u8, reason: &str) -> (GraphState, Option<RunStatus>) {
        let formation = &self.scenario.formation_edges;
        let g = messages::graph_state(&self.world, status, reason, formation);
        let mut run_status = None;
        let alarm = self.margins.not_positive;
        if self.last_status != Some(status) || self.margins.flagged != alarm {
            run_status = Some(messages::run_status(&g, &self.verdict, alarm));
            self.margins.flagged = alarm;
            self.last_status = Some(status);
            self.status_published = Some(g.step);
        }
        self.graph_published = Some(g.step);
        (g, run_status)
    }

    fn set_beat(&mut self, change: impl FnOnce(&mut Heartbeat)) {
        change(&mut self.beat);
        self.beat_changed = true;
    }

    fn flush_beat(&mut self, out: &mut Vec<Action>) {
        if std::mem::take(&mut self.beat_changed) {
            out.push(Action::Heartbeat(self.beat.clone()));
        }
    }

    /// The end, whatever ended the run: final markers, no checkpoint left, the logs closed,
    /// the exit status, the summary and the final status.
    fn finish(&mut self, now: Instant, outcome: Result<(), Stop>, out: &mut Vec<Action>) {
        self.phase = Phase::Done;
        let run_wall = self.run_seconds(now);
        self.set_beat(|b| {
            b.phase = "final".into();
            b.overdue_agents.clear();
        });
        self.flush_beat(out);
        if self.config.markers_every > 0 {
            out.push(Action::PublishMarkers { last: true });
        }
        out.push(Action::RemoveCheckpoints);
        // The last rows not written is an output failure of the run, whatever else ended it.
        let outcome = match (outcome, self.recorder.finish()) {
            (Ok(()), Err(e)) => Err(Stop::Output(e.to_string())),
            (outcome, Err(e)) => {
                out.push(Action::Log(Level::Error, e.to_string()));
                outcome
            }
            (outcome, Ok(())) => outcome,
        };
        let (code, status, reason) = ending(&outcome);
        let stop = (!reason.is_empty()).then(|| reason.clone());
        let elapsed = now.saturating_duration_since(self.started).as_secs_f64();
        let (s, w) = (&self.scenario, &self.world);
        let mut summary = summarize(s, &self.settings, w, &self.metrics, stop, elapsed);
        summary.rejected_commands = self.rejections.by_agent();
        summary.braked_steps = self.realtime_log.braked_steps();
        if self.config.edge_events {
            self.margins.fill(&mut summary);
        }
        // A completed run whose safety objectives failed has an exit status of its own.
        let code = match (code, summary.violation()) {
            (Exit::Ok, Some(violation)) => {
                out.push(Action::Log(
                    Level::Warn,
                    format!("world: VIOLATED: {violation}"),
                ));
                Exit::Violated
            }
            (code, _) => code,
        };
        if self.rejections.total() > 0 {
            out.push(Action::Log(
                Level::Warn,
                format!(
                    "world: {} commands rejected: {:?}",
                    self.rejections.total(),
                    summary.rejected_commands
                ),
            ));
        }
        let steps = self.world.step_index();
        let done = steps - self.first_step;
        let rate = if run_wall > 0.0 {
            done as f64 / run_wall
        } else {
            0.0
        };
        let closing = self.closing_line(&outcome, &summary, &reason, run_wall, rate);
        let (graph, status) = self.graph_message(status, &reason);
        let record = RunRecord {
            mode: self.config.mode,
            processes_expected: self.world.n_agents() + 2,
            steps,
            run_wall_seconds: run_wall,
            steps_per_second: rate,
            incarnation: self.limits.incarnation,
            first_step: self.first_step,
            realtime: (self.config.mode == Mode::Realtime).then(|| self.realtime_log.report()),
            first_step_done: self.first_step_done,
        };
        out.push(Action::Finish(Box::new(Finish {
            code,
            summary,
            status,
            graph,
            record,
            closing,
        })));
    }

    fn closing_line(
        &self,
        outcome: &Result<(), Stop>,
        summary: &Summary,
        reason: &str,
        run_wall: f64,
        rate: f64,
    ) -> (Level, String) {
        let (steps, t) = (self.world.step_index(), self.world.time());
        match outcome {
            Ok(()) => (
                Level::Info,
                format!(
                    "world: finished {steps} steps (t = {t:.3}) in {run_wall:.2} s: {rate:.0} \
                     steps/s; objectives met (errors < {OBJECTIVE_TOLERANCE:e}): {} (formation \
                     error {:.3e}, velocity spread {:.3e})",
                    summary.objectives_met(OBJECTIVE_TOLERANCE),
                    summary.final_formation_error,
                    summary.final_velocity_disagreement
                ),
            ),
            Err(_) => (
                Level::Warn,
                format!("world: STOPPED at step {steps} (t = {t:.3}): {reason}"),
            ),
        }
    }
}

/// The exit status, the final graph status and the reason of a run's end.
fn ending(outcome: &Result<(), Stop>) -> (Exit, u8, String) {
    match outcome {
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
    }
}

fn seconds(s: f64) -> Duration {
    Duration::from_secs_f64(s)
}

/// The certificate as the checkpoint keeps it: its CDR bytes (as on the wire), hex.
fn wire_hex(c: &Certificate) -> Result<String, String> {
    let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(c).map_err(|e| e.to_string())?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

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

/// What the real-time mode did besides stepping (`world_run.json`'s `realtime`, and
/// `summary.json`'s `braked_steps`).
#[derive(Default)]
struct RealtimeLog {
    late_steps: u64,
    /// Agent-steps that held a command older than the current step.
    stale: u64,
    /// Steps each agent was braked (an overdue command), by 0-based agent.
    braked: BTreeMap<usize, u64>,
    stalls: u64,
    skipped_seconds: f64,
}

impl RealtimeLog {
    /// Counts a braked step of agent `i`; true for its first.
    fn note_braked(&mut self, i: usize) -> bool {
        let count = self.braked.entry(i).or_insert(0);
        *count += 1;
        *count == 1
    }

    fn line(&self, steps: u64, n: usize) -> String {
        let braked: u64 = self.braked.values().sum();
        format!(
            "world: realtime: {} of {steps} steps behind real time; {} of {} agent-steps held a \
             command older than the current step, {braked} braked (overdue); {} stalls, {:.3} s \
             skipped",
            self.late_steps,
            self.stale,
            steps * n as u64,
            self.stalls,
            self.skipped_seconds
        )
    }

    /// `summary.json`'s `braked_steps`: agent name -> steps braked.
    fn braked_steps(&self) -> BTreeMap<String, u64> {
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

#[cfg(test)]
mod tests;

/// The margins a world read (`/formation/margin`).
#[derive(Clone, Debug, Default)]
struct MarginWatch {
    /// The smallest certified lower bound and its time.
    min: Option<(f64, f64)>,
    /// The critical links of the margin of the latest step (`critical` markers).
    latest: Option<(u64, CriticalHighlight)>,
    /// Some margin was not proven positive.
    not_positive: bool,
    /// The status published says `margin_not_positive`.
    flagged: bool,
}

impl MarginWatch {
    /// Keeps `m`; true when it is not proven positive.
    fn observe(&mut self, m: &RobustMargin) -> bool {
        if m.lower.is_finite() && self.min.is_none_or(|(l, _)| m.lower < l) {
            self.min = Some((m.lower, m.t));
        }
        if self.latest.as_ref().is_none_or(|(step, _)| m.step >= *step) {
            self.latest = Some((m.step, CriticalHighlight::from_message(m)));
        }
        let alarming = !m.certified;
        self.not_positive |= alarming;
        alarming
    }

    /// The summary's `robust_margin_*` fields, as `simulate --margin` writes them (from the
    /// margins that arrived before the end).
    fn fill(&self, summary: &mut Summary) {
        summary.robust_margin_min = self.min.map(|m| m.0);
        summary.robust_margin_min_time = self.min.map(|m| m.1);
        summary.robust_margin_not_positive = Some(self.not_positive);
    }
}
