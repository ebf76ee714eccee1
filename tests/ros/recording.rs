//! `launch.sh --record`: Example 2 in lockstep with the recorder node, in a network namespace
//! of its own. The run still equals `world_node simulate` bit for bit (the recorder's gate
//! changes when steps go out, not what they carry), and `run.mcap`, read back with the
//! standard Python readers (`mcap`, `mcap-ros2-support`: they decode from the ros2msg schemas
//! in the file), holds every sample of the run: one state, neighbour set and command per agent
//! and step, every graph and status sample, both certificates, and states equal to
//! `trajectory.csv`'s rows exactly. A recorder frozen before it could match anyone, and
//! continued 2 s after the world has its certificate, still records everything: the world
//! waited for it (without that gate the run ends while it is frozen and the file is empty).
//! `world_node simulate --mcap` records the same states and commands. Under `--secure` the
//! recorder has an enclave of its own and records the secured run the same way.
//!
//! What `ros2 bag play` would offer, read with `rosbags` (which shares no code with the
//! project nor with `mcap`): every channel carries its writers' `offered_qos_profiles`
//! (latched topics transient-local, `/clock` best-effort volatile, `/tf` reliable volatile
//! with tf2's depth 100, `/rosout` with its 10 s lifespan), `rosbags-convert` keeps them in a sqlite3 bag's metadata.yaml, `/rosout` is
//! recorded, and the in-process file's log times are a real epoch, not 1970.

use std::process::Command;
use std::time::Duration;

use crate::common::*;
use serde_json::Value;

/// Example 2 cut to 5 s (500 steps) so that the recording test stays short.
const T_FINAL: &str = "5";
const STEPS: u64 = 500;

#[test]
fn a_recorded_lockstep_run_holds_every_sample_and_equals_simulate() {
    let Some(py) = venv_python() else { return };
    let out = out_dir("recording");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--record", "--t-final", T_FINAL],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    assert_eq!(l.json("processes.json")["processes"], 9, "{}", l.describe());
    assert_equals_simulate(&out, "recording_simulate", &["--t-final", T_FINAL]);

    let rec = read_recording(&py, &out, &l.describe());
    assert_eq!(rec["profile"], "ros2");
    assert_counts(&rec, &l.describe());
    assert_states_equal_the_trajectory(&rec, &out.join("trajectory.csv"));

    // `world_node simulate --mcap` records the same states and commands in process.
    let sim = out_dir("recording_simulate_mcap");
    simulate(
        "scenarios/example2.toml",
        &sim,
        &["--t-final", T_FINAL, "--mcap", "--quiet"],
    );
    let in_process = read_recording(&py, &sim, "simulate --mcap");
    assert_eq!(in_process["profile"], "ros2");
    assert_playback_settings(&py, &out, &sim, &l.describe());
    for key in ["states", "commands"] {
        assert!(
            in_process[key] == rec[key],
            "simulate --mcap's {key} differ"
        );
    }
    // Simulate has no certificate (it does not certify), no /rosout (no node runs) and no
    // frames; every other topic is the recorder's, with the same schema.
    let only_recorded = ["/formation/certificate", "/rosout", "/tf", "/tf_static"];
    for (topic, entry) in rec["topics"].as_object().expect("topics") {
        if !only_recorded.contains(&topic.as_str()) {
            assert_eq!(
                in_process["topics"][topic]["schema"], entry["schema"],
                "{topic}"
            );
        }
    }
}

#[test]
fn a_recorder_that_joins_late_still_records_every_sample() {
    let Some(py) = venv_python() else { return };
    let fault = r#"
P=""
for i in $(seq 1 1000); do P=$(pgrep -P $L -x recorder_node) && break; sleep 0.005; done
kill -STOP $P && echo "$P" >"$O.frozen"
for i in $(seq 1 1200); do grep -q "certificate received" "$O/logs/world.log" 2>/dev/null && break; sleep 0.05; done
sleep 2; kill -CONT $P
"#;
    let r = launch_with_fault(
        "recording_late",
        &format!("--record --t-final {T_FINAL}"),
        fault,
        Duration::from_secs(300),
    );
    assert!(
        r.marker("frozen").is_some(),
        "the recorder was not frozen\n{}",
        r.ctx
    );
    assert_eq!(r.rc, "0", "{}", r.ctx);
    r.assert_nothing_left();
    assert_equals_simulate(&r.out, "recording_late_simulate", &["--t-final", T_FINAL]);
    let rec = read_recording(&py, &r.out, &r.ctx);
    assert_counts(&rec, &r.ctx);
    assert_states_equal_the_trajectory(&rec, &r.out.join("trajectory.csv"));
}

/// `bag_qos.py PATH` (rosbags), parsed.
fn bag_qos(py: &std::path::Path, path: &std::path::Path) -> Value {
    let read = Command::new(py)
        .arg(root().join("launch_scripts/bag_qos.py"))
        .arg(path)
        .output()
        .expect("run bag_qos.py");
    assert!(
        read.status.success(),
        "bag_qos.py {} failed:\n{}",
        path.display(),
        String::from_utf8_lossy(&read.stderr),
    );
    serde_json::from_slice(&read.stdout).expect("bag_qos.py prints JSON")
}

/// The profile `ros2 bag play` must offer for `topic`: what its writers offer.
fn expected_qos(topic: &str) -> Value {
    let (reliability, durability, depth, lifespan) = match topic {
        "/clock" => ("best_effort", "volatile", 1, Value::Null),
        "/tf" => ("reliable", "volatile", 100, Value::Null),
        "/rosout" => (
            "reliable",
            "transient_local",
            1,
            Value::from(10_000_000_000u64),
        ),
        _ => ("reliable", "transient_local", 1, Value::Null),
    };
    serde_json::json!([{
        "history": "keep_last",
        "depth": depth,
        "reliability": reliability,
        "durability": durability,
        "lifespan_ns": lifespan,
    }])
}

/// The recorder's `run.mcap` (in `out`) and simulate's (in `sim`) as rosbags reads them: every
/// topic with the profile its writers offer, `/rosout` recorded, the same profiles after
/// `rosbags-convert` to sqlite3, and simulate's log times in the present epoch.
fn assert_playback_settings(
    py: &std::path::Path,
    out: &std::path::Path,
    sim: &std::path::Path,
    context: &str,
) {
    let recorded = bag_qos(py, &out.join("run.mcap"));
    let topics = recorded["topics"].as_object().expect("topics");
    for (topic, entry) in topics {
        assert_eq!(entry["qos"], expected_qos(topic), "{topic}: {entry}");
    }
    for (topic, ty) in [
        ("/rosout", "rcl_interfaces/msg/Log"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
    ] {
        let entry = &recorded["topics"][topic];
        assert_eq!(entry["type"], ty, "{recorded}\n{context}");
        assert!(
            entry["count"].as_u64() >= Some(1),
            "{topic}: {entry}\n{context}"
        );
    }

    let bag = out.join("bag_sqlite3");
    let _ = std::fs::remove_dir_all(&bag);
    let convert = Command::new(py.with_file_name("rosbags-convert"))
        .arg("--src")
        .arg(out.join("run.mcap"))
        .arg("--dst")
        .arg(&bag)
        .args(["--dst-storage", "sqlite3"])
        .output()
        .expect("run rosbags-convert");
    assert!(
        convert.status.success(),
        "rosbags-convert: {}",
        String::from_utf8_lossy(&convert.stderr)
    );
    let converted = bag_qos(py, &bag);
    assert_eq!(converted["topics"], recorded["topics"]);
    let metadata = std::fs::read_to_string(bag.join("metadata.yaml")).expect("metadata.yaml");
    assert!(!metadata.contains("offered_qos_profiles: []"), "{metadata}");

    let in_process = bag_qos(py, &sim.join("run.mcap"));
    for (topic, entry) in in_process["topics"].as_object().expect("topics") {
        assert_eq!(entry["qos"], recorded["topics"][topic]["qos"], "{topic}");
    }
    // 2020-01-01 to now: the recording's own start, plus the run's simulated 5 s.
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("clock")
        .as_nanos() as u64;
    let start = in_process["start_ns"].as_u64().expect("start_ns");
    assert!(
        (1_577_836_800_000_000_000..now).contains(&start),
        "simulate --mcap starts at {start} ns"
    );
    let end = in_process["end_ns"].as_u64().expect("end_ns");
    // The run's own pace: 500 steps of 0.01 s (summed in floating point: to the microsecond).
    assert!(
        (end - start).abs_diff(5_000_000_000) < 1_000,
        "simulate --mcap spans {} ns",
        end - start
    );
}

/// `read_mcap.py OUT/run.mcap`, parsed.
fn read_recording(py: &std::path::Path, out: &std::path::Path, context: &str) -> Value {
    let read = Command::new(py)
        .arg(root().join("launch_scripts/read_mcap.py"))
        .arg(out.join("run.mcap"))
        .output()
        .expect("run read_mcap.py");
    assert!(
        read.status.success(),
        "read_mcap.py failed:\n{}\n{context}",
        String::from_utf8_lossy(&read.stderr),
    );
    serde_json::from_slice(&read.stdout).expect("read_mcap.py prints JSON")
}

fn count(rec: &Value, topic: &str) -> u64 {
    rec["topics"][topic]["count"].as_u64().unwrap_or(0)
}

/// One sample per agent, kind and step 0..=STEPS (the agents answer the last step too); the
/// graph at step 0, every 10th step and at the end; the three statuses; both certificates
/// (the certifier's and the world's relay); /clock (best effort) no more than published.
fn assert_counts(rec: &Value, context: &str) {
    for i in 1..=6 {
        for (kind, schema) in [
            ("state", "formation_msgs/msg/AgentState"),
            ("neighbors", "formation_msgs/msg/NeighborSet"),
            ("cmd", "formation_msgs/msg/ControlInput"),
        ] {
            let topic = format!("/formation/agent_{i}/{kind}");
            assert_eq!(count(rec, &topic), STEPS + 1, "{topic}\n{context}");
            assert_eq!(rec["topics"][&topic]["schema"], schema);
            assert_eq!(rec["topics"][&topic]["encoding"], "cdr");
        }
    }
    let graph_steps: Vec<u64> = rec["graph"]
        .as_array()
        .expect("graph")
        .iter()
        .map(|g| g[0].as_u64().expect("graph step"))
        .collect();
    let mut want: Vec<u64> = std::iter::once(0).chain((10..=STEPS).step_by(10)).collect();
    want.push(STEPS);
    assert_eq!(graph_steps, want, "graph samples\n{context}");
    let statuses: Vec<u64> = rec["status"]
        .as_array()
        .expect("status")
        .iter()
        .map(|s| s[1].as_u64().expect("status"))
        .collect();
    assert_eq!(statuses, [0, 1, 2], "waiting, running, finished\n{context}");
    assert_eq!(
        rec["certificates"],
        serde_json::json!([true, true]),
        "{context}"
    );
    // The live view: never waited for (a full send window drops an array), so at least one.
    assert!(count(rec, "/formation/markers") >= 1, "{context}");
    assert_eq!(
        rec["topics"]["/formation/markers"]["schema"],
        "visualization_msgs/msg/MarkerArray"
    );
    let clock = count(rec, "/clock");
    assert!(
        (1..=STEPS / 10 + 1).contains(&clock),
        "{clock} /clock samples\n{context}"
    );
}

/// Every recorded state equals trajectory.csv's row of its step, to the bit (the CSV has a
/// row per step at dt = 0.01: the 100 Hz default rate).
fn assert_states_equal_the_trajectory(rec: &Value, csv: &std::path::Path) {
    let text = std::fs::read_to_string(csv).expect("trajectory.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect();
    assert_eq!(rows.len() as u64, STEPS + 1);
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    for i in 1..=6 {
        let states = rec["states"][i.to_string()].as_array().expect("states");
        for s in states {
            let step = s[0].as_u64().expect("step") as usize;
            for (field, prefix) in [(1, "x"), (2, "v")] {
                let got = numbers(&s[field]);
                for (k, value) in got.iter().enumerate() {
                    let want = rows[step][column(&format!("{prefix}{i}_{k}"))];
                    assert_eq!(
                        value.to_bits(),
                        want.to_bits(),
                        "agent {i} {prefix}_{k} at step {step}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_bad_recorder_flag_is_refused_before_anything_starts() {
    ensure_built();
    let out = out_dir("recording_bad");
    let missing = out.join("no/such/folder/run.mcap");
    let o = Command::new(bin("recorder_node"))
        .args(["--scenario", "scenarios/example2.toml", "--out"])
        .arg(&missing)
        .current_dir(root())
        .output()
        .expect("run recorder_node");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.starts_with("error: --out: "), "{err}");
    assert!(!missing.exists());
    let o = Command::new(bin("recorder_node"))
        .args([
            "--scenario",
            "scenarios/example2.toml",
            "--idle-timeout",
            "0",
            "--out",
        ])
        .arg(out.join("run.mcap"))
        .current_dir(root())
        .output()
        .expect("run recorder_node");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).starts_with("error: --idle-timeout: "));
    assert!(!out.join("run.mcap").exists(), "nothing half-started");
}

/// `launch.sh --record --secure`: the recorder runs with an enclave of its own (read grants
/// on what it records, a write grant on its progress only) and records the secured run
/// whole: every sample, states equal to `trajectory.csv`, and the run equals `simulate`.
#[test]
fn a_recorded_secure_run_holds_every_sample_and_equals_simulate() {
    let Some(py) = venv_python() else { return };
    let _machine = whole_machine();
    let out = out_dir("recording_secure");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--record", "--secure", "--t-final", T_FINAL],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    let commands = std::fs::read_to_string(out.join("commands.txt")).expect("commands.txt");
    assert_eq!(commands.matches("--enclave").count(), 9, "{commands}");
    assert!(
        commands.contains("enclaves/formation/recorder"),
        "{commands}"
    );
    assert_equals_simulate(&out, "recording_secure_simulate", &["--t-final", T_FINAL]);
    let rec = read_recording(&py, &out, &l.describe());
    assert_counts(&rec, &l.describe());
    assert_states_equal_the_trajectory(&rec, &out.join("trajectory.csv"));
}
