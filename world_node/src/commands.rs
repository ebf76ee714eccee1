//! The world's side of the command protocol, without DDS: which command u_i of which agent
//! counts for which step. The `world_node run` shell feeds it the samples of
//! `/formation/agent_I/cmd` and acts on the answers; every rule is unit-tested here.
//!
//! - **Lockstep** ([`StepCommands`]): step k integrates once every agent's command of step k
//!   is in; a duplicate or an older command is ignored; a command for a later step, a wrong id
//!   or a wrong size ends the run ([`CommandError`]); at the step timeout the missing agents
//!   are named ([`StepCommands::missing_report`]).
//! - **Real time** ([`HeldCommands`]): the latest command of each agent is held (zero-order
//!   hold); an agent silent for longer than the timeout ends the run.
//!
//! Non-finite components are not judged here: the integrator stops the run on them, as the
//! in-process run does (`sim::advance`, exit 3).

use std::fmt;
use std::time::{Duration, Instant};

use formation_msgs::ControlInput;

/// A command that cannot be right: the run ends (exit 5, with this message).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CommandError {
    /// The id in the message is not the agent whose topic carried it.
    WrongId {
        agent: usize,
        id: u32,
        world_step: u64,
    },
    /// u_i has the wrong number of components.
    WrongSize {
        agent: usize,
        step: u64,
        len: usize,
        dim: usize,
    },
    /// A command for a step the world has not published yet.
    FutureStep {
        agent: usize,
        step: u64,
        world_step: u64,
    },
}

impl fmt::Display for CommandError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CommandError::WrongId {
                agent,
                id,
                world_step,
            } => write!(
                f,
                "malformed command on /formation/agent_{agent}/cmd at step {world_step}: id {id} (expected {agent})"
            ),
            CommandError::WrongSize {
                agent,
                step,
                len,
                dim,
            } => write!(
                f,
                "malformed command of agent {agent} for step {step}: {len} components, expected {dim}"
            ),
            CommandError::FutureStep {
                agent,
                step,
                world_step,
            } => write!(
                f,
                "agent {agent} sent a command for step {step} while the world is at step {world_step}"
            ),
        }
    }
}

impl std::error::Error for CommandError {}

/// Checks agent `i`'s (0-based) command against the world at step `world_step`.
pub fn check_command(
    i: usize,
    m: &ControlInput,
    dim: usize,
    world_step: u64,
) -> Result<(), CommandError> {
    let agent = i + 1;
    if m.id as usize != agent {
        return Err(CommandError::WrongId {
            agent,
            id: m.id,
            world_step,
        });
    }
    if m.u.len() != dim {
        return Err(CommandError::WrongSize {
            agent,
            step: m.step,
            len: m.u.len(),
            dim,
        });
    }
    if m.step > world_step {
        return Err(CommandError::FutureStep {
            agent,
            step: m.step,
            world_step,
        });
    }
    Ok(())
}

/// Lockstep: the commands of one step.
pub struct StepCommands {
    dim: usize,
    step: u64,
    got: Vec<bool>,
    pending: usize,
}

impl StepCommands {
    /// For `n` agents in R^`dim`, collecting step 0.
    pub fn new(n: usize, dim: usize) -> StepCommands {
        StepCommands {
            dim,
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

    /// Agent `i`'s command: `Ok(true)` when it is the first for the current step (copy its u
    /// into the inputs), `Ok(false)` for a duplicate or an older step (ignore it).
    pub fn offer(&mut self, i: usize, m: &ControlInput) -> Result<bool, CommandError> {
        check_command(i, m, self.dim, self.step)?;
        if m.step == self.step && !self.got[i] {
            self.got[i] = true;
            self.pending -= 1;
            return Ok(true);
        }
        Ok(false)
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
    dim: usize,
    last_step: Vec<u64>,
    last_heard: Vec<Instant>,
}

impl HeldCommands {
    /// All agents heard at `now` (the first commands were collected in lockstep fashion).
    pub fn new(n: usize, dim: usize, now: Instant) -> HeldCommands {
        HeldCommands {
            dim,
            last_step: vec![0; n],
            last_heard: vec![now; n],
        }
    }

    /// Agent `i`'s command at `now`, the world being at `world_step`: `Ok(true)` when it
    /// replaces the held one (copy its u), `Ok(false)` when it is older than the held one.
    pub fn offer(
        &mut self,
        i: usize,
        m: &ControlInput,
        world_step: u64,
        now: Instant,
    ) -> Result<bool, CommandError> {
        check_command(i, m, self.dim, world_step)?;
        if m.step >= self.last_step[i] {
            self.last_step[i] = m.step;
            self.last_heard[i] = now;
            return Ok(true);
        }
        Ok(false)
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

    fn cmd(agent: u32, step: u64, u: &[f64]) -> ControlInput {
        ControlInput {
            step,
            id: agent,
            u: u.to_vec(),
            ..ControlInput::default()
        }
    }

    #[test]
    fn a_step_completes_with_one_command_per_agent() {
        let mut c = StepCommands::new(3, 2);
        assert_eq!(c.offer(0, &cmd(1, 0, &[1.0, 2.0])), Ok(true));
        assert_eq!(c.offer(2, &cmd(3, 0, &[0.0, 0.0])), Ok(true));
        // A duplicate counts once.
        assert_eq!(c.offer(0, &cmd(1, 0, &[9.0, 9.0])), Ok(false));
        assert!(!c.complete());
        assert_eq!(c.missing(), [1]);
        assert_eq!(c.offer(1, &cmd(2, 0, &[0.5, 0.5])), Ok(true));
        assert!(c.complete());
    }

    #[test]
    fn an_old_step_is_ignored_and_a_future_step_ends_the_run() {
        let mut c = StepCommands::new(2, 1);
        c.begin(5);
        assert_eq!(c.offer(0, &cmd(1, 4, &[1.0])), Ok(false));
        assert!(!c.complete());
        let e = c.offer(1, &cmd(2, 6, &[1.0])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "agent 2 sent a command for step 6 while the world is at step 5"
        );
    }

    #[test]
    fn a_wrong_id_or_size_ends_the_run_with_the_reason() {
        let mut c = StepCommands::new(2, 2);
        let e = c.offer(0, &cmd(2, 0, &[1.0, 1.0])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "malformed command on /formation/agent_1/cmd at step 0: id 2 (expected 1)"
        );
        let e = c.offer(1, &cmd(2, 0, &[1.0])).unwrap_err();
        assert_eq!(
            e,
            CommandError::WrongSize {
                agent: 2,
                step: 0,
                len: 1,
                dim: 2
            }
        );
        assert_eq!(c.missing(), [0, 1], "nothing was accepted");
    }

    #[test]
    fn missing_commands_at_the_timeout_are_named() {
        let mut c = StepCommands::new(6, 2);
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
    fn non_finite_commands_pass_to_the_integrator() {
        // The integrator stops the run on them (exit 3), exactly as the in-process run.
        let mut c = StepCommands::new(1, 2);
        assert_eq!(c.offer(0, &cmd(1, 0, &[f64::NAN, 1e300])), Ok(true));
    }

    #[test]
    fn real_time_holds_the_latest_command_and_names_a_silent_agent() {
        let t0 = Instant::now();
        let mut h = HeldCommands::new(2, 1, t0);
        let t1 = t0 + Duration::from_millis(100);
        assert_eq!(h.offer(0, &cmd(1, 3, &[1.0]), 3, t1), Ok(true));
        // An older command does not replace the held one, nor count as heard.
        assert_eq!(h.offer(0, &cmd(1, 2, &[5.0]), 3, t1), Ok(false));
        assert_eq!(h.step_of(0), 3);
        assert_eq!(h.older_than(3), 1);
        assert!(
            h.offer(1, &cmd(2, 9, &[1.0]), 3, t1).is_err(),
            "future step"
        );
        // Agent 1 was last heard at t0, agent 0 at t1.
        let later = t0 + Duration::from_millis(1050);
        assert_eq!(h.silent(later, Duration::from_secs(1)), Some(1));
        assert_eq!(h.silent(t1, Duration::from_secs(1)), None);
    }
}
