//! Critical links on Example 2, whose initial graph is a tree: at t0 every edge is a bridge
//! (its loss disconnects the team for every theta), and once the run's first new edges
//! close cycles the cycle's edges stop being bridges, their loss leaves a certified positive
//! margin below the current one, and this file's own sampling of Omega agrees with every
//! bound. The events are the run's own (edges.csv of `simulate`).

mod common;

use std::collections::BTreeMap;

use formation_certifier::margin::{critical_links, BridgeKind, MarginMonitor, MarginOptions};
use formation_core::Scenario;
use formation_world::sim::{simulate, SimOptions};

fn sampled_min(s: &Scenario, graph: &BTreeMap<(usize, usize), bool>, cut: (usize, usize)) -> f64 {
    (0..1440)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 1440.0;
            common::lambda2(s, graph, Some(cut), &[a.cos(), a.sin()])
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn example2_tree_edges_are_all_bridges_until_new_edges_close_cycles() {
    let s = Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("critical_ex2_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let options = SimOptions {
        t_final: Some(2.0),
        out_dir: Some(dir.clone()),
        margin: true,
        ..SimOptions::default()
    };
    simulate(&s, &options).unwrap();
    let edges_csv = std::fs::read_to_string(dir.join("edges.csv")).unwrap();
    let critical_csv = std::fs::read_to_string(dir.join("critical_links.csv")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    // The run's file at t0: the tree's 5 edges as certain bridges (1-based), then the top 3.
    let t0: Vec<&str> = critical_csv
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("0,0,"))
        .collect();
    assert_eq!(t0.len(), 8, "{t0:?}");
    assert_eq!(t0[0], "0,0,bridge,0,1,2,0,0,certain");
    assert_eq!(t0[4], "0,0,bridge,0,5,6,0,0,certain");
    assert!(t0[5..]
        .iter()
        .all(|l| l.contains(",top,") && l.ends_with(",certain")));
    // step -> the file's top rows as "i,j,lower" (1-based).
    let mut file_tops: BTreeMap<u64, Vec<String>> = BTreeMap::new();
    for l in critical_csv.lines().skip(1).filter(|l| l.contains(",top,")) {
        let f: Vec<&str> = l.split(',').collect();
        let entry = file_tops.entry(f[1].parse().unwrap()).or_default();
        entry.push(format!("{},{},{}", f[4], f[5], f[6]));
    }

    let mut monitor = MarginMonitor::new(&s, MarginOptions::default());
    let margin = monitor.certify_current();
    let links = critical_links(&monitor, &margin, 3);
    // A tree: every one of the 5 edges is a certain bridge, and the top 3 are bridges.
    let all: Vec<(usize, usize)> = s.edges.iter().map(|e| (e.i, e.j)).collect();
    let bridges: Vec<(usize, usize)> = links.bridges.iter().map(|b| (b.i, b.j)).collect();
    assert_eq!(bridges, all);
    assert!(links
        .bridges
        .iter()
        .all(|b| b.bridge == Some(BridgeKind::Certain) && b.lower == Some(0.0)));
    assert_eq!(links.top.len(), 3);
    assert!(links.top.iter().all(|c| c.bridge.is_some()));

    // Replay the run's events; after each, check every critical link against sampling.
    let mut graph: BTreeMap<(usize, usize), bool> = all.iter().map(|&e| (e, true)).collect();
    let mut saw_cycle_edge = false;
    for line in edges_csv
        .lines()
        .skip(1)
        .filter(|l| !l.contains(",initial,"))
    {
        let f: Vec<&str> = line.split(',').collect();
        let (i, j): (usize, usize) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        let e = (i.min(j) - 1, i.max(j) - 1);
        let (added, removed) = match f[4] {
            "added" => (vec![e], vec![]),
            _ => (vec![], vec![e]),
        };
        if added.is_empty() {
            graph.remove(&e);
        } else {
            graph.entry(e).or_insert(false);
        }
        let margin = monitor.apply(&added, &removed);
        let links = critical_links(&monitor, &margin, 3);
        let bridge_set: Vec<(usize, usize)> = links.bridges.iter().map(|b| (b.i, b.j)).collect();
        for &edge in graph.keys() {
            let without = sampled_min(&s, &graph, edge);
            assert_eq!(
                bridge_set.contains(&edge),
                without.abs() < 1e-9,
                "{edge:?}: {without}"
            );
        }
        for c in &links.top {
            let without = sampled_min(&s, &graph, (c.i, c.j));
            let lower = c.lower.unwrap();
            assert!(lower <= without + 1e-12, "{c:?}: {without}");
            assert!(lower <= margin.upper, "{c:?} above the margin {margin:?}");
            if c.bridge.is_none() {
                saw_cycle_edge = true;
                assert!(lower > 0.0 && without - lower <= 1e-3 * without, "{c:?}");
            }
        }
        // The run's file lists the same top links with the same margins, in the same order.
        let step: u64 = f[1].parse().unwrap();
        let from_library: Vec<String> = links
            .top
            .iter()
            .map(|c| format!("{},{},{}", c.i + 1, c.j + 1, c.lower.unwrap()))
            .collect();
        assert_eq!(file_tops.get(&step), Some(&from_library), "step {step}");
        // Ranked by their certified margin, lowest first.
        let lows: Vec<f64> = links.top.iter().map(|c| c.lower.unwrap()).collect();
        assert!(lows.windows(2).all(|w| w[0] <= w[1]), "{lows:?}");
    }
    assert!(
        saw_cycle_edge,
        "some event left a critical link that is not a bridge"
    );
    assert!(monitor.graph().bridges().len() < all.len());
}
