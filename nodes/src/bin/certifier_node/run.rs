//! `certifier_node run --scenario FILE`: the certifier as the ROS 2 node
//! `/formation/certifier`.
//!
//! Runs [`certify`] on the initial uncertain topology and publishes the result once on
//! `/formation/certificate` (reliable, transient-local, keep-last 1: a late joiner gets it
//! on matching). It then stays up for late joiners until the world reports a final status on
//! `/formation/status` (finished, aborted or refused), or SIGINT/SIGTERM, or `--exit-after`.
//!
//! Exit status: the `certify` codes ([`formation_core::exit::Process::CertifierRun`]),
//! 1 ROS failure, 130/143 on SIGINT/SIGTERM.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use formation_certifier::{certify_observed, CertificateReport, CertifyOptions, Verdict};
use formation_core::heartbeat::Pulse;
use formation_core::{Exit, Scenario};
use formation_msgs::builtin_interfaces::Time;
use formation_msgs::std_msgs::Header;
use formation_msgs::RobustMargin;
use formation_msgs::{Certificate, GraphState, RunStatus};
use formation_ros::cli;
use formation_ros::security::Security;
use formation_ros::{self as ros, topics, Peers, RosNode, NAMESPACE};
use formation_world::margin::MarginRow;
use tokio::sync::mpsc;

use crate::margin::{self, Followed, Follower};

/// `certifier_node run` flags.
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
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json_out: Option<PathBuf>,
    /// Leave this many seconds after publishing, whatever the world does (default: stay
    /// until the world's final status or a signal).
    #[arg(long)]
    exit_after: Option<f64>,
    /// DDS Security enclave directory (SROS2 layout, launch_scripts/keystore.sh); without
    /// it the ROS_SECURITY_* variables decide (formation_ros::security).
    #[arg(long)]
    enclave: Option<PathBuf>,
    /// Rewrite this file about every 0.5 s while the process runs (formation_core::heartbeat;
    /// a thread the solver cannot block): the supervisor's watchdog.
    #[arg(long)]
    heartbeat: Option<PathBuf>,
    /// After the verdict, follow E(t) on /formation/edge_events (world_node run
    /// --edge-events) and publish the certified robust margin of the current uncertain graph
    /// on /formation/margin (latched) at t0 and after every edge event, on a thread beside
    /// the node (module margin).
    #[arg(long)]
    margin: bool,
    /// With --margin: write margin.csv and critical_links.csv into this folder (rewritten
    /// after every event; the columns of `world_node simulate --margin`).
    #[arg(long, requires = "margin")]
    margin_out: Option<PathBuf>,
}

enum Event {
    Status(RunStatus),
    Signal(Exit),
    /// A graph of /formation/edge_events (--margin).
    Edges(GraphState),
    /// The world's step of a /formation/graph sample (--margin: the margins' lag).
    WorldStep(u64),
    /// --margin: the world's last graph is followed (the series is complete).
    MarginComplete,
}

fn nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// The refusal reason in words, from the report (empty when certified).
fn reason(r: &CertificateReport) -> String {
    if r.certified {
        return String::new();
    }
    // The witness travels in its own fields (witness_theta, witness_lambda).
    match r.verdict {
        Verdict::Refuted => "G(t0, theta) is not connected for every theta in Omega".to_string(),
        _ => format!(
            "connectivity could not be certified (solver status {})",
            r.solver_status
        ),
    }
}

/// The message for a report.
pub fn to_message(r: &CertificateReport, scenario_digest: &str) -> Certificate {
    Certificate {
        header: Header {
            stamp: Time::from_secs_f64(0.0),
            frame_id: String::new(),
        },
        scenario: r.scenario.clone(),
        scenario_digest: scenario_digest.to_string(),
        certified: r.certified,
        verdict: r.verdict.to_string(),
        reason: reason(r),
        c_star: nan(r.c_star_verified.or(r.c_star)),
        lambda_lower_bound: nan(r.lambda_lower_bound),
        lambda_upper_bound: r.lambda_upper_bound,
        margin_quantity: r.margin_quantity.clone(),
        lambda2_lower_bound: nan(r.lambda2_lower_bound),
        witness_theta: r.witness_theta.clone().unwrap_or_default(),
        witness_lambda: nan(r.witness_lambda),
        solver_status: r.solver_status.clone(),
        exit_code: i32::from(r.exit().code()),
        report_json: serde_json::to_string(r).unwrap_or_default(),
    }
}

/// After leaving, how long the certifier stays for readers of its certificate still matched.
const LINGER: Duration = Duration::from_secs(2);

/// `--margin`: after the world's final status, how long the certifier waits for the world's
/// last edge event and for the margins of the events before it.
const MARGIN_DRAIN: Duration = Duration::from_secs(30);

/// Entry point of `certifier_node run`.
pub fn main(args: RunArgs) -> ExitCode {
    ros::init_node_process();
    let checked = cli::scenario(&args.scenario).and_then(|s| {
        if let Some(t) = args.exit_after {
            cli::non_negative("--exit-after", t)?;
        }
        let security = cli::security(
            args.enclave.as_deref(),
            &ros::ros_args::current().node_fqn(NAMESPACE, "certifier"),
        )?;
        Ok((s, security))
    });
    match checked {
        Ok((scenario, security)) => cli::run_node(run(args, scenario, security)),
        Err(e) => e.report(),
    }
}

async fn run(args: RunArgs, scenario: Scenario, security: Security) -> Exit {
    let pulse = Pulse::start(args.heartbeat.clone(), "certifying");
    // The agents take the certificate from the world's relay: not discovered (Peers).
    let peers = Peers::NotAgentsIn(NAMESPACE);
    let started =
        RosNode::start_with(NAMESPACE, "certifier", &security, peers).and_then(|mut n| {
            if args.parameter_services {
                n.serve_parameters()?;
            }
            Ok(n)
        });
    let mut node = match started {
        Ok(n) => n,
        Err(e) => {
            tracing::error!("certifier: {e}");
            return Exit::Failure;
        }
    };
    let (tx, mut rx) = mpsc::unbounded_channel();
    let io = (|| -> Result<_, ros::RosError> {
        let p = node.publisher(&topics::certificate())?;
        let g = node.subscription(&topics::run_status())?;
        Ok((p, g))
    })();
    let (publisher, status) = match io {
        Ok(x) => x,
        Err(e) => {
            tracing::error!("certifier: {e}");
            return Exit::Failure;
        }
    };
    let mut tasks = vec![ros::forward(status, tx.clone(), Event::Status)];
    {
        let tx = tx.clone();
        tokio::task::spawn_local(async move {
            let code = ros::shutdown_signal().await;
            let _ = tx.send(Event::Signal(code));
        });
    }
    tracing::info!(
        "certifier: certifying the initial uncertain topology of '{}'",
        scenario.name
    );
    let started = Instant::now();
    // The SDP is CPU-bound: off the event loop, so signals are still handled.
    let digest = scenario.digest.clone();
    let scenario_for_margin = scenario.clone();
    let solve = tokio::task::spawn_blocking(move || {
        certify_observed(&scenario, &CertifyOptions::default(), &|stage| {
            tracing::info!("certifier: {stage}")
        })
    });
    tokio::pin!(solve);
    let report = loop {
        tokio::select! {
            r = &mut solve => break r,
            ev = rx.recv() => {
                if let Some(Event::Signal(code)) = ev {
                    tracing::warn!("certifier: stopped by signal while certifying");
                    return code;
                }
                // Status updates while certifying: nothing to do yet.
            }
        }
    };
    let report = match report {
        Ok(Ok(r)) => r,
        Ok(Err(e @ formation_certifier::CertifyError::BadInput { .. })) => {
            tracing::error!("certifier: {e}");
            return Exit::BadInput;
        }
        Ok(Err(e)) => {
            tracing::error!("certifier: {e}");
            return Exit::Failure;
        }
        Err(e) => {
            tracing::error!("certifier: the certificate computation failed: {e}");
            return Exit::Failure;
        }
    };
    for line in report.summary().lines() {
        tracing::info!("certifier: {line}");
    }
    tracing::info!(
        "certifier: computed in {:.2} s",
        started.elapsed().as_secs_f64()
    );
    if let Some(path) = &args.json_out {
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        if let Err(e) = std::fs::write(path, text + "\n") {
            tracing::warn!("--json-out {}: {e}", path.display());
        }
    }
    pulse.set(|b| b.phase = "verdict".into());
    let msg = to_message(&report, &digest);
    if !report.certified {
        tracing::warn!(
            "certifier: REFUSED: {}; witness theta = {:?} (lambda_2 = {})",
            msg.reason,
            msg.witness_theta,
            msg.witness_lambda
        );
    }
    if let Err(e) = ros::publish(&publisher, msg).await {
        tracing::error!("certifier: cannot publish the certificate: {e}");
        return Exit::Failure;
    }
    tracing::info!(
        "certifier: published on {} (transient-local)",
        topics::certificate()
    );
    let mut code = report.exit();
    let mut run_finished = false;
    let mut follower = None;
    if args.margin {
        match follow_margin(&mut node, &tx, &args, &scenario_for_margin) {
            Ok((f, publisher, more)) => {
                tasks.extend(more);
                follower = Some((f, publisher));
            }
            Err(e) => {
                tracing::error!("certifier: --margin: {e}");
                return Exit::Failure;
            }
        }
    }
    let mut latest_step = 0u64;
    // --margin: the final status came (the run is over) and whether the series is complete.
    let (mut run_over, mut margin_complete): (Option<tokio::time::Instant>, bool) = (None, false);
    let deadline = args
        .exit_after
        .map(|t| tokio::time::Instant::now() + Duration::from_secs_f64(t));
    loop {
        let until = match (deadline, run_over) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let next = async {
            match until {
                Some(d) => tokio::time::timeout_at(d, rx.recv()).await.ok(),
                None => Some(rx.recv().await),
            }
        };
        let next = async {
            match follower.as_mut() {
                Some((f, publisher)) => tokio::select! {
                    ev = next => ev,
                    Some(followed) = f.out.recv() => match followed {
                        Followed::Row(row) => {
                            publish_margin(publisher, &row, latest_step).await;
                            Some(Some(Event::WorldStep(latest_step)))
                        }
                        Followed::Final => Some(Some(Event::MarginComplete)),
                    },
                },
                None => next.await,
            }
        };
        match next.await {
            Some(Some(Event::MarginComplete)) => {
                margin_complete = true;
                if run_over.is_some() {
                    break;
                }
            }
            Some(Some(Event::Edges(g))) => {
                latest_step = latest_step.max(g.step);
                if let Some((f, _)) = &follower {
                    f.push(g);
                }
            }
            Some(Some(Event::WorldStep(k))) => latest_step = latest_step.max(k),
            None => {
                if run_over.is_some() && !margin_complete {
                    tracing::warn!(
                        "certifier: the world's last edge event did not come within {} s: margin.csv may miss the last events",
                        MARGIN_DRAIN.as_secs()
                    );
                }
                break; // --exit-after, or the margin's drain
            }
            Some(None) => break,
            Some(Some(Event::Signal(c))) => {
                code = c;
                break;
            }
            Some(Some(Event::Status(g))) => {
                if matches!(
                    g.status,
                    RunStatus::STATUS_FINISHED
                        | RunStatus::STATUS_ABORTED
                        | RunStatus::STATUS_REFUSED
                ) {
                    tracing::info!(
                        "certifier: the world reports status {} at step {}; leaving",
                        g.status,
                        g.step
                    );
                    // Agents that ran steps had the certificate; after a refusal or an
                    // abort at step 0 some may still wait for it to learn why.
                    run_finished = g.status == RunStatus::STATUS_FINISHED;
                    if follower.is_none() || margin_complete {
                        break;
                    }
                    // The margin follows the world's last graph before leaving.
                    run_over = Some(tokio::time::Instant::now() + MARGIN_DRAIN);
                }
            }
        }
    }
    // Stay briefly for subscribers still being served, unless the run finished (then every
    // agent has had the certificate: waiting would only wait out the lease of a crashed
    // agent's subscription) or a signal says go. After a refusal the agents learn from this
    // certificate why they must not start (stress run 10 of 20 caught agents killed waiting
    // for it when the certifier left at once on STATUS_REFUSED).
    if !run_finished {
        ros::linger(LINGER, || {
            ros::stop_requested().is_none() && node.subscription_count(&publisher) > 0
        })
        .await;
    }
    ros::stop_tasks(tasks).await;
    drop(follower);
    drop(publisher);
    node.shutdown().await;
    code
}

/// The margin's endpoints and thread (`--margin`): /formation/edge_events and
/// /formation/graph forwarded as events, /formation/margin's publisher.
#[allow(clippy::type_complexity)]
fn follow_margin(
    node: &mut RosNode,
    tx: &mpsc::UnboundedSender<Event>,
    args: &RunArgs,
    scenario: &Scenario,
) -> Result<
    (
        Follower,
        ros2_client::Publisher<RobustMargin>,
        Vec<tokio::task::JoinHandle<()>>,
    ),
    ros::RosError,
> {
    let publisher = node.publisher(&topics::margin())?;
    let events = node.subscription(&topics::edge_events())?;
    let graph = node.subscription(&topics::graph())?;
    let tasks = vec![
        ros::forward(events, tx.clone(), Event::Edges),
        ros::forward(graph, tx.clone(), |g: GraphState| Event::WorldStep(g.step)),
    ];
    tracing::info!(
        "certifier: following {} for the robust margin on {}",
        topics::edge_events(),
        topics::margin()
    );
    let follower = Follower::start(scenario.clone(), args.margin_out.clone());
    Ok((follower, publisher, tasks))
}

/// One margin on /formation/margin; a failure is a warning (the run goes on without it).
async fn publish_margin(
    publisher: &ros2_client::Publisher<RobustMargin>,
    row: &MarginRow,
    latest: u64,
) {
    let msg = margin::to_message(row, latest);
    tracing::info!(
        "certifier: robust margin at step {}: lower {} upper {} ({}, {} edges, {:.4} s, lag {} steps)",
        msg.step,
        msg.lower,
        msg.upper,
        msg.method,
        msg.edges,
        msg.compute_seconds,
        msg.lag_steps
    );
    if let Err(e) = ros::publish(publisher, msg).await {
        tracing::warn!("certifier: margin of step {} not published: {e}", row.step);
    }
}
