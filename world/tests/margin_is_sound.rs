//! `simulate --margin` against an independent check: at every row of margin.csv (t0 and
//! each edge event) the published certified lower bound lies below lambda_2 of the graph at
//! that step, sampled densely over Omega by this file's own code (the graph rebuilt from
//! edges.csv, the weights from the scenario's polynomials, a Fibonacci/polar sampling of
//! the ball, nalgebra's symmetric eigenvalues); and the margin never changes the run.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use formation_core::Scenario;
use formation_world::generate::{swarm_toml, SwarmSpec};
use formation_world::sim::{simulate, SimOptions, Summary};

fn run(s: &Scenario, name: &str, t_final: f64, margin: bool) -> (PathBuf, Summary) {
    let dir = std::env::temp_dir().join(format!("margin_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let options = SimOptions {
        t_final: Some(t_final),
        out_dir: Some(dir.clone()),
        margin,
        ..SimOptions::default()
    };
    let summary = simulate(s, &options).unwrap();
    (dir, summary)
}

/// A row of margin.csv.
struct Row {
    t: f64,
    step: u64,
    lower: Option<f64>,
    upper: f64,
    method: String,
    edges: usize,
}

fn margin_rows(dir: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(dir.join("margin.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t,step,lower,upper,method,edges,compute_seconds")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 7, "{l}");
            Row {
                t: f[0].parse().unwrap(),
                step: f[1].parse().unwrap(),
                lower: (!f[2].is_empty()).then(|| f[2].parse().unwrap()),
                upper: f[3].parse().unwrap(),
                method: f[4].to_string(),
                edges: f[5].parse().unwrap(),
            }
        })
        .collect()
}

/// The edge set after each step's events, from edges.csv: (i, j) -> uncertain since t0.
fn graphs_by_step(dir: &Path) -> BTreeMap<u64, BTreeMap<(usize, usize), bool>> {
    let text = std::fs::read_to_string(dir.join("edges.csv")).unwrap();
    let mut graph: BTreeMap<(usize, usize), bool> = BTreeMap::new();
    let mut out = BTreeMap::new();
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let step: u64 = f[1].parse().unwrap();
        let (i, j): (usize, usize) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        let e = (i.min(j) - 1, i.max(j) - 1);
        match f[4] {
            "initial" => {
                graph.insert(e, true);
            }
            "added" => {
                graph.insert(e, false);
            }
            "removed" => {
                graph.remove(&e);
            }
            other => panic!("event {other}"),
        }
        out.insert(step, graph.clone());
    }
    out
}

/// Points of Omega (a ball of 2 or 3 parameters, centre 0 and radius 1 here): its centre,
/// 5 inner shells and a dense boundary.
fn ball_points(r: usize) -> Vec<Vec<f64>> {
    let directions: Vec<Vec<f64>> = match r {
        2 => (0..720)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 720.0;
                vec![a.cos(), a.sin()]
            })
            .collect(),
        3 => {
            let m = 3000;
            let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
            (0..m)
                .map(|k| {
                    let z = 1.0 - 2.0 * (k as f64 + 0.5) / m as f64;
                    let rho = (1.0 - z * z).sqrt();
                    let a = golden * k as f64;
                    vec![rho * a.cos(), rho * a.sin(), z]
                })
                .collect()
        }
        _ => panic!("{r} parameters"),
    };
    let mut points = vec![vec![0.0; r]];
    for shell in [0.2, 0.4, 0.6, 0.8] {
        points.extend(
            directions
                .iter()
                .step_by(10)
                .map(|d| d.iter().map(|x| x * shell).collect()),
        );
    }
    points.extend(directions);
    points
}

/// Every row's bound against the sampled minimum; returns the number of rows.
fn check_rows(s: &Scenario, dir: &Path) -> usize {
    let rows = margin_rows(dir);
    let graphs = graphs_by_step(dir);
    let points = ball_points(s.n_params());
    assert_eq!(rows[0].step, 0);
    for row in &rows {
        let graph = graphs
            .range(..=row.step)
            .next_back()
            .map(|(_, g)| g)
            .unwrap();
        assert_eq!(graph.len(), row.edges, "t = {}", row.t);
        let sampled = points
            .iter()
            .map(|p| common::lambda2(s, graph, None, p))
            .fold(f64::INFINITY, f64::min);
        let lower = row.lower.expect("every row of these runs is proven");
        assert!(
            lower <= sampled,
            "t = {}: lower {lower} above the sampled minimum {sampled}",
            row.t
        );
        assert!(lower <= row.upper, "t = {}", row.t);
        // The cells are tight: the bound is within 1e-3 of the truth (a loose bound would
        // pass the check above trivially).
        if row.method == "cells" {
            assert!(sampled - lower <= 1e-3 * sampled + 1e-9, "t = {}", row.t);
        } else {
            assert_eq!(row.method, "disconnected");
            assert_eq!((lower, row.upper), (0.0, 0.0));
            assert!(sampled.abs() < 1e-9, "t = {}: {sampled}", row.t);
        }
    }
    rows.len()
}

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml_str(text).unwrap()
}

#[test]
fn example2_bounds_lie_below_the_sampled_margin_at_every_event() {
    let s = scenario(include_str!("../../scenarios/example2.toml"));
    let (dir, summary) = run(&s, "ex2", 60.0, true);
    let rows = check_rows(&s, &dir);
    assert!(rows > 1, "Example 2 has edge events");
    let min = summary.robust_margin_min.unwrap();
    assert!(min > 0.0 && summary.robust_margin_not_positive == Some(false));
    let rows_min = margin_rows(&dir)
        .iter()
        .filter_map(|r| r.lower)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(min, rows_min);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Drives the library monitor the run uses through `count` seeded events (chords of
/// weight 1 added between agents 2 to 4 apart, edges removed), checking each bound against
/// this file's sampling of Omega; warm-started from `warm_from_agents` agents on.
fn check_seeded_events(s: &Scenario, count: usize, seed: u64, warm_from_agents: usize) {
    use formation_certifier::margin::{MarginMonitor, MarginOptions, Method};
    let options = MarginOptions {
        warm_from_agents,
        ..MarginOptions::default()
    };
    let mut monitor = MarginMonitor::new(s, options);
    let mut graph: BTreeMap<(usize, usize), bool> =
        s.edges.iter().map(|e| ((e.i, e.j), true)).collect();
    let points = ball_points(s.n_params());
    let mut state: u64 = seed;
    let mut next = move |m: usize| {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 33) as usize) % m
    };
    let n = s.n_agents();
    let mut margin = monitor.certify_current();
    for event in 0..=count {
        let sampled = points
            .iter()
            .map(|p| common::lambda2(s, &graph, None, p))
            .fold(f64::INFINITY, f64::min);
        let lower = margin.lower.unwrap();
        assert_eq!(margin.edges, graph.len());
        if margin.method == Method::Disconnected {
            assert!(sampled.abs() < 1e-9 && lower == 0.0, "event {event}");
        } else {
            assert!(lower <= sampled, "event {event}: {lower} > {sampled}");
            assert!(
                sampled - lower <= 1e-3 * sampled,
                "event {event}: {lower} vs {sampled}"
            );
        }
        if event == count {
            break;
        }
        let (added, removed) = if event % 3 == 2 && !graph.is_empty() {
            let pairs: Vec<(usize, usize)> = graph.keys().copied().collect();
            (vec![], vec![pairs[next(pairs.len())]])
        } else {
            let i = next(n);
            let j = (i + 2 + next(3)) % n;
            if i == j {
                continue;
            }
            (vec![(i.min(j), i.max(j))], vec![])
        };
        for e in &removed {
            graph.remove(e);
        }
        for e in &added {
            graph.entry(*e).or_insert(false);
        }
        margin = monitor.apply(&added, &removed);
    }
}

/// Example 3's own run keeps its 50 edges (no event in 800 s): its events are seeded.
#[test]
fn example3_bounds_lie_below_the_sampled_margin_through_events() {
    let s = scenario(include_str!("../../scenarios/example3.toml"));
    let (dir, _) = run(&s, "ex3", 20.0, true);
    assert_eq!(check_rows(&s, &dir), 1, "the t0 row");
    std::fs::remove_dir_all(&dir).unwrap();
    // Cold (the default below 400 agents) and warm-started.
    check_seeded_events(&s, 16, 11, usize::MAX);
    check_seeded_events(&s, 16, 11, 0);
}

#[test]
fn twenty_random_small_teams_bounds_lie_below_the_sampled_margin() {
    let mut events = 0;
    for seed in 0..20 {
        let spec = SwarmSpec {
            seed,
            t_final: 8.0,
            speed: 5.0,
            jitter: 0.7,
            ..SwarmSpec::new(4 + (seed as usize % 6))
        };
        let s = scenario(&swarm_toml(&spec).unwrap());
        let (dir, _) = run(&s, &format!("team{seed}"), 8.0, true);
        events += check_rows(&s, &dir) - 1;
        std::fs::remove_dir_all(&dir).unwrap();
        check_seeded_events(&s, 8, seed, if seed % 2 == 0 { 0 } else { usize::MAX });
    }
    assert!(events >= 15, "{events} edge events over the 20 teams");
}

#[test]
fn the_margin_does_not_change_the_trajectory() {
    let s = scenario(include_str!("../../scenarios/example2.toml"));
    let (plain, a) = run(&s, "plain", 60.0, false);
    let (with, b) = run(&s, "with", 60.0, true);
    let read = |d: &Path| std::fs::read(d.join("trajectory.csv")).unwrap();
    assert_eq!(read(&plain), read(&with));
    assert_eq!(a.final_positions, b.final_positions);
    assert!(!plain.join("margin.csv").exists() && with.join("margin.csv").exists());
    assert_eq!(a.robust_margin_min, None);
    assert!(b.robust_margin_min.is_some());
    std::fs::remove_dir_all(&plain).unwrap();
    std::fs::remove_dir_all(&with).unwrap();
}
