//! A crashed world resumes from its checkpoint and the run goes on, exactly: the world of a
//! lockstep Example 2 run is killed (SIGKILL) at seeded points; launch.sh restarts it with
//! `--resume`, the new incarnation goes on from `checkpoint.0`/`.1`, the agents answer its
//! step, and the run equals `world_node simulate` (every summary field, `trajectory.csv` byte
//! for byte). With `--no-respawn` the run ends, the report names the killed world, and
//! `trajectory.csv` holds whole rows only. No process is left behind.

use std::time::Duration;

use crate::common::*;

const HORIZON: &str = "30";

/// trajectory.csv size in bytes at which seed `seed` kills the world.
fn kill_point(seed: u64) -> u64 {
    let h = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(29);
    100_000 + h % 2_000_000
}

const KILL_WORLD: &str =
    r#"pkill -KILL -P $L -f -- "world_node run --scenario" && echo killed >"$O.killed""#;

#[test]
fn a_world_killed_at_seeded_points_resumes_and_the_run_equals_simulate() {
    for seed in 1..=2 {
        let size = kill_point(seed);
        let fault = format!("grown_past {size}\n{KILL_WORLD}\n");
        let name = format!("killed_world_seed{seed}");
        let r = launch_with_fault(
            &name,
            &format!("--t-final {HORIZON}"),
            &fault,
            Duration::from_secs(240),
        );
        r.assert_one_restart_after_sigkill("world");
        let world = read_json(&r.out.join("world_run.json"));
        assert_eq!(world["incarnation"], 1, "{world}");
        let resumed = world["resumed_at_step"].as_u64().expect("resumed_at_step");
        assert!(resumed.is_multiple_of(10) && resumed < 3000, "{world}");
        let log = std::fs::read_to_string(r.out.join("logs/world.log")).unwrap();
        assert!(
            log.contains(&format!("incarnation 1 resumes at step {resumed}")),
            "{log}"
        );
        assert!(
            !r.out.join("checkpoint.0").exists(),
            "the finished run left its checkpoint"
        );
        let sim_name = format!("killed_world_seed{seed}_simulate");
        assert_equals_simulate(&r.out, &sim_name, &["--t-final", HORIZON]);
    }
}

#[test]
fn without_respawn_a_killed_world_ends_the_run_and_is_named() {
    let fault = format!("grown_past 300000\n{KILL_WORLD}\n");
    let args = format!("--t-final {HORIZON} --no-respawn");
    let r = launch_with_fault(
        "killed_world_no_respawn",
        &args,
        &fault,
        Duration::from_secs(180),
    );
    assert!(
        r.marker("killed").is_some(),
        "the world was not killed\n{}",
        r.ctx
    );
    assert_eq!(r.rc, "137", "{}", r.ctx);
    r.assert_nothing_left();
    let report = std::fs::read_to_string(r.out.join("report.txt")).unwrap();
    assert!(
        report.contains("NO SUMMARY      the world was killed by signal 9 (exit 137)"),
        "{report}"
    );
    let csv = std::fs::read_to_string(r.out.join("trajectory.csv")).unwrap();
    assert!(csv.ends_with('\n'), "a partial last row");
    let width = csv.lines().next().unwrap().split(',').count();
    assert!(csv.lines().all(|l| l.split(',').count() == width));
    assert!(csv.lines().count() > 100, "the run had started");
}
