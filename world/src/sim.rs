//! A whole run in one process: every agent's input from the same `control_input` the
//! agent processes call, then the world's step; metrics after each step; `summary.json`
//! and `trajectory.csv` at the end. The distributed lockstep run produces the same files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use formation_core::scenario::horizon_problem;
use formation_core::{MuSource, Scenario};
use serde::{Deserialize, Serialize};

use formation_msgs::GraphState;

use crate::edges::EdgeChanges;
use crate::error::SimError;
use crate::margin::MarginSeries;
use crate::mcap::McapLog;
use crate::metrics::{connectivity_every, RunMetrics};
use crate::progress::{Progress, ProgressMode, TICK_EVERY};
use crate::recorder::write_atomically;
pub use crate::recorder::Recorder;
use crate::world::{check_theta, World};

/// Overrides of the scenario's run settings.
#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    pub theta: Option<Vec<f64>>,
    pub dt: Option<f64>,
    pub t_final: Option<f64>,
    pub record_every: Option<usize>,
    /// Where to write `summary.json` and `trajectory.csv`; nothing is written when `None`.
    pub out_dir: Option<PathBuf>,
    /// Go on even when `trajectory.csv` would exceed [`MAX_TRAJECTORY_BYTES`].
    pub force: bool,
    /// How `simulate` shows its progress (default: not at all).
    pub progress: ProgressMode,
    /// Also record the run as the messages a distributed run carries, in `OUT/run.mcap`
    /// ([`crate::mcap`]; needs `out_dir`).
    pub mcap: bool,
    /// Certify the current graph's robust margin at t0 and after every edge event
    /// ([`crate::margin`]): `OUT/margin.csv` and the summary's `robust_margin_*` fields.
    pub margin: bool,
}

/// The largest `trajectory.csv` a run writes without `--force`: 10 GB.
pub const MAX_TRAJECTORY_BYTES: u64 = 10_000_000_000;

/// Rows per second of simulated time when neither `--record-every` nor
/// `simulation.record_every` says (the examples' dt = 0.01 records every step).
pub const DEFAULT_RECORD_HZ: f64 = 100.0;

/// The default bound on `trajectory.csv` (estimated as [`trajectory_bytes`]): when 100 Hz
/// would write more, the default records fewer rows. A 50-agent ring over 400 s at
/// dt = 0.001 wrote 2.4 GB every step; now it records every 46th step, about 60 MB.
pub const DEFAULT_TRAJECTORY_CAP: u64 = 64_000_000;

/// Where a run's `record_every` came from (summary.json `record_every_source`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordSource {
    /// `--record-every`.
    Flag,
    /// `simulation.record_every`.
    Scenario,
    /// [`DEFAULT_RECORD_HZ`].
    DefaultRate,
    /// [`DEFAULT_TRAJECTORY_CAP`] asked for fewer rows than the default rate.
    DefaultCap,
}

/// The default `record_every` of a run: about [`DEFAULT_RECORD_HZ`], or fewer rows if that
/// would exceed [`DEFAULT_TRAJECTORY_CAP`] (the first and the last step are always written).
pub fn default_record_every(
    n_agents: usize,
    dim: usize,
    dt: f64,
    steps: u64,
) -> (usize, RecordSource) {
    let at_rate = ((1.0 / (DEFAULT_RECORD_HZ * dt)).round() as usize).max(1);
    if trajectory_bytes(n_agents, dim, steps, at_rate) <= DEFAULT_TRAJECTORY_CAP {
        return (at_rate, RecordSource::DefaultRate);
    }
    // rows = steps / k + 2 must fit the cap: k >= steps / (cap / row - 2).
    let row = trajectory_bytes(n_agents, dim, 0, 1) / 2;
    let rows = (DEFAULT_TRAJECTORY_CAP / row.max(1))
        .saturating_sub(2)
        .max(1);
    let mut every = steps.div_ceil(rows).max(1) as usize;
    while every < steps as usize
        && trajectory_bytes(n_agents, dim, steps, every) > DEFAULT_TRAJECTORY_CAP
    {
        every += 1;
    }
    (every.max(at_rate), RecordSource::DefaultCap)
}

/// Bytes per value of a `trajectory.csv` row, an upper estimate (full-precision floats are
/// about 20 characters and a comma; Example 2 measures 846 bytes for 37 values).
const BYTES_PER_VALUE: u64 = 24;

/// About how many bytes `trajectory.csv` of a run takes: one row of t and, per agent,
/// position, velocity and input, every `record_every` steps plus the last.
pub fn trajectory_bytes(n_agents: usize, dim: usize, steps: u64, record_every: usize) -> u64 {
    let rows = steps / record_every.max(1) as u64 + 2;
    let values = 1 + 3 * (n_agents * dim) as u64;
    rows.saturating_mul(values).saturating_mul(BYTES_PER_VALUE)
}

/// The run settings a user may override on the command line, shared by `world_node
/// simulate` and `world_node run` (flattened into both).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct Overrides {
    /// Realised theta, comma-separated (default: the scenario's).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub theta: Option<Vec<f64>>,
    /// Integration step (default: the scenario's).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Horizon (default: the scenario's).
    #[arg(long = "t-final")]
    pub t_final: Option<f64>,
    /// Write every K-th step to trajectory.csv (default: the scenario's, else about 100 rows
    /// per simulated second, fewer if the file would exceed 64 MB; summary.json says which).
    #[arg(long = "record-every")]
    pub record_every: Option<usize>,
    /// Write trajectory.csv even when it would exceed 10 GB.
    #[arg(long)]
    pub force: bool,
}

impl Overrides {
    /// The options of a run writing into `out_dir`.
    pub fn options(&self, out_dir: Option<PathBuf>) -> SimOptions {
        SimOptions {
            theta: self.theta.clone(),
            dt: self.dt,
            t_final: self.t_final,
            record_every: self.record_every,
            out_dir,
            force: self.force,
            progress: ProgressMode::Quiet,
            mcap: false,
            margin: false,
        }
    }
}

/// The resolved settings of a run.
#[derive(Clone, Debug)]
pub struct RunSettings {
    pub theta: Vec<f64>,
    pub dt: f64,
    pub steps: u64,
    pub record_every: usize,
    pub record_source: RecordSource,
}

impl RunSettings {
    /// Applies and checks the overrides.
    pub fn resolve(s: &Scenario, o: &SimOptions) -> Result<RunSettings, SimError> {
        let theta = o.theta.clone().unwrap_or_else(|| s.theta.clone());
        check_theta(s, &theta)?;
        let dt = o.dt.unwrap_or(s.dt);
        let t_final = o.t_final.unwrap_or(s.t_final);
        if let Err((which, reason)) = horizon_problem(dt, t_final) {
            let flag = if which == "dt" { "--dt" } else { "--t-final" };
            return Err(SimError::Setting { flag, reason });
        }
        let steps = (t_final / dt).round() as u64;
        let (record_every, record_source) = match (o.record_every, s.record_every) {
            (Some(k), _) => (k, RecordSource::Flag),
            (None, Some(k)) => (k, RecordSource::Scenario),
            (None, None) => default_record_every(s.n_agents(), s.dimension, dt, steps),
        };
        if record_every == 0 {
            return Err(SimError::Setting {
                flag: "--record-every",
                reason: "must be at least 1".into(),
            });
        }
        let bytes = trajectory_bytes(s.n_agents(), s.dimension, steps, record_every);
        if o.out_dir.is_some() && !o.force && bytes > MAX_TRAJECTORY_BYTES {
            return Err(SimError::Setting {
                flag: if o.t_final.is_some() {
                    "--t-final"
                } else {
                    "simulation.t_final"
                },
                reason: format!(
                    "{steps} steps would write about {:.0} GB of trajectory.csv (limit {} GB): \
                     raise --record-every, shorten the horizon, or pass --force",
                    bytes as f64 / 1e9,
                    MAX_TRAJECTORY_BYTES / 1_000_000_000
                ),
            });
        }
        Ok(RunSettings {
            theta,
            dt,
            steps,
            record_every,
            record_source,
        })
    }
}

fn every_step() -> usize {
    1
}

fn from_scenario() -> RecordSource {
    RecordSource::Scenario
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub scenario: String,
    pub n_agents: usize,
    pub dimension: usize,
    pub theta: Vec<f64>,
    pub dt: f64,
    pub steps: u64,
    pub t_final: f64,
    /// Every how many steps trajectory.csv has a row (and the last step), and why
    /// ([`RecordSource`]: the flag, the scenario, or the bounded default).
    #[serde(default = "every_step")]
    pub record_every: usize,
    #[serde(default = "from_scenario")]
    pub record_every_source: RecordSource,
    /// False when the run stopped early (non-finite input); `stop_reason` says why.
    pub completed: bool,
    pub stop_reason: Option<String>,
    pub d_s: f64,
    /// The model's radii of Fig. 2, for the figures (absent in files of older runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radii: Option<ModelRadii>,
    pub min_distance: f64,
    pub min_distance_time: f64,
    pub collision: bool,
    pub connected_throughout: bool,
    pub min_algebraic_connectivity: f64,
    pub min_algebraic_connectivity_time: f64,
    /// Above `metrics::DENSE_CONNECTIVITY_MAX` agents: the eigenvalue was computed (sparse
    /// Lanczos) at most every this many steps, disconnection checked exactly every step;
    /// absent (the dense solve after every edge change) for smaller teams.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub connectivity_every: Option<u64>,
    pub formation_edges_kept: bool,
    /// First formation edge seen broken: time and 1-based agent ids.
    pub first_formation_break: Option<(f64, usize, usize)>,
    /// First collision (distance <= d_s): time and 1-based agent ids of the closest pair.
    #[serde(default)]
    pub first_collision: Option<(f64, usize, usize)>,
    /// First time the graph was found disconnected.
    #[serde(default)]
    pub first_disconnection_time: Option<f64>,
    pub final_formation_error: f64,
    pub final_velocity_disagreement: f64,
    pub max_input_norm: f64,
    pub edge_events: usize,
    pub edges_added: usize,
    pub edges_removed: usize,
    pub final_edge_count: usize,
    pub mu1: f64,
    pub mu2: f64,
    /// "scenario" or "remark2" (our reading; README).
    pub mu_source: String,
    pub mu_max: Option<f64>,
    pub lyapunov_initial: f64,
    pub lyapunov_max: f64,
    pub collision_barrier_activations: usize,
    pub warnings: Vec<String>,
    /// Final states, full precision (JSON floats round-trip exactly).
    pub final_positions: Vec<Vec<f64>>,
    pub final_velocities: Vec<Vec<f64>>,
    /// Commands the distributed world rejected, per agent and reason (`commands::Reason`);
    /// empty for `simulate`, and when nothing was rejected.
    #[serde(default)]
    pub rejected_commands: BTreeMap<String, BTreeMap<String, u64>>,
    /// Real time: steps each agent was braked because its command was overdue
    /// (`formation_world::realtime`); absent when none was (always in lockstep and `simulate`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub braked_steps: BTreeMap<String, u64>,
    /// `simulate --margin` ([`crate::margin`]): the smallest certified lower bound on
    /// min over Omega of lambda_2 of the current graph over the run's edge events, and its
    /// time; absent without `--margin` (or when no event's bound was proven).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust_margin_min: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust_margin_min_time: Option<f64>,
    /// `--margin`: true when some event's margin was not proven positive (a certified
    /// bound <= 0, or none); absent without `--margin`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust_margin_not_positive: Option<bool>,
    pub wall_seconds: f64,
}

/// The radii of Fig. 2 a figure of the run needs (summary.json `radii`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ModelRadii {
    pub r_a: f64,
    pub r_c: f64,
    pub r_z: f64,
    pub r_s: f64,
    pub epsilon: f64,
}

impl ModelRadii {
    pub fn of(s: &Scenario) -> ModelRadii {
        let r = &s.radii;
        ModelRadii {
            r_a: r.r_a,
            r_c: r.r_c,
            r_z: r.r_z,
            r_s: r.r_s,
            epsilon: r.epsilon,
        }
    }
}

impl Summary {
    /// Reads a `summary.json`.
    pub fn load(path: &Path) -> std::io::Result<Summary> {
        let text = std::fs::read_to_string(path)?;
        serde_json::from_str(&text).map_err(std::io::Error::other)
    }

    /// A one-screen report of the run.
    pub fn report(&self) -> String {
        let yes_no = |b: bool| if b { "yes" } else { "NO" };
        let mut r = format!(
            "scenario {}: {} agents in R^{}, theta = {:?}\n",
            self.scenario, self.n_agents, self.dimension, self.theta
        );
        let mut line = |text: String| {
            r.push_str("  ");
            r.push_str(&text);
            r.push('\n');
        };
        line(format!(
            "{} steps of dt = {} to t = {:.3} in {:.3} s wall",
            self.steps, self.dt, self.t_final, self.wall_seconds
        ));
        if let Some(reason) = &self.stop_reason {
            line(format!("STOPPED EARLY: {reason}"));
        }
        if let Some(v) = self.violation() {
            line(format!("VIOLATED: {v}"));
        }
        line(format!(
            "no collision           {}  (min distance {:.4} at t = {:.3}, d_s = {})",
            yes_no(!self.collision),
            self.min_distance,
            self.min_distance_time,
            self.d_s
        ));
        line(format!(
            "connected throughout   {}  (min restricted eigenvalue {:.4} at t = {:.3})",
            yes_no(self.connected_throughout),
            self.min_algebraic_connectivity,
            self.min_algebraic_connectivity_time
        ));
        line(format!(
            "formation edges kept   {}",
            yes_no(self.formation_edges_kept)
        ));
        line(format!(
            "final formation error  {:.3e}",
            self.final_formation_error
        ));
        line(format!(
            "final velocity spread  {:.3e}",
            self.final_velocity_disagreement
        ));
        line(format!("max |u_i|              {:.4}", self.max_input_norm));
        line(format!(
            "edge events            {} (+{} / -{}), {} edges at the end",
            self.edge_events, self.edges_added, self.edges_removed, self.final_edge_count
        ));
        line(format!(
            "W of (17)              {:.4} at t0, max {:.4}; mu1 = mu2 = {:.4} ({})",
            self.lyapunov_initial, self.lyapunov_max, self.mu1, self.mu_source
        ));
        line(format!(
            "collision barrier on   {} times",
            self.collision_barrier_activations
        ));
        if let Some(alarm) = self.robust_margin_not_positive {
            let min = match (self.robust_margin_min, self.robust_margin_min_time) {
                (Some(m), Some(t)) => format!("{m:.6} at t = {t:.3}"),
                _ => "none proven".to_string(),
            };
            let flag = if alarm { "  NOT PROVEN POSITIVE" } else { "" };
            line(format!("robust margin min      {min}{flag}"));
        }
        r
    }

    /// What violated the safety objectives of Problem 1 (no collision, connectivity kept,
    /// formation edges kept), each with its first time and pair: `None` when all held.
    /// A completed run with a violation exits [`formation_core::Exit::Violated`].
    pub fn violation(&self) -> Option<String> {
        let mut what = Vec::new();
        if self.collision {
            what.push(match self.first_collision {
                Some((t, i, j)) => format!(
                    "collision of agents {i} and {j} at t = {t:.3} (min distance {:.4} <= d_s = {})",
                    self.min_distance, self.d_s
                ),
                None => format!("collision (min distance {:.4} <= d_s = {})", self.min_distance, self.d_s),
            });
        }
        if !self.connected_throughout {
            what.push(match self.first_disconnection_time {
                Some(t) => format!("connectivity lost at t = {t:.3}"),
                None => "connectivity lost".to_string(),
            });
        }
        if !self.formation_edges_kept {
            what.push(match self.first_formation_break {
                Some((t, i, j)) => format!("formation edge {i}-{j} broke at t = {t:.3}"),
                None => "a formation edge broke".to_string(),
            });
        }
        (!what.is_empty()).then(|| what.join("; "))
    }

    /// The exit status of a run with this summary: stopped early, violated, or ok.
    pub fn exit(&self) -> formation_core::Exit {
        if !self.completed {
            formation_core::Exit::Stopped
        } else if self.violation().is_some() {
            formation_core::Exit::Violated
        } else {
            formation_core::Exit::Ok
        }
    }

    /// True when every objective of Problem 1 held, the final formation error and velocity
    /// spread below `tolerance` (the world's log uses [`OBJECTIVE_TOLERANCE`]).
    pub fn objectives_met(&self, tolerance: f64) -> bool {
        self.completed
            && !self.collision
            && self.connected_throughout
            && self.formation_edges_kept
            && self.final_formation_error < tolerance
            && self.final_velocity_disagreement < tolerance
    }
}

/// Final formation error and velocity spread below which the convergence objectives of
/// Problem 1 count as met in the world's log (the in-process tests assert the same 1e-3 for the
/// full horizons; the shorter real-time test, with held commands, 1e-2).
pub const OBJECTIVE_TOLERANCE: f64 = 1e-3;

/// Builds the summary from the final world and the metrics.
pub fn summarize(
    s: &Scenario,
    settings: &RunSettings,
    world: &World,
    m: &RunMetrics,
    stop: Option<String>,
    wall: f64,
) -> Summary {
    let per_agent = |flat: &[f64]| {
        flat.chunks(world.dimension())
            .map(<[f64]>::to_vec)
            .collect()
    };
    let (mu_source, mu_max) = match s.mu_source {
        MuSource::Given => ("scenario".to_string(), None),
        MuSource::Remark2 { mu_max } => ("remark2".to_string(), Some(mu_max)),
    };
    Summary {
        scenario: s.name.clone(),
        n_agents: s.n_agents(),
        dimension: s.dimension,
        theta: settings.theta.clone(),
        dt: settings.dt,
        steps: world.step_index(),
        t_final: world.time(),
        record_every: settings.record_every,
        record_every_source: settings.record_source,
        completed: stop.is_none(),
        stop_reason: stop,
        d_s: s.radii.d_s,
        radii: Some(ModelRadii::of(s)),
        min_distance: m.min_distance,
        min_distance_time: m.min_distance_time,
        collision: m.collision(),
        connected_throughout: m.connected_throughout,
        min_algebraic_connectivity: m.min_connectivity,
        min_algebraic_connectivity_time: m.min_connectivity_time,
        connectivity_every: connectivity_every(world.n_agents()),
        formation_edges_kept: m.formation_edges_kept,
        first_formation_break: m.first_formation_break.map(|(t, i, j)| (t, i + 1, j + 1)),
        first_collision: m.first_collision.map(|(t, i, j)| (t, i + 1, j + 1)),
        first_disconnection_time: m.first_disconnection,
        final_formation_error: m.formation_error,
        final_velocity_disagreement: crate::metrics::velocity_disagreement(world),
        max_input_norm: m.max_input_norm,
        edge_events: m.edge_events(),
        edges_added: m.edges_added,
        edges_removed: m.edges_removed,
        final_edge_count: world.edges().edge_count(),
        mu1: s.mu1,
        mu2: s.mu2,
        mu_source,
        mu_max,
        lyapunov_initial: m.lyapunov_initial,
        lyapunov_max: m.lyapunov_max,
        collision_barrier_activations: m.collision_barrier_activations,
        warnings: s.warnings.clone(),
        final_positions: per_agent(world.positions()),
        final_velocities: per_agent(world.velocities()),
        rejected_commands: BTreeMap::new(),
        braked_steps: BTreeMap::new(),
        robust_margin_min: None,
        robust_margin_min_time: None,
        robust_margin_not_positive: None,
        wall_seconds: wall,
    }
}

/// Writes `summary.json` into `dir`.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<(), SimError> {
    let path = dir.join("summary.json");
    let output = |source| SimError::Output {
        path: path.display().to_string(),
        source,
    };
    let text = serde_json::to_string_pretty(summary).map_err(|e| output(e.into()))?;
    write_atomically(&path, &format!("{text}\n")).map_err(output)
}

/// Why [`advance`] took no step.
#[derive(Debug)]
pub enum StepError {
    /// Agent `agent` (1-based) has a non-finite input; its state row was recorded.
    NonFinite { agent: usize },
    /// `trajectory.csv` could not be written.
    Output(std::io::Error),
}

/// One step of a run, the same in every mode (in-process, lockstep, real time): refuse
/// non-finite inputs (recording the state that produced them), record, integrate (1) with
/// the inputs held, observe the metrics, and log the edge changes.
pub fn advance(
    world: &mut World,
    inputs: &[f64],
    recorder: &mut Recorder,
    metrics: &mut RunMetrics,
) -> Result<(), StepError> {
    advance_observed(world, inputs, recorder, metrics).map(|_| ())
}

/// [`advance`], returning the step's edge changes.
pub fn advance_observed(
    world: &mut World,
    inputs: &[f64],
    recorder: &mut Recorder,
    metrics: &mut RunMetrics,
) -> Result<EdgeChanges, StepError> {
    let dim = world.dimension();
    recorder.observe(metrics);
    if let Some(k) = inputs.iter().position(|u| !u.is_finite()) {
        recorder
            .record(world, inputs, true)
            .map_err(StepError::Output)?;
        return Err(StepError::NonFinite { agent: k / dim + 1 });
    }
    recorder
        .record(world, inputs, false)
        .map_err(StepError::Output)?;
    metrics.observe_inputs(inputs, dim);
    let changes = world.step(inputs);
    metrics.observe_step(world, &changes);
    recorder
        .record_edges(world, &changes)
        .map_err(StepError::Output)?;
    // For the next row, and for the last one a run records without a step.
    recorder.observe(metrics);
    Ok(changes)
}

/// Wall seconds a run must still need, by the first steps' rate, for [`long_run_notice`] to
/// say so.
pub const LONG_RUN_SECONDS: f64 = 10.0;

/// The notice `simulate` prints on stderr once (unless quiet), at its first progress tick
/// ([`TICK_EVERY`] steps) after a second of steps, when the rest of the run will take more than
/// [`LONG_RUN_SECONDS`]: `done` of `total` steps took `elapsed` seconds.
pub fn long_run_notice(done: u64, total: u64, elapsed: f64) -> Option<String> {
    if done == 0 || done >= total {
        return None;
    }
    let rest = elapsed / done as f64 * (total - done) as f64;
    (rest > LONG_RUN_SECONDS).then(|| {
        format!(
            "simulate: {total} steps; the first {done} took {elapsed:.1} s, so about {} more \
             (a shorter --t-final or a larger --dt is quicker)",
            duration_text(rest)
        )
    })
}

fn duration_text(seconds: f64) -> String {
    match seconds {
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7200.0 => format!("{:.0} min", s / 60.0),
        s => format!("{:.1} h", s / 3600.0),
    }
}

/// Runs the scenario in one process (`world_node simulate`).
pub fn simulate(s: &Scenario, o: &SimOptions) -> Result<Summary, SimError> {
    let started = Instant::now();
    let settings = RunSettings::resolve(s, o)?;
    let mut world = World::new(s, &settings.theta);
    world.set_dt(settings.dt);
    let dim = world.dimension();
    let mut recorder = Recorder::new(
        o.out_dir.as_deref(),
        world.n_agents(),
        dim,
        settings.record_every,
    )?;
    let io = SimError::Log;
    let mut metrics = RunMetrics::new(&world, s.radii.d_s, s.radii.r_z);
    let mut inputs = vec![0.0; world.n_agents() * dim];
    let mut mcap = match (&o.out_dir, o.mcap) {
        (Some(dir), true) => {
            // The world node's default prefetch radius, r_s + r_s / 2.
            let prefetch = 1.5 * s.radii.r_s;
            let path = dir.join(crate::mcap::MCAP_FILE);
            let mut log = McapLog::create(&path, s, prefetch)?;
            log.graph(&world, GraphState::STATUS_RUNNING, "")?;
            Some(log)
        }
        _ => None,
    };
    let mut margins = o.margin.then(|| MarginSeries::start(s, &world));
    let mut stop = None;
    let mut noticed = false;
    let progress = Progress::new(o.progress, "simulate", "steps", settings.steps);
    loop {
        world.all_inputs(&mut inputs);
        let k = world.step_index();
        // Progress and the long-run notice look at the clock every TICK_EVERY steps only.
        if k.is_multiple_of(TICK_EVERY) {
            progress.update(k);
        }
        if !noticed && k > 0 && k.is_multiple_of(TICK_EVERY) && o.progress != ProgressMode::Quiet {
            let elapsed = started.elapsed().as_secs_f64();
            if elapsed > 1.0 {
                noticed = true;
                if let Some(line) = long_run_notice(k, settings.steps, elapsed) {
                    progress.note(&line);
                }
            }
        }
        if let Some(log) = mcap.as_mut() {
            let last = k == settings.steps;
            if last || recorder.records(k) {
                log.step(&world, &inputs)?;
            }
            if k > 0 && k.is_multiple_of(crate::mcap::GRAPH_EVERY) {
                log.graph(&world, GraphState::STATUS_RUNNING, "")?;
            }
        }
        if world.step_index() == settings.steps {
            // The last row: the final state and the input it would get next.
            recorder.record(&world, &inputs, true).map_err(io)?;
            break;
        }
        match advance_observed(&mut world, &inputs, &mut recorder, &mut metrics) {
            Ok(changes) => {
                if let Some(series) = margins.as_mut() {
                    series.observe(&world, &changes);
                }
            }
            Err(StepError::NonFinite { agent }) => {
                stop = Some(format!(
                    "agent {agent} computed a non-finite input at step {} (t = {})",
                    world.step_index(),
                    world.time()
                ));
                break;
            }
            Err(StepError::Output(e)) => return Err(io(e)),
        }
    }
    progress.finish(world.step_index());
    recorder.finish().map_err(io)?;
    if let Some(mut log) = mcap {
        let (status, reason) = match &stop {
            None => (GraphState::STATUS_FINISHED, ""),
            Some(r) => (GraphState::STATUS_ABORTED, r.as_str()),
        };
        log.graph(&world, status, reason)?;
        log.finish()?;
    }
    let mut summary = summarize(
        s,
        &settings,
        &world,
        &metrics,
        stop,
        started.elapsed().as_secs_f64(),
    );
    if let Some(series) = &margins {
        let min = series.minimum();
        summary.robust_margin_min = min.map(|m| m.0);
        summary.robust_margin_min_time = min.map(|m| m.1);
        summary.robust_margin_not_positive = Some(series.alarming());
        if let Some(dir) = &o.out_dir {
            series.write(dir)?;
        }
    }
    if let Some(dir) = &o.out_dir {
        write_summary(dir, &summary)?;
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example2() -> Scenario {
        Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap()
    }

    #[test]
    fn a_completed_run_that_broke_an_objective_is_violated_and_says_what_and_when() {
        let mut summary = simulate(&example2(), &short(0.5)).unwrap();
        assert_eq!(summary.violation(), None);
        assert_eq!(summary.exit(), formation_core::Exit::Ok);
        summary.collision = true;
        summary.min_distance = 0.953;
        summary.first_collision = Some((3.21, 2, 5));
        summary.formation_edges_kept = false;
        summary.first_formation_break = Some((4.0, 3, 4));
        assert_eq!(
            summary.violation().as_deref(),
            Some(
                "collision of agents 2 and 5 at t = 3.210 (min distance 0.9530 <= d_s = 1.875); \
                 formation edge 3-4 broke at t = 4.000"
            )
        );
        assert_eq!(summary.exit(), formation_core::Exit::Violated);
        assert!(summary
            .report()
            .contains("VIOLATED: collision of agents 2 and 5"));
        summary.completed = false;
        assert_eq!(summary.exit(), formation_core::Exit::Stopped);
    }

    #[test]
    fn the_printed_example2_at_its_witness_is_violated_from_t0() {
        let printed =
            Scenario::from_toml_str(include_str!("../../scenarios/example2_printed.toml")).unwrap();
        let options = SimOptions {
            theta: Some(vec![-0.894, -0.447]),
            ..short(0.5)
        };
        let summary = simulate(&printed, &options).unwrap();
        assert_eq!(summary.first_disconnection_time, Some(0.0));
        assert_eq!(summary.exit(), formation_core::Exit::Violated);
    }

    fn short(t_final: f64) -> SimOptions {
        SimOptions {
            t_final: Some(t_final),
            ..SimOptions::default()
        }
    }

    #[test]
    fn overrides_follow_the_scenario_rules_and_name_the_flag() {
        let s = example2();
        let flag_of = |o: SimOptions| match RunSettings::resolve(&s, &o) {
            Err(SimError::Setting { flag, reason }) => (flag, reason),
            other => panic!("expected a setting error, got {other:?}"),
        };
        let (flag, reason) = flag_of(short(2e7));
        assert_eq!(flag, "--t-final");
        assert!(reason.contains("more than 1e9 steps"), "{reason}");
        let (flag, _) = flag_of(SimOptions {
            dt: Some(-1.0),
            ..SimOptions::default()
        });
        assert_eq!(flag, "--dt");
        assert_eq!(RunSettings::resolve(&s, &short(1.0)).unwrap().steps, 100);
        // 9e6 s at dt = 0.01 recording every step: about 800 GB of trajectory.csv, refused
        // unless forced or thinned.
        let long = SimOptions {
            out_dir: Some(PathBuf::from("unused")),
            record_every: Some(1),
            ..short(9e6)
        };
        let (flag, reason) = flag_of(long.clone());
        assert_eq!(flag, "--t-final");
        assert!(
            reason.contains("GB of trajectory.csv (limit 10 GB)"),
            "{reason}"
        );
        let forced = SimOptions {
            force: true,
            ..long.clone()
        };
        assert!(RunSettings::resolve(&s, &forced).is_ok());
        let thinned = SimOptions {
            record_every: Some(1000),
            ..long
        };
        assert!(RunSettings::resolve(&s, &thinned).is_ok());
        // Without a rate the default thins it below its cap instead.
        let default = RunSettings::resolve(
            &s,
            &SimOptions {
                record_every: None,
                ..thinned
            },
        )
        .unwrap();
        assert_eq!(default.record_source, RecordSource::DefaultCap);
        assert!(
            trajectory_bytes(6, 2, default.steps, default.record_every) <= DEFAULT_TRAJECTORY_CAP
        );
        // Example 2's own run: 846 bytes a row measured, the estimate is above it.
        assert!(trajectory_bytes(6, 2, 6000, 1) > 6002 * 846);
    }

    #[test]
    fn the_default_rate_is_100_hz_and_the_cap_thins_it() {
        // The examples' dt = 0.01: every step, as before the default existed.
        assert_eq!(
            default_record_every(6, 2, 0.01, 6000),
            (1, RecordSource::DefaultRate)
        );
        assert_eq!(
            default_record_every(6, 2, 0.001, 60_000),
            (10, RecordSource::DefaultRate)
        );
        // The 50-agent ring over 400 s at dt = 0.001 (2.4 GB every step): the
        // smallest rate within the cap, and one step less would exceed it.
        let (every, source) = default_record_every(50, 2, 0.001, 400_000);
        assert_eq!(source, RecordSource::DefaultCap);
        assert!(trajectory_bytes(50, 2, 400_000, every) <= DEFAULT_TRAJECTORY_CAP);
        assert!(trajectory_bytes(50, 2, 400_000, every - 1) > DEFAULT_TRAJECTORY_CAP);
        // A cap smaller than two rows still records the first and the last.
        let (every, _) = default_record_every(1_000_000, 3, 0.01, 100);
        assert_eq!(every, 100);
    }

    #[test]
    fn every_input_of_the_examples_stays_within_the_default_bound() {
        let s = example2();
        let run = simulate(&s, &SimOptions::default()).unwrap();
        let bound = formation_agent::input_bound(&s, &s.theta);
        assert!(
            run.max_input_norm < bound,
            "{} >= {bound}",
            run.max_input_norm
        );
    }

    #[test]
    fn a_long_run_is_announced_from_its_first_steps() {
        let line = long_run_notice(100, 1_000_000, 1.0).expect("about 3 h more");
        assert_eq!(
            line,
            "simulate: 1000000 steps; the first 100 took 1.0 s, so about 2.8 h more (a \
             shorter --t-final or a larger --dt is quicker)"
        );
        assert_eq!(
            long_run_notice(100, 1000, 1.0),
            None,
            "9 s more is not long"
        );
        assert!(long_run_notice(100, 2000, 1.0)
            .unwrap()
            .contains("about 19 s more"));
        assert!(long_run_notice(1, 3, 30.0)
            .unwrap()
            .contains("about 60 s more"));
        assert_eq!(long_run_notice(0, 10, 5.0), None);
        assert_eq!(long_run_notice(10, 10, 5.0), None);
    }

    #[test]
    fn runs_are_deterministic() {
        let s = example2();
        let mut a = simulate(&s, &short(5.0)).unwrap();
        let mut b = simulate(&s, &short(5.0)).unwrap();
        a.wall_seconds = 0.0;
        b.wall_seconds = 0.0;
        assert_eq!(a, b);
    }

    #[test]
    fn the_energy_of_17_never_rises_above_its_initial_value_in_example2() {
        let s = simulate(&example2(), &short(20.0)).unwrap();
        assert!(
            s.lyapunov_max <= s.lyapunov_initial * (1.0 + 1e-9),
            "{} > {}",
            s.lyapunov_max,
            s.lyapunov_initial
        );
        assert!(s.lyapunov_initial < s.mu1);
    }

    #[test]
    fn overrides_are_checked_before_anything_runs() {
        let s = example2();
        let bad = |o: SimOptions| simulate(&s, &o).unwrap_err().to_string();
        assert!(bad(SimOptions {
            dt: Some(0.0),
            ..Default::default()
        })
        .starts_with("--dt"));
        assert!(bad(SimOptions {
            t_final: Some(f64::NAN),
            ..Default::default()
        })
        .starts_with("--t-final"));
        assert!(bad(SimOptions {
            record_every: Some(0),
            ..Default::default()
        })
        .starts_with("--record-every"));
        assert!(bad(SimOptions {
            theta: Some(vec![2.0, 0.0]),
            ..Default::default()
        })
        .contains("outside Omega"));
    }

    #[test]
    fn summary_json_round_trips_the_final_states_exactly() {
        let dir = std::env::temp_dir().join(format!("summary_rt_{}", std::process::id()));
        let options = SimOptions {
            out_dir: Some(dir.clone()),
            ..short(3.0)
        };
        let summary = simulate(&example2(), &options).unwrap();
        let loaded = Summary::load(&dir.join("summary.json")).unwrap();
        assert_eq!(loaded, summary);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn steps_follow_dt_and_horizon() {
        let s = simulate(
            &example2(),
            &SimOptions {
                dt: Some(0.05),
                t_final: Some(1.0),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(s.steps, 20);
        assert!((s.t_final - 1.0).abs() < 1e-12);
    }

    #[test]
    fn world_inputs_are_the_controller_applied_to_the_sensed_neighbours() {
        let s = example2();
        let world = World::new(&s, &s.theta);
        let mut all = vec![0.0; 12];
        world.all_inputs(&mut all);
        // Agent 3 (index 2) senses 2, 4, 5 with G23 = 4 + t1, G34 = 3 - t2, G35 = 3 + 2 t1 + t2.
        let ids: Vec<usize> = world.neighbors(2).iter().map(|l| l.j).collect();
        assert_eq!(ids, vec![1, 3, 4]);
        let weights: Vec<f64> = world.neighbors(2).iter().map(|l| l.weight).collect();
        assert_eq!(weights, vec![4.5, 2.7, 4.3]);
        let nbs: Vec<formation_agent::Neighbor> = ids
            .iter()
            .zip(&weights)
            .map(|(&j, &w)| formation_agent::Neighbor {
                id: j,
                position: world.position(j),
                velocity: world.velocity(j),
                offset: world.offset(j),
                weight: w,
                formation: true,
            })
            .collect();
        let own = formation_agent::OwnState {
            position: world.position(2),
            velocity: world.velocity(2),
            offset: world.offset(2),
        };
        let mut u = [0.0; 2];
        formation_agent::control_input(world.params(), &own, &nbs, &mut u);
        assert_eq!(&all[4..6], &u);
    }
}
