//! `outsider`: a ROS 2 participant that tries to steer a run from outside, for the security
//! tests (issue 10, `tests/ros/secure_outsiders.rs`). Not a node of the system.
//!
//! - `outsider certificate --scenario FILE`: publishes a forged `/formation/certificate` with
//!   `certified = true` and FILE's digest (what the world and the agents would accept from
//!   the certifier), latched, once.
//! - `outsider steer --agent I --u X,Y,...`: reads `/formation/agent_I/state` and answers
//!   every new state with a plausible command on `/formation/agent_I/cmd`: finite, of the
//!   scenario's dimension, agent I's id, the state's step and incarnation, within any bound
//!   the world checks; only its value is not agent I's.
//!
//! Both then wait for the world's final `/formation/status` (finished, aborted or refused)
//! and print one JSON line: what was published, how many readers the forged writer matched
//! at most, the states seen (steer) and the final status. Without `--enclave` the participant
//! has no DDS Security at all (like a tool without the plugins); with `--enclave DIR` it joins
//! with that enclave's identity and permissions, e.g. agent 2's, which grant no
//! `/formation/agent_1/cmd`: RustDDS then refuses to create that topic
//! ("Not allowed to create the topic rt/formation/agent_1/cmd"), reported here as
//! `outsider: refused: ...`, exit 3.
//!
//! Exit status: 0 the world's final status arrived, 1 it did not within `--timeout` (or ROS 2
//! failed to start), 2 a bad flag, 3 DDS Security refused an endpoint.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};
use formation_msgs::std_msgs::Header;
use formation_msgs::{AgentState, Certificate, ControlInput, RunStatus};
use formation_ros::cli::{self, BadInput};
use formation_ros::security::Security;
use formation_ros::{self as ros, topics, RosError, RosNode};

#[derive(Parser)]
#[command(
    name = "outsider",
    about = "A participant that tries to steer a run from outside"
)]
struct Cli {
    /// DDS Security enclave to join with (default: no DDS Security at all).
    #[arg(long)]
    enclave: Option<PathBuf>,
    /// The node's fully qualified name (an enclave's grants name its node's services).
    #[arg(long, default_value = "/formation_tools/outsider")]
    node: String,
    /// Seconds to wait for the world's final status.
    #[arg(long, default_value_t = 120.0)]
    timeout: f64,
    #[command(subcommand)]
    role: Role,
}

#[derive(Subcommand)]
enum Role {
    /// Publish a forged certificate (certified = true) for the scenario in FILE.
    Certificate {
        #[arg(long)]
        scenario: PathBuf,
    },
    /// Answer agent I's every state with a forged command u.
    Steer {
        #[arg(long)]
        agent: usize,
        /// The command, comma-separated (the scenario's dimension).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        u: Vec<f64>,
    },
}

/// Exit status when DDS Security refused one of the participant's endpoints.
const REFUSED: u8 = 3;

fn main() -> ExitCode {
    ros::init_node_process();
    let cli = Cli::parse();
    let checked = check(&cli);
    let (security, certificate) = match checked {
        Ok(x) => x,
        Err(e) => return e.report(),
    };
    let Some((namespace, name)) = cli.node.rsplit_once('/') else {
        return BadInput::new("--node", "expected /NAMESPACE/NAME").report();
    };
    let outcome = ros::run_local(async {
        let mut node = RosNode::start_secured(namespace, name, &security)?;
        let report = match &cli.role {
            Role::Certificate { .. } => {
                let cert = certificate.clone().unwrap_or_default();
                forge_certificate(&mut node, cert, cli.timeout).await
            }
            Role::Steer { agent, u } => steer(&mut node, *agent, u, cli.timeout).await,
        };
        node.shutdown().await;
        report
    });
    match outcome {
        Ok(Ok(report)) => {
            println!("{report}");
            if report["final_status"].is_null() {
                eprintln!("outsider: no final status within {} s", cli.timeout);
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
        Ok(Err(e)) if e.0.contains("Not allowed") => {
            eprintln!("outsider: refused: {e}");
            ExitCode::from(REFUSED)
        }
        Ok(Err(e)) => {
            eprintln!("outsider: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("outsider: runtime: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The security and, for `certificate`, the forged certificate.
fn check(cli: &Cli) -> Result<(Security, Option<Certificate>), BadInput> {
    cli::positive("--timeout", cli.timeout)?;
    if !cli.node.starts_with('/') {
        return Err(BadInput::new("--node", "expected /NAMESPACE/NAME"));
    }
    let security = cli::security(cli.enclave.as_deref(), &cli.node)?;
    let certificate = match &cli.role {
        Role::Certificate { scenario } => Some(forged_certificate(&cli::scenario(scenario)?)),
        Role::Steer { agent, u } => {
            if *agent < 1 {
                return Err(BadInput::new("--agent", "agent ids start at 1"));
            }
            if u.is_empty() || u.iter().any(|x| !x.is_finite()) {
                return Err(BadInput::new("--u", "expected finite numbers, e.g. 50,0"));
            }
            None
        }
    };
    Ok((security, certificate))
}

/// What the certifier would publish for a certified `scenario`, with a marker of its source.
fn forged_certificate(scenario: &formation_core::Scenario) -> Certificate {
    Certificate {
        header: Header::default(),
        scenario: scenario.name.clone(),
        scenario_digest: scenario.digest.clone(),
        certified: true,
        verdict: "certified".into(),
        reason: String::new(),
        c_star: 1.0,
        lambda_lower_bound: 1.0,
        lambda_upper_bound: 1.0,
        margin_quantity: "lambda_2".into(),
        lambda2_lower_bound: 1.0,
        witness_theta: Vec::new(),
        witness_lambda: f64::NAN,
        solver_status: "forged".into(),
        exit_code: 0,
        report_json: r#"{"certified": true, "source": "outsider"}"#.into(),
    }
}

fn refused(what: &str, e: RosError) -> RosError {
    RosError(format!("{what}: {}", e.0))
}

async fn forge_certificate(
    node: &mut RosNode,
    cert: Certificate,
    timeout: f64,
) -> Result<serde_json::Value, RosError> {
    let topic = topics::certificate();
    let publisher = node
        .publisher(&topic)
        .map_err(|e| refused(&format!("publisher {topic}"), e))?;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let tasks = vec![ros::forward(
        node.subscription(&topics::run_status())?,
        tx,
        Seen::Status,
    )];
    // Published once: transient-local durability hands it to every reader that matches.
    ros::publish(&publisher, cert).await?;
    let mut watch = Watch::new(timeout);
    while let Some(event) = watch
        .next(&mut rx, || node.subscription_count(&publisher))
        .await
    {
        if let Seen::Status(s) = event {
            watch.status(s);
        }
    }
    ros::stop_tasks(tasks).await;
    Ok(serde_json::json!({
        "role": "certificate",
        "participant": format!("{:?}", publisher.guid().prefix),
        "published": 1,
        "matched_readers": watch.matched,
        "final_status": watch.last.as_ref().map(|s| s.status),
        "final_verdict": watch.last.map(|s| s.verdict),
    }))
}

async fn steer(
    node: &mut RosNode,
    agent: usize,
    u: &[f64],
    timeout: f64,
) -> Result<serde_json::Value, RosError> {
    let topic = topics::control_input(agent);
    let publisher = node
        .publisher(&topic)
        .map_err(|e| refused(&format!("publisher {topic}"), e))?;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let tasks = vec![
        ros::forward(
            node.subscription(&topics::agent_state(agent))?,
            tx.clone(),
            Seen::State,
        ),
        ros::forward(node.subscription(&topics::run_status())?, tx, Seen::Status),
    ];
    let mut watch = Watch::new(timeout);
    let (mut seen, mut published) = (0u64, 0u64);
    let mut latest: Option<(u32, u64)> = None;
    while let Some(event) = watch
        .next(&mut rx, || node.subscription_count(&publisher))
        .await
    {
        match event {
            Seen::State(s) => {
                seen += 1;
                let key = (s.incarnation, s.step);
                if latest.is_some_and(|l| l >= key) {
                    continue;
                }
                latest = Some(key);
                let forged = ControlInput {
                    header: s.header.clone(),
                    step: s.step,
                    incarnation: s.incarnation,
                    id: s.id,
                    u: u.to_vec(),
                };
                // Counted when the writer took it (matched readers or not).
                if publisher.async_publish(forged).await.is_ok() {
                    published += 1;
                }
            }
            Seen::Status(s) => watch.status(s),
        }
    }
    ros::stop_tasks(tasks).await;
    Ok(serde_json::json!({
        "role": "steer",
        "participant": format!("{:?}", publisher.guid().prefix),
        "agent": agent,
        "states_seen": seen,
        "published": published,
        "matched_readers": watch.matched,
        "final_status": watch.last.as_ref().map(|s| s.status),
        "final_verdict": watch.last.map(|s| s.verdict),
    }))
}

/// Waits for the world's final status: hands out events until it came or the time is up,
/// and samples how many readers the forged writer matches (every event, every 100 ms).
struct Watch {
    deadline: tokio::time::Instant,
    matched: usize,
    last: Option<RunStatus>,
}

impl Watch {
    fn new(timeout: f64) -> Watch {
        Watch {
            deadline: tokio::time::Instant::now() + Duration::from_secs_f64(timeout),
            matched: 0,
            last: None,
        }
    }

    fn status(&mut self, s: RunStatus) {
        // Final: finished, aborted or refused.
        if s.status >= RunStatus::STATUS_FINISHED {
            self.last = Some(s);
        }
    }

    async fn next(
        &mut self,
        rx: &mut tokio::sync::mpsc::UnboundedReceiver<Seen>,
        matched: impl Fn() -> usize,
    ) -> Option<Seen> {
        loop {
            self.matched = self.matched.max(matched());
            if self.last.is_some() || tokio::time::Instant::now() >= self.deadline {
                return None;
            }
            let tick =
                (tokio::time::Instant::now() + Duration::from_millis(100)).min(self.deadline);
            match tokio::time::timeout_at(tick, rx.recv()).await {
                Ok(Some(event)) => return Some(event),
                Ok(None) => return None,
                Err(_) => {}
            }
        }
    }
}

enum Seen {
    State(AgentState),
    Status(RunStatus),
}
