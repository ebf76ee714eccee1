//! One test (or a few) per supervision rule.

use super::*;
use formation_core::heartbeat::Stalled;

/// The default policy with a watchdog of 3 s (the figures below count in it).
fn base() -> Policy {
    Policy {
        watchdog_seconds: 3.0,
        ..Policy::default()
    }
}

/// A run of Example 2's shape: certifier, world, agents 1..=n.
fn run(policy: Policy, agents: u32) -> (Supervisor, Vec<Action>) {
    let mut names = vec!["certifier".to_string(), "world".to_string()];
    names.extend((1..=agents).map(|i| format!("agent_{i}")));
    Supervisor::start(policy, &names, "/out")
}

fn sup(agents: u32) -> Supervisor {
    run(base(), agents).0
}

fn no_respawn() -> Policy {
    Policy {
        respawn: false,
        ..base()
    }
}

fn exit(s: &mut Supervisor, name: &str, code: i32, now: f64) -> Vec<Action> {
    s.handle(Event::Exited {
        name: name.into(),
        code,
        now,
    })
}

fn tick(s: &mut Supervisor, now: f64) -> Vec<Action> {
    tick_with(s, now, Files::default())
}

fn tick_with(s: &mut Supervisor, now: f64, files: Files) -> Vec<Action> {
    let mut actions = s.handle(Event::Files(files));
    actions.extend(s.handle(Event::Tick { now }));
    actions
}

fn beat(s: &mut Supervisor, name: &str, now: f64, b: Heartbeat) -> Vec<Action> {
    s.handle(Event::Beat {
        name: name.into(),
        beat: b,
        now,
    })
}

fn spawns(actions: &[Action]) -> Vec<(String, bool)> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Spawn { name, resume, .. } => Some((name.clone(), *resume)),
            _ => None,
        })
        .collect()
}

fn signals(actions: &[Action]) -> Vec<(String, Sig)> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Signal { name, sig } => Some((name.clone(), *sig)),
            _ => None,
        })
        .collect()
}

fn said(actions: &[Action]) -> String {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Say(s) => Some(s.as_str()),
            _ => None,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn finish(actions: &[Action]) -> Option<i32> {
    actions.iter().find_map(|a| match a {
        Action::Finish { code } => Some(*code),
        _ => None,
    })
}

/// Ends every process still running with `code` at `now`; returns the last actions.
fn end_all(s: &mut Supervisor, code: i32, now: f64) -> Vec<Action> {
    let running: Vec<String> = s
        .exit_codes()
        .into_iter()
        .filter(|(_, c)| c.is_none())
        .map(|(n, _)| n)
        .collect();
    let mut last = Vec::new();
    for name in running {
        last = exit(s, &name, code, now);
    }
    last
}

const SIGKILL: i32 = 137;

#[test]
fn every_process_is_started_in_order() {
    let (_, actions) = run(base(), 2);
    let names: Vec<String> = spawns(&actions).into_iter().map(|(n, _)| n).collect();
    assert_eq!(names, ["certifier", "world", "agent_1", "agent_2"]);
}

#[test]
fn a_crash_is_a_signal_or_exit_1_and_a_nodes_own_end_is_not() {
    for code in [1, 130, 137, 139, 143] {
        assert!(crashed(code), "{code}");
    }
    for code in [0, 2, 3, 4, 5, 6, 7] {
        assert!(!crashed(code), "{code}");
    }
    assert_eq!(signal_code(9), SIGKILL);
}

#[test]
fn a_crashed_agent_is_restarted_with_its_log_appended() {
    let mut s = sup(3);
    let a = exit(&mut s, "agent_2", SIGKILL, 4.0);
    assert_eq!(spawns(&a), [("agent_2".to_string(), false)]);
    assert!(a.contains(&Action::Spawn {
        name: "agent_2".into(),
        resume: false,
        append_log: true
    }));
    assert!(said(&a).contains("agent_2 crashed (exit 137); restart 1 of 3"));
    assert!(a.iter().any(|x| matches!(x, Action::Note { text, .. }
        if text == "=== launch.sh: restarted after exit 137 ===")));
    assert_eq!(s.restarts().len(), 1);
    assert_eq!(s.restarts()[0].exit_code, SIGKILL);
    assert_eq!(s.restarts()[0].at_seconds, 4.0);
}

#[test]
fn an_agents_own_end_is_not_restarted() {
    let mut s = sup(2);
    for code in [0, 2, 4, 5, 6] {
        let mut s2 = s.clone();
        assert!(
            spawns(&exit(&mut s2, "agent_1", code, 1.0)).is_empty(),
            "{code}"
        );
    }
    assert!(spawns(&exit(&mut s, "agent_1", 1, 1.0)).len() == 1);
}

#[test]
fn the_world_resumes_from_its_checkpoint() {
    let mut s = sup(1);
    let a = exit(&mut s, "world", SIGKILL, 3.0);
    assert_eq!(spawns(&a), [("world".to_string(), true)]);
    assert!(!s.finished());
}

#[test]
fn restarts_stop_at_the_limit() {
    let mut s = sup(1);
    for k in 0..3 {
        assert_eq!(
            spawns(&exit(&mut s, "agent_1", SIGKILL, f64::from(k))).len(),
            1
        );
    }
    assert!(spawns(&exit(&mut s, "agent_1", SIGKILL, 3.5)).is_empty());
    assert_eq!(s.restarts().len(), 3);
    assert_eq!(s.exit_codes()[2], ("agent_1".to_string(), Some(SIGKILL)));
}

#[test]
fn restart_limits_count_within_the_window() {
    let policy = Policy {
        max_restarts: 2,
        restart_window_seconds: 100.0,
        ..base()
    };
    let (mut s, _) = run(policy, 1);
    assert_eq!(spawns(&exit(&mut s, "agent_1", SIGKILL, 10.0)).len(), 1);
    assert_eq!(spawns(&exit(&mut s, "agent_1", SIGKILL, 50.0)).len(), 1);
    // Two within the last 100 s: a third now is refused ...
    let mut refused = s.clone();
    assert!(spawns(&exit(&mut refused, "agent_1", SIGKILL, 109.0)).is_empty());
    // ... but granted once the first has left the window, and the count says so.
    let a = exit(&mut s, "agent_1", SIGKILL, 111.0);
    assert_eq!(spawns(&a).len(), 1);
    assert!(
        said(&a).contains("restart 2 of 2 within 100 s"),
        "{}",
        said(&a)
    );
    // A long run under rare crashes never gives up.
    for k in 1..50 {
        let at = 111.0 + 60.0 * f64::from(k);
        assert_eq!(
            spawns(&exit(&mut s, "agent_1", SIGKILL, at)).len(),
            1,
            "{at}"
        );
    }
}

#[test]
fn a_window_of_0_counts_the_whole_run() {
    assert_eq!(restarts_within(&[1.0, 2.0, 3.0], 1e6, 0.0), 3);
    assert_eq!(restarts_within(&[1.0, 2.0, 3.0], 4.0, 2.5), 2);
    assert_eq!(restarts_within(&[], 4.0, 2.5), 0);
}

#[test]
fn no_respawn_restarts_nothing() {
    let (mut s, _) = run(no_respawn(), 1);
    assert!(spawns(&exit(&mut s, "agent_1", SIGKILL, 1.0)).is_empty());
    assert!(spawns(&exit(&mut s, "world", SIGKILL, 1.0)).is_empty());
}

#[test]
fn the_certifier_is_restarted_only_before_its_verdict() {
    let mut before = sup(1);
    assert_eq!(
        spawns(&exit(&mut before, "certifier", SIGKILL, 1.0)).len(),
        1
    );
    let mut after = sup(1);
    let files = Files {
        certificate: true,
        world_run: false,
    };
    tick_with(&mut after, 1.0, files);
    let a = exit(&mut after, "certifier", SIGKILL, 1.5);
    assert!(spawns(&a).is_empty());
    assert!(
        finish(&a).is_none() && signals(&a).is_empty(),
        "the run goes on"
    );
}

#[test]
fn a_certifier_killed_just_after_the_worlds_certificate_is_not_restarted() {
    // Between two looks the world wrote certificate.json and the certifier was killed.
    let mut s = sup(1);
    tick(&mut s, 1.0);
    let died = vec![Event::Exited {
        name: "certifier".into(),
        code: SIGKILL,
        now: 1.1,
    }];
    let files = Files {
        certificate: true,
        world_run: false,
    };
    let mut actions = Vec::new();
    for event in look(1.1, None, Vec::new(), files, died) {
        actions.extend(s.handle(event));
    }
    assert!(spawns(&actions).is_empty(), "{actions:?}");
    assert!(s.restarts().is_empty());
    assert!(finish(&actions).is_none(), "the run goes on");
}

#[test]
fn the_recorder_is_never_restarted() {
    let names = ["recorder", "world", "agent_1"].map(String::from);
    let (mut s, _) = Supervisor::start(base(), &names, "/o");
    assert!(spawns(&exit(&mut s, "recorder", SIGKILL, 1.0)).is_empty());
    assert!(!s.finished());
}

#[test]
fn a_certifier_dead_without_a_verdict_ends_the_run_lost() {
    let mut s = sup(2);
    let a = exit(&mut s, "certifier", 1, 2.0);
    // Exit 1 is a crash: restarted first.
    assert_eq!(spawns(&a).len(), 1);
    let (mut s, _) = run(no_respawn(), 2);
    let a = exit(&mut s, "certifier", 1, 2.0);
    assert!(said(&a).contains("the certifier died (exit 1) before the run finished"));
    assert!(said(&a).contains("/out/logs/certifier.log"));
    assert_eq!(signals(&a).len(), 3, "world and agents stopped: {a:?}");
    assert!(signals(&a).iter().all(|(_, sig)| *sig == Sig::Term));
    let last = end_all(&mut s, 143, 2.5);
    assert_eq!(finish(&last), Some(5));
    // With a verdict (certified, refuted, inconclusive) its end changes nothing.
    for code in [0, 4, 6] {
        let (mut s, _) = run(no_respawn(), 1);
        assert!(
            signals(&exit(&mut s, "certifier", code, 2.0)).is_empty(),
            "{code}"
        );
    }
    // Nor once the world has the certificate.
    let (mut s, _) = run(no_respawn(), 1);
    let files = Files {
        certificate: true,
        world_run: false,
    };
    tick_with(&mut s, 1.0, files);
    assert!(signals(&exit(&mut s, "certifier", 1, 2.0)).is_empty());
}

#[test]
fn the_worlds_end_ends_the_run_with_its_code() {
    let mut s = sup(2);
    exit(&mut s, "certifier", 0, 1.0);
    let a = exit(&mut s, "world", 3, 10.0);
    assert!(signals(&a).is_empty(), "the others may leave on their own");
    exit(&mut s, "agent_1", 0, 10.2);
    let a = exit(&mut s, "agent_2", 0, 10.3);
    assert_eq!(finish(&a), Some(3));
    assert!(s.finished());
}

#[test]
fn agents_that_stay_after_the_world_are_stopped_then_killed() {
    let mut s = sup(1);
    exit(&mut s, "certifier", 0, 1.0);
    exit(&mut s, "world", 0, 10.0);
    assert!(tick(&mut s, 19.0).is_empty());
    let a = tick(&mut s, 20.0);
    assert_eq!(signals(&a), [("agent_1".to_string(), Sig::Term)]);
    assert!(tick(&mut s, 24.9).is_empty());
    let a = tick(&mut s, 25.0);
    assert_eq!(
        a,
        [Action::Escalate {
            name: "agent_1".into()
        }]
    );
    assert_eq!(finish(&exit(&mut s, "agent_1", SIGKILL, 25.1)), Some(0));
}

#[test]
fn a_process_that_is_never_reaped_does_not_hold_the_end() {
    let mut s = sup(1);
    exit(&mut s, "certifier", 0, 1.0);
    exit(&mut s, "world", 0, 10.0);
    tick(&mut s, 20.0);
    tick(&mut s, 25.0);
    assert_eq!(finish(&tick(&mut s, 27.0)), Some(0));
    assert_eq!(s.exit_codes()[2], ("agent_1".to_string(), None));
}

#[test]
fn a_crashed_agent_after_the_worlds_end_is_not_restarted() {
    let mut s = sup(1);
    exit(&mut s, "certifier", 0, 1.0);
    exit(&mut s, "world", 0, 10.0);
    assert!(spawns(&exit(&mut s, "agent_1", SIGKILL, 10.5)).is_empty());
}

/// The heartbeat of a lockstep world stalled at `step` on `agents`.
fn stall(step: u64, agents: &[u32]) -> Heartbeat {
    Heartbeat {
        seq: step,
        step,
        phase: "stall".into(),
        stalled: Some(Stalled {
            step,
            agents: agents.to_vec(),
        }),
        ..Heartbeat::default()
    }
}

#[test]
fn stalled_agents_are_killed_once_per_step() {
    let mut s = sup(5);
    let a = beat(&mut s, "world", 5.0, stall(40, &[4]));
    assert_eq!(signals(&a), [("agent_4".to_string(), Sig::Kill)]);
    assert!(said(&a).contains("the world waits for agent_4 at step 40; SIGKILL to restart it"));
    // The same notice read again: nothing more.
    assert!(signals(&beat(&mut s, "world", 5.5, stall(40, &[4]))).is_empty());
    // The restarted agent is stuck again at a later step: killed again.
    exit(&mut s, "agent_4", SIGKILL, 5.6);
    let a = beat(&mut s, "world", 9.0, stall(41, &[4, 5]));
    assert_eq!(
        signals(&a),
        [
            ("agent_4".to_string(), Sig::Kill),
            ("agent_5".to_string(), Sig::Kill)
        ]
    );
    // Without respawn the world names the lost agent itself.
    let (mut s, _) = run(no_respawn(), 5);
    assert!(signals(&beat(&mut s, "world", 5.0, stall(40, &[4]))).is_empty());
}

#[test]
fn a_stalled_agent_that_already_left_lost_is_started_again() {
    let mut s = sup(5);
    // Agent 3 left LOST (its own end, not restarted) before the world's step timeout.
    assert!(spawns(&exit(&mut s, "agent_3", 5, 60.0)).is_empty());
    let a = beat(&mut s, "world", 120.0, stall(0, &[3, 4]));
    assert_eq!(spawns(&a), [("agent_3".to_string(), false)]);
    assert_eq!(signals(&a), [("agent_4".to_string(), Sig::Kill)]);
    assert!(
        said(&a).contains("agent_3 left as lost while the world waits for it at step 0 (exit 5)")
    );
    assert_eq!(s.restarts().len(), 1);
    // Read again: nothing more.
    assert!(spawns(&beat(&mut s, "world", 120.5, stall(0, &[3]))).is_empty());
    // An agent that refused the run (exit 4) would refuse again: it stays ended.
    exit(&mut s, "agent_5", 4, 121.0);
    assert!(spawns(&beat(&mut s, "world", 122.0, stall(1, &[5]))).is_empty());
    // The restart limit holds for it too.
    let limited = Policy {
        max_restarts: 0,
        ..base()
    };
    let (mut s, _) = run(limited, 5);
    exit(&mut s, "agent_3", 5, 60.0);
    assert!(spawns(&beat(&mut s, "world", 120.0, stall(0, &[3]))).is_empty());
}

#[test]
fn the_linger_is_cut_once_the_world_has_its_files_and_the_agents_left() {
    let done = Files {
        certificate: true,
        world_run: true,
    };
    let mut s = sup(2);
    exit(&mut s, "agent_1", 0, 9.0);
    assert!(
        signals(&tick_with(&mut s, 9.1, done)).is_empty(),
        "agent_2 runs"
    );
    exit(&mut s, "agent_2", 0, 9.2);
    let a = tick_with(&mut s, 9.3, done);
    assert_eq!(signals(&a), [("world".to_string(), Sig::Term)]);
    assert!(signals(&tick_with(&mut s, 9.4, done)).is_empty(), "once");
    // Files not written yet: no cut.
    let mut s = sup(1);
    exit(&mut s, "agent_1", 0, 0.5);
    assert!(signals(&tick(&mut s, 1.0)).is_empty());
}

#[test]
fn with_record_the_linger_is_cut_only_after_a_restart() {
    let policy = Policy {
        record: true,
        ..base()
    };
    let done = Files {
        certificate: true,
        world_run: true,
    };
    let (mut s, _) = run(policy.clone(), 1);
    exit(&mut s, "agent_1", 0, 9.0);
    assert!(signals(&tick_with(&mut s, 9.1, done)).is_empty());
    let (mut s, _) = run(policy, 1);
    exit(&mut s, "agent_1", SIGKILL, 3.0);
    exit(&mut s, "agent_1", 0, 9.0);
    assert_eq!(
        signals(&tick_with(&mut s, 9.1, done)),
        [("world".to_string(), Sig::Term)]
    );
}

#[test]
fn the_timeout_stops_everything_with_124() {
    let policy = Policy {
        timeout_seconds: 60.0,
        ..base()
    };
    let (mut s, _) = run(policy, 1);
    for t in 0..60 {
        beat(&mut s, "world", f64::from(t), Heartbeat::default());
        beat(&mut s, "certifier", f64::from(t), Heartbeat::default());
        assert!(tick(&mut s, f64::from(t)).is_empty());
    }
    let a = tick(&mut s, 60.0);
    assert!(said(&a).contains("--timeout 60 s expired; stopping all processes"));
    assert_eq!(signals(&a).len(), 3);
    assert_eq!(finish(&end_all(&mut s, 143, 61.0)), Some(124));
}

#[test]
fn a_signal_stops_everything_with_its_code() {
    for (exit_, code) in [(Exit::Sigint, 130), (Exit::Sigterm, 143)] {
        let mut s = sup(1);
        let a = s.handle(Event::Signal {
            exit: exit_,
            now: 3.0,
        });
        assert!(said(&a).contains("interrupted; stopping all processes"));
        assert_eq!(signals(&a).len(), 3);
        // A second signal changes nothing.
        assert!(s
            .handle(Event::Signal {
                exit: Exit::Sigterm,
                now: 3.1
            })
            .is_empty());
        // The world ends as on any SIGTERM (its own code); the run has the signal's.
        exit(&mut s, "world", 143, 3.2);
        exit(&mut s, "certifier", 143, 3.2);
        assert_eq!(finish(&exit(&mut s, "agent_1", 0, 3.3)), Some(code));
    }
}

#[test]
fn a_signal_while_stopping_for_the_timeout_wins() {
    let policy = Policy {
        timeout_seconds: 10.0,
        ..base()
    };
    let (mut s, _) = run(policy, 1);
    tick(&mut s, 10.0);
    let a = s.handle(Event::Signal {
        exit: Exit::Sigint,
        now: 10.5,
    });
    assert!(signals(&a).is_empty(), "already stopping");
    assert_eq!(finish(&end_all(&mut s, 143, 11.0)), Some(130));
}

#[test]
fn a_frozen_world_is_killed_and_resumes() {
    let verdict = Files {
        certificate: true,
        world_run: false,
    };
    let mut s = sup(1);
    beat(&mut s, "world", 1.0, Heartbeat::default());
    assert!(
        tick_with(&mut s, 3.9, verdict).is_empty(),
        "3 s without a beat are allowed"
    );
    let a = tick_with(&mut s, 4.1, verdict);
    assert_eq!(signals(&a), [("world".to_string(), Sig::Kill)]);
    assert!(said(&a).contains("world made no progress (no heartbeat for 3 s): frozen"));
    assert!(
        signals(&tick_with(&mut s, 4.3, verdict)).is_empty(),
        "killed once"
    );
    let a = exit(&mut s, "world", SIGKILL, 4.4);
    assert_eq!(spawns(&a), [("world".to_string(), true)]);
    assert!(said(&a).contains("world was frozen (exit 137); restart 1 of 3"));
    assert!(s.restarts()[0].frozen);
    // The next incarnation gets its start-up allowance before its first beat.
    let later = 4.4 + FIRST_BEAT_SECONDS + 2.9;
    assert!(signals(&tick_with(&mut s, later, verdict)).is_empty());
}

#[test]
fn a_world_that_beats_is_never_frozen() {
    let mut s = sup(1);
    for k in 0..2000 {
        let now = 0.5 * f64::from(k);
        beat(&mut s, "world", now, Heartbeat::default());
        if now < 100.0 {
            beat(&mut s, "certifier", now, Heartbeat::default());
        }
        let files = Files {
            certificate: now >= 100.0,
            world_run: false,
        };
        assert!(tick_with(&mut s, now + 0.2, files).is_empty(), "{now}");
    }
}

#[test]
fn the_first_beat_has_a_start_up_allowance() {
    let mut s = sup(1);
    assert!(tick(&mut s, FIRST_BEAT_SECONDS + 2.9).is_empty());
    let a = tick(&mut s, FIRST_BEAT_SECONDS + 3.1);
    assert_eq!(
        signals(&a),
        [
            ("certifier".to_string(), Sig::Kill),
            ("world".to_string(), Sig::Kill)
        ]
    );
}

#[test]
fn a_frozen_world_without_respawn_ends_the_run_lost_naming_it() {
    let (mut s, _) = run(no_respawn(), 1);
    beat(&mut s, "world", 1.0, Heartbeat::default());
    beat(&mut s, "certifier", 5.0, Heartbeat::default());
    let a = tick(&mut s, 4.5);
    assert!(said(&a).contains("world made no progress"), "{}", said(&a));
    assert!(said(&a).contains("--no-respawn"));
    assert_eq!(signals(&a).len(), 3);
    assert!(signals(&a).iter().all(|(_, sig)| *sig == Sig::Term));
    tick(&mut s, 9.5);
    assert_eq!(finish(&end_all(&mut s, SIGKILL, 9.6)), Some(5));
}

#[test]
fn a_frozen_world_past_its_restarts_ends_the_run_lost() {
    let policy = Policy {
        max_restarts: 0,
        ..base()
    };
    let (mut s, _) = run(policy, 1);
    beat(&mut s, "world", 1.0, Heartbeat::default());
    beat(&mut s, "certifier", 4.0, Heartbeat::default());
    tick(&mut s, 4.5);
    assert!(spawns(&exit(&mut s, "world", SIGKILL, 4.6)).is_empty());
    assert_eq!(finish(&end_all(&mut s, 0, 5.0)), Some(5));
}

#[test]
fn a_frozen_certifier_is_watched_only_before_its_verdict() {
    let mut s = sup(1);
    beat(&mut s, "certifier", 1.0, Heartbeat::default());
    beat(&mut s, "world", 4.0, Heartbeat::default());
    let a = tick(&mut s, 4.5);
    assert_eq!(signals(&a), [("certifier".to_string(), Sig::Kill)]);
    assert_eq!(spawns(&exit(&mut s, "certifier", SIGKILL, 4.6)).len(), 1);
    // After the verdict a silent certifier is no concern.
    let mut s = sup(1);
    let files = Files {
        certificate: true,
        world_run: false,
    };
    beat(&mut s, "certifier", 1.0, Heartbeat::default());
    beat(&mut s, "world", 4.0, Heartbeat::default());
    assert!(signals(&tick_with(&mut s, 4.5, files)).is_empty());
}

#[test]
fn a_frozen_certifier_without_respawn_ends_the_run_lost() {
    let (mut s, _) = run(no_respawn(), 1);
    beat(&mut s, "certifier", 1.0, Heartbeat::default());
    beat(&mut s, "world", 4.0, Heartbeat::default());
    let a = tick(&mut s, 4.5);
    assert!(said(&a).contains("certifier made no progress"));
    assert_eq!(finish(&end_all(&mut s, 143, 5.0)), Some(5));
}

fn overdue(ids: &[u32]) -> Heartbeat {
    Heartbeat {
        phase: "stepping".into(),
        overdue_agents: ids.to_vec(),
        ..Heartbeat::default()
    }
}

/// Beats of the world naming `ids` overdue and of the certifier, every 0.5 s from `from` to
/// `to`; the actions of the ticks between.
fn beats(s: &mut Supervisor, from: f64, to: f64, ids: &[u32]) -> Vec<Action> {
    let mut all = Vec::new();
    let mut now = from;
    while now <= to {
        all.extend(beat(s, "world", now, overdue(ids)));
        beat(s, "certifier", now, Heartbeat::default());
        all.extend(tick(s, now + 0.1));
        now += 0.5;
    }
    all
}

#[test]
fn an_agent_whose_commands_stopped_is_killed_and_restarted() {
    let mut s = sup(3);
    assert!(beats(&mut s, 0.0, 20.0, &[]).is_empty());
    // Overdue from 20 s on: killed once it has been for more than 3 s.
    let a = beats(&mut s, 20.0, 22.9, &[2]);
    assert!(signals(&a).is_empty(), "{a:?}");
    let a = beats(&mut s, 23.0, 23.5, &[2]);
    assert_eq!(signals(&a), [("agent_2".to_string(), Sig::Kill)]);
    assert!(said(&a).contains("agent_2 made no progress (no command for 3 s): frozen"));
    assert!(
        signals(&beats(&mut s, 24.0, 25.0, &[2])).is_empty(),
        "killed once"
    );
    assert_eq!(spawns(&exit(&mut s, "agent_2", SIGKILL, 25.2)).len(), 1);
    // The new agent has its start-up allowance: overdue until it joins, not killed.
    let a = beats(&mut s, 25.5, 25.2 + STARTUP_SECONDS + 2.9, &[2]);
    assert!(signals(&a).is_empty(), "{a:?}");
    // It sends again: no longer overdue.
    assert!(beats(&mut s, 40.0, 100.0, &[]).is_empty());
}

#[test]
fn an_agent_frozen_early_is_found_as_soon() {
    // The world names agents overdue only after every first command: no start-up allowance.
    let mut s = sup(3);
    beats(&mut s, 0.0, 1.5, &[]);
    let a = beats(&mut s, 2.0, 5.5, &[3]);
    assert_eq!(signals(&a), [("agent_3".to_string(), Sig::Kill)]);
}

#[test]
fn overdue_agents_that_recover_are_left_alone() {
    let mut s = sup(2);
    beats(&mut s, 0.0, 20.0, &[]);
    let mut actions = beats(&mut s, 20.0, 22.0, &[1]);
    actions.extend(beats(&mut s, 22.5, 23.0, &[]));
    actions.extend(beats(&mut s, 23.5, 25.5, &[1]));
    assert!(
        signals(&actions).is_empty(),
        "never overdue for 3 s running"
    );
}

#[test]
fn a_frozen_agent_without_respawn_ends_the_run_lost_naming_it() {
    let (mut s, _) = run(no_respawn(), 2);
    beats(&mut s, 0.0, 20.0, &[]);
    let a = beats(&mut s, 20.0, 24.0, &[2]);
    assert!(said(&a).contains("agent_2 made no progress"), "{a:?}");
    assert_eq!(finish(&end_all(&mut s, 143, 25.0)), Some(5));
}

#[test]
fn no_watchdog_with_a_period_of_0() {
    let policy = Policy {
        watchdog_seconds: 0.0,
        ..base()
    };
    let (mut s, _) = run(policy, 1);
    assert!(tick(&mut s, 1000.0).is_empty());
}

#[test]
fn the_watchdog_rests_after_the_worlds_files() {
    let mut s = sup(1);
    let done = Files {
        certificate: true,
        world_run: true,
    };
    beat(&mut s, "world", 1.0, Heartbeat::default());
    // The world lingers for late subscribers (agent_1 still runs): not frozen.
    assert!(signals(&tick_with(&mut s, 30.0, done)).is_empty());
}
