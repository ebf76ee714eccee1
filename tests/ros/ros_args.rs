//! `--ros-args` as a ROS 2 user passes them, seen the way ROS tools see them:
//! - two teams of Example 2 launched at once on the same domain and the same network, each
//!   under its own namespace (`launch.sh --namespace`, each team's certifier started by hand
//!   under it), do not hear each other: each run equals `world_node simulate`, and rclpy's
//!   graph shows `/team1/...` and `/team2/...`, nothing under `/formation`;
//! - with `--parameter-services` the world and the certifier answer rclpy's ListParameters and
//!   GetParameters with their settings (and refuse SetParameters: read-only), while a node
//!   without them serves none.

use std::time::Duration;

use crate::common::*;
use serde_json::Value;

fn rc(out: &std::path::Path, name: &str) -> String {
    std::fs::read_to_string(out.join(format!("{name}.rc")))
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// The node names (a list) or the topic names (an object's keys) of `inspect.py list`.
fn names(list: &Value, key: &str) -> Vec<String> {
    match &list[key] {
        Value::Array(a) => a
            .iter()
            .filter_map(|v| v.as_str().map(String::from))
            .collect(),
        Value::Object(o) => o.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

#[test]
fn two_teams_under_their_namespaces_share_a_domain_without_hearing_each_other() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let out = out_dir("two_teams");
    // Both launches in this one network namespace, on one domain. They start without their
    // certifiers, so their worlds wait at the gate until rclpy has seen both graphs; then each
    // team's certifier starts under its namespace, and the runs go.
    let script = format!(
        r#"
O={out}
export ROS_DOMAIN_ID=42
for t in 1 2; do
  "$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" \
      --out "$O/team$t" --namespace /team$t --t-final 3 --no-certifier >"$O/team$t.log" 2>&1 &
  echo $! >"$O/team$t.pid"
done
{py} "$ROOT/launch_scripts/inspect.py" --timeout 60 list \
    --wait-for /team1/world --wait-for /team2/world --wait-for /team1/agent_6 --wait-for /team2/agent_6 \
    --wait-for-topic /team1/agent_6/cmd --wait-for-topic /team2/agent_6/cmd \
    --wait-for-topic /team1/tf --wait-for-topic /team2/tf --json >"$O/list.json" 2>"$O/list.err"
echo $? >"$O/list.rc"
for t in 1 2; do
  "$ROOT/target/release/certifier_node" run --scenario "$ROOT/scenarios/example2.toml" \
      --ros-args -r __ns:=/team$t >"$O/certifier$t.log" 2>&1 &
  echo $! >"$O/certifier$t.pid"
done
for t in 1 2; do wait $(cat "$O/team$t.pid"); echo $? >"$O/team$t.rc"; done
for t in 1 2; do wait $(cat "$O/certifier$t.pid"); echo $? >"$O/certifier$t.rc"; done
"#,
        out = out.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(300));
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_default();
    let ctx = format!(
        "stderr:\n{}\nteam1.log:\n{}\nteam2.log:\n{}\nlist.err:\n{}",
        String::from_utf8_lossy(&o.stderr),
        read("team1.log"),
        read("team2.log"),
        read("list.err")
    );
    for (k, t) in ["team1", "team2"].iter().enumerate() {
        assert_eq!(rc(&out, t), "0", "{t}\n{ctx}");
        let certifier = format!("certifier{}", k + 1);
        assert_eq!(rc(&out, &certifier), "0", "{certifier}\n{ctx}");
        assert!(
            read(&format!("{t}.log")).contains(&format!("namespace /{t}")),
            "{ctx}"
        );
        assert_equals_simulate(
            &out.join(t),
            &format!("two_teams_{t}_simulate"),
            &["--t-final", "3"],
        );
    }
    assert_eq!(rc(&out, "list"), "0", "{ctx}");
    let list: Value = serde_json::from_str(&read("list.json")).expect("list.json");
    let nodes = names(&list, "nodes");
    let topics = names(&list, "topics");
    for t in ["team1", "team2"] {
        for node in ["world", "agent_1", "agent_6"] {
            assert!(nodes.contains(&format!("/{t}/{node}")), "{nodes:?}");
        }
        for topic in [
            "agent_1/state",
            "agent_6/cmd",
            "certificate",
            "graph",
            "tf",
            "clock",
        ] {
            assert!(topics.contains(&format!("/{t}/{topic}")), "{topics:?}");
        }
    }
    assert!(
        !nodes
            .iter()
            .chain(&topics)
            .any(|n| n.starts_with("/formation/")),
        "nothing is left under /formation: {nodes:?} {topics:?}"
    );
    assert!(!topics.contains(&"/tf".to_string()), "{topics:?}");
}

#[test]
fn parameter_services_answer_rclpy_and_refuse_to_set() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let out = out_dir("parameter_services");
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O/run" \
    --mode realtime --realtime-factor 4 --t-final 60 --parameter-services >"$O/launch.log" 2>&1 &
L=$!
{py} "$ROOT/launch_scripts/inspect.py" --timeout 60 params /formation/world --set t_final=1 \
    >"$O/world.json" 2>"$O/world.err"; echo $? >"$O/world.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 params /formation/certifier \
    >"$O/certifier.json" 2>"$O/certifier.err"; echo $? >"$O/certifier.rc"
{py} "$ROOT/launch_scripts/inspect.py" --timeout 3 params /formation/agent_1 \
    >"$O/agent.json" 2>"$O/agent.err"; echo $? >"$O/agent.rc"
kill -TERM $L
wait $L; echo $? >"$O/launch.rc"
"#,
        out = out.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(240));
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_default();
    let ctx = format!(
        "stderr:\n{}\nlaunch.log:\n{}\nworld.err:\n{}\ncertifier.err:\n{}",
        String::from_utf8_lossy(&o.stderr),
        read("launch.log"),
        read("world.err"),
        read("certifier.err")
    );
    assert_eq!(rc(&out, "world"), "0", "{ctx}");
    let world: Value = serde_json::from_str(&read("world.json")).expect("world.json");
    let values = &world["values"];
    assert_eq!(values["t_final"], 60, "{world}");
    assert_eq!(values["mode"], "realtime", "{world}");
    assert_eq!(values["realtime_factor"], 4, "{world}");
    assert!(
        values["scenario"]
            .as_str()
            .is_some_and(|s| s.ends_with("scenarios/example2.toml")),
        "{world}"
    );
    assert_eq!(values["parameter_services"], true, "{world}");
    let set = &world["set"][0];
    assert_eq!(set["successful"], false, "{world}");
    assert!(
        set["reason"]
            .as_str()
            .unwrap_or_default()
            .contains("read-only"),
        "{world}"
    );
    assert_eq!(rc(&out, "certifier"), "0", "{ctx}");
    let certifier: Value = serde_json::from_str(&read("certifier.json")).expect("certifier.json");
    assert!(
        certifier["names"]
            .as_array()
            .is_some_and(|n| n.iter().any(|v| v == "scenario")),
        "{certifier}"
    );
    assert_eq!(rc(&out, "agent"), "1", "agents serve no parameters\n{ctx}");
    assert!(read("agent.err").contains("serves no parameters"), "{ctx}");
    assert_eq!(rc(&out, "launch"), "143", "{ctx}");
}
