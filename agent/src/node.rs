//! What agent I does, as a plain state machine: events in ([`Event`]), actions out
//! ([`Action`]). No DDS, no async, no clock: the `agent_node` binary turns DDS samples into
//! events and actions into subscriptions and publications, so every rule below is unit-tested
//! without a network.
//!
//! - **Gating.** No command before a certificate with `certified = true` (unless
//!   `allow_uncertified`); a refusal ends the agent with [`Outcome::Refused`].
//! - **Local information only.** The agent's inputs are its own state, its neighbour set (ids,
//!   realised weights G_ij(theta) and the prefetch list, from the world's sensing/link layer),
//!   the states of the agents it subscribed to, the certificate and the run status.
//! - **Subscriptions follow the prefetch list** ([`Action::Subscribe`] /
//!   [`Action::Unsubscribe`]): a neighbour's state topic is open before the link appears.
//! - **When to compute u_i of (16).** Lockstep: once the own state, the neighbour set and every
//!   neighbour's state of step k are in, once per step. Real time: on every new own state, from
//!   the latest neighbour states.
//! - **Stale and duplicate samples** (a step older than the one held) are ignored; malformed
//!   ones (wrong id or size, non-finite numbers, bad id lists) are reported ([`Action::Warn`])
//!   and ignored.
//! - **A restarted world** resumes from its checkpoint with a higher `incarnation` and a step
//!   that may be lower than the one held: samples are ordered by (incarnation, step)
//!   ([`Stamp`]), so the agent answers the resumed step (the same numbers in lockstep).

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use formation_core::{Scenario, Verdict};
use formation_msgs::std_msgs::Header;
use formation_msgs::{AgentState, Certificate, ControlInput, NeighborSet, RunStatus};

use crate::{control_input, ControllerParams, Neighbor, OwnState};

/// How world and agents advance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Step k is computed from step-k data only (deterministic, equals the in-process run).
    Lockstep,
    /// The world integrates in (scaled) real time; agents answer from the latest data.
    Realtime,
}

impl FromStr for Mode {
    type Err = String;

    fn from_str(s: &str) -> Result<Mode, String> {
        match s {
            "lockstep" => Ok(Mode::Lockstep),
            "realtime" => Ok(Mode::Realtime),
            _ => Err(format!("expected lockstep or realtime, got '{s}'")),
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        })
    }
}

/// An input of the agent. Agent ids in events are 0-based.
#[derive(Clone, Debug)]
pub enum Event {
    /// A sample of the agent's own state topic.
    OwnState(AgentState),
    /// A sample of the agent's neighbour-set topic.
    NeighborSet(NeighborSet),
    /// A sample of agent `j`'s state topic (one the agent subscribed to).
    NeighborState(usize, AgentState),
    Certificate(Certificate),
    /// The world's run status (`/formation/status`).
    RunStatus(RunStatus),
}

/// What the agent asks its shell to do, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Open a subscription to agent `j`'s state topic (0-based).
    Subscribe(usize),
    /// Close the subscription to agent `j`'s state topic.
    Unsubscribe(usize),
    /// Publish u_i on the agent's command topic.
    Publish(ControlInput),
    /// Report something to the user (information).
    Info(String),
    /// Report an input that was ignored, with the reason.
    Warn(String),
    /// Stop: the run is over for this agent.
    Exit(Outcome),
}

/// Why the agent stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The world finished the run.
    Finished,
    /// The certificate (or the world) refused the initial topology with this verdict (refuted
    /// or inconclusive): no control was applied.
    Refused(Verdict),
    /// The world aborted the run, or went silent past the timeout.
    Lost,
}

/// Counters of how the state subscriptions followed the prefetch list.
#[derive(Clone, Copy, Default, Debug, PartialEq, Eq)]
pub struct Stats {
    pub opened: u64,
    pub closed: u64,
    /// Times u_i had to wait because a neighbour's state had not arrived at all yet (the
    /// prefetch horizon was too short for that link).
    pub waits_for_new_neighbor: u64,
    pub commands_sent: u64,
}

/// Where a sample belongs in the run: (world incarnation, step). A world restarted from its
/// checkpoint publishes a higher incarnation, whose steps supersede every step of the
/// earlier one.
pub type Stamp = (u32, u64);

fn state_stamp(s: &AgentState) -> Stamp {
    (s.incarnation, s.step)
}

fn set_stamp(s: &NeighborSet) -> Stamp {
    (s.incarnation, s.step)
}

/// Agent I's logic.
pub struct AgentNode {
    me: usize,
    mode: Mode,
    allow_uncertified: bool,
    scenario: Scenario,
    params: ControllerParams,
    certified: bool,
    own: Option<AgentState>,
    neighbors: Option<NeighborSet>,
    /// The agents whose state topic is subscribed (0-based), with the latest state of each.
    others: BTreeMap<usize, Option<AgentState>>,
    last_sent: Option<Stamp>,
    u: Vec<f64>,
    stats: Stats,
}

impl AgentNode {
    /// Agent `me` (0-based, `me < scenario.n_agents()`).
    pub fn new(scenario: Scenario, me: usize, mode: Mode, allow_uncertified: bool) -> AgentNode {
        let dim = scenario.dimension;
        AgentNode {
            me,
            mode,
            allow_uncertified,
            params: ControllerParams::from_scenario(&scenario),
            scenario,
            certified: allow_uncertified,
            own: None,
            neighbors: None,
            others: BTreeMap::new(),
            last_sent: None,
            u: vec![0.0; dim],
            stats: Stats::default(),
        }
    }

    /// Whether control is enabled (a certificate arrived, or `allow_uncertified`).
    pub fn certified(&self) -> bool {
        self.certified
    }

    /// The step of the latest own state, if any.
    pub fn last_step(&self) -> Option<u64> {
        self.own.as_ref().map(|s| s.step)
    }

    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The agents whose state topic is subscribed (0-based).
    pub fn subscribed(&self) -> impl Iterator<Item = usize> + '_ {
        self.others.keys().copied()
    }

    /// Handles one input; returns what to do, in order.
    pub fn handle(&mut self, event: Event) -> Vec<Action> {
        let mut actions = Vec::new();
        match event {
            Event::OwnState(s) => match self.check_state(&s, self.me) {
                Ok(()) if self.own.as_ref().is_none_or(|o| newer(&s, o)) => self.own = Some(s),
                Ok(()) => {}
                Err(e) => actions.push(Action::Warn(e)),
            },
            Event::NeighborSet(m) => match self.check_neighbors(&m) {
                Ok(())
                    if self
                        .neighbors
                        .as_ref()
                        .is_none_or(|o| set_stamp(&m) >= set_stamp(o)) =>
                {
                    self.neighbors = Some(m);
                    self.follow_prefetch(&mut actions);
                }
                Ok(()) => {}
                Err(e) => actions.push(Action::Warn(e)),
            },
            Event::NeighborState(j, s) => match self.check_state(&s, j) {
                Ok(()) => {
                    if let Some(slot) = self.others.get_mut(&j) {
                        if slot.as_ref().is_none_or(|o| newer(&s, o)) {
                            *slot = Some(s);
                        }
                    }
                }
                Err(e) => actions.push(Action::Warn(e)),
            },
            Event::Certificate(c) => self.on_certificate(&c, &mut actions),
            Event::RunStatus(g) => self.on_run_status(&g, &mut actions),
        }
        if self.certified && !actions.iter().any(|a| matches!(a, Action::Exit(_))) {
            if let Some(cmd) = self.command() {
                self.last_sent = Some((cmd.incarnation, cmd.step));
                self.stats.commands_sent += 1;
                actions.push(Action::Publish(cmd));
            }
        }
        actions
    }

    /// Nothing arrived for the shell's timeout (the certificate's before certification, a new
    /// own state after): the agent gives up.
    pub fn on_timeout(&self, seconds: f64) -> Vec<Action> {
        let id = self.me + 1;
        let at = self
            .own
            .as_ref()
            .map_or("none yet".to_string(), |s| format!("step {}", s.step));
        let what = if self.certified {
            format!("agent {id}: LOST: no new state from the world for {seconds} s (last: {at})")
        } else {
            format!("agent {id}: LOST: no certificate within {seconds} s (last state: {at})")
        };
        vec![Action::Warn(what), Action::Exit(Outcome::Lost)]
    }

    fn on_certificate(&mut self, c: &Certificate, actions: &mut Vec<Action>) {
        let id = self.me + 1;
        if let Some(why) = self.scenario.foreign_certificate(&c.scenario_digest) {
            actions.push(Action::Warn(format!(
                "agent {id}: ignored a certificate for '{}': {why}",
                c.scenario
            )));
            return;
        }
        if c.certified {
            if !self.certified {
                actions.push(Action::Info(format!(
                    "agent {id}: certificate received ({}), control enabled",
                    c.verdict
                )));
            }
            self.certified = true;
        } else if self.allow_uncertified {
            actions.push(Action::Warn(format!(
                "agent {id}: certificate REFUSED but --allow-uncertified: {}",
                c.reason
            )));
        } else {
            actions.push(Action::Warn(format!(
                "agent {id}: certificate REFUSED ({}): {}; witness theta = {:?} (lambda_2 = {}); no control applied",
                c.verdict, c.reason, c.witness_theta, c.witness_lambda
            )));
            actions.push(Action::Exit(Outcome::Refused(Verdict::of_refusal(
                &c.verdict,
            ))));
        }
    }

    fn on_run_status(&mut self, g: &RunStatus, actions: &mut Vec<Action>) {
        let id = self.me + 1;
        let sent = self.stats.commands_sent;
        match g.status {
            RunStatus::STATUS_FINISHED => {
                actions.push(Action::Info(format!(
                    "agent {id}: the world finished at step {}; {sent} commands sent",
                    g.step
                )));
                actions.push(Action::Exit(Outcome::Finished));
            }
            RunStatus::STATUS_ABORTED => {
                actions.push(Action::Warn(format!(
                    "agent {id}: the world aborted the run at step {} ({sent} commands sent, last for step {}): {}",
                    g.step,
                    self.last_sent.map_or("none".into(), |(_, k)| k.to_string()),
                    g.reason
                )));
                actions.push(Action::Exit(Outcome::Lost));
            }
            RunStatus::STATUS_REFUSED if !self.allow_uncertified => {
                actions.push(Action::Warn(format!(
                    "agent {id}: the world reports the refusal: {}",
                    g.reason
                )));
                actions.push(Action::Exit(Outcome::Refused(Verdict::of_refusal(
                    &g.verdict,
                ))));
            }
            _ => {}
        }
    }

    /// Subscriptions follow the prefetch list of the latest neighbour set.
    fn follow_prefetch(&mut self, actions: &mut Vec<Action>) {
        let Some(set) = &self.neighbors else { return };
        let want: Vec<usize> = set.prefetch.iter().map(|&j| j as usize - 1).collect();
        let stale: Vec<usize> = self
            .others
            .keys()
            .copied()
            .filter(|j| want.binary_search(j).is_err())
            .collect();
        for j in stale {
            self.others.remove(&j);
            self.stats.closed += 1;
            actions.push(Action::Unsubscribe(j));
        }
        for j in want {
            if let std::collections::btree_map::Entry::Vacant(e) = self.others.entry(j) {
                e.insert(None);
                self.stats.opened += 1;
                actions.push(Action::Subscribe(j));
            }
        }
    }

    /// The command u_i of (16) when the data for a new step is complete.
    fn command(&mut self) -> Option<ControlInput> {
        let own = self.own.as_ref()?;
        let set = self.neighbors.as_ref()?;
        let (k, stamp) = (own.step, state_stamp(own));
        if self.last_sent.is_some_and(|s| s >= stamp) {
            return None;
        }
        if self.mode == Mode::Lockstep && set_stamp(set) != stamp {
            return None;
        }
        let mut list = Vec::with_capacity(set.neighbors.len());
        for (&j1, &w) in set.neighbors.iter().zip(&set.weights) {
            let j = j1 as usize - 1;
            // Not received yet (a subscription that is still being matched): wait.
            let Some(state) = self.others.get(&j).and_then(Option::as_ref) else {
                self.stats.waits_for_new_neighbor += 1;
                return None;
            };
            if self.mode == Mode::Lockstep && state_stamp(state) != stamp {
                return None;
            }
            list.push(Neighbor {
                id: j,
                position: &state.position,
                velocity: &state.velocity,
                offset: &self.scenario.agents[j].offset,
                weight: w,
                formation: self.scenario.is_formation_edge(self.me, j),
            });
        }
        let me = OwnState {
            position: &own.position,
            velocity: &own.velocity,
            offset: &self.scenario.agents[self.me].offset,
        };
        control_input(&self.params, &me, list.iter(), &mut self.u);
        Some(ControlInput {
            header: Header {
                stamp: own.header.stamp,
                frame_id: "world".into(),
            },
            step: k,
            incarnation: own.incarnation,
            id: self.me as u32 + 1,
            u: self.u.clone(),
        })
    }

    fn check_state(&self, s: &AgentState, expect: usize) -> Result<(), String> {
        let dim = self.scenario.dimension;
        if s.id as usize != expect + 1 {
            return Err(invalid(
                "state",
                format!("id {} on agent {}'s topic", s.id, expect + 1),
            ));
        }
        if s.position.len() != dim || s.velocity.len() != dim {
            return Err(invalid(
                "state",
                format!(
                    "agent {}: {} / {} components, expected {dim}",
                    s.id,
                    s.position.len(),
                    s.velocity.len()
                ),
            ));
        }
        if let Some(x) = s
            .position
            .iter()
            .chain(&s.velocity)
            .find(|x| !x.is_finite())
        {
            return Err(invalid(
                "state",
                format!("agent {}: component {x} is not finite", s.id),
            ));
        }
        Ok(())
    }

    fn check_neighbors(&self, m: &NeighborSet) -> Result<(), String> {
        let (me1, n) = (self.me + 1, self.scenario.n_agents());
        let bad = |reason: String| Err(invalid("neighbour set", reason));
        if m.id as usize != me1 {
            return bad(format!("id {} on agent {me1}'s topic", m.id));
        }
        if m.weights.len() != m.neighbors.len() {
            return bad(format!(
                "{} neighbours but {} weights",
                m.neighbors.len(),
                m.weights.len()
            ));
        }
        if let Some(w) = m.weights.iter().find(|w| !w.is_finite()) {
            return bad(format!("weight {w} is not finite"));
        }
        for list in [&m.neighbors, &m.prefetch] {
            if let Some(w) = list.windows(2).find(|w| w[0] >= w[1]) {
                return bad(format!("ids not increasing: {} then {}", w[0], w[1]));
            }
            if let Some(j) = list
                .iter()
                .find(|&&j| j < 1 || j as usize > n || j as usize == me1)
            {
                return bad(format!("id {j} is not another agent of 1..={n}"));
            }
        }
        if let Some(j) = m
            .neighbors
            .iter()
            .find(|j| m.prefetch.binary_search(j).is_err())
        {
            return bad(format!("neighbour {j} missing from the prefetch list"));
        }
        Ok(())
    }
}

/// `a` supersedes or repeats `b` (a duplicate changes nothing).
fn newer(a: &AgentState, b: &AgentState) -> bool {
    state_stamp(a) >= state_stamp(b)
}

/// A message that cannot be used, with the reason.
fn invalid(what: &str, reason: String) -> String {
    format!("ignored a malformed {what}: {reason}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation_msgs::builtin_interfaces::Time;

    fn example2() -> Scenario {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/example2.toml");
        Scenario::load(&path).expect("scenarios/example2.toml")
    }

    /// Agent 3 (0-based 2): in Example 2's initial tree its neighbours are 2, 4 and 5.
    const ME: usize = 2;

    fn agent(mode: Mode) -> AgentNode {
        AgentNode::new(example2(), ME, mode, false)
    }

    fn state(s: &Scenario, j: usize, step: u64) -> AgentState {
        AgentState {
            header: Header {
                stamp: Time::from_secs_f64(step as f64 * 0.01),
                frame_id: "world".into(),
            },
            step,
            incarnation: 0,
            id: j as u32 + 1,
            position: s.agents[j].position.clone(),
            velocity: vec![0.0; s.dimension],
        }
    }

    /// Neighbours and prefetch list as 1-based ids; weights 1.
    fn set(step: u64, neighbors: &[u32], prefetch: &[u32]) -> NeighborSet {
        NeighborSet {
            header: Header::default(),
            step,
            incarnation: 0,
            id: ME as u32 + 1,
            neighbors: neighbors.to_vec(),
            weights: vec![1.0; neighbors.len()],
            prefetch: prefetch.to_vec(),
        }
    }

    fn certificate(certified: bool) -> Certificate {
        Certificate {
            scenario_digest: example2().digest,
            certified,
            verdict: if certified { "certified" } else { "refuted" }.into(),
            reason: if certified {
                ""
            } else {
                "lambda_2 < 0 at the witness"
            }
            .into(),
            ..Certificate::default()
        }
    }

    fn status(code: u8, step: u64) -> RunStatus {
        RunStatus {
            status: code,
            step,
            reason: "test".into(),
            ..RunStatus::default()
        }
    }

    fn published(actions: &[Action]) -> Vec<&ControlInput> {
        actions
            .iter()
            .filter_map(|a| match a {
                Action::Publish(c) => Some(c),
                _ => None,
            })
            .collect()
    }

    /// Feeds the own state, the neighbour set and the neighbours' states of `step`.
    fn feed_step(a: &mut AgentNode, s: &Scenario, step: u64) -> Vec<Action> {
        feed_stamp(a, s, (0, step))
    }

    /// [`feed_step`] for a world incarnation.
    fn feed_stamp(a: &mut AgentNode, s: &Scenario, (inc, step): Stamp) -> Vec<Action> {
        let own = AgentState {
            incarnation: inc,
            ..state(s, ME, step)
        };
        let mut out = a.handle(Event::OwnState(own));
        let links = NeighborSet {
            incarnation: inc,
            ..set(step, &[2, 4, 5], &[2, 4, 5])
        };
        out.extend(a.handle(Event::NeighborSet(links)));
        for j in [1, 3, 4] {
            let other = AgentState {
                incarnation: inc,
                ..state(s, j, step)
            };
            out.extend(a.handle(Event::NeighborState(j, other)));
        }
        out
    }

    #[test]
    fn a_restarted_world_is_answered_at_its_resumed_step() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        a.handle(Event::Certificate(certificate(true)));
        for k in 0..=7 {
            assert_eq!(published(&feed_step(&mut a, &s, k)).len(), 1);
        }
        // Incarnation 1 resumes at step 5 (its checkpoint): answered, with its incarnation.
        let out = feed_stamp(&mut a, &s, (1, 5));
        let cmds = published(&out);
        assert_eq!(cmds.len(), 1, "{out:?}");
        assert_eq!((cmds[0].incarnation, cmds[0].step), (1, 5));
        // The same numbers as the first answer of step 5 (the data are the same).
        let mut fresh = agent(Mode::Lockstep);
        fresh.handle(Event::Certificate(certificate(true)));
        let first = feed_step(&mut fresh, &s, 5);
        assert_eq!(published(&first)[0].u, cmds[0].u);
        // A late sample of the earlier incarnation changes nothing.
        assert!(published(&feed_stamp(&mut a, &s, (0, 8))).is_empty());
        assert_eq!(published(&feed_stamp(&mut a, &s, (1, 6))).len(), 1);
    }

    #[test]
    fn lockstep_does_not_mix_incarnations() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        a.handle(Event::Certificate(certificate(true)));
        let own = AgentState {
            incarnation: 1,
            ..state(&s, ME, 3)
        };
        a.handle(Event::OwnState(own));
        let links = NeighborSet {
            incarnation: 1,
            ..set(3, &[2, 4, 5], &[2, 4, 5])
        };
        a.handle(Event::NeighborSet(links));
        // Neighbours still at (0, 3): the same step of the earlier world is not this one.
        for j in [1, 3, 4] {
            assert!(published(&a.handle(Event::NeighborState(j, state(&s, j, 3)))).is_empty());
        }
    }

    #[test]
    fn mode_parses_and_prints() {
        for m in [Mode::Lockstep, Mode::Realtime] {
            assert_eq!(m.to_string().parse::<Mode>(), Ok(m));
        }
        assert!("fast".parse::<Mode>().unwrap_err().contains("'fast'"));
    }

    #[test]
    fn refused_certificate_stops_the_agent_without_control() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        let early = feed_step(&mut a, &s, 0);
        assert!(
            published(&early).is_empty(),
            "no certificate yet: {early:?}"
        );
        let out = a.handle(Event::Certificate(certificate(false)));
        let refuted = Action::Exit(Outcome::Refused(Verdict::Refuted));
        assert_eq!(out.last(), Some(&refuted), "{out:?}");
        assert!(published(&out).is_empty());
        assert!(!a.certified());
        // An inconclusive certificate ends the agent with that verdict (its own exit code).
        let mut b = agent(Mode::Lockstep);
        let inconclusive = Certificate {
            verdict: "inconclusive".into(),
            ..certificate(false)
        };
        let out = b.handle(Event::Certificate(inconclusive));
        let expected = Action::Exit(Outcome::Refused(Verdict::Inconclusive));
        assert_eq!(out.last(), Some(&expected), "{out:?}");
    }

    #[test]
    fn refusal_is_only_a_warning_with_allow_uncertified() {
        let s = example2();
        let mut a = AgentNode::new(example2(), ME, Mode::Lockstep, true);
        let out = a.handle(Event::Certificate(certificate(false)));
        assert!(matches!(out.as_slice(), [Action::Warn(w)] if w.contains("--allow-uncertified")));
        assert_eq!(published(&feed_step(&mut a, &s, 0)).len(), 1);
    }

    #[test]
    fn a_certificate_for_another_scenario_is_ignored() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        feed_step(&mut a, &s, 0);
        let foreign = Certificate {
            scenario_digest: "0".repeat(64),
            ..certificate(true)
        };
        let out = a.handle(Event::Certificate(foreign));
        assert!(published(&out).is_empty(), "{out:?}");
        assert!(matches!(&out[..], [Action::Warn(w)] if w.contains("ignored a certificate")));
        assert!(!a.certified());
        // Not a refusal either: this run's certificate still counts when it comes.
        let refused_elsewhere = Certificate {
            scenario_digest: String::new(),
            ..certificate(false)
        };
        assert!(!a
            .handle(Event::Certificate(refused_elsewhere))
            .iter()
            .any(|x| matches!(x, Action::Exit(_))));
        assert_eq!(
            published(&a.handle(Event::Certificate(certificate(true)))).len(),
            1
        );
    }

    #[test]
    fn certificate_after_the_states_releases_the_pending_command() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        assert!(published(&feed_step(&mut a, &s, 0)).is_empty());
        let out = a.handle(Event::Certificate(certificate(true)));
        let cmds = published(&out);
        assert_eq!(cmds.len(), 1, "{out:?}");
        assert_eq!((cmds[0].step, cmds[0].id), (0, ME as u32 + 1));
        assert!(matches!(&out[0], Action::Info(i) if i.contains("control enabled")));
    }

    #[test]
    fn lockstep_waits_for_every_neighbour_of_the_step_and_sends_once() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        a.handle(Event::Certificate(certificate(true)));
        a.handle(Event::OwnState(state(&s, ME, 0)));
        a.handle(Event::NeighborSet(set(0, &[2, 4, 5], &[2, 4, 5])));
        assert!(published(&a.handle(Event::NeighborState(1, state(&s, 1, 0)))).is_empty());
        assert!(published(&a.handle(Event::NeighborState(3, state(&s, 3, 0)))).is_empty());
        // The last missing neighbour of step 0 completes the data.
        let out = a.handle(Event::NeighborState(4, state(&s, 4, 0)));
        assert_eq!(published(&out).len(), 1);
        // Duplicates and older samples send nothing more.
        assert!(published(&a.handle(Event::NeighborState(4, state(&s, 4, 0)))).is_empty());
        assert!(published(&a.handle(Event::OwnState(state(&s, ME, 0)))).is_empty());
        // Step 1: the own state alone is not enough in lockstep.
        assert!(published(&a.handle(Event::OwnState(state(&s, ME, 1)))).is_empty());
        let out = feed_step(&mut a, &s, 1);
        assert_eq!(
            published(&out).iter().map(|c| c.step).collect::<Vec<_>>(),
            [1]
        );
        assert_eq!(a.stats().commands_sent, 2);
    }

    #[test]
    fn the_command_is_the_controller_on_the_received_data() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        a.handle(Event::Certificate(certificate(true)));
        let out = feed_step(&mut a, &s, 0);
        let cmd = published(&out)[0].clone();
        let params = ControllerParams::from_scenario(&s);
        let zero = vec![0.0; s.dimension];
        let others: Vec<Neighbor> = [1usize, 3, 4]
            .iter()
            .map(|&j| Neighbor {
                id: j,
                position: &s.agents[j].position,
                velocity: &zero,
                offset: &s.agents[j].offset,
                weight: 1.0,
                formation: s.is_formation_edge(ME, j),
            })
            .collect();
        let me = OwnState {
            position: &s.agents[ME].position,
            velocity: &zero,
            offset: &s.agents[ME].offset,
        };
        let mut u = vec![0.0; s.dimension];
        control_input(&params, &me, others.iter(), &mut u);
        assert_eq!(cmd.u, u);
        assert!(
            u.iter().any(|x| *x != 0.0),
            "a trivial command proves nothing"
        );
    }

    #[test]
    fn realtime_answers_every_new_own_state_from_the_latest_neighbours() {
        let s = example2();
        let mut a = agent(Mode::Realtime);
        a.handle(Event::Certificate(certificate(true)));
        assert_eq!(published(&feed_step(&mut a, &s, 0)).len(), 1);
        // Step 1 of the own state with neighbours still at step 0: sent at once.
        let out = a.handle(Event::OwnState(state(&s, ME, 1)));
        assert_eq!(
            published(&out).iter().map(|c| c.step).collect::<Vec<_>>(),
            [1]
        );
    }

    #[test]
    fn subscriptions_follow_the_prefetch_list() {
        let mut a = agent(Mode::Lockstep);
        let out = a.handle(Event::NeighborSet(set(0, &[2, 4], &[2, 4, 5])));
        assert_eq!(
            out,
            [
                Action::Subscribe(1),
                Action::Subscribe(3),
                Action::Subscribe(4)
            ]
        );
        // Agent 6 comes within the prefetch radius, agent 2 leaves it.
        let out = a.handle(Event::NeighborSet(set(1, &[4, 5], &[4, 5, 6])));
        assert_eq!(out, [Action::Unsubscribe(1), Action::Subscribe(5)]);
        assert_eq!(a.subscribed().collect::<Vec<_>>(), [3, 4, 5]);
        // An older neighbour set changes nothing.
        assert!(a.handle(Event::NeighborSet(set(0, &[2], &[2]))).is_empty());
        let st = a.stats();
        assert_eq!((st.opened, st.closed), (4, 1));
    }

    #[test]
    fn a_new_neighbour_without_a_state_yet_makes_the_agent_wait() {
        let s = example2();
        let mut a = agent(Mode::Realtime);
        a.handle(Event::Certificate(certificate(true)));
        a.handle(Event::NeighborSet(set(0, &[2], &[2])));
        let out = a.handle(Event::OwnState(state(&s, ME, 0)));
        assert!(published(&out).is_empty());
        assert_eq!(a.stats().waits_for_new_neighbor, 1);
        let out = a.handle(Event::NeighborState(1, state(&s, 1, 0)));
        assert_eq!(published(&out).len(), 1);
    }

    #[test]
    fn malformed_samples_are_reported_and_ignored() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        let mut wrong_id = state(&s, ME, 0);
        wrong_id.id = 1;
        let mut short = state(&s, ME, 0);
        short.position.pop();
        let mut unsorted = set(0, &[4, 2], &[2, 4]);
        unsorted.weights = vec![1.0, 1.0];
        let mut self_link = set(0, &[3], &[3]);
        self_link.weights = vec![1.0];
        let mut no_prefetch = set(0, &[2], &[]);
        no_prefetch.weights = vec![1.0];
        let mut nan_position = state(&s, ME, 0);
        nan_position.position[0] = f64::NAN;
        let mut inf_weight = set(0, &[2], &[2]);
        inf_weight.weights = vec![f64::INFINITY];
        for (event, why) in [
            (Event::OwnState(wrong_id), "id 1 on agent 3's topic"),
            (Event::OwnState(short), "components"),
            (Event::NeighborSet(unsorted), "not increasing"),
            (Event::NeighborSet(self_link), "not another agent"),
            (
                Event::NeighborSet(no_prefetch),
                "missing from the prefetch list",
            ),
            (Event::OwnState(nan_position), "component NaN is not finite"),
            (Event::NeighborSet(inf_weight), "weight inf is not finite"),
        ] {
            let out = a.handle(event);
            assert!(
                matches!(out.as_slice(), [Action::Warn(w)] if w.contains(why)),
                "{why}: {out:?}"
            );
        }
        assert_eq!(a.last_step(), None);
        assert_eq!(a.subscribed().count(), 0);
    }

    #[test]
    fn run_status_ends_the_agent() {
        let mut a = agent(Mode::Lockstep);
        assert!(a
            .handle(Event::RunStatus(status(RunStatus::STATUS_RUNNING, 3)))
            .is_empty());
        let out = a.handle(Event::RunStatus(status(RunStatus::STATUS_FINISHED, 200)));
        assert_eq!(out.last(), Some(&Action::Exit(Outcome::Finished)));
        let out = a.handle(Event::RunStatus(status(RunStatus::STATUS_ABORTED, 7)));
        assert_eq!(out.last(), Some(&Action::Exit(Outcome::Lost)));
        let refused = RunStatus {
            verdict: "refuted".into(),
            ..status(RunStatus::STATUS_REFUSED, 0)
        };
        let out = a.handle(Event::RunStatus(refused));
        let expected = Action::Exit(Outcome::Refused(Verdict::Refuted));
        assert_eq!(out.last(), Some(&expected));
    }

    #[test]
    fn timeout_names_what_was_missing() {
        let s = example2();
        let mut a = agent(Mode::Lockstep);
        let out = a.on_timeout(900.0);
        assert!(matches!(&out[0], Action::Warn(w) if w.contains("no certificate within 900 s")));
        assert_eq!(out[1], Action::Exit(Outcome::Lost));
        a.handle(Event::Certificate(certificate(true)));
        a.handle(Event::OwnState(state(&s, ME, 4)));
        let out = a.on_timeout(60.0);
        assert!(
            matches!(&out[0], Action::Warn(w) if w.contains("no new state from the world for 60 s (last: step 4)"))
        );
    }
}
