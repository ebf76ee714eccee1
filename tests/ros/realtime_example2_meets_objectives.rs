//! Real-time mode: Example 2's 8 processes, the world integrating at 4x real time with each
//! agent's latest command held (zero-order hold), agents computing on the latest data. Not
//! equal to the in-process run (timing decides which command is applied); the objectives
//! are checked: no collision, connected throughout, formation edges kept, formation reached.

use std::time::Duration;

use crate::common::*;

#[test]
fn realtime_example2_meets_objectives() {
    let _machine = whole_machine();
    let out = out_dir("realtime_example2");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--mode", "realtime", "--realtime-factor", "4"],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    let s = l.json("summary.json");
    let ctx = l.describe();
    assert_safe_and_connected(&s, &ctx);
    assert_eq!(s["steps"], 6000);
    let err = s["final_formation_error"].as_f64().unwrap();
    assert!(
        err < 1e-2,
        "formation not reached in real time: error {err}\n{ctx}"
    );
    let vel = s["final_velocity_disagreement"].as_f64().unwrap();
    assert!(vel < 1e-2, "velocities did not agree: {vel}\n{ctx}");
    // It really ran in real time: 60 simulated seconds at 4x take about 15 s.
    let w = l.json("world_run.json");
    // Spelt as in processes.json.
    assert_eq!(w["mode"], l.json("processes.json")["mode"], "{w}");
    assert_eq!(w["mode"], "realtime", "{w}");
    let wall = w["run_wall_seconds"].as_f64().unwrap();
    assert!(wall >= 14.5, "60 s at 4x real time took only {wall} s");
}

/// A world stopped for 3 s in real time (SIGSTOP, as an overloaded or paused host) does not
/// run the lost 300 steps back to back on commands computed before the stall (it did, and
/// the formation broke, with collisions): it skips the lost time and goes on at the
/// real-time pace, and its peers, whose leases of it ended meanwhile, are matched again
/// (RustDDS patch 17). The run goes on 3,800 steps (38 s) past the stall, well past the 3 s
/// lease and the 10 s step timeout. The objectives hold and every process exits 0.
#[test]
fn a_world_stalled_for_3_s_in_real_time_goes_on_safely() {
    let _machine = whole_machine();
    let fault = r#"
grown_past 150000
W=$(pgrep -P $L -x world_node)
kill -STOP $W && echo stopped >"$O.killed"
sleep 3
kill -CONT $W
"#;
    let r = launch_with_fault(
        "realtime_world_stalled",
        "--mode realtime --t-final 40",
        fault,
        Duration::from_secs(240),
    );
    assert!(r.marker("killed").is_some(), "not stopped\n{}", r.ctx);
    assert_eq!(r.rc, "0", "{}", r.ctx);
    r.assert_nothing_left();
    let s = read_json(&r.out.join("summary.json"));
    assert_safe_and_connected(&s, &r.ctx);
    let err = s["final_formation_error"].as_f64().unwrap();
    assert!(err < 1e-2, "formation error {err}\n{}", r.ctx);
    let realtime = &read_json(&r.out.join("world_run.json"))["realtime"];
    assert!(realtime["stalls"].as_u64() >= Some(1), "{realtime}");
    // The 3 s were skipped, not caught up (other, shorter lags of a loaded machine may add
    // to the total).
    let skipped = realtime["skipped_seconds"].as_f64().unwrap();
    assert!(skipped >= 2.5, "{realtime}");
}

/// `--rt-priority 10 --pin`: the world and every agent run under SCHED_FIFO, pinned (the
/// world on the last CPU, the agents on the others), and the run meets its objectives as at
/// the normal policy. Each node logs the policy and CPUs the kernel reports once they are
/// applied (that the threads started later inherit them is formation_ros::sched's unit test).
#[test]
fn realtime_example2_under_fifo_and_pinning_meets_objectives() {
    let _machine = whole_machine();
    let out = out_dir("realtime_example2_fifo");
    let args = [
        "--mode",
        "realtime",
        "--realtime-factor",
        "4",
        "--t-final",
        "20",
    ];
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &[&args[..], &["--rt-priority", "10", "--pin"]].concat(),
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    assert_safe_and_connected(&l.json("summary.json"), &l.describe());
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (world_cpus, agent_cpus) = if cpus >= 2 {
        (
            format!("[{}]", cpus - 1),
            format!("{:?}", (0..cpus - 1).collect::<Vec<_>>()),
        )
    } else {
        ("[0]".to_string(), "[0]".to_string())
    };
    let world = l.log("world");
    assert!(
        world.contains(&format!(
            "scheduling: SCHED_FIFO, priority 10, CPUs {world_cpus}"
        )),
        "{world}"
    );
    for i in 1..=6 {
        let agent = l.log(&format!("agent_{i}"));
        assert!(
            agent.contains(&format!(
                "scheduling: SCHED_FIFO, priority 10, CPUs {agent_cpus}"
            )),
            "agent {i}: {agent}"
        );
    }
}
