//! `pingpong ping|pong`: the transport's own limit (issue 11, `launch_scripts/bench_runtime.sh`).
//!
//! `pong` echoes every sample of `/formation/bench/ping` on `/formation/bench/pong`; `ping`
//! sends round r, waits for its echo, sends round r + 1, and prints the round-trip times as one
//! JSON line. Both topics have the message (`AgentState`, n = 2) and QoS (reliable,
//! transient-local, keep-last 1) of the agents' state and command topics, so a lockstep step
//! (world to agent to world) can be compared with one round trip. The first `--warmup` rounds
//! (discovery and matching included) are not counted.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use formation_msgs::AgentState;
use formation_ros::{self as ros, topics, RosError, RosNode};
use futures::StreamExt;
use ros2_client::{Publisher, Subscription};

#[derive(Parser)]
#[command(name = "pingpong", about = "DDS round trip on the state/command QoS")]
struct Cli {
    #[command(subcommand)]
    role: Role,
}

#[derive(Subcommand)]
enum Role {
    /// Send rounds and time their echoes.
    Ping {
        /// Rounds timed (at least 1).
        #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..))]
        rounds: u64,
        /// Rounds before those, not timed (discovery, matching, caches).
        #[arg(long, default_value_t = 200)]
        warmup: u64,
        /// Seconds to wait for one echo.
        #[arg(long, default_value_t = 30.0)]
        timeout: f64,
    },
    /// Echo until the last round.
    Pong {
        /// Seconds to wait for the next round.
        #[arg(long, default_value_t = 60.0)]
        timeout: f64,
    },
}

/// The step of the sample that ends the exchange.
const LAST: u64 = u64::MAX;

fn main() -> ExitCode {
    ros::init_node_process();
    let cli: Cli = formation_ros::ros_args::node_args(|_| "pingpong".to_string());
    let outcome = ros::run_local(async move {
        match cli.role {
            Role::Ping {
                rounds,
                warmup,
                timeout,
            } => ping(rounds, warmup, Duration::from_secs_f64(timeout)).await,
            Role::Pong { timeout } => pong(Duration::from_secs_f64(timeout)).await,
        }
    });
    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("pingpong: {e}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("pingpong: runtime: {e}");
            ExitCode::FAILURE
        }
    }
}

fn sample(step: u64) -> AgentState {
    AgentState {
        step,
        id: 1,
        position: vec![step as f64, 0.0],
        velocity: vec![0.0, 0.0],
        ..Default::default()
    }
}

async fn ping(rounds: u64, warmup: u64, timeout: Duration) -> Result<(), RosError> {
    let mut node = RosNode::start(topics::bench_ping().namespace.as_str(), "ping")?;
    let out = node.publisher(&topics::bench_ping())?;
    let echoes = node.subscription(&topics::bench_pong())?;
    let timed = time_rounds(&out, &echoes, rounds, warmup, timeout).await;
    if timed.is_ok() {
        ros::linger(Duration::from_secs(2), || node.subscription_count(&out) > 0).await;
    }
    drop((echoes, out));
    node.shutdown().await;
    println!("{}", summary(&mut timed?));
    Ok(())
}

/// Sends round r, waits for its echo, for `warmup + rounds` rounds, then the last sample; the
/// round trips of the timed rounds, in microseconds.
async fn time_rounds(
    out: &Publisher<AgentState>,
    echoes: &Subscription<AgentState>,
    rounds: u64,
    warmup: u64,
    timeout: Duration,
) -> Result<Vec<f64>, RosError> {
    let stream = echoes.async_stream();
    futures::pin_mut!(stream);
    let mut rtt_us = Vec::with_capacity(rounds as usize);
    for r in 0..warmup + rounds {
        let sent = Instant::now();
        ros::publish(out, sample(r)).await?;
        loop {
            match tokio::time::timeout(timeout, stream.next()).await {
                Err(_) => return Err(RosError(format!("no echo of round {r} in {timeout:?}"))),
                Ok(None) => return Err(RosError("the echo stream ended".into())),
                Ok(Some(Err(e))) => tracing::warn!("undecodable echo: {e:?}"),
                Ok(Some(Ok((m, _)))) if m.step == r => break,
                Ok(Some(Ok(_))) => {} // an older round, delivered again on (re)match
            }
        }
        if r >= warmup {
            rtt_us.push(sent.elapsed().as_secs_f64() * 1e6);
        }
    }
    ros::publish(out, sample(LAST)).await?;
    Ok(rtt_us)
}

async fn pong(timeout: Duration) -> Result<(), RosError> {
    let mut node = RosNode::start(topics::bench_pong().namespace.as_str(), "pong")?;
    let out = node.publisher(&topics::bench_pong())?;
    let rounds = node.subscription(&topics::bench_ping())?;
    let echoed = echo(&out, &rounds, timeout).await;
    drop((rounds, out));
    node.shutdown().await;
    echoed
}

/// Echoes every round until the last one.
async fn echo(
    out: &Publisher<AgentState>,
    rounds: &Subscription<AgentState>,
    timeout: Duration,
) -> Result<(), RosError> {
    let stream = rounds.async_stream();
    futures::pin_mut!(stream);
    loop {
        match tokio::time::timeout(timeout, stream.next()).await {
            Err(_) => return Err(RosError(format!("no round in {timeout:?}"))),
            Ok(None) => return Err(RosError("the round stream ended".into())),
            Ok(Some(Err(e))) => tracing::warn!("undecodable round: {e:?}"),
            Ok(Some(Ok((m, _)))) if m.step == LAST => return Ok(()),
            Ok(Some(Ok((m, _)))) => ros::publish(out, sample(m.step)).await?,
        }
    }
}

/// Median, p99 and mean of the round trips, one JSON line.
fn summary(rtt_us: &mut [f64]) -> serde_json::Value {
    rtt_us.sort_by(f64::total_cmp);
    let at = |q: f64| rtt_us[((rtt_us.len() - 1) as f64 * q).round() as usize];
    let mean = rtt_us.iter().sum::<f64>() / rtt_us.len() as f64;
    serde_json::json!({
        "rounds": rtt_us.len(),
        "median_us": at(0.5),
        "p99_us": at(0.99),
        "mean_us": mean,
    })
}
