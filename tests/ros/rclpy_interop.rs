//! Interoperability with the real ROS 2 Jazzy rclpy (the venv of `launch_scripts/setup_venv.sh`:
//! the ros-jazzy-* wheels plus the built formation_msgs), in the same network namespace as
//! the system:
//! - rclpy's graph shows the nodes /formation/agent_1..6, /formation/world and
//!   /formation/certifier, and the topics with their formation_msgs/msg/... types;
//! - rclpy decodes AgentState with the right values (equal to the world's trajectory row
//!   of the same step) and the Certificate with the certifier's numbers;
//! - `inspect.py info [-v]` and `hz` print what `ros2 topic info [-v]` and `ros2 topic hz`
//!   print, in their layout (the world's state writer, its QoS; about 100 Hz in this 1x run);
//! - rclpy decodes the world's frames: `/tf` (tf2_msgs/TFMessage) holds `world -> agent_I`
//!   at the agents' positions of that step, `/tf_static` the identity `map -> world`;
//! - a Certificate published by rclpy is received by the Rust world and agents: with no
//!   certifier process, the run starts on it and completes; one whose scenario digest is
//!   another file's (Example 3's) is ignored.
//!
//! Skips only when the venv is absent and FORMATION_REQUIRE_RCLPY is unset (CI sets it).

use std::time::Duration;

use crate::common::*;
use serde_json::Value;

fn read_code(path: &std::path::Path) -> i32 {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .trim()
        .parse()
        .unwrap_or(-1)
}

#[test]
fn rclpy_sees_nodes_topics_and_decodes_messages() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let out = out_dir("rclpy_interop_inspect");
    let waits = list_waits(
        &example2_nodes(),
        &[
            "/formation/certificate",
            "/formation/graph",
            "/formation/status",
            "/clock",
            "/formation/agent_6/cmd",
            "/tf",
            "/tf_static",
        ],
    );
    // A real-time run long enough to be inspected; stopped with SIGTERM afterwards.
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O/run" \
    --mode realtime --t-final 60 >"$O/launch.log" 2>&1 &
L=$!
{py} "$ROOT/launch_scripts/inspect.py" --timeout 60 echo /rosout --type rcl_interfaces/msg/Log -n 10 --json \
    >"$O/rosout.json" 2>"$O/rosout.err" &
R=$!
{py} "$ROOT/launch_scripts/inspect.py" --timeout 60 list {waits} --json >"$O/list.json" 2>"$O/list.err"; echo $? >"$O/list.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 echo /formation/agent_1/state -n 5 --json >"$O/state.json" 2>"$O/state.err"; echo $? >"$O/state.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 echo /formation/certificate --json >"$O/cert.json" 2>"$O/cert.err"; echo $? >"$O/cert.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 echo /formation/agent_3/neighbors --json >"$O/nbrs.json" 2>"$O/nbrs.err"; echo $? >"$O/nbrs.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 echo /formation/graph --json >"$O/graph.json" 2>"$O/graph.err"; echo $? >"$O/graph.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 echo /tf -n 3 --json >"$O/tf.json" 2>"$O/tf.err"; echo $? >"$O/tf.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 echo /tf_static --json >"$O/tf_static.json" 2>"$O/tf_static.err"; echo $? >"$O/tf_static.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 info /formation/agent_1/state >"$O/info.txt" 2>"$O/info.err"; echo $? >"$O/info.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 info -v /formation/agent_1/state >"$O/info_v.txt" 2>"$O/info_v.err"; echo $? >"$O/info_v.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 hz /formation/agent_1/state --prints 2 >"$O/hz.txt" 2>"$O/hz.err"; echo $? >"$O/hz.rc"
wait $R; echo $? >"$O/rosout.rc"
kill -TERM $L
wait $L; echo $? >"$O/launch.rc"
"#,
        out = out.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(240));
    let launch_log = std::fs::read_to_string(out.join("launch.log")).unwrap_or_default();
    let ctx = format!(
        "script stderr:\n{}\nlaunch.log:\n{launch_log}",
        String::from_utf8_lossy(&o.stderr)
    );

    // The graph as rclpy sees it.
    assert_eq!(
        read_code(&out.join("list.rc")),
        0,
        "inspect.py list: {}\n{ctx}",
        std::fs::read_to_string(out.join("list.json")).unwrap_or_default()
    );
    let list = read_json(&out.join("list.json"));
    let nodes: Vec<&str> = list["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    for n in ["/formation/world", "/formation/certifier"]
        .into_iter()
        .map(String::from)
        .chain((1..=6).map(|i| format!("/formation/agent_{i}")))
    {
        assert!(
            nodes.contains(&n.as_str()),
            "rclpy does not see node {n}: {nodes:?}"
        );
    }
    let topics = &list["topics"];
    let has = |topic: &str, ty: &str| {
        topics[topic]
            .as_array()
            .is_some_and(|v| v.iter().any(|t| t == ty))
    };
    for i in 1..=6 {
        assert!(
            has(
                &format!("/formation/agent_{i}/state"),
                "formation_msgs/msg/AgentState"
            ),
            "{topics}"
        );
        assert!(
            has(
                &format!("/formation/agent_{i}/cmd"),
                "formation_msgs/msg/ControlInput"
            ),
            "{topics}"
        );
        assert!(
            has(
                &format!("/formation/agent_{i}/neighbors"),
                "formation_msgs/msg/NeighborSet"
            ),
            "{topics}"
        );
    }
    assert!(
        has("/formation/certificate", "formation_msgs/msg/Certificate"),
        "{topics}"
    );
    assert!(
        has("/formation/graph", "formation_msgs/msg/GraphState"),
        "{topics}"
    );
    assert!(
        has("/formation/status", "formation_msgs/msg/RunStatus"),
        "{topics}"
    );
    // One type on /clock: the world's Clock, and no node's reader of another type (what
    // ros2-client's spinner would add in every node).
    assert_eq!(
        topics["/clock"],
        serde_json::json!(["rosgraph_msgs/msg/Clock"]),
        "{topics}"
    );

    // /rosout carries the nodes' log lines: each line from a Rust node is in its log file.
    assert_eq!(
        read_code(&out.join("rosout.rc")),
        0,
        "inspect.py echo /rosout\n{ctx}"
    );
    let lines = read_json(&out.join("rosout.json"));
    let mut rust_lines = 0;
    for m in lines["messages"].as_array().expect("messages") {
        let name = m["name"].as_str().expect("name");
        if name != "world" && name != "certifier" && !name.starts_with("agent_") {
            continue; // rclpy's own
        }
        let text = m["msg"].as_str().expect("msg");
        let log = std::fs::read_to_string(out.join(format!("run/logs/{name}.log"))).unwrap();
        assert!(
            log.contains(text),
            "/rosout line of {name} not in its log: {text}"
        );
        rust_lines += 1;
    }
    assert!(
        rust_lines >= 5,
        "only {rust_lines} /rosout lines from the Rust nodes: {lines}"
    );

    // AgentState decoded by rclpy equals the world's own record of that step.
    assert_eq!(
        read_code(&out.join("state.rc")),
        0,
        "inspect.py echo state\n{ctx}"
    );
    let states = read_json(&out.join("state.json"));
    let msgs = states["messages"].as_array().expect("messages");
    assert_eq!(msgs.len(), 5);
    let traj =
        std::fs::read_to_string(out.join("run/trajectory.csv")).expect("trajectory.csv of the run");
    let rows: Vec<Vec<f64>> = traj
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let mut last_step = 0;
    for m in msgs {
        assert_eq!(m["id"], 1);
        assert_eq!(m["header"]["frame_id"], "world");
        let step = m["step"].as_u64().expect("step");
        assert!(step >= last_step, "steps out of order");
        last_step = step;
        let pos = numbers(&m["position"]);
        let vel = numbers(&m["velocity"]);
        assert_eq!(pos.len(), 2);
        assert_eq!(vel.len(), 2);
        // trajectory.csv: t, then per agent x (2), v (2), u (2); row k is step k.
        let row = rows
            .get(step as usize)
            .unwrap_or_else(|| panic!("no trajectory row for step {step}"));
        assert_eq!(
            &row[1..3],
            pos.as_slice(),
            "position of agent 1 at step {step}"
        );
        assert_eq!(
            &row[3..5],
            vel.as_slice(),
            "velocity of agent 1 at step {step}"
        );
        let t = m["header"]["stamp"]["sec"].as_f64().unwrap()
            + m["header"]["stamp"]["nanosec"].as_f64().unwrap() * 1e-9;
        assert!((t - row[0]).abs() < 1e-6, "stamp {t} vs t = {}", row[0]);
    }

    // The Certificate decoded by rclpy carries the certifier's numbers.
    assert_eq!(
        read_code(&out.join("cert.rc")),
        0,
        "inspect.py echo certificate\n{ctx}"
    );
    let cert = &read_json(&out.join("cert.json"))["messages"][0];
    let report = read_json(&out.join("run/certificate_report.json"));
    assert_eq!(cert["certified"], true);
    assert_eq!(cert["verdict"], "certified");
    assert_eq!(cert["scenario"], "example2");
    assert_eq!(cert["exit_code"], 0);
    assert_eq!(cert["witness_theta"].as_array().map(Vec::len), Some(0));
    assert_eq!(cert["c_star"].as_f64(), report["c_star_verified"].as_f64());
    assert_eq!(
        cert["lambda_lower_bound"].as_f64(),
        report["lambda_lower_bound"].as_f64()
    );
    // The bounds say what they bound, and lambda_2's own bound travels beside them.
    assert_eq!(cert["margin_quantity"], report["margin_quantity"]);
    assert!(cert["margin_quantity"]
        .as_str()
        .is_some_and(|q| q.contains("lambda")));
    assert_eq!(
        cert["lambda2_lower_bound"].as_f64(),
        report["lambda2_lower_bound"].as_f64()
    );
    let inner: Value =
        serde_json::from_str(cert["report_json"].as_str().unwrap()).expect("report_json");
    assert_eq!(inner["verdict"], "certified");

    // NeighborSet and GraphState decode consistently: agent 3 is linked to 2, 4 and 5 from
    // t0 (the initial tree), with positive realised weights, and the graph lists the edges.
    assert_eq!(
        read_code(&out.join("nbrs.rc")),
        0,
        "inspect.py echo neighbors
{ctx}"
    );
    let n = &read_json(&out.join("nbrs.json"))["messages"][0];
    assert_eq!(n["id"], 3);
    let ids = ids(&n["neighbors"]);
    let weights = numbers(&n["weights"]);
    assert_eq!(ids.len(), weights.len());
    for j in [2, 4, 5] {
        assert!(ids.contains(&j), "agent 3's neighbours {ids:?} lack {j}");
    }
    assert!(weights.iter().all(|w| *w > 0.0), "{weights:?}");
    let prefetch = crate::common::ids(&n["prefetch"]);
    assert!(
        ids.iter().all(|j| prefetch.contains(j)),
        "prefetch {prefetch:?} must contain {ids:?}"
    );
    assert_eq!(
        read_code(&out.join("graph.rc")),
        0,
        "inspect.py echo graph
{ctx}"
    );
    let g = &read_json(&out.join("graph.json"))["messages"][0];
    assert_eq!(g["n_agents"], 6);
    let ne = g["edge_i"].as_array().unwrap().len();
    assert!(
        ne >= 5
            && g["edge_j"].as_array().unwrap().len() == ne
            && g["edge_weight"].as_array().unwrap().len() == ne
    );
    assert_eq!(g["connected"], true);

    // /tf: every agent's frame at its position of that step (the markers' cadence),
    // unrotated; /tf_static: map -> world.
    assert!(has("/tf", "tf2_msgs/msg/TFMessage"), "{topics}");
    assert!(has("/tf_static", "tf2_msgs/msg/TFMessage"), "{topics}");
    assert_eq!(
        read_code(&out.join("tf.rc")),
        0,
        "inspect.py echo /tf\n{ctx}"
    );
    let tf = read_json(&out.join("tf.json"));
    let tf = tf["messages"].as_array().expect("messages");
    assert_eq!(tf.len(), 3);
    for m in tf {
        assert_transforms_equal_the_states(&m["transforms"], &rows);
    }
    assert_eq!(
        read_code(&out.join("tf_static.rc")),
        0,
        "inspect.py echo /tf_static\n{ctx}"
    );
    let fixed = &read_json(&out.join("tf_static.json"))["messages"][0]["transforms"];
    assert_eq!(fixed.as_array().map(Vec::len), Some(1), "{fixed}");
    assert_eq!(fixed[0]["header"]["frame_id"], "map");
    assert_eq!(fixed[0]["child_frame_id"], "world");
    assert_eq!(
        numbers(&serde_json::json!([
            fixed[0]["transform"]["translation"]["x"],
            fixed[0]["transform"]["translation"]["y"],
            fixed[0]["transform"]["translation"]["z"],
            fixed[0]["transform"]["rotation"]["w"]
        ])),
        [0.0, 0.0, 0.0, 1.0]
    );

    assert_topic_info_and_hz(&out, &ctx);

    // SIGTERM to launch.sh stops everything cleanly: every process exited, none orphaned.
    assert_eq!(read_code(&out.join("launch.rc")), 143, "{ctx}");
    let procs = read_json(&out.join("run/processes.json"));
    for (name, code) in procs["exit_codes"].as_object().unwrap() {
        assert!(code.is_i64(), "{name} has no exit code: {procs}");
    }

    // A clean run: no node logged an error (what /rosout carries is in these files), the
    // "Inconsistent topic update" of a topic with two types among them.
    let logs = std::fs::read_dir(out.join("run/logs")).expect("run/logs");
    let mut read = 0;
    for entry in logs.map(|e| e.expect("run/logs entry").path()) {
        let text = std::fs::read_to_string(&entry).unwrap_or_default();
        let errors: Vec<&str> = text.lines().filter(|l| l.contains(" ERROR ")).collect();
        assert!(errors.is_empty(), "{}: {errors:#?}", entry.display());
        read += 1;
    }
    assert!(read >= 8, "only {read} node logs in run/logs");
}

/// `inspect.py info`, `info -v` and `hz` of agent 1's state in the layout of ros2cli's
/// `ros2 topic info`, `ros2 topic info -v` and `ros2 topic hz` (Jazzy).
fn assert_topic_info_and_hz(out: &std::path::Path, ctx: &str) {
    let text = |name: &str| {
        assert_eq!(
            read_code(&out.join(format!("{name}.rc"))),
            0,
            "{name}\n{ctx}"
        );
        std::fs::read_to_string(out.join(format!("{name}.txt"))).expect("output")
    };
    let info = text("info");
    let lines: Vec<&str> = info.lines().collect();
    assert_eq!(lines.len(), 3, "{info}");
    assert_eq!(lines[0], "Type: formation_msgs/msg/AgentState");
    assert_eq!(lines[1], "Publisher count: 1");
    let subscriptions: u32 = lines[2]
        .strip_prefix("Subscription count: ")
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{info}"));
    assert!(subscriptions >= 1, "{info}");

    // -v: blank lines between the entries, then each endpoint as rclpy describes it.
    let verbose = text("info_v");
    let head = "Type: formation_msgs/msg/AgentState\n\nPublisher count: 1\n\n\
                Node name: world\nNode namespace: /formation\n\
                Topic type: formation_msgs/msg/AgentState\n";
    assert!(verbose.starts_with(head), "{verbose}");
    for line in [
        "Endpoint type: PUBLISHER",
        "  Reliability: RELIABLE",
        "  Durability: TRANSIENT_LOCAL",
        "Endpoint type: SUBSCRIPTION",
    ] {
        assert!(
            verbose.contains(&format!("\n{line}\n")),
            "{line}: {verbose}"
        );
    }
    assert!(
        verbose.contains(&format!("\n\nSubscription count: {subscriptions}\n\n")),
        "{verbose}"
    );

    // hz: two reports, each `average rate: R` then `\tmin: ..s max: ..s std dev: ..s window: N`.
    let hz = text("hz");
    let lines: Vec<&str> = hz.lines().collect();
    assert_eq!(lines.len(), 4, "{hz}");
    for report in lines.chunks(2) {
        let rate: f64 = report[0]
            .strip_prefix("average rate: ")
            .and_then(|r| r.parse().ok())
            .unwrap_or_else(|| panic!("{hz}"));
        // 100 states a second at 1x: the order of magnitude (not a speed target).
        assert!((10.0..1000.0).contains(&rate), "{hz}");
        let fields: Vec<&str> = report[1].split(' ').collect();
        assert_eq!(fields[0], "\tmin:", "{hz}");
        assert_eq!(
            (fields[2], fields[4], fields[5], fields[7]),
            ("max:", "std", "dev:", "window:"),
            "{hz}"
        );
        for seconds in [fields[1], fields[3], fields[6]] {
            let value = seconds
                .strip_suffix('s')
                .and_then(|v| v.parse::<f64>().ok());
            assert!(value.is_some_and(|v| v >= 0.0), "{seconds}: {hz}");
        }
        assert!(fields[8].parse::<u32>().is_ok_and(|n| n > 0), "{hz}");
    }
}

/// One `/tf` message (rclpy's decoding, as JSON): `world -> agent_I` for I = 1..6, each at
/// agent I's position in the trajectory row of the stamp's time, exactly, z = 0, unrotated.
fn assert_transforms_equal_the_states(transforms: &Value, rows: &[Vec<f64>]) {
    let transforms = transforms.as_array().expect("transforms");
    assert_eq!(transforms.len(), 6, "{transforms:?}");
    for (k, t) in transforms.iter().enumerate() {
        let stamp = &t["header"]["stamp"];
        let time = stamp["sec"].as_f64().unwrap() + stamp["nanosec"].as_f64().unwrap() * 1e-9;
        let row = rows
            .iter()
            .find(|r| (r[0] - time).abs() < 1e-6)
            .unwrap_or_else(|| panic!("no trajectory row at t = {time}"));
        assert_eq!(t["header"]["frame_id"], "world");
        assert_eq!(t["child_frame_id"], format!("agent_{}", k + 1));
        let v = &t["transform"]["translation"];
        let q = &t["transform"]["rotation"];
        let got = numbers(&serde_json::json!([v["x"], v["y"], v["z"]]));
        // trajectory.csv: t, then per agent x (2), v (2), u (2).
        let x = &row[1 + 6 * k..3 + 6 * k];
        assert_eq!(got, [x[0], x[1], 0.0], "agent {} at t = {time}", k + 1);
        let rotation = numbers(&serde_json::json!([q["x"], q["y"], q["z"], q["w"]]));
        assert_eq!(rotation, [0.0, 0.0, 0.0, 1.0]);
    }
}

#[test]
fn rust_nodes_receive_an_rclpy_certificate() {
    let Some(py) = venv_python() else { return };
    let out = out_dir("rclpy_interop_publisher");
    let marker = format!("from-rclpy-{}", std::process::id());
    // No certifier: the only certificate is the one rclpy publishes.
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --no-certifier --scenario "$ROOT/scenarios/example2.toml" \
    --out "$O/run" --mode lockstep --t-final 2 >"$O/launch.log" 2>&1 &
L=$!
# First a certificate of another scenario (Example 3's file): the world must ignore it.
{py} "$ROOT/launch_scripts/inspect.py" --timeout 90 publish-certificate --scenario example3 \
    --scenario-file "$ROOT/scenarios/example3.toml" --marker foreign >"$O/foreign.json" 2>"$O/foreign.err" &
F=$!
for i in $(seq 1 600); do grep -q "ignored a certificate" "$O/run/logs/world.log" 2>/dev/null && break; sleep 0.1; done
{py} "$ROOT/launch_scripts/inspect.py" --timeout 90 publish-certificate --scenario example2 \
    --scenario-file "$ROOT/scenarios/example2.toml" --marker {marker} \
    >"$O/pub.json" 2>"$O/pub.err"; echo $? >"$O/pub.rc"
wait $L; echo $? >"$O/launch.rc"
wait $F
"#,
        out = out.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(240));
    let launch_log = std::fs::read_to_string(out.join("launch.log")).unwrap_or_default();
    let world_log = std::fs::read_to_string(out.join("run/logs/world.log")).unwrap_or_default();
    let ctx = format!(
        "stderr:\n{}\nlaunch.log:\n{launch_log}\nworld.log:\n{world_log}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(read_code(&out.join("launch.rc")), 0, "{ctx}");
    assert!(world_log.contains("certificate received"), "{ctx}");
    assert!(
        world_log.contains("ignored a certificate for 'example3': its scenario digest"),
        "{ctx}"
    );
    // The world stored the report it accepted: the one rclpy sent for this scenario.
    let received = read_json(&out.join("run/certificate.json"));
    assert_eq!(received["source"], "rclpy", "{received}");
    assert_eq!(received["marker"], marker.as_str());
    for i in 1..=6 {
        let log = std::fs::read_to_string(out.join(format!("run/logs/agent_{i}.log")))
            .unwrap_or_default();
        assert!(log.contains("certificate received"), "agent {i}:\n{log}");
    }
    let summary = read_json(&out.join("run/summary.json"));
    assert_eq!(summary["steps"], 200);
    assert_safe_and_connected(&summary, &ctx);
    // And rclpy saw the world's final status (2 = finished) on /formation/graph.
    assert_eq!(read_code(&out.join("pub.rc")), 0, "{ctx}");
    assert_eq!(read_json(&out.join("pub.json"))["world_final_status"], 2);
}

/// How far behind the newest sample a late joiner's first sample was: the stamps of what
/// arrived (`inspect.py first-samples`: `[arrival, stamp]`, seconds) advance like wall time
/// in a 1x run, so `newest stamp - first stamp - (arrival of the newest)` is the age of the
/// first sample when it arrived, about 0 when it was the writer's newest.
fn first_sample_age(samples: &Value) -> f64 {
    let rows = matrix(&samples["samples"]);
    let first = rows.first().expect("at least one sample")[1];
    let newest = rows
        .iter()
        .max_by(|a, b| a[1].total_cmp(&b[1]))
        .expect("samples");
    newest[1] - first - newest[0]
}

/// A late rclpy reader (reliable, transient-local, keep-last 1, what a ROS tool uses) of a
/// state topic and of the markers, joining a real-time run 8 s in, gets the newest sample
/// first: not the samples a keep-last-1 writer kept for readers that had not acknowledged
/// them (2.5 s of old states; the markers from t = 0, DELETEALL first).
#[test]
fn late_rclpy_reader_gets_the_newest_sample_first() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let out = out_dir("rclpy_late_reader");
    // Example 2 at 1x: about 740 bytes of trajectory.csv a step, 100 steps a second, so 8 s
    // in is about 600 kB.
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O/run" \
    --mode realtime --t-final 40 >"$O/launch.log" 2>&1 &
L=$!
for i in $(seq 1 600); do
  [[ $(stat -c %s "$O/run/trajectory.csv" 2>/dev/null || echo 0) -gt 600000 ]] && break
  sleep 0.05
done
{py} "$ROOT/launch_scripts/inspect.py" --timeout 20 first-samples /formation/agent_1/state >"$O/state.json" 2>"$O/state.err" &
S=$!
{py} "$ROOT/launch_scripts/inspect.py" --timeout 20 first-samples /formation/markers >"$O/markers.json" 2>"$O/markers.err"; echo $? >"$O/markers.rc"
wait $S; echo $? >"$O/state.rc"
kill -TERM $L
wait $L
"#,
        out = out.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(120));
    let ctx = format!(
        "script stderr:\n{}\nlaunch.log:\n{}",
        String::from_utf8_lossy(&o.stderr),
        std::fs::read_to_string(out.join("launch.log")).unwrap_or_default()
    );
    for topic in ["state", "markers"] {
        assert_eq!(
            read_code(&out.join(format!("{topic}.rc"))),
            0,
            "first-samples {topic}: {}\n{ctx}",
            std::fs::read_to_string(out.join(format!("{topic}.err"))).unwrap_or_default()
        );
        let samples = read_json(&out.join(format!("{topic}.json")));
        let first_stamp = matrix(&samples["samples"])[0][1];
        assert!(
            first_stamp > 7.0,
            "{topic}: the first sample is from t = {first_stamp}: {samples}"
        );
        let age = first_sample_age(&samples);
        assert!(
            age < 0.5,
            "{topic}: the first sample was {age} s old: {samples}\n{ctx}"
        );
    }
}
