//! "Nothing below the binaries knows about DDS", for dependencies and not only for code: the
//! node libraries and the message crate do not pull ros2-client, RustDDS or tokio in (only
//! `formation_ros` and the binaries of `formation_nodes` do).

use std::process::Command;

fn normal_dependencies(package: &str) -> String {
    let out = Command::new(env!("CARGO"))
        .args([
            "tree",
            "--offline",
            "-e",
            "normal",
            "--prefix",
            "none",
            "-p",
            package,
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn node_libraries_and_messages_do_not_depend_on_dds() {
    for package in [
        "formation_core",
        "formation_msgs",
        "formation_agent",
        "formation_world",
        "formation_certifier",
        "formation_record",
    ] {
        let tree = normal_dependencies(package);
        for dds in ["ros2-client ", "rustdds ", "tokio "] {
            assert!(
                !tree.lines().any(|l| l.starts_with(dds)),
                "{package} depends on {dds}:\n{tree}"
            );
        }
    }
}

#[test]
fn the_node_shell_does_depend_on_dds() {
    // The check above can fail: the same query finds them where they belong.
    let tree = normal_dependencies("formation_ros");
    assert!(
        tree.lines().any(|l| l.starts_with("ros2-client ")),
        "{tree}"
    );
    assert!(tree.lines().any(|l| l.starts_with("rustdds ")), "{tree}");
}
