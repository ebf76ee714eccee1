//! What the recorder holds, step by step: the lockstep gate of `launch.sh --record`.
//!
//! Every per-step topic is reliable with a keep-last-1 writer (formation_ros's QoS table): a
//! matched reader gets every sample, but a sample published before the writer matched the
//! recorder's reader is replaced by the next one. Matching is asynchronous and one-sided (a
//! reader may see a writer before the writer sees it), so no start-up wait can promise a
//! complete recording. The world therefore waits, before it publishes step k + 1, until the
//! recorder reports that it holds every agent's state, neighbour set and command of step k
//! and the latest graph and status samples: a sample is then never replaced before the
//! recorder has it, whoever matched whom first. [`StepTracker`] computes that report.

use std::collections::BTreeMap;

use formation_msgs::builtin_interfaces::Time;
use formation_msgs::std_msgs::Header;
use formation_msgs::RecorderProgress;

/// A received sample, as far as the bookkeeping cares (`agent` is 0-based and comes from the
/// topic the sample arrived on, never from its content).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sample {
    State { agent: usize, step: u64 },
    Neighbors { agent: usize, step: u64 },
    Command { agent: usize, step: u64 },
    Graph { step: u64, status: u8 },
    Status { step: u64, status: u8 },
}

/// What the recorder reports (`formation_msgs/RecorderProgress`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Progress {
    /// The latest step of which every agent's state, neighbour set and command is recorded.
    pub step: Option<u64>,
    /// The step of the latest `/formation/graph` sample recorded.
    pub graph_step: Option<u64>,
    /// The step of the latest `/formation/status` sample recorded.
    pub status_step: Option<u64>,
}

impl Progress {
    /// The wire message (`-1` for none).
    pub fn to_message(self) -> RecorderProgress {
        let wire = |s: Option<u64>| s.map_or(-1, |v| i64::try_from(v).unwrap_or(i64::MAX));
        RecorderProgress {
            header: Header {
                stamp: Time::default(),
                frame_id: String::new(),
            },
            step: wire(self.step),
            graph_step: wire(self.graph_step),
            status_step: wire(self.status_step),
        }
    }

    /// From the wire message (a negative step is none).
    pub fn from_message(m: &RecorderProgress) -> Progress {
        let step = |v: i64| u64::try_from(v).ok();
        Progress {
            step: step(m.step),
            graph_step: step(m.graph_step),
            status_step: step(m.status_step),
        }
    }

    /// Whether the recorder holds step `step` and the graph and status samples of steps up to
    /// `graph_step` and `status_step` (what the world published last).
    pub fn covers(&self, step: u64, graph_step: Option<u64>, status_step: Option<u64>) -> bool {
        let at_least = |have: Option<u64>, want: Option<u64>| match (have, want) {
            (_, None) => true,
            (Some(h), Some(w)) => h >= w,
            (None, Some(_)) => false,
        };
        at_least(self.step, Some(step))
            && at_least(self.graph_step, graph_step)
            && at_least(self.status_step, status_step)
    }
}

/// At most this many steps are tracked at once, and once a step is complete only the steps
/// up to this far beyond it (a forged step number cannot grow memory; under the gate the
/// samples are at most one step ahead).
pub const MAX_PENDING_STEPS: usize = 256;

const STATE: u8 = 1;
const NEIGHBORS: u8 = 2;
const COMMAND: u8 = 4;
const ALL: u8 = STATE | NEIGHBORS | COMMAND;

/// GraphState's and RunStatus's constants: finished, and the statuses after which the world
/// publishes nothing more (finished, aborted, refused).
const FINISHED: u8 = 2;
fn is_terminal(status: u8) -> bool {
    matches!(status, 2..=4)
}

/// Counts, per step, which of the 3 N per-step samples arrived.
#[derive(Clone, Debug)]
pub struct StepTracker {
    n_agents: usize,
    /// Per pending step: a bit set per agent, and how many agents are complete.
    pending: BTreeMap<u64, (Vec<u8>, usize)>,
    progress: Progress,
    /// The world's final graph and status samples (finished, aborted or refused): step and
    /// status.
    final_graph: Option<(u64, u8)>,
    final_status: Option<(u64, u8)>,
}

impl StepTracker {
    pub fn new(n_agents: usize) -> StepTracker {
        StepTracker {
            n_agents,
            pending: BTreeMap::new(),
            progress: Progress::default(),
            final_graph: None,
            final_status: None,
        }
    }

    /// Takes `sample` into account; true when [`StepTracker::progress`] changed.
    pub fn observe(&mut self, sample: Sample) -> bool {
        let before = self.progress;
        match sample {
            Sample::State { agent, step } => self.mark(agent, step, STATE),
            Sample::Neighbors { agent, step } => self.mark(agent, step, NEIGHBORS),
            Sample::Command { agent, step } => self.mark(agent, step, COMMAND),
            Sample::Graph { step, status } => {
                raise(&mut self.progress.graph_step, step);
                if is_terminal(status) {
                    self.final_graph = Some((step, status));
                }
            }
            Sample::Status { step, status } => {
                raise(&mut self.progress.status_step, step);
                if is_terminal(status) {
                    self.final_status = Some((step, status));
                }
            }
        }
        self.progress != before
    }

    pub fn progress(&self) -> Progress {
        self.progress
    }

    /// The world's final graph sample (finished, aborted or refused) is recorded: what is
    /// still missing can only be in flight on other topics.
    pub fn final_graph_seen(&self) -> bool {
        self.final_graph.is_some()
    }

    /// Everything of the run is recorded: the final graph and status and, when the run
    /// finished, every sample of its last step (samples of different writers arrive in any
    /// order: the final graph can overtake the last commands and the final status).
    pub fn finished(&self) -> bool {
        match (self.final_graph, self.final_status) {
            (Some((step, status)), Some(_)) => {
                status != FINISHED || self.progress.step.is_some_and(|s| s >= step)
            }
            _ => false,
        }
    }

    fn mark(&mut self, agent: usize, step: u64, bit: u8) {
        let window = MAX_PENDING_STEPS as u64;
        let outside = |s: u64| step <= s || step - s > window;
        if agent >= self.n_agents || self.progress.step.is_some_and(outside) {
            return;
        }
        if !self.pending.contains_key(&step) && self.pending.len() >= MAX_PENDING_STEPS {
            return;
        }
        let n = self.n_agents;
        let (bits, complete) = self.pending.entry(step).or_insert_with(|| (vec![0; n], 0));
        let was = bits[agent];
        bits[agent] |= bit;
        if was != ALL && bits[agent] == ALL {
            *complete += 1;
        }
        if *complete == n {
            raise(&mut self.progress.step, step);
            self.pending = self.pending.split_off(&(step + 1));
        }
    }
}

fn raise(slot: &mut Option<u64>, value: u64) {
    if slot.is_none_or(|s| value > s) {
        *slot = Some(value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn whole_step(t: &mut StepTracker, n: usize, step: u64) {
        for agent in 0..n {
            t.observe(Sample::State { agent, step });
            t.observe(Sample::Neighbors { agent, step });
            t.observe(Sample::Command { agent, step });
        }
    }

    #[test]
    fn a_step_counts_once_every_agent_state_neighbour_set_and_command_is_in() {
        let mut t = StepTracker::new(2);
        for agent in 0..2 {
            t.observe(Sample::State { agent, step: 0 });
            t.observe(Sample::Neighbors { agent, step: 0 });
        }
        t.observe(Sample::Command { agent: 0, step: 0 });
        assert_eq!(t.progress().step, None, "agent 2's command is missing");
        // A duplicate does not complete anything.
        t.observe(Sample::Command { agent: 0, step: 0 });
        assert_eq!(t.progress().step, None);
        assert!(t.observe(Sample::Command { agent: 1, step: 0 }));
        assert_eq!(t.progress().step, Some(0));
        whole_step(&mut t, 2, 1);
        assert_eq!(t.progress().step, Some(1));
        // A late sample of an old step changes nothing.
        assert!(!t.observe(Sample::State { agent: 0, step: 0 }));
    }

    #[test]
    fn graph_and_status_steps_and_the_end_of_the_run() {
        let mut t = StepTracker::new(1);
        t.observe(Sample::Status { step: 0, status: 0 });
        t.observe(Sample::Graph { step: 0, status: 0 });
        let p = t.progress();
        assert_eq!((p.graph_step, p.status_step), (Some(0), Some(0)));
        assert!(!t.finished());
        whole_step(&mut t, 1, 8);
        // The final graph overtook the final status and the last step's samples.
        t.observe(Sample::Graph { step: 9, status: 2 });
        assert!(t.final_graph_seen());
        assert!(!t.finished(), "the final status is missing");
        t.observe(Sample::Status { step: 9, status: 2 });
        assert!(!t.finished(), "step 9 is missing");
        whole_step(&mut t, 1, 9);
        assert!(t.finished());
        // An aborted run has no complete last step to wait for.
        let mut t = StepTracker::new(1);
        t.observe(Sample::Status { step: 3, status: 3 });
        t.observe(Sample::Graph { step: 3, status: 3 });
        assert!(t.finished());
    }

    #[test]
    fn covers_asks_for_the_step_and_the_latest_graph_and_status() {
        let p = Progress {
            step: Some(4),
            graph_step: Some(0),
            status_step: Some(0),
        };
        assert!(p.covers(4, Some(0), Some(0)));
        assert!(p.covers(3, None, None));
        assert!(!p.covers(5, Some(0), Some(0)));
        assert!(
            !p.covers(4, Some(4), Some(0)),
            "the graph of step 4 is not in"
        );
        assert!(!Progress::default().covers(0, None, None));
    }

    #[test]
    fn progress_round_trips_through_its_message() {
        for p in [
            Progress::default(),
            Progress {
                step: Some(7),
                graph_step: Some(0),
                status_step: None,
            },
        ] {
            assert_eq!(Progress::from_message(&p.to_message()), p);
        }
        assert_eq!(Progress::default().to_message().step, -1);
    }

    #[test]
    fn forged_agents_and_far_steps_cannot_grow_the_bookkeeping() {
        let mut t = StepTracker::new(2);
        t.observe(Sample::State { agent: 7, step: 0 });
        assert!(t.pending.is_empty());
        for step in 0..10_000 {
            t.observe(Sample::Command {
                agent: 0,
                step: 1_000_000 + step,
            });
        }
        assert_eq!(t.pending.len(), MAX_PENDING_STEPS);
        // A step found complete among them moves the window there and drops the rest below.
        whole_step(&mut t, 2, 1_000_000);
        assert_eq!(t.progress().step, Some(1_000_000));
        assert_eq!(t.pending.len(), MAX_PENDING_STEPS - 1);
        // Once a step is complete, only steps near it are tracked.
        let mut t = StepTracker::new(1);
        whole_step(&mut t, 1, 0);
        for step in 1000..2000 {
            t.observe(Sample::Command { agent: 0, step });
        }
        assert!(t.pending.is_empty());
        whole_step(&mut t, 1, 1);
        assert_eq!(t.progress().step, Some(1));
    }
}
