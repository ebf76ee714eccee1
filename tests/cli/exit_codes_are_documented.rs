//! The exit-code table is one: what `world_node exit-codes` prints (generated from
//! `formation_core::exit`) is the table in the README, and what `launch.sh` evaluates.

use std::process::Command;

fn world_node(args: &[&str]) -> String {
    let out = Command::new(crate::common::bin("world_node"))
        .args(args)
        .output()
        .expect("run world_node");
    assert!(out.status.success(), "{out:?}");
    String::from_utf8(out.stdout).expect("utf-8")
}

#[test]
fn readme_shows_the_generated_table() {
    crate::common::ensure_built();
    let table = world_node(&["exit-codes"]);
    assert_eq!(table, formation_core::exit::markdown_table());
    let readme = std::fs::read_to_string(crate::common::root().join("README.md")).unwrap();
    assert!(
        readme.contains(&table),
        "README.md's exit-code table differs from `world_node exit-codes`:\n{table}"
    );
}

#[test]
fn launch_reads_the_codes_from_the_binary() {
    crate::common::ensure_built();
    let shell = world_node(&["exit-codes", "--shell"]);
    assert_eq!(shell, formation_core::Exit::shell_assignments());
    let launch =
        std::fs::read_to_string(crate::common::root().join("launch_scripts/launch.sh")).unwrap();
    assert!(launch.contains(r#"eval "$("$BIN/world_node" exit-codes --shell)""#));
    assert!(
        launch.contains("$EXIT_BAD_INPUT"),
        "launch.sh does not use EXIT_BAD_INPUT"
    );
    // The supervisor launch.sh execs decides the rest with formation_core's table itself.
    let rules = std::fs::read_to_string(crate::common::root().join("launch/src/rules.rs")).unwrap();
    for name in [
        "Exit::Refuted",
        "Exit::Inconclusive",
        "Exit::Lost",
        "Exit::Timeout",
    ] {
        assert!(
            rules.contains(name),
            "launch/src/rules.rs does not use {name}"
        );
    }
}
