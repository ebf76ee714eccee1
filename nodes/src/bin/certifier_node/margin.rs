//! `certifier_node run --margin`: after its verdict the certifier follows E(t) on
//! `/formation/edge_events` and publishes the certified robust margin of the current
//! uncertain graph on `/formation/margin` (latched), with the series in `--margin-out`'s
//! `margin.csv` and `critical_links.csv`, as `world_node simulate --margin` writes them.
//!
//! The certification runs on a thread of its own ([`Follower`]), never in the world's step:
//! events queue up (the topic keeps 256 of them), and the lag in steps is reported with
//! each margin.

use std::path::PathBuf;
use std::sync::mpsc as std_mpsc;

use formation_core::Scenario;
use formation_msgs::builtin_interfaces::Time;
use formation_msgs::std_msgs::Header;
use formation_msgs::{GraphState, RobustMargin};
use formation_world::margin::{MarginRow, MarginSeries};
use tokio::sync::mpsc;

/// The edges of a graph message as the monitor takes them: 0-based pairs with
/// `edge_uncertain`. `None` when the message does not describe a graph of `n` agents with a
/// flag per edge (without the flags an edge of E(t0) that broke and came back, weighing 1,
/// could not be told from one that kept G_ij(theta)).
pub fn flagged_edges(g: &GraphState, n: usize) -> Option<Vec<(usize, usize, bool)>> {
    let m = g.edge_i.len();
    if g.edge_j.len() != m || g.edge_uncertain.len() != m || g.n_agents as usize != n {
        return None;
    }
    g.edge_i
        .iter()
        .zip(&g.edge_j)
        .enumerate()
        .map(|(e, (&i, &j))| {
            let (i, j) = (i as usize, j as usize);
            let valid = i >= 1 && j >= 1 && i <= n && j <= n && i != j;
            valid.then_some((i - 1, j - 1, g.edge_uncertain[e]))
        })
        .collect()
}

/// A row as the message publishes it; `lag_steps` from the world's latest step seen.
pub fn to_message(row: &MarginRow, latest_step: u64) -> RobustMargin {
    let m = &row.margin;
    let one_based = |v: usize| (v + 1) as u32;
    let mut msg = RobustMargin {
        header: Header {
            stamp: Time::from_secs_f64(row.t),
            frame_id: String::new(),
        },
        step: row.step,
        t: row.t,
        certified: m.lower.is_some_and(|l| l > 0.0),
        lower: m.lower.unwrap_or(f64::NAN),
        upper: m.upper,
        upper_theta: m.upper_theta.clone(),
        method: m.method.as_str().to_string(),
        edges: m.edges as u32,
        compute_seconds: m.compute_seconds,
        lag_steps: latest_step.saturating_sub(row.step),
        ..RobustMargin::default()
    };
    for b in &row.critical.bridges {
        msg.bridge_i.push(one_based(b.i));
        msg.bridge_j.push(one_based(b.j));
    }
    for c in &row.critical.top {
        msg.critical_i.push(one_based(c.i));
        msg.critical_j.push(one_based(c.j));
        msg.critical_lower.push(c.lower.unwrap_or(f64::NAN));
    }
    msg
}

/// What the monitor's thread hands back.
pub enum Followed {
    /// A new row (G(t0, theta)'s first).
    Row(Box<MarginRow>),
    /// The world's last graph (its status no longer running) is followed: the series is
    /// complete and written.
    Final,
}

/// The monitor's thread: graphs in, rows out.
pub struct Follower {
    events: std_mpsc::Sender<GraphState>,
    pub out: mpsc::UnboundedReceiver<Followed>,
}

impl Follower {
    /// Starts the thread on `scenario`; `out`: the folder of margin.csv (rewritten after
    /// every row).
    pub fn start(scenario: Scenario, out: Option<PathBuf>) -> Follower {
        let (events, inbox) = std_mpsc::channel::<GraphState>();
        let (tx, followed) = mpsc::unbounded_channel();
        std::thread::spawn(move || {
            let n = scenario.n_agents();
            let mut series = MarginSeries::start_at(&scenario, 0.0, 0);
            let save = |series: &MarginSeries| {
                if let Some(dir) = &out {
                    if let Err(e) = series.write(dir) {
                        tracing::warn!("certifier: margin.csv not written: {e}");
                    }
                }
            };
            save(&series);
            let _ = tx.send(Followed::Row(Box::new(series.rows[0].clone())));
            for g in inbox {
                let last = g.status != GraphState::STATUS_RUNNING;
                let Some(edges) = flagged_edges(&g, n) else {
                    tracing::warn!(
                        "certifier: edge event of step {} is not a graph of {n} agents",
                        g.step
                    );
                    continue;
                };
                if let Some(row) = series.follow(g.t, g.step, &edges).cloned() {
                    save(&series);
                    if row.margin.is_alarming() {
                        tracing::warn!(
                            "certifier: the robust margin at step {} is not proven positive ({:?})",
                            row.step,
                            row.margin.lower
                        );
                    }
                    if tx.send(Followed::Row(Box::new(row))).is_err() {
                        break;
                    }
                }
                if last && tx.send(Followed::Final).is_err() {
                    break;
                }
            }
        });
        Follower {
            events,
            out: followed,
        }
    }

    /// Queues a graph of `/formation/edge_events`.
    pub fn push(&self, g: GraphState) {
        let _ = self.events.send(g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flagged_edges_are_zero_based_and_checked() {
        let g = GraphState {
            n_agents: 3,
            edge_i: vec![1, 2],
            edge_j: vec![2, 3],
            edge_uncertain: vec![true, false],
            ..GraphState::default()
        };
        assert_eq!(
            flagged_edges(&g, 3),
            Some(vec![(0, 1, true), (1, 2, false)])
        );
        assert_eq!(flagged_edges(&g, 4), None);
        let bad = GraphState {
            edge_j: vec![2, 4],
            ..g.clone()
        };
        assert_eq!(flagged_edges(&bad, 3), None);
        let short = GraphState {
            edge_j: vec![2],
            ..g.clone()
        };
        assert_eq!(flagged_edges(&short, 3), None);
        let unflagged = GraphState {
            edge_uncertain: Vec::new(),
            ..g
        };
        assert_eq!(flagged_edges(&unflagged, 3), None);
    }
}
