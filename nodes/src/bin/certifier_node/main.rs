//! `certifier_node`: the connectivity certificate from the command line (`certify`, `bench`,
//! `generate-ring`: thin wrappers over the `formation_certifier` library) and as the ROS 2 node
//! `/formation/certifier` (`run`, in `run.rs`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use formation_certifier::basis::BasisKind;
use formation_certifier::bench::{baseline_table, bench_one, has_cvxpy, run_bench, Case};
use formation_certifier::problems::{CSpace, Sparsity};
use formation_certifier::ring::ring_scenario_toml;
use formation_certifier::{certify_observed, CertifyOptions, Formulation, StructuredMargin};
use formation_core::exit::Process;
use formation_core::Scenario;
use formation_world::progress::{ProgressMode, Stages};

mod margin;
mod run;

#[derive(Parser)]
#[command(
    name = "certifier_node",
    version,
    about = "Robust connectivity certificate (Han & Panagou, Section III.A) on Clarabel"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum FormulationArg {
    /// paper if its dense Gram matrix is small (<= 40 rows), else structured
    Auto,
    /// Theorem 1 as printed: dense P, R, Gram matrix (small N only)
    Paper,
    /// grounded Laplacian with sparse multipliers and Gram matrix (scales)
    Structured,
}

#[derive(Clone, Copy, ValueEnum)]
enum BasisArg {
    /// orthonormal (Helmert) basis of the complement of 1
    Orthonormal,
    /// M = [I; -1^T]
    Incidence,
}

#[derive(Clone, Copy, ValueEnum)]
enum SparsityArg {
    /// node-aligned clique blocks from a chordal extension of L_g's pattern
    Cliques,
    /// one sparse cone; Clarabel's chordal decomposition splits it
    Pattern,
    /// one sparse cone on a node-aligned chordal extension of L_g's pattern
    ChordalPattern,
    /// clique blocks from a chordal extension of the Gram rows' own sparsity graph
    GramChordal,
    /// dense multipliers and Gram matrix
    Dense,
}

#[derive(Clone, Copy, ValueEnum)]
enum CSpaceArg {
    /// S_H - c I >= 0, as eq. (12) prints it: H - c phi^T phi I is SOS
    Gram,
    /// H - c I is SOS
    Polynomial,
}

#[derive(Clone, Copy, ValueEnum)]
enum MarginArg {
    /// lambda_min of the grounded Laplacian (robust; a weak lambda_2 bound)
    Grounded,
    /// lambda_2 itself through the lifted program (the mean as tree variables; slower)
    Lambda2,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run as the ROS 2 node /formation/certifier: certify, publish on /formation/certificate.
    #[command(after_help = Process::CertifierRun.help())]
    Run(run::RunArgs),
    /// Decide whether G(t0, theta) is connected for every theta in Omega.
    #[command(after_help = Process::CertifierCertify.help())]
    Certify {
        /// Scenario TOML file.
        #[arg(long)]
        scenario: PathBuf,
        #[arg(long, value_enum, default_value = "auto")]
        formulation: FormulationArg,
        /// M of Lemma 2 for Theorem 1 (paper formulation).
        #[arg(long, value_enum, default_value = "orthonormal")]
        basis: BasisArg,
        /// Where Theorem 1's c I is subtracted.
        #[arg(long, value_enum, default_value = "gram")]
        c_space: CSpaceArg,
        /// Degree of P(theta) (even; odd rounds up).
        #[arg(long, default_value_t = 0)]
        p_degree: u32,
        /// Degree of the SOS multipliers R_i(theta) (even; odd rounds up).
        #[arg(long, default_value_t = 0)]
        r_degree: u32,
        /// Agent (1-based) removed for the grounded Laplacian (structured); default: highest degree.
        #[arg(long)]
        ground: Option<usize>,
        /// What the structured formulation bounds and certifies with.
        #[arg(long, value_enum, default_value = "grounded")]
        margin: MarginArg,
        /// How the structured formulation exploits sparsity.
        #[arg(long, value_enum, default_value = "cliques")]
        sparsity: SparsityArg,
        /// Certified iff the verified c* exceeds this.
        #[arg(long, default_value_t = formation_certifier::DEFAULT_CERTIFY_TOL)]
        tol: f64,
        /// Print one JSON object instead of the summary.
        #[arg(long)]
        json: bool,
        /// Turn Clarabel's equilibration off (first attempt; retries change settings anyway).
        #[arg(long)]
        no_equilibrate: bool,
        /// Keep free Gram entries for coefficients that must vanish (structured; default is
        /// term sparsity: they get none, a restriction that shrinks the cliques).
        #[arg(long)]
        no_term_sparsity: bool,
        /// No bound without an SDP: neither the concavity cells (module cells, used when
        /// every weight is affine and Omega a ball or a box) nor the weights' floors (module
        /// floors, used where level 0's SDP would need more than 1 GiB). `--margin lambda2`
        /// is then the lifted SDP only, and beside a grounded margin lambda2_lower_bound
        /// comes from interlacing.
        #[arg(long)]
        no_cells: bool,
        /// Seconds (from the start of the SDPs) the hierarchy may spend raising the multiplier
        /// degree and dropping term sparsity before answering inconclusive; 0 turns it off.
        #[arg(long, default_value_t = formation_certifier::DEFAULT_ESCALATION_SECONDS)]
        escalation_seconds: f64,
        /// Show Clarabel's iteration log.
        #[arg(long)]
        verbose: bool,
        /// No progress on stderr (default: a spinner with the stage on a terminal, else a
        /// line per stage: sampling, level 0, the hierarchy).
        #[arg(long)]
        quiet: bool,
    },
    /// Print the synthetic ring scenario of size N (scenarios/ring50_certify.toml is N = 50).
    GenerateRing {
        #[arg(long)]
        n: usize,
    },
    /// Benchmark table on the ring family (each size in a fresh process; not a test).
    Bench {
        /// Sizes to run with the structured formulation.
        #[arg(long, value_delimiter = ',', default_value = "6,20,50,100,200")]
        sizes: Vec<usize>,
        /// Also run the paper formulation for sizes up to this.
        #[arg(long, default_value_t = 20)]
        paper_up_to: usize,
        /// Also run the lambda_2 margin (`--margin lambda2`: the concavity cells) for sizes up
        /// to this.
        #[arg(long, default_value_t = 10_000)]
        lambda2_up_to: usize,
        /// Also run the lifted lambda_2 program (`--margin lambda2 --no-cells`) for sizes up
        /// to this.
        #[arg(long, default_value_t = 50)]
        lifted_up_to: usize,
        /// Run the cvxpy + SCS baseline (certifier/bench/cvxpy_baseline.py) for sizes up
        /// to this (0: none).
        #[arg(long, default_value_t = 100)]
        baseline_up_to: usize,
        /// The Python with cvxpy for the baseline; default: $VIRTUAL_ENV/bin/python, else
        /// .venv-bench/bin/python (launch_scripts/setup_bench_venv.sh), else python3.
        #[arg(long)]
        python: Option<PathBuf>,
    },
    /// One benchmark measurement as a JSON line (used by `bench`).
    #[command(hide = true)]
    BenchOne {
        #[arg(long)]
        n: usize,
        #[arg(long, value_enum)]
        formulation: FormulationArg,
        #[arg(long, value_enum, default_value = "grounded")]
        margin: MarginArg,
        #[arg(long)]
        no_cells: bool,
    },
}

/// The baseline's Python when `--python` is not given.
fn default_python() -> PathBuf {
    let venv = std::env::var_os("VIRTUAL_ENV").map(|v| PathBuf::from(v).join("bin/python"));
    venv.into_iter()
        .chain([PathBuf::from(".venv-bench/bin/python")])
        .find(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from("python3"))
}

fn structured_margin(m: MarginArg) -> StructuredMargin {
    match m {
        MarginArg::Grounded => StructuredMargin::Grounded,
        MarginArg::Lambda2 => StructuredMargin::Lambda2,
    }
}

fn formulation(f: FormulationArg) -> Formulation {
    match f {
        FormulationArg::Auto => Formulation::Auto,
        FormulationArg::Paper => Formulation::Paper,
        FormulationArg::Structured => Formulation::Structured,
    }
}

fn bad_input(field: &str, reason: &str) -> ExitCode {
    formation_ros::cli::BadInput::new(field, reason).report()
}

fn main() -> ExitCode {
    let cli: Cli = formation_ros::ros_args::node_args(|_| "certifier".to_string());
    match cli.command {
        Cmd::Run(args) => run::main(args),
        Cmd::Certify {
            scenario,
            formulation: f,
            basis,
            c_space,
            p_degree,
            r_degree,
            ground,
            margin,
            sparsity,
            no_equilibrate,
            no_term_sparsity,
            no_cells,
            escalation_seconds,
            tol,
            json,
            verbose,
            quiet,
        } => {
            let s = match Scenario::load(&scenario) {
                Ok(s) => s,
                Err(e) => return bad_input(&e.field, &e.reason),
            };
            let mut options = CertifyOptions {
                formulation: formulation(f),
                basis: match basis {
                    BasisArg::Orthonormal => BasisKind::Orthonormal,
                    BasisArg::Incidence => BasisKind::Incidence,
                },
                p_degree,
                r_degree,
                certify_tol: tol,
                escalation_seconds,
                structured_margin: structured_margin(margin),
                c_space: match c_space {
                    CSpaceArg::Gram => CSpace::Gram,
                    CSpaceArg::Polynomial => CSpace::Polynomial,
                },
                sparsity: match sparsity {
                    SparsityArg::Cliques => Sparsity::Cliques,
                    SparsityArg::Pattern => Sparsity::Pattern,
                    SparsityArg::Dense => Sparsity::Dense,
                    SparsityArg::ChordalPattern => Sparsity::ChordalPattern,
                    SparsityArg::GramChordal => Sparsity::GramChordal,
                },
                ..CertifyOptions::default()
            };
            options.solver.verbose = verbose;
            options.solver.equilibrate = !no_equilibrate;
            options.term_sparsity = !no_term_sparsity;
            options.lambda2_cells = !no_cells;
            if let Some(g) = ground {
                if g == 0 || g > s.n_agents() {
                    return bad_input(
                        "--ground",
                        &format!("agent {g} is not one of 1..={}", s.n_agents()),
                    );
                }
                options.ground_node = Some(g - 1);
            }
            let stages = Stages::new(ProgressMode::for_stderr(quiet), "certify");
            let outcome = certify_observed(&s, &options, &|what| stages.begin(what));
            stages.finish();
            let report = match outcome {
                Ok(r) => r,
                Err(formation_certifier::CertifyError::BadInput { field, reason }) => {
                    return bad_input(&field, &reason)
                }
                Err(e @ formation_certifier::CertifyError::Solver(_)) => {
                    eprintln!("error: {e}");
                    return ExitCode::FAILURE;
                }
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report).expect("report serialises")
                );
            } else {
                print!("{}", report.summary());
            }
            report.exit().into()
        }
        Cmd::GenerateRing { n } => match ring_scenario_toml(n) {
            Ok(t) => {
                print!("{t}");
                ExitCode::SUCCESS
            }
            Err(e) => bad_input("--n", &e),
        },
        Cmd::Bench {
            sizes,
            paper_up_to,
            lambda2_up_to,
            lifted_up_to,
            baseline_up_to,
            python,
        } => {
            let exe = match std::env::current_exe() {
                Ok(p) => p,
                Err(e) => return bad_input("bench", &format!("cannot find own executable: {e}")),
            };
            let mut cases = Vec::new();
            let case = |n, formulation, margin, cells| Case {
                n,
                formulation,
                margin,
                cells,
            };
            let (structured, lambda2) = (Formulation::Structured, StructuredMargin::Lambda2);
            for &n in &sizes {
                if n <= paper_up_to {
                    cases.push(case(
                        n,
                        Formulation::Paper,
                        StructuredMargin::Grounded,
                        true,
                    ));
                }
                cases.push(case(n, structured, StructuredMargin::Grounded, true));
                if n <= lambda2_up_to {
                    cases.push(case(n, structured, lambda2, true));
                }
                if n <= lifted_up_to {
                    cases.push(case(n, structured, lambda2, false));
                }
            }
            let (table, rows) = run_bench(&exe, &cases);
            print!("{table}");
            if baseline_up_to > 0 {
                let python = python.unwrap_or_else(default_python);
                if has_cvxpy(&python) {
                    print!("{}", baseline_table(&python, &rows, baseline_up_to));
                } else {
                    println!(
                        "baseline: {} cannot import cvxpy, skipped (launch_scripts/setup_bench_venv.sh makes one)",
                        python.display()
                    );
                }
            }
            ExitCode::SUCCESS
        }
        Cmd::BenchOne {
            n,
            formulation: f,
            margin,
            no_cells,
        } => match bench_one(Case {
            n,
            formulation: formulation(f),
            margin: structured_margin(margin),
            cells: !no_cells,
        }) {
            Ok(line) => {
                println!("{line}");
                ExitCode::SUCCESS
            }
            Err(e) => bad_input("bench-one", &e),
        },
    }
}
