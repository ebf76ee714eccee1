//! `world_node`: the simulated world.
//!
//! - `world_node simulate --scenario FILE --out DIR`: the whole run in one process.
//! - `world_node run --scenario FILE`: the ROS 2 world node of the distributed run.
//! - `world_node plot --run DIR [--snapshot-times T,..]`: figures (SVG, PNG) and report.html.
//! - `world_node report --run DIR`: the one-screen report of a distributed run.
//! - `world_node info --scenario FILE [--json]`: name, number of agents, dimension.
//! - `world_node exit-codes [--shell]`: the system's exit-status table (`formation_core::exit`).
//! - `world_node generate --agents N --out FILE`: a lattice team of N agents (`formation_world::generate`).
//! - `world_node sweep --scenario FILE --samples K`: K runs over Omega (`formation_world::sweep`).
//!
//! Exit status of each subcommand: `formation_core::exit::Process` (in `--help`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use formation_core::exit::{markdown_table, Exit, Process};
use formation_core::Scenario;
use formation_world::progress::{Progress, ProgressMode};
use formation_world::sim::{Overrides, SimOptions};
use formation_world::simulate;

mod run;

#[derive(Parser)]
#[command(
    name = "world_node",
    version,
    about = "The simulated world of the formation system"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs all agents in this process with the same controller the agent nodes use.
    #[command(after_help = Process::WorldSimulate.help())]
    Simulate(SimulateArgs),
    /// Runs the world as the ROS 2 node /formation/world (agents are separate processes).
    #[command(after_help = Process::WorldRun.help())]
    Run(run::RunArgs),
    /// Draws a finished run: the paper's figures as SVG and PNG, and report.html.
    Plot(FigureArgs),
    /// Prints the one-screen report of a distributed run from its files (launch.sh keeps it
    /// as report.txt).
    Report(PlotArgs),
    /// Validates a scenario and prints what a launcher needs: name, n_agents, dimension.
    Info(InfoArgs),
    /// Prints the exit-status table of every process (a Markdown table, as in the README).
    ExitCodes(ExitCodesArgs),
    /// Writes a scenario of N agents on a lattice (valid initial graph and formation).
    Generate(GenerateArgs),
    /// Simulates K values of theta over Omega in parallel: sweep.json, the worst case of
    /// each objective with its theta, and a scatter figure for 2 parameters.
    Sweep(SweepArgs),
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Scenario file (TOML, see scenarios/).
    #[arg(long)]
    scenario: PathBuf,
    /// Number of sampled values of theta (besides the realised theta and the certifier's
    /// worst-margin point).
    #[arg(long)]
    samples: usize,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Runs in parallel (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Output folder for sweep.json and sweep_scatter.svg (default out/sweep_NAME).
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress on stderr (default: a bar on a terminal, else a line every 5 s).
    #[arg(long)]
    quiet: bool,
    /// Also certify each run's robust margin at every edge event (as simulate --margin):
    /// each point's smallest certified margin, and the worst point.
    #[arg(long)]
    margin: bool,
}

#[derive(clap::Args)]
struct GenerateArgs {
    /// Number of agents (2 to 100,000).
    #[arg(long)]
    agents: usize,
    /// Seed of the position and velocity noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Position noise around the lattice, each coordinate in [-J, J].
    #[arg(long, default_value_t = 0.5)]
    jitter: f64,
    /// Initial velocities, each coordinate in [-S, S].
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Horizon of the scenario.
    #[arg(long = "t-final", default_value_t = 10.0)]
    t_final: f64,
    /// Scenario file to write.
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct ExitCodesArgs {
    /// `EXIT_NAME=code` lines instead (launch.sh evaluates them).
    #[arg(long)]
    shell: bool,
}

#[derive(clap::Args)]
struct InfoArgs {
    /// Scenario file (TOML, see scenarios/).
    #[arg(long)]
    scenario: PathBuf,
    /// One JSON object instead of `key value` lines.
    #[arg(long)]
    json: bool,
    /// One JSON object with the design data every agent's controller (16) uses: the radii,
    /// mu_1 and mu_2 (Remark 2 resolved), tau, E^f, the scenario digest and the exit codes
    /// (what `launch_scripts/rclpy_agent.py` reads instead of re-implementing Remark 2).
    #[arg(long, conflicts_with = "json")]
    design: bool,
}

#[derive(clap::Args)]
struct PlotArgs {
    /// A run folder holding summary.json and trajectory.csv.
    #[arg(long)]
    run: PathBuf,
}

#[derive(clap::Args)]
struct FigureArgs {
    /// A run folder holding summary.json, trajectory.csv, metrics.csv and edges.csv.
    #[arg(long)]
    run: PathBuf,
    /// Times of the graph snapshots, comma-separated seconds (default: t0, t_final / 60,
    /// / 20, / 6, / 2 and t_final).
    #[arg(long = "snapshot-times", allow_hyphen_values = true)]
    snapshot_times: Option<String>,
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Scenario file (TOML, see scenarios/).
    #[arg(long)]
    scenario: PathBuf,
    /// Output folder for summary.json and trajectory.csv (created if needed).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    overrides: Overrides,
    /// No progress on stderr (default: a bar on a terminal, else a line every 5 s).
    #[arg(long)]
    quiet: bool,
    /// Also write OUT/run.mcap: the run as the messages a distributed lockstep run carries
    /// (states, neighbour sets, commands, graph, status, /clock), as launch.sh --record does.
    #[arg(long)]
    mcap: bool,
    /// Also certify the robust margin of the current uncertain graph (min over Omega of
    /// lambda_2) at t0 and after every edge event: OUT/margin.csv and summary.json's
    /// robust_margin_min (docs/margin.md).
    #[arg(long)]
    margin: bool,
}

fn main() -> ExitCode {
    let cli: Cli = formation_ros::ros_args::node_args(|_| "world".to_string());
    match cli.command {
        Command::Simulate(args) => run_simulate(args),
        Command::Run(args) => run::main(args),
        Command::Plot(args) => run_plot(args),
        Command::Report(args) => match formation_world::report::run_report(&args.run) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                Exit::BadInput.into()
            }
        },
        Command::Info(args) => run_info(args),
        Command::Generate(args) => run_generate(args),
        Command::Sweep(args) => run_sweep(args),
        Command::ExitCodes(args) => {
            if args.shell {
                print!("{}", Exit::shell_assignments());
            } else {
                print!("{}", markdown_table());
            }
            ExitCode::SUCCESS
        }
    }
}

fn run_info(args: InfoArgs) -> ExitCode {
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: --scenario: {e}");
            return Exit::BadInput.into();
        }
    };
    let (name, n, dim) = (&scenario.name, scenario.n_agents(), scenario.dimension);
    if args.design {
        println!("{}", design_json(&scenario));
    } else if args.json {
        let info = serde_json::json!({"name": name, "n_agents": n, "dimension": dim});
        println!("{info}");
    } else {
        println!("name {name}\nn_agents {n}\ndimension {dim}");
    }
    ExitCode::SUCCESS
}

/// `info --design`: agent ids 1-based as on the topics, f64 values exact (serde_json's
/// float round trip), so a peer agent computes bit-identical inputs.
fn design_json(s: &Scenario) -> serde_json::Value {
    let p = formation_agent::ControllerParams::from_scenario(s);
    let formation: Vec<[usize; 2]> = s
        .formation_edges
        .iter()
        .map(|&(i, j)| [i + 1, j + 1])
        .collect();
    let exit_codes: serde_json::Map<String, serde_json::Value> = Exit::ALL
        .iter()
        .map(|e| (e.shell_name().to_string(), e.code().into()))
        .collect();
    serde_json::json!({
        "name": s.name, "n_agents": s.n_agents(), "dimension": s.dimension,
        "digest": s.digest, "dt": s.dt,
        "r_s": p.r_s, "r_z": p.r_z, "d_s": p.d_s, "mu1": p.mu1, "mu2": p.mu2,
        "offsets": s.agents.iter().map(|a| a.offset.clone()).collect::<Vec<_>>(),
        "formation_edges": formation,
        "exit_codes": exit_codes,
    })
}

/// The certifier's sampled minimiser of the restricted eigenvalue of G(t0, theta) over
/// Omega (its refutation witness, or the worst-margin point), when the dense eigenvalue per
/// sample is affordable.
fn worst_margin_point(s: &Scenario) -> Option<formation_world::sweep::NamedPoint> {
    use formation_certifier::sampling::{minimise_over_omega, SearchBudget};
    if s.n_params() == 0 || s.n_agents() > formation_world::metrics::DENSE_CONNECTIVITY_MAX {
        return None;
    }
    let f = |t: &[f64]| formation_certifier::restricted_lambda(s, t);
    let m = minimise_over_omega(s, &f, SearchBudget::for_size(s.n_agents()));
    s.in_omega(&m.theta)
        .then(|| formation_world::sweep::NamedPoint {
            source: "worst_margin".into(),
            theta: m.theta,
        })
}

fn run_sweep(args: SweepArgs) -> ExitCode {
    use formation_world::sweep::{sweep, SweepError, SweepOptions};
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return Exit::BadInput.into();
        }
    };
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let options = SweepOptions {
        samples: args.samples,
        seed: args.seed,
        jobs,
        extra: if args.samples == 0 {
            Vec::new()
        } else {
            worst_margin_point(&scenario).into_iter().collect()
        },
        margin: args.margin,
    };
    let mode = ProgressMode::for_stderr(args.quiet);
    let bar = std::sync::OnceLock::new();
    let progress = |done: usize, total: usize| {
        bar.get_or_init(|| Progress::new(mode, "sweep", "runs", total as u64))
            .update(done as u64);
    };
    let result = sweep(&scenario, &options, &progress);
    if let (Some(bar), Ok(r)) = (bar.get(), &result) {
        bar.finish(r.points.len() as u64);
    }
    let report = match result {
        Ok(r) => r,
        Err(e @ SweepError::BadInput { .. }) => {
            eprintln!("error: {e}");
            return Exit::BadInput.into();
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    print!("{}", report.table());
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("out/sweep_{}", scenario.name)));
    match formation_world::plot::write_sweep(&report, &out) {
        Ok(files) => {
            for f in files {
                println!("  wrote {}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run_generate(args: GenerateArgs) -> ExitCode {
    use formation_world::generate::{swarm_toml, SwarmSpec};
    let spec = SwarmSpec {
        seed: args.seed,
        jitter: args.jitter,
        speed: args.speed,
        t_final: args.t_final,
        ..SwarmSpec::new(args.agents)
    };
    let text = match swarm_toml(&spec) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            return Exit::BadInput.into();
        }
    };
    // Validated as any scenario file before it is written.
    let scenario = match Scenario::from_toml_str(&text) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return Exit::BadInput.into();
        }
    };
    if let Err(e) = std::fs::write(&args.out, text) {
        eprintln!("error: --out: {}: {e}", args.out.display());
        return ExitCode::FAILURE;
    }
    println!(
        "wrote {}: {} agents, {} formation edges",
        args.out.display(),
        scenario.n_agents(),
        scenario.formation_edges.len()
    );
    ExitCode::SUCCESS
}

fn run_plot(args: FigureArgs) -> ExitCode {
    use formation_world::plot::{parse_times, plot_run, PlotOptions};
    let outcome = args
        .snapshot_times
        .as_deref()
        .map(parse_times)
        .transpose()
        .and_then(|snapshot_times| plot_run(&args.run, &PlotOptions { snapshot_times }));
    match outcome {
        Ok(outcome) => {
            for f in outcome.files {
                println!("wrote {}", f.display());
            }
            if outcome.font.is_none() {
                eprintln!("warning: no system font found: the PNGs have no text (the SVGs do)");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            Exit::BadInput.into()
        }
    }
}

fn run_simulate(args: SimulateArgs) -> ExitCode {
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return Exit::BadInput.into();
        }
    };
    for w in &scenario.warnings {
        eprintln!("warning: {w}");
    }
    let options = SimOptions {
        progress: ProgressMode::for_stderr(args.quiet),
        mcap: args.mcap,
        margin: args.margin,
        ..args.overrides.options(Some(args.out.clone()))
    };
    match simulate(&scenario, &options) {
        Ok(summary) => {
            if summary.robust_margin_not_positive == Some(true) {
                eprintln!(
                    "warning: the robust margin of the current graph was not proven positive at some edge event (margin.csv): the graph may be disconnected for some theta in Omega"
                );
            }
            print!("{}", summary.report());
            let mcap = if args.mcap { ", run.mcap" } else { "" };
            let margin = if args.margin {
                ", margin.csv, critical_links.csv"
            } else {
                ""
            };
            println!(
                "  wrote {}/summary.json, trajectory.csv, metrics.csv, edges.csv{mcap}{margin}",
                args.out.display()
            );
            summary.exit().into()
        }
        Err(e @ (formation_world::SimError::Output { .. } | formation_world::SimError::Log(_))) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e}");
            Exit::BadInput.into()
        }
    }
}
