use super::*;

fn args(text: &str) -> Vec<OsString> {
    text.split_whitespace().map(OsString::from).collect()
}

fn node(text: &str, default_name: &str) -> (Vec<String>, RosArgs) {
    let s = split(args(text)).expect("split");
    let ros = for_node(&s.ros, default_name).expect("for_node");
    (s.app_args, ros)
}

/// A command shaped like world_node's: a subcommand with a value flag, a switch, a list.
fn command() -> clap::Command {
    use clap::{Arg, ArgAction, Command};
    overriding(
        Command::new("world_node").subcommand(
            Command::new("run")
                .arg(Arg::new("scenario").long("scenario").required(true))
                .arg(Arg::new("t_final").long("t-final"))
                .arg(
                    Arg::new("no_respawn")
                        .long("no-respawn")
                        .action(ArgAction::SetTrue),
                )
                .arg(Arg::new("ids").long("ids").action(ArgAction::Append)),
        ),
    )
}

#[test]
fn ros_sections_are_split_from_the_binarys_arguments() {
    let (app, ros) = node(
        "world_node run --scenario s.toml --ros-args -r __ns:=/team2 -r __node:=w2 \
         -r graph:=/viz/graph -- --t-final 5",
        "world",
    );
    assert_eq!(
        app,
        [
            "world_node",
            "run",
            "--scenario",
            "s.toml",
            "--t-final",
            "5"
        ]
    );
    assert_eq!(ros.namespace.as_deref(), Some("/team2"));
    assert_eq!(ros.node_name.as_deref(), Some("w2"));
    assert_eq!(
        ros.remaps,
        [("graph".to_string(), "/viz/graph".to_string())]
    );
}

#[test]
fn node_prefixed_rules_apply_to_that_node_only() {
    let text = "agent_node --ros-args -r agent_3:__ns:=/x -p agent_3:id:=3 -p id:=4";
    let (_, three) = node(text, "agent_3");
    assert_eq!(three.namespace.as_deref(), Some("/x"));
    assert_eq!(three.params.len(), 2);
    let (_, four) = node(text, "agent_4");
    assert_eq!(four.namespace, None);
    assert_eq!(four.params.len(), 1);
}

#[test]
fn bad_ros_arguments_are_refused_naming_them() {
    for (text, says) in [
        ("world_node --ros-args --bogus", "--bogus"),
        ("world_node --ros-args -r __ns:=team2", "team2"),
        ("world_node --ros-args -r __node:=a/b", "a/b"),
        ("world_node --ros-args -r __log:=x", "__log"),
        ("world_node --ros-args -r bad?name:=x", "bad?name"),
        ("world_node --ros-args -p", "--param"),
    ] {
        let refused = split(args(text)).and_then(|s| for_node(&s.ros, "world"));
        let e = refused.expect_err(text);
        assert_eq!(e.flag, "--ros-args", "{text}");
        assert!(e.reason.contains(says), "{text}: {}", e.reason);
    }
}

#[test]
fn the_namespace_moves_our_topics_and_leaves_absolute_ones() {
    let (_, ros) = node("w --ros-args -r __ns:=/team2 -r /tf:=tf", "world");
    assert_eq!(
        ros.topic_name("/formation", "/formation/agent_1/state"),
        "/team2/agent_1/state"
    );
    assert_eq!(ros.topic_name("/formation", "/clock"), "/clock");
    assert_eq!(ros.topic_name("/formation", "/tf"), "/team2/tf");
    // Without a namespace nothing moves; a relative remap resolves in /formation.
    let (_, plain) = node("w --ros-args -r graph:=metrics", "world");
    assert_eq!(
        plain.topic_name("/formation", "/formation/graph"),
        "/formation/metrics"
    );
    assert_eq!(
        plain.topic_name("/formation", "/formation/status"),
        "/formation/status"
    );
    // To the root namespace.
    let (_, root) = node("w --ros-args -r __ns:=/", "world");
    assert_eq!(root.topic_name("/formation", "/formation/graph"), "/graph");
}

#[test]
fn parameters_become_flags_before_the_users_own() {
    let cmd = command();
    let (app, ros) = node(
        "world_node run --scenario s.toml --t-final 9 --ros-args -p t_final:=5 \
         -p no_respawn:=true -p ids:=[1,2]",
        "world",
    );
    let params = ros.params_for("/formation/world").unwrap();
    let argv = with_params(&cmd, &app, &params).unwrap();
    assert_eq!(
        argv,
        [
            "world_node",
            "run",
            "--t-final",
            "5",
            "--no-respawn",
            "--ids",
            "1",
            "--ids",
            "2",
            "--scenario",
            "s.toml",
            "--t-final",
            "9"
        ]
    );
    // The user's --t-final 9 wins (the last one), the switch is set, the list appended.
    let m = cmd.try_get_matches_from(&argv).unwrap();
    let run = m.subcommand_matches("run").unwrap();
    assert_eq!(run.get_one::<String>("t_final").unwrap(), "9");
    assert!(run.get_flag("no_respawn"));
    let ids: Vec<&String> = run.get_many("ids").unwrap().collect();
    assert_eq!(ids, ["1", "2"]);
}

#[test]
fn an_unknown_or_mistyped_parameter_is_refused_naming_it() {
    let cmd = command();
    let app: Vec<String> = ["world_node", "run"].map(String::from).to_vec();
    let unknown = [("t_finale".to_string(), Value::Text("5".into()))];
    let e = with_params(&cmd, &app, &unknown).unwrap_err();
    assert_eq!(e.flag, "-p t_finale");
    assert!(
        e.reason.contains("run has no such parameter"),
        "{}",
        e.reason
    );
    assert!(e.reason.contains("t_final"), "{}", e.reason);
    let switch = [("no_respawn".to_string(), Value::Text("yes".into()))];
    let e = with_params(&cmd, &app, &switch).unwrap_err();
    assert!(e.reason.contains("true or false"), "{}", e.reason);
}

#[test]
fn a_params_file_applies_by_fully_qualified_node_name_and_p_overrides_it() {
    let dir = std::env::temp_dir().join(format!("ros_args_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("params.yaml");
    std::fs::write(
        &file,
        "/**:\n  ros__parameters:\n    t_final: 7.5\n\
         /formation/world:\n  ros__parameters:\n    no_respawn: true\n\
         world:\n  ros__parameters:\n    ids: [3]\n\
         /formation/certifier:\n  ros__parameters:\n    scenario: other.toml\n",
    )
    .unwrap();
    let text = format!(
        "world_node run --ros-args --params-file {} -p t_final:=2",
        file.display()
    );
    let (_, ros) = node(&text, "world");
    let params = ros.params_for("/formation/world").unwrap();
    // `world:` is `/world` (fully qualified), not this node; `-p` comes last.
    assert_eq!(
        params,
        [
            ("t_final".to_string(), Value::Text("7.5".into())),
            ("no_respawn".to_string(), Value::Bool(true)),
            ("t_final".to_string(), Value::Text("2".into())),
        ]
    );
    let (_, missing) = node("w --ros-args --params-file /nonexistent.yaml", "world");
    let e = missing.params_for("/formation/world").unwrap_err();
    assert_eq!(e.flag, "--params-file");
    assert!(e.reason.contains("/nonexistent.yaml"), "{}", e.reason);
    std::fs::write(&file, "world: [1, 2]\n").unwrap();
    let e = ros.params_for("/formation/world").unwrap_err();
    assert!(e.reason.contains("world"), "{}", e.reason);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_parameter_names_are_the_long_flags() {
    let cmd = command();
    let run = cmd.find_subcommand("run").unwrap();
    assert_eq!(
        parameter_names(run),
        ["scenario", "t_final", "no_respawn", "ids"]
    );
}

#[test]
fn the_effective_parameters_are_the_flags_values_by_type() {
    let cmd = command();
    let m = cmd
        .clone()
        .try_get_matches_from([
            "world_node",
            "run",
            "--scenario",
            "s.toml",
            "--t-final",
            "2.5",
            "--ids",
            "1",
            "--ids",
            "2",
        ])
        .unwrap();
    assert_eq!(
        effective_parameters(&cmd, &m),
        [
            ("scenario".to_string(), Param::String("s.toml".into())),
            ("t_final".to_string(), Param::Double(2.5)),
            ("no_respawn".to_string(), Param::Bool(false)),
            (
                "ids".to_string(),
                Param::StringArray(vec!["1".into(), "2".into()])
            ),
        ]
    );
}
