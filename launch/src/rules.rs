//! The supervision rules of a run as a state machine without IO: events in (a process
//! exited, the run's files, a heartbeat, the clock, a signal), actions out (spawn, signal,
//! say, finish). `formation_launch` feeds it and carries the actions out.
//!
//! The rules:
//! - A crash is an exit by a signal or with 1 ([`crashed`]); a node's own ends (0 finished,
//!   2 bad input, 4/6 refused, 5 lost the world) are not. With respawn a crashed process is
//!   restarted, at most `max_restarts` times within any `restart_window_seconds`; the world
//!   comes back with `--resume` (from its checkpoint), a certifier only before the world
//!   has its certificate, the recorder never (a new recorder would start a new file).
//! - The world's end ends the run: the others get a moment to leave on its final status,
//!   then they are stopped; the run's code is the world's.
//! - A lockstep world stalled on agents (its heartbeat names them) gets them killed, once per
//!   step and agent, so that they restart; one that has already left as lost (exit 5) is
//!   started again (within the same restart limits).
//! - The linger cut: once the world has written its files and every agent has left, the
//!   world's wait for late subscribers is cut with SIGTERM.
//! - A certifier that died without a verdict ends the run with [`Exit::Lost`].
//! - The watchdog: a world or (before the verdict) certifier whose heartbeat stops, or in
//!   real time an agent the world's heartbeat names as overdue, for `watchdog_seconds`, is
//!   frozen: killed and restarted as a crashed one, or with --no-respawn the run ends with
//!   [`Exit::Lost`] naming it.
//! - `--timeout` ends the run with [`Exit::Timeout`], SIGINT/SIGTERM with theirs.

use std::collections::{BTreeMap, BTreeSet};

use formation_core::heartbeat::Heartbeat;
use formation_core::Exit;

use crate::plan::Policy;

/// Seconds a process is given after SIGTERM before SIGKILL.
pub const STOP_GRACE_SECONDS: f64 = 5.0;
/// Seconds the others are given to leave after the world's end.
pub const DRAIN_SECONDS: f64 = 10.0;
/// Seconds after SIGKILL after which the run ends even if a process was not reaped.
pub const KILL_WAIT_SECONDS: f64 = 2.0;
/// Start-up allowance of a restarted agent before its overdue commands count: DDS discovery
/// and, under --secure, authentication take seconds.
pub const STARTUP_SECONDS: f64 = 10.0;
/// Allowance of a (re)started world or certifier before its first beat is expected (its
/// heartbeat thread starts with the node, before DDS).
pub const FIRST_BEAT_SECONDS: f64 = 5.0;

/// What a process is to the rules, from its name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    World,
    Certifier,
    Recorder,
    Agent(u32),
    Other,
}

impl Role {
    pub fn of(name: &str) -> Role {
        match name {
            "world" => Role::World,
            "certifier" => Role::Certifier,
            "recorder" => Role::Recorder,
            other => other
                .strip_prefix("agent_")
                .and_then(|i| i.parse().ok())
                .map_or(Role::Other, Role::Agent),
        }
    }
}

/// A crash: ended by a signal (128 + n), or with 1 (any other failure).
pub fn crashed(code: i32) -> bool {
    code == i32::from(Exit::Failure.code()) || code >= 128
}

/// The exit code a shell gives a process ended by signal `signal`.
pub fn signal_code(signal: i32) -> i32 {
    128 + signal
}

/// The signals the supervisor sends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sig {
    Term,
    Kill,
}

/// The run's files the rules look at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Files {
    /// OUT/certificate.json: the world has the certificate (the certifier's verdict is in).
    pub certificate: bool,
    /// OUT/world_run.json: the world has written its files.
    pub world_run: bool,
}

/// What happened.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// The run's files as they are now (see [`look`] for when).
    Files(Files),
    /// The clock.
    Tick { now: f64 },
    /// A process ended with `code` (128 + n for signal n).
    Exited { name: String, code: i32, now: f64 },
    /// A heartbeat the supervisor had not seen yet.
    Beat {
        name: String,
        beat: Heartbeat,
        now: f64,
    },
    /// SIGINT or SIGTERM reached the supervisor.
    Signal { exit: Exit, now: f64 },
}

/// One look at the run as the rules must see it: the signal, the new heartbeats, the run's
/// files, the exits, the clock. The files are read after the exits were reaped and come
/// before them: the certificate the world wrote just before the certifier was killed is then
/// known when that death is judged (a certifier dead after its verdict is not restarted).
pub fn look(
    now: f64,
    signal: Option<Exit>,
    beats: Vec<Event>,
    files: Files,
    exits: Vec<Event>,
) -> Vec<Event> {
    let mut events: Vec<Event> = signal
        .map(|exit| Event::Signal { exit, now })
        .into_iter()
        .collect();
    events.extend(beats);
    events.push(Event::Files(files));
    events.extend(exits);
    events.push(Event::Tick { now });
    events
}

/// What to do, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Start the process (again): its log appended to when `append_log`, its command line
    /// with `--resume` added when `resume` (the world's next incarnation).
    Spawn {
        name: String,
        resume: bool,
        append_log: bool,
    },
    /// Send a signal to the running process.
    Signal { name: String, sig: Sig },
    /// It ignored SIGTERM: SIGKILL (the shell names its pid).
    Escalate { name: String },
    /// A line for stderr (the shell prefixes `launch.sh: `).
    Say(String),
    /// A line for the process's log.
    Note { name: String, text: String },
    /// Every process has ended: the run's exit code.
    Finish { code: i32 },
}

/// One restart, for processes.json and the report.
#[derive(Clone, Debug, PartialEq)]
pub struct Restart {
    pub name: String,
    pub exit_code: i32,
    pub at_seconds: f64,
    /// The watchdog found it frozen (it was killed for that), rather than crashed.
    pub frozen: bool,
}

#[derive(Clone, Debug)]
struct Proc {
    name: String,
    role: Role,
    /// The last exit code, while it is not running.
    exit: Option<i32>,
    started_at: f64,
    restarts_at: Vec<f64>,
    /// When this incarnation last beat.
    last_beat: Option<f64>,
    /// Killed by the watchdog (this incarnation).
    frozen: bool,
}

impl Proc {
    fn running(&self) -> bool {
        self.exit.is_none()
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Running,
    /// The world has ended; the others may leave until then.
    Draining {
        until: f64,
    },
    /// SIGTERM sent; SIGKILL at `kill_at`.
    Stopping {
        kill_at: f64,
    },
    /// SIGKILL sent; the run ends by `until` whatever is left.
    Killing {
        until: f64,
    },
    Done,
}

/// Why the run ends with a code of its own rather than the world's.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Outcome {
    Lost,
    Timeout,
    Signal(Exit),
}

/// The supervisor's state.
#[derive(Clone, Debug)]
pub struct Supervisor {
    policy: Policy,
    procs: Vec<Proc>,
    restarts: Vec<Restart>,
    phase: Phase,
    outcome: Option<Outcome>,
    files: Files,
    linger_cut: bool,
    /// (step, agent) stalls already acted on.
    stalls_killed: BTreeSet<(u64, u32)>,
    /// Real time: since when the world's heartbeat names each agent as overdue.
    overdue_since: BTreeMap<u32, f64>,
    /// The run's output folder, for messages.
    out_dir: String,
}

impl Supervisor {
    /// The supervisor of processes `names` (started in this order) of the run in `out_dir`,
    /// and the actions that start them.
    pub fn start(policy: Policy, names: &[String], out_dir: &str) -> (Supervisor, Vec<Action>) {
        let procs = names
            .iter()
            .map(|name| Proc {
                name: name.clone(),
                role: Role::of(name),
                exit: None,
                started_at: 0.0,
                restarts_at: Vec::new(),
                last_beat: None,
                frozen: false,
            })
            .collect();
        let actions = names
            .iter()
            .map(|name| Action::Spawn {
                name: name.clone(),
                resume: false,
                append_log: false,
            })
            .collect();
        let sup = Supervisor {
            policy,
            procs,
            restarts: Vec::new(),
            phase: Phase::Running,
            outcome: None,
            files: Files::default(),
            linger_cut: false,
            stalls_killed: BTreeSet::new(),
            overdue_since: BTreeMap::new(),
            out_dir: out_dir.into(),
        };
        (sup, actions)
    }

    /// The restarts so far.
    pub fn restarts(&self) -> &[Restart] {
        &self.restarts
    }

    /// Every process's name and last exit code (None: still running), in start order.
    pub fn exit_codes(&self) -> Vec<(String, Option<i32>)> {
        self.procs
            .iter()
            .map(|p| (p.name.clone(), p.exit))
            .collect()
    }

    /// True once [`Action::Finish`] was given.
    pub fn finished(&self) -> bool {
        self.phase == Phase::Done
    }

    /// The actions an event calls for.
    pub fn handle(&mut self, event: Event) -> Vec<Action> {
        if self.phase == Phase::Done {
            return Vec::new();
        }
        let mut out = Vec::new();
        match event {
            Event::Files(files) => self.files = files,
            Event::Tick { now } => self.tick(now, &mut out),
            Event::Exited { name, code, now } => self.exited(&name, code, now, &mut out),
            Event::Beat { name, beat, now } => self.beat(&name, &beat, now, &mut out),
            Event::Signal { exit, now } => self.signalled(exit, now, &mut out),
        }
        self.finish_if_all_ended(&mut out);
        out
    }

    fn proc_mut(&mut self, name: &str) -> Option<&mut Proc> {
        self.procs.iter_mut().find(|p| p.name == name)
    }

    fn proc(&self, name: &str) -> Option<&Proc> {
        self.procs.iter().find(|p| p.name == name)
    }

    fn running(&self, name: &str) -> bool {
        self.proc(name).is_some_and(Proc::running)
    }

    fn tick(&mut self, now: f64, out: &mut Vec<Action>) {
        match self.phase {
            Phase::Running => {
                if now >= self.policy.timeout_seconds {
                    out.push(Action::Say(format!(
                        "--timeout {} s expired; stopping all processes",
                        self.policy.timeout_seconds
                    )));
                    self.end_with(Outcome::Timeout, now, out);
                    return;
                }
                self.cut_linger(out);
                self.watch(now, out);
            }
            Phase::Draining { until } if now >= until => self.stop_all(now, out),
            Phase::Stopping { kill_at } if now >= kill_at => {
                for p in self.procs.iter().filter(|p| p.running()) {
                    out.push(Action::Escalate {
                        name: p.name.clone(),
                    });
                }
                self.phase = Phase::Killing {
                    until: now + KILL_WAIT_SECONDS,
                };
            }
            Phase::Killing { until } if now >= until => self.finish(out),
            _ => {}
        }
    }

    fn exited(&mut self, name: &str, code: i32, now: f64, out: &mut Vec<Action>) {
        let Some(p) = self.proc_mut(name) else {
            return;
        };
        if !p.running() {
            return;
        }
        p.exit = Some(code);
        let (role, frozen) = (p.role, p.frozen);
        if role == Role::World {
            // The next incarnation names its own overdue agents.
            self.overdue_since.clear();
        }
        if self.phase != Phase::Running {
            return;
        }
        let how = if frozen { "was frozen" } else { "crashed" };
        if crashed(code) && self.restart(name, code, how, now, out) {
            return;
        }
        match role {
            Role::World => {
                if frozen {
                    self.outcome.get_or_insert(Outcome::Lost);
                }
                self.phase = Phase::Draining {
                    until: now + DRAIN_SECONDS,
                };
            }
            Role::Certifier if !self.files.certificate && !is_verdict(code) => {
                out.push(Action::Say(format!(
                    "the certifier died (exit {code}) before the run finished; stopping all processes (see {}/logs/certifier.log)",
                    self.out_dir
                )));
                self.end_with(Outcome::Lost, now, out);
            }
            _ => {}
        }
    }

    /// Restarts a process that ended (`how` says why, for the log) if the policy allows it;
    /// true if it did.
    fn restart(
        &mut self,
        name: &str,
        code: i32,
        how: &str,
        now: f64,
        out: &mut Vec<Action>,
    ) -> bool {
        let policy = self.policy.clone();
        let certificate = self.files.certificate;
        let Some(p) = self.proc_mut(name) else {
            return false;
        };
        let restartable = match p.role {
            Role::Recorder => false,
            Role::Certifier => !certificate,
            _ => true,
        };
        if !policy.respawn || !restartable {
            return false;
        }
        let recent = restarts_within(&p.restarts_at, now, policy.restart_window_seconds);
        if recent >= policy.max_restarts as usize {
            return false;
        }
        p.restarts_at.push(now);
        p.exit = None;
        p.started_at = now;
        p.last_beat = None;
        let frozen = std::mem::take(&mut p.frozen);
        let resume = p.role == Role::World;
        let window = match policy.restart_window_seconds {
            w if w > 0.0 => format!(" within {w} s"),
            _ => String::new(),
        };
        out.push(Action::Say(format!(
            "{name} {how} (exit {code}); restart {} of {}{window}",
            recent + 1,
            policy.max_restarts
        )));
        out.push(Action::Note {
            name: name.into(),
            text: format!("=== launch.sh: restarted after exit {code} ==="),
        });
        out.push(Action::Spawn {
            name: name.into(),
            resume,
            append_log: true,
        });
        self.restarts.push(Restart {
            name: name.into(),
            exit_code: code,
            at_seconds: now,
            frozen,
        });
        true
    }

    fn beat(&mut self, name: &str, beat: &Heartbeat, now: f64, out: &mut Vec<Action>) {
        let Some(p) = self.proc_mut(name) else {
            return;
        };
        if !p.running() {
            return;
        }
        p.last_beat = Some(now);
        if p.role != Role::World {
            return;
        }
        self.overdue_since
            .retain(|id, _| beat.overdue_agents.contains(id));
        for &id in &beat.overdue_agents {
            self.overdue_since.entry(id).or_insert(now);
        }
        if let Some(stalled) = &beat.stalled {
            self.restart_stalled(stalled.step, &stalled.agents, now, out);
        }
    }

    /// A lockstep world waited for `agents` at `step` past its step timeout: they are frozen
    /// or stuck, so kill them (once per step and agent); respawn restarts them. One that has
    /// already left as lost (no state from the world within its LOST timeout, which is
    /// shorter than the world's start-up timeout) is started again at once: the world still
    /// waits for it, and nothing else would bring it back.
    fn restart_stalled(&mut self, step: u64, agents: &[u32], now: f64, out: &mut Vec<Action>) {
        if !self.policy.respawn || self.phase != Phase::Running {
            return;
        }
        for &id in agents {
            if !self.stalls_killed.insert((step, id)) {
                continue;
            }
            let name = format!("agent_{id}");
            match self.proc(&name).map(|p| p.exit) {
                Some(None) => {
                    out.push(Action::Say(format!(
                        "the world waits for {name} at step {step}; SIGKILL to restart it"
                    )));
                    out.push(Action::Signal {
                        name,
                        sig: Sig::Kill,
                    });
                }
                Some(Some(code)) if code == i32::from(Exit::Lost.code()) => {
                    let how = format!("left as lost while the world waits for it at step {step}");
                    self.restart(&name, code, &how, now, out);
                }
                // Other own ends (bad input, refused) would only repeat themselves.
                _ => {}
            }
        }
    }

    /// After its final status the world waits until it has met every agent and until no
    /// agent subscribes any more; once it has written its files and every agent has left
    /// (they leave on the final status), that wait is cut with SIGTERM (the world keeps the
    /// run's exit status). With --record the recorder may still take the world's last
    /// samples: then only the leases of restarted agents are cut short.
    fn cut_linger(&mut self, out: &mut Vec<Action>) {
        if self.linger_cut || !self.files.world_run || !self.running("world") {
            return;
        }
        if self.policy.record && self.restarts.is_empty() {
            return;
        }
        let agent_running = self
            .procs
            .iter()
            .any(|p| matches!(p.role, Role::Agent(_)) && p.running());
        if agent_running {
            return;
        }
        self.linger_cut = true;
        out.push(Action::Signal {
            name: "world".into(),
            sig: Sig::Term,
        });
    }

    /// The watchdog: finds the processes that made no progress for `watchdog_seconds`.
    fn watch(&mut self, now: f64, out: &mut Vec<Action>) {
        let period = self.policy.watchdog_seconds;
        if period <= 0.0 || self.linger_cut || self.files.world_run {
            return;
        }
        let mut frozen = Vec::new();
        for p in self.procs.iter().filter(|p| p.running()) {
            let watched = match p.role {
                Role::World => true,
                Role::Certifier => !self.files.certificate,
                _ => false,
            };
            if watched && !p.frozen && silent_since(p, now) > period {
                frozen.push((p.name.clone(), format!("no heartbeat for {period} s")));
            }
        }
        for (&id, &since) in &self.overdue_since {
            let name = format!("agent_{id}");
            let Some(p) = self.proc(&name) else {
                continue;
            };
            // A restarted agent gets its start-up allowance before its commands count (the
            // world names agents overdue only once every first command was in).
            let since = match p.restarts_at.last() {
                Some(&restarted) => since.max(restarted + STARTUP_SECONDS),
                None => since,
            };
            if p.running() && !p.frozen && now - since > period {
                frozen.push((name, format!("no command for {period} s")));
            }
        }
        for (name, why) in frozen {
            self.frozen(&name, &why, now, out);
        }
    }

    fn frozen(&mut self, name: &str, why: &str, now: f64, out: &mut Vec<Action>) {
        if self.phase != Phase::Running {
            return;
        }
        if !self.policy.respawn {
            out.push(Action::Say(format!(
                "{name} made no progress ({why}): frozen; stopping all processes (--no-respawn)"
            )));
            self.end_with(Outcome::Lost, now, out);
            return;
        }
        if let Some(p) = self.proc_mut(name) {
            p.frozen = true;
        }
        out.push(Action::Say(format!(
            "{name} made no progress ({why}): frozen; SIGKILL to restart it"
        )));
        out.push(Action::Signal {
            name: name.into(),
            sig: Sig::Kill,
        });
    }

    fn signalled(&mut self, exit: Exit, now: f64, out: &mut Vec<Action>) {
        if matches!(self.outcome, Some(Outcome::Signal(_))) {
            return;
        }
        self.outcome = Some(Outcome::Signal(exit));
        out.push(Action::Say("interrupted; stopping all processes".into()));
        if matches!(self.phase, Phase::Running | Phase::Draining { .. }) {
            self.stop_all(now, out);
        }
    }

    fn end_with(&mut self, outcome: Outcome, now: f64, out: &mut Vec<Action>) {
        self.outcome.get_or_insert(outcome);
        self.stop_all(now, out);
    }

    /// SIGTERM to everything still running; SIGKILL after the grace period.
    fn stop_all(&mut self, now: f64, out: &mut Vec<Action>) {
        for p in self.procs.iter().filter(|p| p.running()) {
            out.push(Action::Signal {
                name: p.name.clone(),
                sig: Sig::Term,
            });
        }
        self.phase = Phase::Stopping {
            kill_at: now + STOP_GRACE_SECONDS,
        };
    }

    fn finish_if_all_ended(&mut self, out: &mut Vec<Action>) {
        let ending = !matches!(self.phase, Phase::Running | Phase::Done);
        if ending && self.procs.iter().all(|p| !p.running()) {
            self.finish(out);
        }
    }

    fn finish(&mut self, out: &mut Vec<Action>) {
        self.phase = Phase::Done;
        out.push(Action::Finish { code: self.code() });
    }

    /// The run's exit code: a signal's, else the timeout's or a lost process's, else the
    /// world's (1 if it has none).
    pub fn code(&self) -> i32 {
        let world = self
            .proc("world")
            .and_then(|p| p.exit)
            .unwrap_or(i32::from(Exit::Failure.code()));
        match self.outcome {
            Some(Outcome::Signal(e)) => i32::from(e.code()),
            Some(Outcome::Timeout) => i32::from(Exit::Timeout.code()),
            Some(Outcome::Lost) => i32::from(Exit::Lost.code()),
            None => world,
        }
    }
}

/// A certifier's own end with a verdict: certified, refuted or inconclusive.
fn is_verdict(code: i32) -> bool {
    [Exit::Ok, Exit::Refuted, Exit::Inconclusive]
        .iter()
        .any(|e| i32::from(e.code()) == code)
}

/// Restarts at `times` within the `window` seconds before `now` (0: the whole run).
pub fn restarts_within(times: &[f64], now: f64, window: f64) -> usize {
    if window <= 0.0 {
        return times.len();
    }
    times.iter().filter(|&&t| t > now - window).count()
}

/// Seconds since the process last showed progress: its last beat, or its start plus the
/// allowance before the first.
fn silent_since(p: &Proc, now: f64) -> f64 {
    let since = p.last_beat.unwrap_or(p.started_at + FIRST_BEAT_SECONDS);
    now - since
}

#[cfg(test)]
mod tests;
