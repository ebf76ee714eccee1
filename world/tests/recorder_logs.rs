//! The run's logs as [`Recorder`] writes them: whole rows only at any moment, a resumed
//! recorder replacing the rows after its checkpoint, and an edge log that replays to the
//! world's edge set (read back with the figures' reader, [`EdgeLog`]).

use std::path::{Path, PathBuf};

use formation_core::Scenario;
use formation_world::metrics::RunMetrics;
use formation_world::plot::EdgeLog;
use formation_world::recorder::{EDGES_FILE, METRICS_FILE, TRAJECTORY_FILE};
use formation_world::sim::{advance, Recorder};
use formation_world::World;

fn example2() -> Scenario {
    Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recorder_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Records steps 0..steps of Example 2 as a run does ([`advance`]: inputs from the world
/// itself, metrics, edge events).
fn record_steps(r: &mut Recorder, world: &mut World, m: &mut RunMetrics, steps: u64) {
    let mut u = vec![0.0; 12];
    for _ in 0..steps {
        world.all_inputs(&mut u);
        advance(world, &u, r, m).unwrap();
    }
}

fn metrics_of(world: &World) -> RunMetrics {
    RunMetrics::new(world, 1.875, 2.5)
}

#[test]
fn the_file_only_ever_holds_whole_rows() {
    let s = example2();
    let dir = temp_dir("whole");
    let mut world = World::new(&s, &s.theta);
    let mut m = metrics_of(&world);
    let mut r = Recorder::new(Some(&dir), 6, 2, 1).unwrap();
    let path = dir.join(TRAJECTORY_FILE);
    for _ in 0..200 {
        record_steps(&mut r, &mut world, &mut m, 1);
        // What a process killed now would leave.
        let on_disk = std::fs::read(&path).unwrap();
        assert!(on_disk.is_empty() || on_disk.ends_with(b"\n"));
    }
    assert!(
        std::fs::metadata(&path).unwrap().len() > 0,
        "a chunk went out"
    );
    r.finish().unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().count(), 201);
    assert!(text.starts_with("t,x1_0,x1_1,v1_0,v1_1,u1_0,u1_1,x2_0"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_resumed_recorder_replaces_the_rows_after_the_checkpoint_in_every_log() {
    let s = example2();
    let (a, b) = (temp_dir("straight"), temp_dir("resumed"));
    let mut world = World::new(&s, &s.theta);
    let mut m = metrics_of(&world);
    let mut straight = Recorder::new(Some(&a), 6, 2, 3).unwrap();
    record_steps(&mut straight, &mut world, &mut m, 90);
    straight.finish().unwrap();

    let mut world = World::new(&s, &s.theta);
    let mut m = metrics_of(&world);
    let mut first = Recorder::new(Some(&b), 6, 2, 3).unwrap();
    record_steps(&mut first, &mut world, &mut m, 40);
    let length = first.commit().unwrap();
    let (at_checkpoint, metrics_then) = (world.clone(), m.clone());
    // Rows and edge events after the checkpoint (Example 2 adds edges from step 30 on),
    // then the crash.
    record_steps(&mut first, &mut world, &mut m, 25);
    first.finish().unwrap();
    drop(first);
    let (mut world, mut m) = (at_checkpoint, metrics_then);
    let mut resumed = Recorder::resume(&b, 3, length).unwrap();
    record_steps(&mut resumed, &mut world, &mut m, 50);
    resumed.finish().unwrap();
    for name in [TRAJECTORY_FILE, METRICS_FILE, EDGES_FILE] {
        let read = |d: &Path| std::fs::read(d.join(name)).unwrap();
        assert!(read(&a) == read(&b), "resumed {name} differs");
    }
    let edges = std::fs::read_to_string(a.join(EDGES_FILE)).unwrap();
    assert!(
        edges
            .lines()
            .any(|l| l.contains(",added,")
                && l.split(',').nth(1).unwrap().parse::<u64>().unwrap() > 40),
        "{edges}"
    );
    let err = Recorder::resume(&b, 3, 1 << 40).err().unwrap().to_string();
    assert!(
        err.contains("shorter than the 1099511627776 bytes"),
        "{err}"
    );
    for d in [a, b] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn the_edge_log_replays_to_the_worlds_edge_set_at_every_step() {
    let s = example2();
    let dir = temp_dir("replay");
    let mut world = World::new(&s, &s.theta);
    let mut m = metrics_of(&world);
    // Thinned rows: the graph must not depend on them.
    let mut r = Recorder::new(Some(&dir), 6, 2, 7).unwrap();
    let mut truth = vec![world.edges().edges().collect::<Vec<_>>()];
    for _ in 0..400 {
        record_steps(&mut r, &mut world, &mut m, 1);
        truth.push(world.edges().edges().collect());
    }
    r.finish().unwrap();
    let log = EdgeLog::load_csv(&dir.join(EDGES_FILE), 6).unwrap();
    assert!(
        log.change_steps().len() > 3,
        "Example 2 changes its edges early"
    );
    for (k, edges) in truth.iter().enumerate() {
        let replayed: Vec<_> = log
            .graph_at(k as u64)
            .iter()
            .map(|(&(i, j), e)| (i, j, e.weight))
            .collect();
        assert_eq!(&replayed, edges, "step {k}");
    }
    let formation: Vec<_> = log.graph_at(0).values().map(|e| e.formation).collect();
    assert_eq!(
        formation,
        vec![true; 5],
        "Example 2's E^f is its initial tree"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
