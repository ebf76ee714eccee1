//! `world_node`: the simulated world.
//!
//! - `world_node simulate --scenario FILE --out DIR`: the whole run in one process.
//! - `world_node run --scenario FILE`: the ROS 2 world node of the distributed run.
//! - `world_node plot --run DIR`: SVG figures of a finished run.
//! - `world_node report --run DIR`: the one-screen report of a distributed run.
//! - `world_node info --scenario FILE [--json]`: name, number of agents, dimension.
//!
//! Exit status: 0 the run completed (whatever the objectives say), 2 bad input,
//! 3 the run stopped early (non-finite input; see summary.json), 1 other failures.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use formation_core::Scenario;
use world_node::sim::Overrides;
use world_node::simulate;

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
    /// Draws a finished run (trajectories.svg, min_distance.svg, velocity_disagreement.svg).
    Plot(PlotArgs),
    /// Prints the one-screen report of a distributed run from its files (launch.sh keeps it
    /// as report.txt).
    Report(PlotArgs),
    /// Validates a scenario and prints what a launcher needs: name, n_agents, dimension.
    Info(InfoArgs),
}

#[derive(clap::Args)]
struct InfoArgs {
    /// Scenario file (TOML, see scenarios/).
    #[arg(long)]
    scenario: PathBuf,
    /// One JSON object instead of `key value` lines.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct PlotArgs {
    /// A run folder holding summary.json and trajectory.csv.
    #[arg(long)]
    run: PathBuf,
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
}

const EXIT_BAD_INPUT: u8 = 2;
const EXIT_STOPPED: u8 = 3;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate(args) => run_simulate(args),
        Command::Run(args) => run::main(args),
        Command::Plot(args) => run_plot(args),
        Command::Report(args) => match world_node::report::run_report(&args.run) {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_BAD_INPUT)
            }
        },
        Command::Info(args) => run_info(args),
    }
}

fn run_info(args: InfoArgs) -> ExitCode {
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: --scenario: {e}");
            return ExitCode::from(EXIT_BAD_INPUT);
        }
    };
    let (name, n, dim) = (&scenario.name, scenario.n_agents(), scenario.dimension);
    if args.json {
        let info = serde_json::json!({"name": name, "n_agents": n, "dimension": dim});
        println!("{info}");
    } else {
        println!("name {name}\nn_agents {n}\ndimension {dim}");
    }
    ExitCode::SUCCESS
}

fn run_plot(args: PlotArgs) -> ExitCode {
    match world_node::plot::plot_run(&args.run) {
        Ok(files) => {
            for f in files {
                println!("wrote {}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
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
    let options = args.overrides.options(Some(args.out.clone()));
    match simulate(&scenario, &options) {
        Ok(summary) => {
            print!("{}", summary.report());
            println!(
                "  wrote {}/summary.json and trajectory.csv",
                args.out.display()
            );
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
