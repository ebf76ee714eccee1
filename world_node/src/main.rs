//! `world_node`: the simulated world.
//!
//! - `world_node simulate --scenario FILE --out DIR`: the whole run in one process.
//!
//! Exit status: 0 the run completed (whatever the objectives say), 2 bad input,
//! 3 the run stopped early (non-finite input; see summary.json), 1 other failures.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use formation_core::Scenario;
use world_node::{simulate, SimOptions, Summary};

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
    Simulate(SimulateArgs),
    /// Runs the world as the ROS 2 node /formation/world (agents are separate processes).
    Run(run::RunArgs),
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Scenario file (TOML, see scenarios/).
    #[arg(long)]
    scenario: PathBuf,
    /// Output folder for summary.json and trajectory.csv (created if needed).
    #[arg(long)]
    out: PathBuf,
    /// Realised theta, comma-separated (default: the scenario's).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    theta: Option<Vec<f64>>,
    /// Integration step (default: the scenario's).
    #[arg(long)]
    dt: Option<f64>,
    /// Horizon (default: the scenario's).
    #[arg(long = "t-final")]
    t_final: Option<f64>,
    /// Write every K-th step to trajectory.csv (default: the scenario's, else 1).
    #[arg(long = "record-every")]
    record_every: Option<usize>,
}

const EXIT_BAD_INPUT: u8 = 2;
const EXIT_STOPPED: u8 = 3;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate(args) => run_simulate(args),
        Command::Run(args) => run::main(args),
    }
}

fn run_simulate(args: SimulateArgs) -> ExitCode {
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    for w in &scenario.warnings {
        eprintln!("warning: {w}");
    }
    let options = SimOptions {
        theta: args.theta,
        dt: args.dt,
        t_final: args.t_final,
        record_every: args.record_every,
        out_dir: Some(args.out.clone()),
    };
    match simulate(&scenario, &options) {
        Ok(summary) => {
            print_report(&summary, &args.out);
            if summary.completed {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(EXIT_STOPPED)
            }
        }
        Err(world_node::SimError::Output { path, source }) => {
            eprintln!("error: {path}: {source}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "NO"
    }
}

/// A one-screen report of the run.
fn print_report(s: &Summary, out: &std::path::Path) {
    println!(
        "scenario {}: {} agents in R^{}, theta = {:?}",
        s.scenario, s.n_agents, s.dimension, s.theta
    );
    println!(
        "  {} steps of dt = {} to t = {:.3} in {:.3} s wall",
        s.steps, s.dt, s.t_final, s.wall_seconds
    );
    if let Some(reason) = &s.stop_reason {
        println!("  STOPPED EARLY: {reason}");
    }
    println!(
        "  no collision           {}  (min distance {:.4} at t = {:.3}, d_s = {})",
        yes_no(!s.collision),
        s.min_distance,
        s.min_distance_time,
        s.d_s
    );
    println!(
        "  connected throughout   {}  (min restricted eigenvalue {:.4} at t = {:.3})",
        yes_no(s.connected_throughout),
        s.min_algebraic_connectivity,
        s.min_algebraic_connectivity_time
    );
    println!(
        "  formation edges kept   {}",
        yes_no(s.formation_edges_kept)
    );
    println!("  final formation error  {:.3e}", s.final_formation_error);
    println!(
        "  final velocity spread  {:.3e}",
        s.final_velocity_disagreement
    );
    println!("  max |u_i|              {:.4}", s.max_input_norm);
    println!(
        "  edge events            {} (+{} / -{}), {} edges at the end",
        s.edge_events, s.edges_added, s.edges_removed, s.final_edge_count
    );
    println!(
        "  W of (17)              {:.4} at t0, max {:.4}; mu1 = mu2 = {:.4} ({})",
        s.lyapunov_initial, s.lyapunov_max, s.mu1, s.mu_source
    );
    println!(
        "  collision barrier on   {} times",
        s.collision_barrier_activations
    );
    println!("  wrote {}/summary.json and trajectory.csv", out.display());
}
