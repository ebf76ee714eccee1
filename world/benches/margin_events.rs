//! Re-certification time of the robust margin per edge event (`formation_certifier::margin`),
//! warm-started and cold, for Example 3 (50 agents, 3 parameters) and a 1,000-agent
//! `world_node generate` lattice (2 parameters). A benchmark, not a test: it prints figures
//! and the load average beside them.
//!
//! cargo bench -p formation_world --bench margin_events
//!
//! Events. Example 3's own run has no edge event over its 800 s (its ring keeps its 50
//! edges), so its events are synthetic and seeded: 200 of them, each adding a chord of
//! weight 1 between agents two apart on the ring or removing an edge that is not a bridge
//! (the graph stays connected, so every event runs the cells). The lattice's events are
//! its own run's, from t0 (`MARGIN_BENCH_EVENTS`, default 40). The first row (t0) is cold
//! in both modes and not counted. `MARGIN_BENCH_GAP` sets the cells' refinement target.

use std::time::Instant;

use formation_certifier::margin::{CurrentGraph, MarginMonitor, MarginOptions};
use formation_core::Scenario;
use formation_world::generate::{swarm_toml, SwarmSpec};
use formation_world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Event = (Vec<(usize, usize)>, Vec<(usize, usize)>);

fn example3() -> Scenario {
    Scenario::from_toml_str(include_str!("../../scenarios/example3.toml")).expect("example3")
}

/// Seeded chords and removals of non-bridges on Example 3's graph.
fn synthetic_events(s: &Scenario, count: usize) -> Vec<Event> {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = s.n_agents();
    let mut g = CurrentGraph::initial(s);
    let mut events = Vec::new();
    while events.len() < count {
        let event: Event = if rng.random_bool(0.5) {
            let i = rng.random_range(0..n);
            let j = (i + 2) % n;
            if g.pairs().contains(&(i.min(j), i.max(j))) {
                continue;
            }
            (vec![(i, j)], vec![])
        } else {
            let bridges = g.bridges();
            let candidates: Vec<(usize, usize)> = g
                .pairs()
                .into_iter()
                .filter(|e| !bridges.contains(e))
                .collect();
            if candidates.is_empty() {
                continue;
            }
            (
                vec![],
                vec![candidates[rng.random_range(0..candidates.len())]],
            )
        };
        g.apply(&event.0, &event.1);
        events.push(event);
    }
    events
}

/// The first `count` edge events of the scenario's own run.
fn run_events(s: &Scenario, count: usize) -> Vec<Event> {
    let mut world = World::new(s, &s.theta);
    let mut inputs = vec![0.0; world.n_agents() * world.dimension()];
    let steps = (s.t_final / s.dt).round() as u64;
    let mut events = Vec::new();
    while events.len() < count && world.step_index() < steps {
        world.all_inputs(&mut inputs);
        let c = world.step(&inputs);
        if !c.is_empty() {
            events.push((c.added, c.removed));
        }
    }
    events
}

/// Seconds per event (t0 excluded) of the monitor through `events`, the certified lower
/// bounds and the relative gaps (upper - lower) / upper.
fn per_event(s: &Scenario, events: &[Event], warm: bool) -> (f64, Vec<f64>, Vec<f64>, Vec<f64>) {
    let options = MarginOptions {
        warm_from_agents: if warm { 0 } else { usize::MAX },
        rel_gap: rel_gap(),
        ..MarginOptions::default()
    };
    let mut m = MarginMonitor::new(s, options);
    let start = Instant::now();
    let first = m.certify_current();
    let t0 = start.elapsed().as_secs_f64();
    assert!(first.lower.is_some_and(|l| l > 0.0), "{first:?}");
    let mut seconds = Vec::new();
    let mut lowers = Vec::new();
    let mut gaps = Vec::new();
    for (added, removed) in events {
        let start = Instant::now();
        let margin = m.apply(added, removed);
        seconds.push(start.elapsed().as_secs_f64());
        let lower = margin.lower.unwrap_or(f64::NAN);
        lowers.push(lower);
        gaps.push((margin.upper - lower) / margin.upper);
    }
    (t0, seconds, lowers, gaps)
}

/// The cells' refinement target (`MARGIN_BENCH_GAP`, default the monitor's).
fn rel_gap() -> f64 {
    std::env::var("MARGIN_BENCH_GAP")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(MarginOptions::default().rel_gap)
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

fn report(label: &str, s: &Scenario, events: &[Event], cold_events: usize) {
    let (t0, warm, warm_lower, warm_gaps) = per_event(s, events, true);
    let additions: Vec<f64> = events
        .iter()
        .zip(&warm)
        .filter(|(e, _)| e.1.is_empty())
        .map(|(_, &t)| t)
        .collect();
    if !additions.is_empty() {
        println!(
            "{label}: {} events only add edges: warm median {:.2} ms, p90 {:.2} ms",
            additions.len(),
            1e3 * quantile(&additions, 0.5),
            1e3 * quantile(&additions, 0.9)
        );
    }
    let (_, cold, cold_lower, _) = per_event(s, &events[..cold_events.min(events.len())], false);
    let worst = warm_lower
        .iter()
        .zip(&cold_lower)
        .map(|(a, b)| ((a - b) / b).abs())
        .fold(0.0, f64::max);
    println!(
        "{label}: N = {}, {} events; t0 (cold) {:.2} ms; warm median {:.2} ms, p90 {:.2} ms; cold median {:.2} ms, p90 {:.2} ms ({} events); largest relative difference of the bounds {worst:.1e}; warm (upper - lower) / upper median {:.1e}, largest {:.1e}; load {}",
        s.n_agents(),
        events.len(),
        1e3 * t0,
        1e3 * quantile(&warm, 0.5),
        1e3 * quantile(&warm, 0.9),
        1e3 * quantile(&cold, 0.5),
        1e3 * quantile(&cold, 0.9),
        cold.len(),
        quantile(&warm_gaps, 0.5),
        quantile(&warm_gaps, 1.0),
        load()
    );
}

fn main() {
    println!("cells' rel_gap {:e}", rel_gap());
    let ex3 = example3();
    let events = synthetic_events(&ex3, 200);
    report("example3 (synthetic events)", &ex3, &events, 200);
    let count = std::env::var("MARGIN_BENCH_EVENTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let swarm =
        Scenario::from_toml_str(&swarm_toml(&SwarmSpec::new(1000)).expect("spec")).expect("swarm");
    if count > 0 {
        let events = run_events(&swarm, count);
        report("swarm1000 (its run's events)", &swarm, &events, 5);
    }
}
