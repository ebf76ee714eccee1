//! The world's run logic without a network: every path the ROS fault tests exercise, driven
//! by events with a made-up clock.

use super::*;
use crate::sim::SimOptions;
use formation_agent::{Action as AgentAction, AgentNode, Event as AgentEvent};

fn example2() -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/example2.toml");
    Scenario::load(&path).expect("scenarios/example2.toml")
}

fn settings(s: &Scenario, steps: u64) -> RunSettings {
    let o = SimOptions {
        t_final: Some(steps as f64 * s.dt),
        ..SimOptions::default()
    };
    RunSettings::resolve(s, &o).expect("settings")
}

fn config(mode: Mode) -> Config {
    Config {
        mode,
        allow_uncertified: false,
        step_timeout: 10.0,
        stall_grace: 0,
        startup_timeout: 120.0,
        certificate_timeout: 900.0,
        realtime_factor: 1.0,
        command_deadline: 5,
        brake_time: 0.1,
        prefetch_radius: 3.0,
        graph_every: 10,
        edge_events: false,
        clock_every: 10,
        markers_every: 0,
        checkpoint_every: 0,
        record: false,
        certificate_topic: "/formation/certificate".into(),
        out: "out".into(),
    }
}

fn certificate(s: &Scenario, verdict: &str) -> Certificate {
    Certificate {
        scenario: s.name.clone(),
        scenario_digest: s.digest.clone(),
        certified: verdict == "certified",
        verdict: verdict.into(),
        reason: format!("the test says {verdict}"),
        report_json: format!("{{\"verdict\": \"{verdict}\"}}"),
        ..Certificate::default()
    }
}

/// A world node, its clock and everything it asked for, as the shell drives it: after
/// every non-empty batch it reports [`Event::Performed`].
struct Harness {
    node: WorldNode,
    scenario: Scenario,
    t0: Instant,
    now: Instant,
    actions: Vec<Action>,
}

impl Harness {
    fn new(steps: u64, config: Config) -> Harness {
        let s = example2();
        let settings = settings(&s, steps);
        let recorder = Recorder::new(None, s.n_agents(), s.dimension, settings.record_every)
            .expect("recorder");
        let t0 = Instant::now();
        let node = WorldNode::new(&s, &settings, config, recorder, None, t0);
        Harness::with(node, s, t0)
    }

    fn with(node: WorldNode, scenario: Scenario, t0: Instant) -> Harness {
        Harness {
            node,
            scenario,
            t0,
            now: t0,
            actions: Vec::new(),
        }
    }

    fn at(&mut self, seconds: f64) -> &mut Harness {
        self.now = self.t0 + Duration::from_secs_f64(seconds);
        self
    }

    /// The event, then `Performed` while a batch asked for something; the actions of all.
    fn send(&mut self, event: Event) -> Vec<Action> {
        let mut all = Vec::new();
        let mut batch = self.node.handle(self.now, event);
        while !batch.is_empty() {
            all.append(&mut batch);
            batch = self.node.handle(self.now, Event::Performed);
        }
        self.actions.extend(all.iter().cloned());
        all
    }

    fn start_certified(&mut self) -> Vec<Action> {
        let mut a = self.send(Event::Start);
        let c = certificate(&self.scenario, "certified");
        a.extend(self.send(Event::Certificate(c)));
        a
    }

    fn step(&self) -> u64 {
        self.node.world().step_index()
    }

    /// Agent i's command of the world's current step, as its controller computes it.
    fn command(&self, i: usize) -> ControlInput {
        let world = self.node.world();
        let mut u = vec![0.0; world.dimension()];
        world.agent_input(i, &mut u);
        messages::command(world, i, &u, self.node.incarnation())
    }

    /// Every agent but those in `except` (0-based) answers the current step.
    fn answer(&mut self, except: &[usize]) -> Vec<Action> {
        let mut a = Vec::new();
        for i in 0..self.scenario.n_agents() {
            if !except.contains(&i) {
                let c = self.command(i);
                a.extend(self.send(Event::Command(i, c)));
            }
        }
        a
    }

    /// Answers every step until the run finishes.
    fn answer_to_the_end(&mut self) -> Finish {
        for _ in 0..100_000 {
            if let Some(f) = finish_of(&self.answer(&[])) {
                return f;
            }
        }
        panic!("the run did not finish");
    }
}

fn finish_of(actions: &[Action]) -> Option<Finish> {
    actions.iter().find_map(|a| match a {
        Action::Finish(f) => Some((**f).clone()),
        _ => None,
    })
}

fn finished(actions: &[Action]) -> Finish {
    finish_of(actions).unwrap_or_else(|| panic!("no Finish in {actions:#?}"))
}

fn published_steps(actions: &[Action]) -> Vec<u64> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::PublishStep { states, .. } => Some(states[0].step),
            _ => None,
        })
        .collect()
}

fn logs(actions: &[Action], level: Level) -> Vec<String> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Log(l, line) if *l == level => Some(line.clone()),
            _ => None,
        })
        .collect()
}

fn beats(actions: &[Action]) -> Vec<Heartbeat> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Heartbeat(b) => Some(b.clone()),
            _ => None,
        })
        .collect()
}

fn checkpoints(actions: &[Action]) -> Vec<Checkpoint> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::WriteCheckpoint { checkpoint, .. } => Some((**checkpoint).clone()),
            _ => None,
        })
        .collect()
}

fn simulated(steps: u64) -> Summary {
    let s = example2();
    let o = SimOptions {
        t_final: Some(steps as f64 * s.dt),
        ..SimOptions::default()
    };
    crate::simulate(&s, &o).expect("simulate")
}

/// The parts of a summary both runs must share bit for bit (not the wall time).
fn same_run(a: &Summary, b: &Summary) {
    assert_eq!(a.final_positions, b.final_positions);
    assert_eq!(a.final_velocities, b.final_velocities);
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.min_distance.to_bits(), b.min_distance.to_bits());
    assert_eq!(a.lyapunov_max.to_bits(), b.lyapunov_max.to_bits());
    assert_eq!(a.edge_events, b.edge_events);
    assert_eq!(
        a.min_algebraic_connectivity.to_bits(),
        b.min_algebraic_connectivity.to_bits()
    );
}

#[test]
fn lockstep_with_the_agents_own_logic_equals_simulate_bit_for_bit() {
    const STEPS: u64 = 300;
    let mut h = Harness::new(STEPS, config(Mode::Lockstep));
    let s = h.scenario.clone();
    let n = s.n_agents();
    let mut agents: Vec<AgentNode> = (0..n)
        .map(|i| AgentNode::new(s.clone(), i, Mode::Lockstep, false))
        .collect();
    let mut inbox: VecDeque<Action> = h.send(Event::Start).into();
    let cert = certificate(&s, "certified");
    for a in &mut agents {
        a.handle(AgentEvent::Certificate(cert.clone()));
    }
    inbox.extend(h.send(Event::Certificate(cert)));
    let finish = loop {
        let action = inbox.pop_front().expect("the world went quiet");
        let Action::PublishStep { sets, states, .. } = action else {
            if let Action::Finish(f) = action {
                break f;
            }
            continue;
        };
        let mut commands = Vec::new();
        for (me, agent) in agents.iter_mut().enumerate() {
            let mut out = agent.handle(AgentEvent::NeighborSet(sets[me].clone()));
            out.extend(agent.handle(AgentEvent::OwnState(states[me].clone())));
            let subscribed: Vec<usize> = agent.subscribed().collect();
            for j in subscribed {
                out.extend(agent.handle(AgentEvent::NeighborState(j, states[j].clone())));
            }
            commands.extend(out.into_iter().filter_map(|a| match a {
                AgentAction::Publish(c) => Some((me, c)),
                _ => None,
            }));
        }
        assert_eq!(
            commands.len(),
            n,
            "every agent answers step {}",
            states[0].step
        );
        for (i, c) in commands {
            inbox.extend(h.send(Event::Command(i, c)));
        }
    };
    assert_eq!(finish.code, Exit::Ok);
    assert_eq!(finish.graph.status, GraphState::STATUS_FINISHED);
    same_run(&finish.summary, &simulated(STEPS));
}

#[test]
fn nothing_is_integrated_before_the_certificate_and_early_commands_count_for_step_0() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    let start = h.send(Event::Start);
    assert_eq!(published_steps(&start), vec![0]);
    let graph = start.iter().find_map(|a| match a {
        Action::PublishGraph { status, .. } => status.clone(),
        _ => None,
    });
    let waiting = GraphState::STATUS_WAITING_FOR_CERTIFICATE;
    assert_eq!(graph.expect("a status").status, waiting);
    assert_eq!(beats(&start).last().expect("a beat").phase, "certificate");
    let early = h.answer(&[]);
    assert_eq!(h.step(), 0, "commands before the certificate: {early:?}");
    assert!(published_steps(&early).is_empty());
    let accepted = h.send(Event::Certificate(certificate(&h.scenario, "certified")));
    assert!(matches!(accepted[0], Action::RelayCertificate { .. }));
    assert!(matches!(accepted[1], Action::WriteCertificateReport(_)));
    assert_eq!(h.step(), 1, "the kept commands made step 0");
    assert_eq!(published_steps(&accepted), vec![1]);
    assert_eq!(h.answer_to_the_end().code, Exit::Ok);
}

#[test]
fn a_refused_certificate_ends_the_run_with_its_verdict_and_no_control() {
    for (verdict, code) in [
        ("refuted", Exit::Refuted),
        ("inconclusive", Exit::Inconclusive),
    ] {
        let mut h = Harness::new(20, config(Mode::Lockstep));
        h.send(Event::Start);
        h.answer(&[]);
        let mut c = certificate(&h.scenario, verdict);
        c.witness_theta = vec![0.5, -0.5];
        let actions = h.send(Event::Certificate(c));
        // Relayed first: the agents hear the verdict from the world only.
        let relayed = actions.iter().position(|a| {
            matches!(a, Action::RelayCertificate { certificate } if certificate.verdict == verdict)
        });
        let finish = actions.iter().position(|a| matches!(a, Action::Finish(_)));
        assert!(relayed.is_some() && relayed < finish, "{actions:#?}");
        let f = finished(&actions);
        assert_eq!(f.code, code);
        assert_eq!(f.graph.status, GraphState::STATUS_REFUSED);
        assert_eq!(f.status.expect("status changed").verdict, verdict);
        assert!(
            f.graph.reason.starts_with(&format!(
                "connectivity certificate refused ({verdict}): the test says {verdict}; \
                 witness theta = [0.5, -0.5]"
            )),
            "{}",
            f.graph.reason
        );
        assert_eq!(f.summary.steps, 0, "no control was applied");
        assert!(!f.summary.completed);
        assert!(h.node.finished());
    }
}

#[test]
fn a_certificate_for_another_scenario_is_ignored() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    h.send(Event::Start);
    let mut c = certificate(&h.scenario, "refuted");
    c.scenario = "example3".into();
    c.scenario_digest = "abc".into();
    let a = h.send(Event::Certificate(c));
    let warned = logs(&a, Level::Warn);
    assert_eq!(warned.len(), 1);
    assert!(
        warned[0]
            .starts_with("world: ignored a certificate for 'example3': its scenario digest abc"),
        "{warned:?}"
    );
    assert!(!h.node.finished());
    let accepted = h.send(Event::Certificate(certificate(&h.scenario, "certified")));
    assert!(logs(&accepted, Level::Info)[0].starts_with("world: certificate received: certified"));
}

#[test]
fn no_certificate_within_the_timeout_loses_the_run() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    h.send(Event::Start);
    assert_eq!(h.node.deadline(), Some(h.t0 + Duration::from_secs(900)));
    assert!(h.at(899.0).send(Event::Tick).is_empty());
    let f = finished(&h.at(900.0).send(Event::Tick));
    assert_eq!(f.code, Exit::Lost);
    assert_eq!(f.graph.status, GraphState::STATUS_ABORTED);
    assert_eq!(
        f.graph.reason,
        "no certificate arrived on /formation/certificate within 900 s"
    );
    assert_eq!(f.record.first_step_done, None);
}

#[test]
fn allow_uncertified_steps_without_a_certificate() {
    let mut c = config(Mode::Lockstep);
    c.allow_uncertified = true;
    let mut h = Harness::new(20, c);
    h.send(Event::Start);
    h.answer(&[]);
    assert_eq!(h.step(), 1);
    assert_eq!(h.answer_to_the_end().code, Exit::Ok);
}

#[test]
fn timeouts_count_from_the_end_of_the_publications() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    h.send(Event::Start);
    let accepted = h.node.handle(
        h.now,
        Event::Certificate(certificate(&h.scenario, "certified")),
    );
    assert!(!accepted.is_empty());
    assert_eq!(h.node.deadline(), None, "armed once the relay is out");
    h.at(7.0).send(Event::Performed);
    assert_eq!(h.node.deadline(), Some(h.t0 + Duration::from_secs(127)));
}

#[test]
fn a_missing_command_at_the_step_timeout_names_the_agent() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    h.start_certified();
    h.at(1.0).answer(&[]);
    h.answer(&[2]);
    assert!(
        h.at(10.5).send(Event::Tick).is_empty(),
        "10 s after step 1 went out"
    );
    let f = finished(&h.at(11.0).send(Event::Tick));
    assert_eq!(f.code, Exit::Lost);
    assert_eq!(
        f.graph.reason,
        "agent 3 sent no command for step 1 (t = 0.01) within 10 s"
    );
    assert_eq!(
        f.summary.stop_reason.as_deref(),
        Some(f.graph.reason.as_str())
    );
}

#[test]
fn the_first_step_waits_the_startup_timeout() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    h.start_certified();
    h.answer(&[5]);
    assert!(h.at(119.0).send(Event::Tick).is_empty());
    let f = finished(&h.at(120.0).send(Event::Tick));
    assert!(f
        .graph
        .reason
        .starts_with("agent 6 sent no command for step 0 "));
}

#[test]
fn stall_grace_names_the_agents_for_a_restart_and_waits_again() {
    let mut c = config(Mode::Lockstep);
    c.stall_grace = 1;
    let mut h = Harness::new(20, c);
    h.start_certified();
    h.answer(&[]);
    h.answer(&[3]);
    let stall = h.at(10.0).send(Event::Tick);
    assert!(!h.node.finished());
    let warned = logs(&stall, Level::Warn);
    assert!(
        warned[0].contains("asking the supervisor to restart agents [4] (0 more step timeouts"),
        "{warned:?}"
    );
    let beat = beats(&stall).pop().expect("a beat");
    assert_eq!(beat.phase, "stall");
    assert_eq!(
        beat.stalled,
        Some(Stalled {
            step: 1,
            agents: vec![4]
        })
    );
    assert_eq!(h.node.deadline(), Some(h.t0 + Duration::from_secs(20)));
    // The restarted agent answers the same step: the commands already in stayed in.
    let c = h.command(3);
    let resumed = h.at(15.0).send(Event::Command(3, c));
    assert_eq!(h.step(), 2);
    let beat = beats(&resumed).into_iter().find(|b| b.phase == "stepping");
    assert_eq!(beat.expect("stepping again").stalled, None);
    // No grace left: the next stall ends the run.
    h.answer(&[3]);
    let f = finished(&h.at(26.0).send(Event::Tick));
    assert_eq!(f.code, Exit::Lost);
    assert!(f
        .graph
        .reason
        .starts_with("agent 4 sent no command for step 2 "));
}

#[test]
fn forged_commands_are_rejected_counted_and_never_fatal() {
    let mut h = Harness::new(30, config(Mode::Lockstep));
    h.start_certified();
    let mut forged = Vec::new();
    for _ in 0..2 {
        let mut wrong_id = h.command(0);
        wrong_id.id = 2;
        let mut huge = h.command(1);
        huge.u = vec![1e9, 0.0];
        let mut nan = h.command(1);
        nan.u = vec![f64::NAN, 0.0];
        let mut future = h.command(2);
        future.step += 5;
        forged.extend([(0, wrong_id), (1, huge), (1, nan), (2, future)]);
    }
    let mut warned = Vec::new();
    for (i, c) in forged {
        warned.extend(logs(&h.send(Event::Command(i, c)), Level::Warn));
    }
    assert_eq!(
        warned.len(),
        4,
        "the first of each agent and reason: {warned:?}"
    );
    assert_eq!(h.step(), 0);
    h.answer(&[]);
    let mut old = h.command(4);
    old.step = 0;
    h.answer(&[]);
    h.send(Event::Command(4, old));
    let f = h.answer_to_the_end();
    assert_eq!(f.code, Exit::Ok);
    let r = &f.summary.rejected_commands;
    assert_eq!(r["agent_1"]["wrong_id"], 2);
    assert_eq!(r["agent_2"]["too_large"], 2);
    assert_eq!(r["agent_2"]["non_finite"], 2);
    assert_eq!(r["agent_3"]["future_step"], 2);
    assert_eq!(r["agent_5"]["stale"], 1);
    let total = logs(&h.actions, Level::Warn);
    assert!(
        total
            .iter()
            .any(|l| l.starts_with("world: 9 commands rejected")),
        "{total:?}"
    );
    same_run(&f.summary, &simulated(30));
}

#[test]
fn a_signal_ends_the_run_with_its_exit_status() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    h.start_certified();
    h.answer(&[]);
    let f = finished(&h.send(Event::Signal(Exit::Sigterm)));
    assert_eq!(f.code, Exit::Sigterm);
    assert_eq!(f.graph.status, GraphState::STATUS_ABORTED);
    assert_eq!(f.graph.reason, "world stopped by signal (exit 143)");
    assert!(h.send(Event::Tick).is_empty(), "nothing after the end");
}

#[test]
fn a_failed_publication_ends_the_run_lost() {
    let mut h = Harness::new(20, config(Mode::Lockstep));
    h.start_certified();
    let f = finished(&h.send(Event::Lost("publish abandoned".into())));
    assert_eq!(f.code, Exit::Lost);
    assert_eq!(f.graph.reason, "publish abandoned");
}

#[test]
fn the_end_publishes_the_final_markers_and_leaves_no_checkpoint() {
    let mut c = config(Mode::Lockstep);
    c.markers_every = 10;
    let mut h = Harness::new(20, c);
    h.start_certified();
    let f = h.answer_to_the_end();
    let end: Vec<&Action> = h.actions.iter().rev().take(4).collect();
    assert!(matches!(end[0], Action::Finish(_)));
    assert!(matches!(end[1], Action::RemoveCheckpoints));
    assert!(matches!(end[2], Action::PublishMarkers { last: true }));
    assert!(matches!(end[3], Action::Heartbeat(b) if b.phase == "final"));
    let markers = h
        .actions
        .iter()
        .filter(|a| matches!(a, Action::PublishMarkers { last: false }));
    assert_eq!(markers.count(), 3, "steps 0, 10 and 20");
    assert_eq!(f.record.steps, 20);
    assert_eq!(
        f.record.processes_expected, 8,
        "6 agents, the certifier, the world"
    );
    assert!(f.record.first_step_done.is_some());
    assert!(
        logs(&[Action::Log(f.closing.0, f.closing.1)], Level::Info)[0]
            .starts_with("world: finished 20 steps (t = 0.200)")
    );
}

#[test]
fn checkpoints_are_taken_every_k_steps_and_a_failed_one_keeps_its_number() {
    let mut c = config(Mode::Lockstep);
    c.checkpoint_every = 5;
    let mut h = Harness::new(20, c);
    h.start_certified();
    h.answer_to_the_end();
    let all = checkpoints(&h.actions);
    let steps: Vec<u64> = all.iter().map(|c| c.world.step_index).collect();
    assert_eq!(steps, vec![0, 5, 10, 15, 20]);
    let sequence: Vec<u64> = all.iter().map(|c| c.sequence).collect();
    assert_eq!(sequence, vec![0, 1, 2, 3, 4]);
    assert!(all.iter().all(|c| !c.certificate.is_empty()));

    let mut c = config(Mode::Lockstep);
    c.checkpoint_every = 5;
    let mut h = Harness::new(20, c);
    h.start_certified();
    h.send(Event::CheckpointNotWritten);
    h.answer_to_the_end();
    let sequence: Vec<u64> = checkpoints(&h.actions).iter().map(|c| c.sequence).collect();
    assert_eq!(sequence, vec![0, 0, 1, 2, 3]);
}

#[test]
fn a_resumed_world_goes_on_from_its_checkpoint_as_the_next_incarnation() {
    const STEPS: u64 = 40;
    let mut c = config(Mode::Lockstep);
    c.checkpoint_every = 10;
    let mut first = Harness::new(STEPS, c.clone());
    first.start_certified();
    while first.step() < 25 {
        first.answer(&[]);
    }
    let saved = checkpoints(&first.actions).pop().expect("a checkpoint");
    assert_eq!(saved.world.step_index, 20);
    // The first world dies here; the next one starts from the checkpoint.
    let s = example2();
    let settings = settings(&s, STEPS);
    let recorder =
        Recorder::new(None, s.n_agents(), s.dimension, settings.record_every).expect("recorder");
    let certificate = Some(certificate(&s, "certified"));
    let resumed = Resumed {
        world: saved.world(&s).expect("world"),
        checkpoint: saved,
        certificate,
    };
    let t0 = Instant::now();
    let node = WorldNode::new(&s, &settings, c, recorder, Some(resumed), t0);
    let mut h = Harness::with(node, s, t0);
    let start = h.send(Event::Start);
    assert!(logs(&start, Level::Info)[0].starts_with("world: incarnation 1 resumes at step 20"));
    assert!(matches!(
        start
            .iter()
            .find(|a| matches!(a, Action::RelayCertificate { .. })),
        Some(Action::RelayCertificate { .. })
    ));
    let Some(Action::PublishStep { states, .. }) = start
        .iter()
        .find(|a| matches!(a, Action::PublishStep { .. }))
    else {
        panic!("no step published: {start:?}");
    };
    assert_eq!((states[0].step, states[0].incarnation), (20, 1));
    // A command the agents sent the first world is ignored, not rejected.
    let mut old = h.command(0);
    old.incarnation = 0;
    h.send(Event::Command(0, old));
    let f = h.answer_to_the_end();
    assert_eq!(f.code, Exit::Ok);
    assert!(f.summary.rejected_commands.is_empty());
    assert_eq!((f.record.incarnation, f.record.first_step), (1, 20));
    assert_eq!(
        checkpoints(&h.actions)[0].sequence,
        3,
        "after the saved one's 2"
    );
    same_run(&f.summary, &simulated(STEPS));
}

#[test]
fn with_a_recorder_a_step_waits_until_the_previous_one_is_recorded() {
    let mut c = config(Mode::Lockstep);
    c.record = true;
    let mut h = Harness::new(20, c);
    h.start_certified();
    let after0 = h.answer(&[]);
    assert!(
        published_steps(&after0).is_empty(),
        "step 1 waits for the recorder"
    );
    let lagging = Progress {
        step: Some(0),
        graph_step: None,
        status_step: None,
    };
    assert!(published_steps(&h.send(Event::Recorded(lagging))).is_empty());
    let holds = Progress {
        step: Some(0),
        graph_step: Some(0),
        status_step: Some(0),
    };
    assert_eq!(
        published_steps(&h.at(1.0).send(Event::Recorded(holds))),
        vec![1]
    );
    h.answer(&[]);
    let f = finished(&h.at(12.0).send(Event::Tick));
    assert_eq!(
        f.graph.reason,
        "the recorder did not report step 1 recorded within 10 s"
    );
}

/// A real-time run at factor 1 (dt = 0.01 s), certified at t0: steps are due every 10 ms
/// once every agent's first command is in.
fn realtime(steps: u64) -> Harness {
    let mut h = Harness::new(steps, config(Mode::Realtime));
    h.start_certified();
    h
}

impl Harness {
    /// The next step when it is due.
    fn tick_when_due(&mut self) -> Vec<Action> {
        self.now = self.node.deadline().expect("a step due");
        self.send(Event::Tick)
    }

    /// Every agent but those in `except` answers each step, to the end of the run.
    fn run_realtime(&mut self, except: &[usize]) -> Finish {
        while !self.node.finished() {
            self.answer(except);
            self.tick_when_due();
        }
        finish_of(&self.actions).expect("finished")
    }
}

#[test]
fn realtime_steps_at_the_pace_with_the_latest_commands_held() {
    let mut h = realtime(20);
    let first = h.at(0.5).answer(&[]);
    assert_eq!(published_steps(&first), vec![1], "the first step at once");
    let due = h.t0 + Duration::from_millis(500) + Duration::from_millis(10);
    assert_eq!(h.node.deadline(), Some(due));
    h.now = due - Duration::from_millis(1);
    assert!(h.send(Event::Tick).is_empty(), "not due yet");
    let f = h.run_realtime(&[]);
    assert_eq!(f.code, Exit::Ok);
    assert!(f.summary.braked_steps.is_empty());
    let rt = f.record.realtime.expect("realtime record");
    assert_eq!(rt["late_steps"], 0);
    assert_eq!(rt["stalls"], 0);
    assert_eq!(rt["stale_agent_steps"], 0);
    let done = logs(&h.actions, Level::Info);
    assert!(done
        .iter()
        .any(|l| l.starts_with("world: realtime: 0 of 20 steps behind")));
}

#[test]
fn realtime_brakes_an_agent_whose_command_is_overdue() {
    let mut h = realtime(40);
    h.answer(&[]);
    let mut warned = Vec::new();
    while h.step() < 20 {
        h.answer(&[1]);
        warned.extend(logs(&h.tick_when_due(), Level::Warn));
    }
    assert_eq!(
        warned,
        vec!["world: agent 2 braked at step 6: its command is overdue".to_string()]
    );
    assert_eq!(
        beats(&h.actions).pop().expect("a beat").overdue_agents,
        vec![2]
    );
    let f = h.run_realtime(&[]);
    assert_eq!(f.code, Exit::Ok);
    assert_eq!(f.summary.braked_steps["agent_2"], 14, "steps 6 to 19");
    let rt = f.record.realtime.expect("realtime record");
    assert_eq!(rt["braked_agent_steps"], 14);
    let cleared = beats(&h.actions)
        .into_iter()
        .rev()
        .find(|b| b.phase == "stepping");
    assert_eq!(cleared.expect("a beat").overdue_agents, Vec::<u32>::new());
}

#[test]
fn realtime_ends_the_run_on_an_agent_silent_past_the_timeout() {
    let mut h = realtime(100_000);
    h.answer(&[]);
    let f = h.run_realtime(&[2]);
    assert_eq!(f.code, Exit::Lost);
    assert!(
        f.graph
            .reason
            .starts_with("agent 3 sent no command for 10 s (last for step 0, "),
        "{}",
        f.graph.reason
    );
    let silent = h.now.duration_since(h.t0).as_secs_f64();
    assert!(silent > 10.0 && silent < 10.02, "{silent}");
}

#[test]
fn realtime_does_not_catch_up_after_a_stall() {
    let mut h = realtime(100);
    h.answer(&[]);
    h.answer(&[]);
    // Step 1's states go out 2 s late (the process was stopped while it published them).
    h.now = h.node.deadline().expect("a step due");
    assert!(!h.node.handle(h.now, Event::Tick).is_empty());
    h.now = h.t0 + Duration::from_millis(2010);
    let warned = logs(&h.send(Event::Performed), Level::Warn);
    assert_eq!(
        warned,
        vec![
            "world: real time: 1.990 s behind at step 2 (t = 0.020); not caught up, the run \
             goes on at the real-time pace from here"
                .to_string()
        ]
    );
    assert_eq!(h.node.deadline(), Some(h.now), "the next step is due now");
    let f = h.run_realtime(&[]);
    let rt = f.record.realtime.expect("realtime record");
    assert_eq!(rt["stalls"], 1);
    assert_eq!(rt["late_steps"], 1);
}

/// `--edge-events`: the graph is published on `/formation/edge_events` at the first step and
/// after exactly the steps whose edge set changed (simulate's rows of `edges.csv`, from its
/// own `advance_observed`), and each edge says whether it still carries G_ij(theta): the
/// initial edges that never broke do, edges added later do not.
#[test]
fn edge_events_follow_every_change_of_the_edge_set() {
    const STEPS: u64 = 300;
    let mut h = Harness::new(
        STEPS,
        Config {
            edge_events: true,
            ..config(Mode::Lockstep)
        },
    );
    h.start_certified();
    h.answer_to_the_end();
    let events: Vec<&GraphState> = h
        .actions
        .iter()
        .filter_map(|a| match a {
            Action::PublishEdgeEvent(g) => Some(g),
            _ => None,
        })
        .collect();
    let s = h.scenario.clone();
    let mut world = World::new(&s, &s.theta);
    let (mut changed, mut uncertain) = (Vec::new(), std::collections::BTreeSet::new());
    uncertain.extend(s.edges.iter().map(|e| (e.i.min(e.j), e.i.max(e.j))));
    let mut inputs = vec![0.0; s.n_agents() * s.dimension];
    let mut last = None;
    for _ in 0..STEPS {
        world.all_inputs(&mut inputs);
        let c = world.step(&inputs);
        c.removed.iter().for_each(|e| {
            uncertain.remove(e);
        });
        if !c.is_empty() {
            changed.push(world.step_index());
            last = Some(uncertain.clone());
        }
    }
    assert!(
        changed.len() >= 3,
        "Example 2 changes its edges by step 300"
    );
    let steps: Vec<u64> = events.iter().map(|g| g.step).collect();
    assert_eq!(steps[0], 0, "the first step's graph");
    assert_eq!(
        &steps[1..],
        &changed[..],
        "one event per changed step, in order"
    );
    let g = events.last().unwrap();
    assert_eq!(g.edge_uncertain.len(), g.edge_i.len());
    let flagged: std::collections::BTreeSet<(usize, usize)> = (0..g.edge_i.len())
        .filter(|&e| g.edge_uncertain[e])
        .map(|e| (g.edge_i[e] as usize - 1, g.edge_j[e] as usize - 1))
        .collect();
    assert_eq!(Some(flagged), last);
    assert!(
        g.edge_uncertain.contains(&false),
        "edges added after t0 weigh 1"
    );
}

/// A margin on `/formation/margin` that is not proven positive is a warning every time, flags
/// the status once (republished at once with `margin_not_positive`), and reaches the
/// summary's `robust_margin_*` fields; a certified one only counts for the minimum.
#[test]
fn a_margin_not_proven_positive_is_a_warning_and_flags_the_status() {
    let mut h = certified_with_edge_events();
    let margin = |step: u64, lower: f64| RobustMargin {
        step,
        t: step as f64 * 0.01,
        certified: lower > 0.0,
        lower,
        method: "cells".into(),
        ..RobustMargin::default()
    };
    let a = h.send(Event::Margin(margin(0, 0.45)));
    assert!(logs(&a, Level::Warn).is_empty(), "{a:?}");
    let flagged = |a: &[Action]| -> Vec<bool> {
        a.iter()
            .filter_map(|x| match x {
                Action::PublishGraph {
                    status: Some(s), ..
                } => Some(s.margin_not_positive),
                _ => None,
            })
            .collect()
    };
    assert_eq!(flagged(&a), Vec::<bool>::new());
    let a = h.send(Event::Margin(margin(7, -0.2)));
    assert_eq!(logs(&a, Level::Warn).len(), 1, "{a:?}");
    assert_eq!(flagged(&a), vec![true]);
    let a = h.send(Event::Margin(margin(9, f64::NAN)));
    assert_eq!(logs(&a, Level::Warn).len(), 1, "{a:?}");
    assert_eq!(flagged(&a), Vec::<bool>::new(), "flagged once");
    let f = h.answer_to_the_end();
    assert_eq!(f.summary.robust_margin_min, Some(-0.2));
    assert_eq!(f.summary.robust_margin_min_time, Some(0.07));
    assert_eq!(f.summary.robust_margin_not_positive, Some(true));
    assert_eq!(f.status.map(|s| s.margin_not_positive), Some(true));
}

/// The critical links of the margin of the latest step are kept for the `critical` markers:
/// none before the first margin, a margin of an earlier step (one delayed) does not replace
/// them.
#[test]
fn the_latest_margins_critical_links_are_kept_for_the_markers() {
    let mut h = certified_with_edge_events();
    assert_eq!(h.node.critical_links(), None);
    let margin = |step: u64, bridge: (u32, u32)| RobustMargin {
        step,
        certified: true,
        lower: 0.4,
        bridge_i: vec![bridge.0],
        bridge_j: vec![bridge.1],
        ..RobustMargin::default()
    };
    let bridges = |h: &Harness| h.node.critical_links().map(|c| c.bridges.clone());
    h.send(Event::Margin(margin(5, (1, 2))));
    assert_eq!(bridges(&h), Some(vec![(0, 1)]));
    h.send(Event::Margin(margin(3, (2, 3))));
    assert_eq!(bridges(&h), Some(vec![(0, 1)]), "an earlier step's margin");
    h.send(Event::Margin(margin(8, (3, 2))));
    assert_eq!(bridges(&h), Some(vec![(1, 2)]));
}

/// A lockstep world of 50 steps that follows margins (`--edge-events`), certified.
fn certified_with_edge_events() -> Harness {
    let mut h = Harness::new(
        50,
        Config {
            edge_events: true,
            ..config(Mode::Lockstep)
        },
    );
    h.start_certified();
    h
}
