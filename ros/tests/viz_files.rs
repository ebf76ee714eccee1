//! The viewers' files in viz/, read as the viewers read them: the RViz2 config parses as YAML
//! and shows the live view on the topic table's topics with the QoS their writers offer (a
//! reader asking more than the writer offers would not match), with the TF display and the
//! fixed frame of the markers; the Foxglove layout parses as JSON and names only topics of
//! the topic table and fields of their messages.

use std::collections::BTreeMap;
use std::path::PathBuf;

use formation_msgs::rcl_interfaces::Log;
use formation_msgs::rosgraph_msgs::Clock;
use formation_msgs::tf2_msgs::TFMessage;
use formation_msgs::visualization_msgs::MarkerArray;
use formation_msgs::{AgentState, Certificate, GraphState, RosMessage, RunStatus};
use formation_ros::topics;

type Fields = &'static [(&'static str, &'static str)];

fn viz(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../viz")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The topics a viewer may show (agent 1's for the per-agent ones): name -> message fields.
fn table() -> BTreeMap<String, Fields> {
    fn entry<M: RosMessage>(t: topics::Topic<M>) -> (String, Fields) {
        (t.to_string(), M::FIELDS)
    }
    BTreeMap::from([
        entry::<MarkerArray>(topics::markers()),
        entry::<GraphState>(topics::graph()),
        entry::<RunStatus>(topics::run_status()),
        entry::<Certificate>(topics::certificate()),
        entry::<AgentState>(topics::agent_state(1)),
        entry::<TFMessage>(topics::tf()),
        entry::<TFMessage>(topics::tf_static()),
        entry::<Clock>(topics::clock()),
        entry::<Log>(topics::rosout()),
    ])
}

/// The frame of every marker (`formation_world::markers::FRAME`) and TF's root below `map`.
const FRAME: &str = "world";

#[test]
fn the_rviz_config_shows_the_markers_and_tf_with_the_writers_qos() {
    let config: serde_yaml::Value = serde_yaml::from_str(&viz("formation.rviz")).expect("YAML");
    let manager = &config["Visualization Manager"];
    assert_eq!(
        manager["Global Options"]["Fixed Frame"].as_str(),
        Some(FRAME)
    );
    let displays = manager["Displays"].as_sequence().expect("Displays");
    let of_class = |class: &str| {
        displays
            .iter()
            .find(|d| d["Class"].as_str() == Some(class))
            .unwrap_or_else(|| panic!("no {class} display"))
    };
    let tf = of_class("rviz_default_plugins/TF");
    assert_eq!(tf["Enabled"].as_bool(), Some(true));
    let markers = of_class("rviz_default_plugins/MarkerArray");
    assert_eq!(markers["Enabled"].as_bool(), Some(true));
    let topic = &markers["Topic"];
    let table_markers = topics::markers();
    assert_eq!(topic["Value"].as_str(), Some(&*table_markers.to_string()));
    let offered = table_markers.offered_qos();
    let reliability = if offered.reliable {
        "Reliable"
    } else {
        "Best Effort"
    };
    let durability = if offered.transient_local {
        "Transient Local"
    } else {
        "Volatile"
    };
    assert_eq!(topic["Reliability Policy"].as_str(), Some(reliability));
    assert_eq!(topic["Durability Policy"].as_str(), Some(durability));
    assert_eq!(topic["History Policy"].as_str(), Some("Keep Last"));
    let depth = topic["Depth"].as_u64().expect("Depth");
    assert_eq!(Some(depth as usize), offered.keep_last);
    for ns in ["agents", "edges", "labels", "safety", "ghost"] {
        assert_eq!(
            markers["Namespaces"][ns].as_bool(),
            Some(true),
            "namespace {ns}"
        );
    }
    // Every topic the config names is one of the table's.
    let table = table();
    for d in displays {
        if let Some(name) = d["Topic"]["Value"].as_str() {
            assert!(table.contains_key(name), "{name} is not in the topic table");
        }
    }
}

/// `/topic.field[k]` -> (topic, field).
fn split_path(path: &str) -> (&str, &str) {
    let (topic, rest) = path
        .split_once('.')
        .unwrap_or_else(|| panic!("{path}: no field"));
    let field = rest.split(['[', '.']).next().unwrap_or(rest);
    (topic, field)
}

#[test]
fn the_foxglove_layout_names_only_topics_and_fields_of_the_topic_table() {
    let layout: serde_json::Value =
        serde_json::from_str(&viz("foxglove_layout.json")).expect("JSON");
    let panels = layout["configById"].as_object().expect("configById");
    // The layout tree places every configured panel, and only those.
    fn leaves(node: &serde_json::Value, out: &mut Vec<String>) {
        match node.as_str() {
            Some(id) => out.push(id.to_string()),
            None => {
                assert!(["row", "column"].contains(&node["direction"].as_str().unwrap_or("")));
                leaves(&node["first"], out);
                leaves(&node["second"], out);
            }
        }
    }
    let mut placed = Vec::new();
    leaves(&layout["layout"], &mut placed);
    placed.sort();
    let mut configured: Vec<String> = panels.keys().cloned().collect();
    configured.sort();
    assert_eq!(placed, configured);
    let table = table();
    let three_d = &panels["3D!formation"];
    assert_eq!(three_d["followTf"].as_str(), Some(FRAME));
    let shown = three_d["topics"].as_object().expect("3D topics");
    assert!(shown.contains_key(&topics::markers().to_string()));
    for name in shown.keys() {
        assert!(table.contains_key(name), "{name} is not in the topic table");
    }
    let mut plotted = 0;
    for (id, panel) in panels.iter().filter(|(id, _)| id.starts_with("Plot!")) {
        for path in panel["paths"].as_array().expect("paths") {
            let value = path["value"].as_str().expect("value");
            let (topic, field) = split_path(value);
            let fields = table
                .get(topic)
                .unwrap_or_else(|| panic!("{id}: {topic} is not in the topic table"));
            let kind = fields
                .iter()
                .find(|(name, _)| *name == field)
                .map(|(_, kind)| *kind)
                .unwrap_or_else(|| panic!("{id}: {topic} has no field {field}"));
            let numeric = kind.starts_with("float") || kind.starts_with("int") || kind == "bool";
            assert!(numeric, "{value}: a {kind} cannot be plotted");
            assert_eq!(
                kind.ends_with(']'),
                value.ends_with(']'),
                "{value}: index of a {kind}"
            );
            plotted += 1;
        }
    }
    let graph = topics::graph().to_string();
    let all = layout.to_string();
    for field in ["min_distance", "formation_error"] {
        assert!(
            all.contains(&format!("{graph}.{field}")),
            "{field} not plotted"
        );
    }
    assert!(plotted >= 2);
}
