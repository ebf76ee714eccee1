//! `--ros-args` on the command line of a node binary, as `ros2 run` passes them: `-p` and
//! `--params-file` set the binary's flags (the user's own flags win over both, `-p` over a
//! file), and what cannot be used is refused with exit 2, naming it, before anything runs.

use crate::common::{bin, ensure_built, out_dir, read_json, root};

fn world(args: &[&str]) -> std::process::Output {
    ensure_built();
    std::process::Command::new(bin("world_node"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run world_node")
}

/// The run's steps (Example 2's dt is 0.01: t_final 0.5 is 50 steps).
fn steps(out: &std::path::Path) -> u64 {
    read_json(&out.join("summary.json"))["steps"]
        .as_u64()
        .expect("summary.steps")
}

#[test]
fn parameters_and_a_params_file_set_the_flags_and_the_users_flags_win() {
    let out = out_dir("ros_args_params");
    let params = out.join("params.yaml");
    std::fs::write(
        &params,
        "/**:\n  ros__parameters:\n    t_final: 0.7\n    record_every: 2\n\
         /formation/certifier:\n  ros__parameters:\n    t_final: 9.0\n",
    )
    .unwrap();
    let file = params.to_str().unwrap();
    let run = out.join("run");
    let sim = |extra: &[&str]| {
        let mut args = vec!["simulate", "--scenario", "scenarios/example2.toml", "--out"];
        args.push(run.to_str().unwrap());
        args.extend_from_slice(extra);
        let o = world(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    sim(&["--ros-args", "-p", "t_final:=0.5"]);
    assert_eq!(steps(&run), 50);
    // The file's `/**` applies (the certifier's section does not), `-p` wins over it.
    sim(&["--ros-args", "--params-file", file]);
    assert_eq!(steps(&run), 70);
    assert_eq!(read_json(&run.join("summary.json"))["record_every"], 2);
    sim(&["--ros-args", "--params-file", file, "-p", "t_final:=0.4"]);
    assert_eq!(steps(&run), 40);
    // The user's flag wins over both, wherever the ROS section is.
    sim(&["--ros-args", "-p", "t_final:=0.4", "--", "--t-final", "0.3"]);
    assert_eq!(steps(&run), 30);
}

#[test]
fn what_ros_args_cannot_use_is_refused_naming_it() {
    let out = out_dir("ros_args_refused");
    let run = out.join("run");
    let run = run.to_str().unwrap();
    let base = [
        "simulate",
        "--scenario",
        "scenarios/example2.toml",
        "--out",
        run,
    ];
    for (extra, says) in [
        (
            &["--ros-args", "-p", "t_finale:=1"][..],
            "error: -p t_finale: simulate has no such parameter",
        ),
        (&["--ros-args", "-p", "t_final:=[1, {a: 2}]"][..], "t_final"),
        (&["--ros-args", "--bogus"][..], "error: --ros-args: "),
        (&["--ros-args", "-r", "__ns:=team2"][..], "__ns:=team2"),
        (
            &["--ros-args", "--params-file", "/nonexistent/params.yaml"][..],
            "error: --params-file: /nonexistent/params.yaml",
        ),
    ] {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        let o = world(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(says), "{extra:?}: {err}");
        assert!(
            !std::path::Path::new(run).exists(),
            "{extra:?} created {run}"
        );
    }
}
