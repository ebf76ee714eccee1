//! The live view `/formation/markers` (visualization_msgs/MarkerArray) as rclpy decodes it:
//! Example 2 in lockstep through launch.sh, in a network namespace of its own, with
//! `inspect.py markers` subscribed to the markers, every agent's state and the graph before
//! it publishes the certificate itself (`--no-certifier`), so no step is missed by design.
//! Asserts the frame, one disc per agent at the agent's published position (the states of the
//! same stamp, and summary.json's final positions for the final array) labelled with its id,
//! the edge count of the graph, the colours by kind, and that the run still equals
//! `world_node simulate`.

use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

use crate::common::*;
use serde_json::Value;

const CYLINDER: i64 = 3;
const TEXT_VIEW_FACING: i64 = 9;
const LINE_LIST: i64 = 5;
const DELETE: i64 = 2;
const DELETEALL: i64 = 3;
/// `formation_world::markers` colours (f32 in the message).
const FORMATION_GREEN: [f64; 4] = [0.1, 0.75, 0.2, 1.0];
const ADDED_ORANGE: [f64; 4] = [1.0, 0.55, 0.0, 1.0];

fn field<'a>(m: &'a Value, key: &str) -> &'a Value {
    m.get(key).unwrap_or_else(|| panic!("no {key} in {m}"))
}

fn of_ns<'a>(array: &'a [Value], ns: &str) -> Vec<&'a Value> {
    array.iter().filter(|m| m["ns"] == ns).collect()
}

fn same_color(m: &Value, want: [f64; 4]) -> bool {
    numbers(field(m, "color"))
        .iter()
        .zip(want)
        .all(|(a, b)| (a - b).abs() < 1e-6)
}

/// Agent id -> (x, y, z) of the `agents` discs; each is a cylinder in frame `world`.
fn discs(array: &[Value]) -> BTreeMap<i64, Vec<f64>> {
    of_ns(array, "agents")
        .into_iter()
        .map(|m| {
            assert_eq!(m["type"], CYLINDER, "{m}");
            assert_eq!(m["scale"][0], 1.5, "diameter 2 r_a: {m}");
            (m["id"].as_i64().expect("id"), numbers(&m["position"]))
        })
        .collect()
}

/// (id, action, segments) of the `edges` line lists.
fn edge_lists(array: &[Value]) -> Vec<(i64, i64, usize)> {
    of_ns(array, "edges")
        .into_iter()
        .map(|m| {
            assert_eq!(m["type"], LINE_LIST, "{m}");
            let n = m["points"].as_array().expect("points").len();
            (
                m["id"].as_i64().unwrap(),
                m["action"].as_i64().unwrap(),
                n / 2,
            )
        })
        .collect()
}

#[test]
fn live_markers_show_agents_edges_and_ghost() {
    let Some(py) = venv_python() else { return };
    let out = out_dir("markers_live");
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --no-certifier --scenario "$ROOT/scenarios/example2.toml" \
    --out "$O/run" --mode lockstep --markers-every 10 --markers-sensing >"$O/launch.log" 2>&1 &
L=$!
{py} "$ROOT/launch_scripts/inspect.py" --timeout 240 markers --agents 6 --certify --scenario example2 \
    --scenario-file "$ROOT/scenarios/example2.toml" >"$O/markers.json" 2>"$O/markers.err"; echo $? >"$O/markers.rc"
wait $L; echo $? >"$O/launch.rc"
"#,
        out = out.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(400));
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_default();
    let ctx = format!(
        "script stderr:\n{}\nlaunch.log:\n{}\nmarkers.err:\n{}",
        String::from_utf8_lossy(&o.stderr),
        read("launch.log"),
        read("markers.err")
    );
    assert_eq!(read("launch.rc").trim(), "0", "{ctx}");
    assert_eq!(read("markers.rc").trim(), "0", "{ctx}");
    let rec = read_json(&out.join("markers.json"));
    let summary = read_json(&out.join("run/summary.json"));

    // Markers read the world, never change it.
    let sim = out_dir("markers_live_simulate");
    simulate("scenarios/example2.toml", &sim, &[]);
    let a = std::fs::read(out.join("run/trajectory.csv")).expect("trajectory.csv");
    let b = std::fs::read(sim.join("trajectory.csv")).expect("simulate trajectory.csv");
    assert!(a == b, "trajectory.csv differs from world_node simulate's");

    let arrays: Vec<&Vec<Value>> = field(&rec, "markers")
        .as_array()
        .expect("markers")
        .iter()
        .map(|a| a.as_array().expect("an array"))
        .collect();
    assert!(arrays.len() > 100, "only {} arrays", arrays.len());
    // Step 0's array, latched while the world waited for the certificate, clears the view.
    assert_eq!(
        arrays[0][0]["action"],
        DELETEALL,
        "{}",
        Value::from(arrays[0].clone())
    );
    for array in &arrays {
        assert!(array.iter().all(|m| m["frame"] == "world"));
        assert_eq!(of_ns(array, "sensing").len(), 6);
        assert_eq!(of_ns(array, "ghost").len(), 6);
    }

    // Every array whose stamp has all six states: one disc per agent at its position.
    let states = field(&rec, "states");
    let graphs: BTreeMap<i64, usize> = field(&rec, "graph")
        .as_array()
        .expect("graph")
        .iter()
        .map(|g| {
            (
                g["stamp"].as_i64().unwrap(),
                g["edges"].as_array().unwrap().len(),
            )
        })
        .collect();
    let mut paired = 0;
    for array in &arrays {
        let stamp = array[0]["stamp"].as_i64().expect("stamp").to_string();
        let positions: Option<Vec<Vec<f64>>> = (1..=6)
            .map(|i| states[i.to_string()].get(&stamp).map(numbers))
            .collect();
        let Some(positions) = positions else { continue };
        let d = discs(array);
        assert_eq!(
            d.keys().copied().collect::<Vec<_>>(),
            (1..=6).collect::<Vec<_>>()
        );
        for (i, p) in positions.iter().enumerate() {
            assert_eq!(
                d[&(i as i64 + 1)],
                vec![p[0], p[1], 0.0],
                "agent {} at {stamp}",
                i + 1
            );
        }
        // Each disc carries its agent's id as text, just above it.
        let labels = of_ns(array, "labels");
        assert_eq!(labels.len(), 6, "labels at {stamp}");
        for l in labels {
            let id = l["id"].as_i64().expect("id");
            assert_eq!(
                (l["type"].as_i64(), l["text"].as_str()),
                (Some(TEXT_VIEW_FACING), Some(&*id.to_string()))
            );
            let (at, disc) = (numbers(&l["position"]), &d[&id]);
            assert!(at[0] == disc[0] && at[1] == disc[1] && at[2] > 0.0, "{l}");
        }
        if let Some(&edges) = graphs.get(&stamp.parse().unwrap()) {
            let drawn: usize = edge_lists(array).iter().map(|e| e.2).sum();
            assert_eq!(drawn, edges, "edges at {stamp}");
        }
        paired += 1;
    }
    // The world's state writers keep only the latest sample (keep-last 1) and never wait for a
    // reader, so a Python reader slower than the lockstep (on a loaded machine: 106 of 526
    // arrays paired) misses states; 20 paired arrays keep the check above from being empty.
    assert!(paired >= 20, "{paired} of {} arrays paired", arrays.len());

    // The final array: summary.json's positions, E^f green, the 10 edges added after t0 orange.
    let last = arrays.last().expect("an array");
    let finals = matrix(&summary["final_positions"]);
    for (id, p) in discs(last) {
        let f = &finals[id as usize - 1];
        assert_eq!(p, vec![f[0], f[1], 0.0], "agent {id}");
    }
    let kinds = edge_lists(last);
    assert_eq!(
        kinds,
        vec![(0, 0, 5), (1, DELETE, 0), (2, 0, 10)],
        "{kinds:?}"
    );
    assert_eq!(summary["final_edge_count"], 15);
    let lists = of_ns(last, "edges");
    assert!(same_color(lists[0], FORMATION_GREEN), "{}", lists[0]);
    assert!(same_color(lists[2], ADDED_ORANGE), "{}", lists[2]);
    let at = |p: &[f64]| finals.iter().position(|f| f[0] == p[0] && f[1] == p[1]);
    let formation = [(0, 1), (1, 2), (2, 3), (2, 4), (4, 5)];
    for (list, in_ef) in [(lists[0], true), (lists[2], false)] {
        let pts: Vec<Vec<f64>> = matrix(&list["points"]);
        for seg in pts.chunks(2) {
            let (i, j) = (
                at(&seg[0]).expect("an agent"),
                at(&seg[1]).expect("an agent"),
            );
            assert_eq!(formation.contains(&(i.min(j), i.max(j))), in_ef, "{i}-{j}");
        }
    }
    // Converged: the ghost covers the agents.
    for g in of_ns(last, "ghost") {
        let f = &finals[g["id"].as_u64().unwrap() as usize - 1];
        let p = numbers(&g["position"]);
        assert!(
            (p[0] - f[0]).abs() < 1e-3 && (p[1] - f[1]).abs() < 1e-3,
            "{g}"
        );
    }

    let run = read_json(&out.join("run/world_run.json"));
    let m = &run["markers"];
    assert_eq!(m["published"], 602, "{run}");
    eprintln!(
        "markers: {} arrays, {} received, {paired} paired with states, {} bytes final, {} us \
         mean, {} steps/s",
        m["published"],
        arrays.len(),
        m["final_bytes"],
        m["mean_microseconds"],
        run["steps_per_second"]
    );
}

/// A bad `--markers-every` is refused before anything starts: exit 2 and the flag named.
#[test]
fn bad_markers_flags_are_refused() {
    ensure_built();
    let out = out_dir("markers_bad").join("never");
    let world = |args: &[&str]| {
        Command::new(bin("world_node"))
            .args(["run", "--scenario"])
            .arg(root().join("scenarios/example2.toml"))
            .arg("--out")
            .arg(&out)
            .args(args)
            .output()
            .expect("world_node run")
    };
    for (args, flag) in [
        (&["--markers-every", "x"][..], "--markers-every"),
        (&["--markers-every", "-1"][..], "--markers-every"),
        (
            &["--markers-every", "0", "--markers-sensing"][..],
            "--markers-sensing",
        ),
    ] {
        let o = world(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(flag),
            "{args:?}: {err}"
        );
        assert!(!out.exists(), "{args:?} created {}", out.display());
    }
    let o = Command::new(root().join("launch_scripts/launch.sh"))
        .args([
            "--no-build",
            "--scenario",
            "scenarios/example2.toml",
            "--markers-every",
            "1.5",
        ])
        .arg("--out")
        .arg(&out)
        .current_dir(root())
        .output()
        .expect("launch.sh");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("error: --markers-every:"), "{err}");
    assert!(!out.exists(), "launch.sh created {}", out.display());
}
