//! The world's side of the command protocol, without DDS: which command u_i of which agent
//! counts for which step, and which cannot be right. The `world_node run` shell feeds it the
//! samples of `/formation/agent_I/cmd` and acts on the answers; every rule is unit-tested here.
//!
//! Every command is checked before use ([`check_command`]): finite, of the scenario's
//! dimension, with the id of the topic's agent, not for a step the world has not published,
//! and |u_i| within `u_max` (`model.u_max`, else `formation_agent::input_bound`). A command that
//! fails is **rejected**: never applied, counted per agent and [`Reason`] ([`Rejections`],
//! `summary.json`'s `rejected_commands`), and it never ends the run: one forged sample must
//! not stop the team. In lockstep the world keeps waiting for a valid command (the step
//! timeout still applies).
//!
//! - **Lockstep** ([`StepCommands`]): step k integrates once every agent's command of step k
//!   is in; a second command for step k is ignored (the first counts); one for an older step
//!   is rejected as stale; at the step timeout the missing agents are named
//!   ([`StepCommands::missing_report`]).
//! - **Real time** ([`HeldCommands`]): the latest command of each agent is held (zero-order
//!   hold); one older than the held one is rejected as stale; an agent silent for longer than
//!   the timeout ends the run.
//!
//! A command of an earlier world incarnation (`ControlInput.incarnation`: sent to the world
//! before it restarted from its checkpoint) is ignored like a second command for a step: it
//! is expected traffic, not a bad sample. One for a later incarnation is rejected as a future
//! step.
//!
//! Decision: a non-finite command is rejected, where `world_node simulate` stops on it (exit
//! 3). Both runs agree whenever the controller is sound (its inputs are finite); a NaN from
//! the network is what the check is for. A non-finite *state* still stops the run (exit 3).

use std::collections::BTreeMap;
use std::fmt;
use std::time::{Duration, Instant};

use formation_msgs::ControlInput;

/// Why a command was rejected.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// A component is NaN or infinite.
    NonFinite,
    /// u_i has the wrong number of components.
    WrongSize,
    /// The id in the message is not the agent whose topic carried it.
    WrongId,
    /// For a step the world has not published yet.
    FutureStep,
    /// For a step older than the one being collected (lockstep) or held (real time).
    Stale,
    /// |u_i| above the scenario's bound.
    TooLarge,
}

impl Reason {
    /// As `summary.json` spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Reason::NonFinite => "non_finite",
            Reason::WrongSize => "wrong_size",
            Reason::WrongId => "wrong_id",
            Reason::FutureStep => "future_step",
            Reason::Stale => "stale",
            Reason::TooLarge => "too_large",
        }
    }
}

/// A rejected command: whose topic, which reason, and what it said.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejection {
    /// 1-based agent of the topic.
    pub agent: usize,
    pub reason: Reason,
    pub detail: String,
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "rejected a command on /formation/agent_{}/cmd ({}): {}",
            self.agent,
            self.reason.as_str(),
            self.detail
        )
    }
}

impl std::error::Error for Rejection {}

/// What a valid command must satisfy.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// The dimension n of u_i.
    pub dim: usize,
    /// The bound on |u_i|.
    pub u_max: f64,
    /// The world's incarnation (0, one more after each restart from a checkpoint).
    pub incarnation: u32,
}

/// Sent to the world before it restarted: ignored, not rejected.
fn from_earlier_world(m: &ControlInput, limits: Limits) -> bool {
    m.incarnation < limits.incarnation
}

/// Checks agent `i`'s (0-based) command against the world at step `world_step`.
pub fn check_command(
    i: usize,
    m: &ControlInput,
    limits: Limits,
    world_step: u64,
) -> Result<(), Rejection> {
    let agent = i + 1;
    let reject = |reason, detail: String| {
        Err(Rejection {
            agent,
            reason,
            detail,
        })
    };
    if m.id as usize != agent {
        return reject(Reason::WrongId, format!("id {} (expected {agent})", m.id));
    }
    if m.u.len() != limits.dim {
        let detail = format!("{} components, expected {}", m.u.len(), limits.dim);
        return reject(Reason::WrongSize, detail);
    }
    if let Some(x) = m.u.iter().find(|x| !x.is_finite()) {
        return reject(
            Reason::NonFinite,
            format!("component {x} for step {}", m.step),
        );
    }
    if m.incarnation > limits.incarnation {
        let detail = format!(
            "for world incarnation {} while the world is incarnation {}",
            m.incarnation, limits.incarnation
        );
        return reject(Reason::FutureStep, detail);
    }
    if m.step > world_step {
        let detail = format!(
            "for step {} while the world is at step {world_step}",
            m.step
        );
        return reject(Reason::FutureStep, detail);
    }
    let norm = scaled_norm(&m.u);
    if norm > limits.u_max {
        let detail = format!("|u| = {norm:e} above u_max = {:e}", limits.u_max);
        return reject(Reason::TooLarge, detail);
    }
    Ok(())
}

/// |u| without overflow (1e300 squared is inf): scaled by the largest component.
fn scaled_norm(u: &[f64]) -> f64 {
    let scale = u.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    if scale == 0.0 {
        return 0.0;
    }
    scale * u.iter().map(|x| (x / scale).powi(2)).sum::<f64>().sqrt()
}

/// Rejected commands, counted per agent and reason. Serialised (for the world's checkpoint) as
/// a list of (1-based agent, reason, count).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(into = "Vec<(usize, Reason, u64)>", from = "Vec<(usize, Reason, u64)>")]
pub struct Rejections {
    counts: BTreeMap<(usize, Reason), u64>,
}

impl From<Rejections> for Vec<(usize, Reason, u64)> {
    fn from(r: Rejections) -> Self {
        r.counts
            .into_iter()
            .map(|((a, why), c)| (a, why, c))
            .collect()
    }
}

impl From<Vec<(usize, Reason, u64)>> for Rejections {
    fn from(list: Vec<(usize, Reason, u64)>) -> Self {
        let counts = list.into_iter().map(|(a, why, c)| ((a, why), c)).collect();
        Rejections { counts }
    }
}

impl Rejections {
    /// Counts `r`; true when it is the first of its agent and reason (worth a log line: a
    /// flood of them is one line and a count).
    pub fn count(&mut self, r: &Rejection) -> bool {
        let c = self.counts.entry((r.agent, r.reason)).or_insert(0);
        *c += 1;
        *c == 1
    }

    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }

    /// `{"agent_1": {"non_finite": 3}, ...}` as `summary.json` holds it.
    pub fn by_agent(&self) -> BTreeMap<String, BTreeMap<String, u64>> {
        let mut out: BTreeMap<String, BTreeMap<String, u64>> = BTreeMap::new();
        for (&(agent, reason), &c) in &self.counts {
            out.entry(format!("agent_{agent}"))
                .or_default()
                .insert(reason.as_str().to_string(), c);
        }
        out
    }
}

/// Lockstep: the commands of one step.
pub struct StepCommands {
    limits: Limits,
    step: u64,
    got: Vec<bool>,
    pending: usize,
}

impl StepCommands {
    /// For `n` agents, collecting step 0.
    pub fn new(n: usize, limits: Limits) -> StepCommands {
        StepCommands {
            limits,
            step: 0,
            got: vec![false; n],
            pending: n,
        }
    }

    /// Starts collecting step `k`.
    pub fn begin(&mut self, k: u64) {
        self.step = k;
        self.got.iter_mut().for_each(|g| *g = false);
        self.pending = self.got.len();
    }

    /// Agent `i`'s command: `Ok(true)` when it is the first valid one for the current step
    /// (copy its u into the inputs), `Ok(false)` for a second one (ignored), `Err` when it is
    /// rejected (count it; the run goes on).
    pub fn offer(&mut self, i: usize, m: &ControlInput) -> Result<bool, Rejection> {
        if from_earlier_world(m, self.limits) {
            return Ok(false);
        }
        check_command(i, m, self.limits, self.step)?;
        if m.step < self.step {
            return Err(Rejection {
                agent: i + 1,
                reason: Reason::Stale,
                detail: format!(
                    "for step {} while the world collects step {}",
                    m.step, self.step
                ),
            });
        }
        if self.got[i] {
            return Ok(false);
        }
        self.got[i] = true;
        self.pending -= 1;
        Ok(true)
    }

    /// Every agent's command of the current step is in.
    pub fn complete(&self) -> bool {
        self.pending == 0
    }

    /// The agents (0-based) whose command of the current step is missing.
    pub fn missing(&self) -> Vec<usize> {
        (0..self.got.len()).filter(|&i| !self.got[i]).collect()
    }

    /// "agent 2, agent 5 sent no command for step k (t = ..) within .. s".
    pub fn missing_report(&self, t: f64, timeout: f64) -> String {
        let names: Vec<String> = self
            .missing()
            .iter()
            .map(|i| format!("agent {}", i + 1))
            .collect();
        format!(
            "{} sent no command for step {} (t = {t}) within {timeout} s",
            names.join(", "),
            self.step
        )
    }
}

/// Real time: the latest command of each agent, held until a newer one arrives.
pub struct HeldCommands {
    limits: Limits,
    last_step: Vec<u64>,
    last_heard: Vec<Instant>,
}

impl HeldCommands {
    /// All agents heard at `now`, each holding its command for `step` (the first commands
    /// were collected in lockstep fashion, for the incarnation's first step).
    pub fn new(n: usize, limits: Limits, now: Instant, step: u64) -> HeldCommands {
        HeldCommands {
            limits,
            last_step: vec![step; n],
            last_heard: vec![now; n],
        }
    }

    /// Agent `i`'s command at `now`, the world being at `world_step`: `Ok(true)` when it
    /// replaces the held one (copy its u), `Err` when it is rejected (also when older than
    /// the held one: stale). A rejected command does not count as hearing from the agent.
    pub fn offer(
        &mut self,
        i: usize,
        m: &ControlInput,
        world_step: u64,
        now: Instant,
    ) -> Result<bool, Rejection> {
        if from_earlier_world(m, self.limits) {
            return Ok(false);
        }
        check_command(i, m, self.limits, world_step)?;
        if m.step < self.last_step[i] {
            return Err(Rejection {
                agent: i + 1,
                reason: Reason::Stale,
                detail: format!(
                    "for step {}, older than the held step {}",
                    m.step, self.last_step[i]
                ),
            });
        }
        self.last_step[i] = m.step;
        self.last_heard[i] = now;
        Ok(true)
    }

    /// The first agent (0-based) not heard from for longer than `timeout`.
    pub fn silent(&self, now: Instant, timeout: Duration) -> Option<usize> {
        (0..self.last_heard.len()).find(|&i| now.duration_since(self.last_heard[i]) > timeout)
    }

    /// The step of agent `i`'s held command.
    pub fn step_of(&self, i: usize) -> u64 {
        self.last_step[i]
    }

    /// How many agents hold a command older than step `k`.
    pub fn older_than(&self, k: u64) -> usize {
        self.last_step.iter().filter(|&&s| s < k).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: Limits = Limits {
        dim: 2,
        u_max: 100.0,
        incarnation: 0,
    };

    fn cmd(agent: u32, step: u64, u: &[f64]) -> ControlInput {
        ControlInput {
            step,
            id: agent,
            u: u.to_vec(),
            ..ControlInput::default()
        }
    }

    fn reason(r: Result<bool, Rejection>) -> Reason {
        r.expect_err("rejected").reason
    }

    #[test]
    fn a_step_completes_with_one_command_per_agent() {
        let mut c = StepCommands::new(3, LIMITS);
        assert_eq!(c.offer(0, &cmd(1, 0, &[1.0, 2.0])), Ok(true));
        assert_eq!(c.offer(2, &cmd(3, 0, &[0.0, 0.0])), Ok(true));
        // A second command for the step is ignored: the first counts.
        assert_eq!(c.offer(0, &cmd(1, 0, &[9.0, 9.0])), Ok(false));
        assert!(!c.complete());
        assert_eq!(c.missing(), [1]);
        assert_eq!(c.offer(1, &cmd(2, 0, &[0.5, 0.5])), Ok(true));
        assert!(c.complete());
    }

    #[test]
    fn every_bad_command_is_rejected_and_the_valid_one_still_counts() {
        let mut c = StepCommands::new(2, LIMITS);
        c.begin(5);
        let bad = [
            (cmd(1, 4, &[1.0, 1.0]), Reason::Stale),
            (cmd(1, 6, &[1.0, 1.0]), Reason::FutureStep),
            (cmd(2, 5, &[1.0, 1.0]), Reason::WrongId),
            (cmd(1, 5, &[1.0]), Reason::WrongSize),
            (cmd(1, 5, &[f64::NAN, 0.0]), Reason::NonFinite),
            (cmd(1, 5, &[f64::INFINITY, 0.0]), Reason::NonFinite),
            (cmd(1, 5, &[1e300, 0.0]), Reason::TooLarge),
            (cmd(1, 5, &[80.0, 80.0]), Reason::TooLarge),
        ];
        let mut counts = Rejections::default();
        for (m, want) in &bad {
            let r = c.offer(0, m).expect_err("rejected");
            assert_eq!(r.reason, *want, "{m:?}");
            counts.count(&r);
        }
        assert_eq!(c.missing(), [0, 1], "nothing was accepted");
        assert_eq!(c.offer(0, &cmd(1, 5, &[60.0, 60.0])), Ok(true));
        assert_eq!(counts.total(), bad.len() as u64);
        let map = counts.by_agent();
        assert_eq!(map["agent_1"]["non_finite"], 2);
        assert_eq!(map["agent_1"]["too_large"], 2);
        assert_eq!(map.len(), 1);
    }

    #[test]
    fn commands_to_an_earlier_world_are_ignored_and_to_a_later_one_rejected() {
        let restarted = Limits {
            incarnation: 2,
            ..LIMITS
        };
        let of = |incarnation: u32, step: u64| ControlInput {
            incarnation,
            ..cmd(1, step, &[1.0, 1.0])
        };
        let mut c = StepCommands::new(1, restarted);
        c.begin(40);
        // Latched from before the restart, for a step the resumed world has not reached.
        assert_eq!(c.offer(0, &of(1, 47)), Ok(false));
        let r = c.offer(0, &of(3, 40)).unwrap_err();
        assert_eq!(r.reason, Reason::FutureStep);
        assert_eq!(
            r.detail,
            "for world incarnation 3 while the world is incarnation 2"
        );
        assert!(!c.complete());
        assert_eq!(c.offer(0, &of(2, 40)), Ok(true));
        let mut h = HeldCommands::new(1, restarted, Instant::now(), 0);
        assert_eq!(h.offer(0, &of(1, 47), 40, Instant::now()), Ok(false));
        assert_eq!(h.step_of(0), 0);
    }

    #[test]
    fn a_rejection_names_the_topic_the_reason_and_what_it_said() {
        let mut c = StepCommands::new(2, LIMITS);
        let r = c.offer(0, &cmd(2, 0, &[1.0, 1.0])).unwrap_err();
        assert_eq!(
            r.to_string(),
            "rejected a command on /formation/agent_1/cmd (wrong_id): id 2 (expected 1)"
        );
        let r = c.offer(1, &cmd(2, 3, &[1.0, 1.0])).unwrap_err();
        assert_eq!(r.detail, "for step 3 while the world is at step 0");
        let r = c.offer(0, &cmd(1, 0, &[1e300, 0.0])).unwrap_err();
        assert_eq!(r.detail, "|u| = 1e300 above u_max = 1e2");
    }

    #[test]
    fn the_first_of_a_flood_is_worth_a_log_line() {
        let mut counts = Rejections::default();
        let r = Rejection {
            agent: 3,
            reason: Reason::NonFinite,
            detail: String::new(),
        };
        assert!(counts.count(&r));
        assert!(!counts.count(&r));
        assert_eq!(counts.by_agent()["agent_3"]["non_finite"], 2);
    }

    #[test]
    fn missing_commands_at_the_timeout_are_named() {
        let mut c = StepCommands::new(6, LIMITS);
        c.begin(0);
        for i in 0..5 {
            c.offer(i, &cmd(i as u32 + 1, 0, &[0.0, 0.0])).unwrap();
        }
        assert_eq!(
            c.missing_report(0.0, 10.0),
            "agent 6 sent no command for step 0 (t = 0) within 10 s"
        );
        c.begin(1);
        c.offer(1, &cmd(2, 1, &[0.0, 0.0])).unwrap();
        assert!(c
            .missing_report(0.01, 10.0)
            .starts_with("agent 1, agent 3, agent 4, agent 5, agent 6 sent no command for step 1"));
    }

    #[test]
    fn real_time_holds_the_latest_command_and_names_a_silent_agent() {
        let t0 = Instant::now();
        let limits = Limits { dim: 1, ..LIMITS };
        let mut h = HeldCommands::new(2, limits, t0, 0);
        let t1 = t0 + Duration::from_millis(100);
        assert_eq!(h.offer(0, &cmd(1, 3, &[1.0]), 3, t1), Ok(true));
        // An older command does not replace the held one, nor count as heard.
        assert_eq!(reason(h.offer(0, &cmd(1, 2, &[5.0]), 3, t1)), Reason::Stale);
        assert_eq!(h.step_of(0), 3);
        assert_eq!(h.older_than(3), 1);
        assert_eq!(
            reason(h.offer(1, &cmd(2, 9, &[1.0]), 3, t1)),
            Reason::FutureStep
        );
        // A rejected command is not a sign of life: agent 1 was last heard at t0.
        assert_eq!(
            reason(h.offer(1, &cmd(2, 3, &[f64::NAN]), 3, t1)),
            Reason::NonFinite
        );
        let later = t0 + Duration::from_millis(1050);
        assert_eq!(h.silent(later, Duration::from_secs(1)), Some(1));
        assert_eq!(h.silent(t1, Duration::from_secs(1)), None);
    }
}
