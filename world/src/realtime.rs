//! The real-time mode's rules, without DDS: when each step is due ([`Pace`]) and what an
//! agent whose command is too old gets instead ([`brake`]).
//!
//! - **No catching up after a stall.** Step k is due at `start + k * period`. A world that
//!   falls behind by a little (scheduling jitter) catches up; one that falls behind by more
//!   than [`Pace::new`]'s `max_lag` (it was stopped, or starved of CPU) does not run the lost
//!   steps back to back on commands computed before the stall: it re-anchors the schedule so
//!   that the next step is due now, and counts the simulated time it skipped.
//! - **Commands have a deadline.** In real time the world holds each agent's latest command
//!   (zero-order hold). A command for a step more than `deadline` steps behind the world's was
//!   computed from a state that is no longer the agent's: the agent is braked instead,
//!   u_i = -v_i / tau ([`brake`]), until a fresh command arrives.
//!
//! Decision (docs/decisions.md): the fallback is braking, not the controller (16) evaluated by
//! the world. The paper's guarantee needs every agent to apply (16) on current states; no
//! input computed without the agent's own process restores it. Braking bounds what a stale
//! agent can do: its velocity decays by exp(-t / tau), so it moves at most |v_i| tau further
//! (0.1 |v_i| at the default tau = 0.1 s), and the agents that still run (16) see it through
//! their barrier terms as any neighbour. With the exact ZOH step, dt / tau = 0.1 multiplies
//! the velocity by 0.9 a step: stable for any dt < 2 tau.

use std::time::{Duration, Instant};

/// When the steps of a real-time run are due.
#[derive(Clone, Debug)]
pub struct Pace {
    start: Instant,
    first_step: u64,
    period: Duration,
    max_lag: Duration,
    skipped: Duration,
    stalls: u64,
}

/// What [`Pace::after_step`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lateness {
    /// On time, or late by at most `max_lag` (caught up by not sleeping).
    OnPace,
    /// Late by more: the schedule moved on by `skipped`, the next step is due now.
    Stalled { skipped: Duration },
}

impl Pace {
    /// Step `first_step` is due at `start`, each next one `period` later; a lag above
    /// `max_lag` is a stall.
    pub fn new(start: Instant, first_step: u64, period: Duration, max_lag: Duration) -> Pace {
        Pace {
            start,
            first_step,
            period,
            max_lag,
            skipped: Duration::ZERO,
            stalls: 0,
        }
    }

    /// When step `k` is due.
    pub fn due(&self, k: u64) -> Instant {
        self.start
            + self
                .period
                .mul_f64(k.saturating_sub(self.first_step) as f64)
    }

    /// Checks the pace at `now`, with step `k` the next to run: re-anchors after a stall.
    pub fn after_step(&mut self, now: Instant, k: u64) -> Lateness {
        let due = self.due(k);
        let lag = now.saturating_duration_since(due);
        if lag <= self.max_lag {
            return Lateness::OnPace;
        }
        self.start += lag;
        self.skipped += lag;
        self.stalls += 1;
        Lateness::Stalled { skipped: lag }
    }

    /// Wall time skipped by re-anchoring, in all.
    pub fn skipped(&self) -> Duration {
        self.skipped
    }

    /// How many times the schedule was re-anchored.
    pub fn stalls(&self) -> u64 {
        self.stalls
    }
}

/// Default time constant of the braking fallback, seconds.
pub const DEFAULT_BRAKE_TIME: f64 = 0.1;

/// Default command deadline, in steps.
pub const DEFAULT_COMMAND_DEADLINE: u64 = 5;

/// The braking input u = -v / tau for an agent whose command is overdue, into `u`.
pub fn brake(velocity: &[f64], tau: f64, u: &mut [f64]) {
    for (u, v) in u.iter_mut().zip(velocity) {
        *u = -v / tau;
    }
}

/// Whether a command held for step `held` is overdue at world step `k`: more than
/// `deadline` steps behind.
pub fn overdue(held: u64, k: u64, deadline: u64) -> bool {
    k.saturating_sub(held) > deadline
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn steps_are_due_one_period_apart_from_the_first() {
        let t0 = Instant::now();
        let p = Pace::new(t0, 100, 10 * MS, 50 * MS);
        assert_eq!(p.due(100), t0);
        assert_eq!(p.due(103), t0 + 30 * MS);
    }

    #[test]
    fn a_small_lag_is_caught_up_a_stall_is_not() {
        let t0 = Instant::now();
        let mut p = Pace::new(t0, 0, 10 * MS, 50 * MS);
        // Step 5 due at 50 ms; at 90 ms the world is 40 ms late: catch up.
        assert_eq!(p.after_step(t0 + 90 * MS, 5), Lateness::OnPace);
        assert_eq!(p.due(5), t0 + 50 * MS);
        // Stopped for 3 s: step 6 due at 60 ms, now 3.06 s. The schedule moves on by 3 s, the
        // next step is due now and the ones after one period apart again.
        let now = t0 + 3060 * MS;
        assert_eq!(
            p.after_step(now, 6),
            Lateness::Stalled { skipped: 3000 * MS }
        );
        assert_eq!(p.due(6), now);
        assert_eq!(p.due(7), now + 10 * MS);
        assert_eq!(p.skipped(), 3000 * MS);
        assert_eq!(p.stalls(), 1);
        assert_eq!(p.after_step(now + 5 * MS, 7), Lateness::OnPace);
    }

    #[test]
    fn a_command_is_overdue_past_its_deadline() {
        assert!(!overdue(10, 10, 5));
        assert!(!overdue(10, 15, 5));
        assert!(overdue(10, 16, 5));
        // A command for a later step than the world's (not possible here) is not overdue.
        assert!(!overdue(20, 10, 5));
    }

    #[test]
    fn braking_opposes_the_velocity_and_decays_it() {
        let mut u = [0.0; 2];
        brake(&[2.0, -1.0], 0.1, &mut u);
        assert_eq!(u, [-20.0, 10.0]);
        // The exact ZOH step of the double integrator with u held: v' = v + u dt.
        let (dt, tau) = (0.01, DEFAULT_BRAKE_TIME);
        let mut v = 3.0;
        let mut travelled = 0.0;
        for _ in 0..1000 {
            let u = -v / tau;
            travelled += v * dt + 0.5 * u * dt * dt;
            v += u * dt;
        }
        assert!(v.abs() < 1e-12);
        assert!(travelled <= 3.0 * tau, "travelled {travelled}");
    }
}
