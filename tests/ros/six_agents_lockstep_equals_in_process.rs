//! The user's integration test: Example 2's 6 agents as 8 processes (certifier, world, one
//! `agent_node` per agent) on localhost, in lockstep, in a network namespace of their own.
//! Asserts the objectives (no collision, connected throughout, formation edges kept,
//! formation reached) and equality with the in-process `world_node simulate` on the same
//! scenario: final states within 1e-12 (in fact bit-identical), and the same trajectory file.

use std::time::Duration;

use crate::common::*;

#[test]
fn six_agents_lockstep_equals_in_process() {
    let out = out_dir("six_agents_lockstep");
    let sim_out = out_dir("six_agents_lockstep_simulate");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--mode", "lockstep"],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());

    // 8 processes, all exited 0; the certificate certified the corrected Example 2.
    let procs = l.json("processes.json");
    assert_eq!(procs["processes"], 8, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    let cert = l.json("certificate_report.json");
    assert_eq!(cert["certified"], true);

    let distributed = l.json("summary.json");
    let context = l.describe();
    assert_safe_and_connected(&distributed, &context);
    let err = distributed["final_formation_error"]
        .as_f64()
        .expect("final_formation_error");
    assert!(
        err < 1e-6,
        "formation not reached: final formation error {err}\n{context}"
    );
    assert_eq!(distributed["steps"], 6000);

    let reference = simulate("scenarios/example2.toml", &sim_out, &[]);
    for key in ["final_positions", "final_velocities"] {
        let d = max_abs_diff(&matrix(&distributed[key]), &matrix(&reference[key]));
        assert!(d <= 1e-12, "{key} differ from world_node simulate by {d:e}");
    }
    for key in [
        "steps",
        "min_distance",
        "edge_events",
        "max_input_norm",
        "final_formation_error",
    ] {
        assert_eq!(
            distributed[key], reference[key],
            "{key} differs from world_node simulate"
        );
    }
    // The records, byte for byte: states and inputs, lambda_2 and W, the edge events.
    for file in ["trajectory.csv", "metrics.csv", "edges.csv"] {
        let a = std::fs::read(out.join(file)).expect("distributed run's file");
        let b = std::fs::read(sim_out.join(file)).expect("simulate's file");
        assert!(a == b, "{file} differs from world_node simulate's");
    }

    // The one-screen report is there and says so.
    let report = std::fs::read_to_string(out.join("report.txt")).expect("report.txt");
    assert!(report.contains("8 processes"), "{report}");
    assert!(report.contains("steps/s"), "{report}");
    // launch.sh draws the run.
    for figure in [
        "snapshots.svg",
        "trajectories.svg",
        "min_distance.svg",
        "velocity_disagreement.svg",
        "algebraic_connectivity.svg",
        "input_norms.svg",
        "lyapunov.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(figure)).expect(figure);
        assert!(svg.starts_with("<svg"), "{figure}");
        assert!(
            out.join(figure.replace(".svg", ".png")).is_file(),
            "{figure}"
        );
    }
    assert!(out.join("report.html").is_file());
    assert!(report.contains("figures"), "{report}");
}
