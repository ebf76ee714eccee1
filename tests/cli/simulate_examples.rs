//! `world_node simulate` on the shipped scenarios, driven as a user would: the binary, its
//! files and its exit status.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

use crate::common::{bin, out_dir, read_json, root, simulate_output as simulate};

fn summary(out: &Path) -> Value {
    read_json(&out.join("summary.json"))
}

/// A run that must complete: its output and its summary.
fn simulate_ok(scenario: &str, out: &Path, extra: &[&str]) -> (Output, Value) {
    let run = simulate(scenario, out, extra);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let s = summary(out);
    (run, s)
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("summary.{key} is not a number: {}", v[key]))
}

fn b(v: &Value, key: &str) -> bool {
    v[key]
        .as_bool()
        .unwrap_or_else(|| panic!("summary.{key} is not a bool: {}", v[key]))
}

fn assert_objectives(s: &Value) {
    assert!(b(s, "completed"), "{s}");
    assert!(
        !b(s, "collision"),
        "collision: min distance {}",
        s["min_distance"]
    );
    assert!(f(s, "min_distance") > f(s, "d_s"));
    assert!(
        b(s, "connected_throughout"),
        "lost connectivity: {}",
        s["min_algebraic_connectivity"]
    );
    assert!(
        b(s, "formation_edges_kept"),
        "formation edge broke: {}",
        s["first_formation_break"]
    );
    assert!(
        f(s, "final_formation_error") < 1e-3,
        "formation error {}",
        s["final_formation_error"]
    );
    assert!(
        f(s, "final_velocity_disagreement") < 1e-3,
        "velocity spread {}",
        s["final_velocity_disagreement"]
    );
    // The energy W of (17) stays below mu (the argument of Theorem 2).
    assert!(f(s, "lyapunov_max") < f(s, "mu1").min(f(s, "mu2")));
}

#[test]
fn example2_reaches_the_formation_without_collision_or_disconnection() {
    let out = out_dir("example2");
    let (run, s) = simulate_ok("scenarios/example2.toml", &out, &[]);
    assert_objectives(&s);
    assert_eq!(s["steps"], 6000);
    assert_eq!(s["theta"], serde_json::json!([0.5, 0.3]));
    // Every step recorded: a header, 6000 step rows and the final state.
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap().split(',').count(), 1 + 6 * 3 * 2);
    assert_eq!(lines.count(), 6001);
    let report = String::from_utf8_lossy(&run.stdout);
    assert!(report.contains("no collision           yes"), "{report}");
    // The figures of the run.
    let plot = Command::new(bin("world_node"))
        .arg("plot")
        .arg("--run")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    for figure in [
        "snapshots",
        "trajectories",
        "min_distance",
        "velocity_disagreement",
        "algebraic_connectivity",
        "input_norms",
        "lyapunov",
    ] {
        let svg = std::fs::read_to_string(out.join(format!("{figure}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("example2"),
            "{figure}"
        );
        let png = std::fs::read(out.join(format!("{figure}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "{figure}.png");
    }
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("snapshots.svg"), "{page}");
}

#[test]
fn plot_refuses_bad_snapshot_times_and_a_folder_without_the_records_with_exit_2() {
    let out = out_dir("plot_refusals");
    simulate_ok("scenarios/example2.toml", &out, &["--t-final", "1"]);
    let plot = |args: &[&str]| {
        Command::new(bin("world_node"))
            .arg("plot")
            .args(args)
            .output()
            .unwrap()
    };
    let run = out.to_str().unwrap();
    let bad = plot(&["--run", run, "--snapshot-times", "0,abc"]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.starts_with("error: --snapshot-times: 'abc' is not a number"),
        "{err}"
    );
    let late = plot(&["--run", run, "--snapshot-times", "0,5"]);
    assert_eq!(late.status.code(), Some(2));
    assert!(
        !out.join("report.html").exists(),
        "nothing written on bad input"
    );
    let empty = out_dir("plot_refusals_empty");
    std::fs::create_dir_all(&empty).unwrap();
    let missing = plot(&["--run", empty.to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        err.starts_with("error: --run: ") && err.contains("summary.json"),
        "{err}"
    );
    let ok = plot(&["--run", run, "--snapshot-times", "0,0.5,1"]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
}

#[test]
fn example3_fifty_agents_reach_the_circle() {
    let out = out_dir("example3");
    let (_, s) = simulate_ok("scenarios/example3.toml", &out, &[]);
    assert_objectives(&s);
    assert_eq!(s["n_agents"], 50);
    assert_eq!(f(&s, "t_final"), 800.0);
}

/// At theta = (-0.894, -0.447) the printed G35 = 2 t1 + t2 = -2.235 < 0: the initial
/// weighted graph is not connected (restricted eigenvalue about -2.57 < 0, the certifier's
/// witness). What we observe: the connectivity barrier (13) on the formation edges does
/// not depend on G, so edge 3-5 is kept anyway; as the agents close in, new edges of
/// weight 1 appear and the Laplacian becomes positive definite, and this run happens to
/// converge. Connectivity in the sense of Problem 1 (lambda_2 > 0) fails at t0, which is
/// exactly what the certificate exists to prevent: nothing guarantees this outcome.
#[test]
fn printed_example2_at_the_witness_starts_disconnected() {
    let out = out_dir("example2_printed_witness");
    let run = simulate(
        "scenarios/example2_printed.toml",
        &out,
        &["--theta=-0.894,-0.447"],
    );
    // Completed, but an objective failed: exit 7, and the report says what and when.
    assert_eq!(
        run.status.code(),
        Some(i32::from(formation_core::Exit::Violated.code())),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let printed = String::from_utf8_lossy(&run.stdout);
    assert!(
        printed.contains("VIOLATED: connectivity lost at t = 0.000"),
        "{printed}"
    );
    let s = summary(&out);
    assert!(!b(&s, "connected_throughout"));
    assert_eq!(s["first_disconnection_time"], 0.0);
    let lambda = f(&s, "min_algebraic_connectivity");
    assert!(
        (-2.6..-2.5).contains(&lambda),
        "restricted eigenvalue {lambda}"
    );
    assert_eq!(f(&s, "min_algebraic_connectivity_time"), 0.0);
    assert!(s["edges_added"].as_u64().unwrap() > 0);
    // Observed, not guaranteed: the formation is still reached and nothing collides.
    assert!(!b(&s, "collision"));
    assert!(b(&s, "formation_edges_kept"));
    assert!(f(&s, "final_formation_error") < 1e-3);
}

#[test]
fn realised_theta_outside_omega_is_refused_with_exit_2() {
    let out = out_dir("bad_theta");
    let run = simulate("scenarios/example2.toml", &out, &["--theta", "0.9,0.9"]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("--theta") && err.contains("outside Omega"),
        "{err}"
    );
    assert!(!out.join("summary.json").exists(), "nothing half-started");
    let run = simulate("scenarios/example2.toml", &out, &["--theta", "0.1"]);
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("expected 2 values"));
}

#[test]
fn an_invalid_scenario_file_is_refused_with_exit_2() {
    let dir = out_dir("bad_scenario");
    let path = dir.join("bad.toml");
    let text = std::fs::read_to_string(root().join("scenarios/example2.toml"))
        .unwrap()
        .replace("r_s = 8.0", "r_s = -1.0");
    std::fs::write(&path, text).unwrap();
    let run = simulate(path.to_str().unwrap(), &dir.join("out"), &[]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("error: model.r_s: must be a positive number"),
        "{err}"
    );
    assert!(!dir.join("out").exists());
    let run = simulate("scenarios/example2.toml", &dir.join("out"), &["--dt=-1"]);
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("--dt"));
}

/// Issue 14: the 50-agent ring over 400 s at dt = 0.001 wrote 2.4 GB of trajectory.csv when the
/// scenario gave no `record_every`. The bounded default (100 rows per simulated second, fewer
/// under a 64 MB cap) keeps it well under 100 MB and says so in summary.json.
#[test]
fn a_long_fine_run_without_a_rate_writes_a_bounded_trajectory() {
    let out = out_dir("bounded_trajectory");
    let text = std::fs::read_to_string(root().join("scenarios/example3.toml")).expect("example3");
    let unrated: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("record_every"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(unrated, text, "example3.toml sets record_every");
    let scenario = out.join("ring50_unrated.toml");
    std::fs::write(&scenario, unrated).expect("write the scenario");
    let scenario = scenario.to_string_lossy().into_owned();
    let (_, s) = simulate_ok(&scenario, &out, &["--dt", "0.001", "--t-final", "400"]);
    assert_eq!(s["steps"], 400_000, "{s}");
    assert_eq!(s["record_every_source"], "default_cap", "{s}");
    let every = s["record_every"].as_u64().expect("record_every");
    let bytes = std::fs::metadata(out.join("trajectory.csv"))
        .expect("trajectory.csv")
        .len();
    assert!(bytes < 100_000_000, "{bytes} bytes");
    // One header, a row every `every` steps from step 0, and the last step's.
    let rows = std::fs::read_to_string(out.join("trajectory.csv"))
        .expect("read trajectory.csv")
        .lines()
        .count() as u64;
    let last = u64::from(400_000 % every != 0);
    assert_eq!(rows, 1 + (400_000 / every + 1) + last, "{every}");
    // Example 2 (dt = 0.01, no record_every) still records every step.
    let (_, s2) = simulate_ok(
        "scenarios/example2.toml",
        &out_dir("bounded_trajectory_example2"),
        &["--t-final", "1"],
    );
    assert_eq!(s2["record_every"], 1, "{s2}");
    assert_eq!(s2["record_every_source"], "default_rate", "{s2}");
}

/// Failing to write is an output failure: `simulate` on a full disk (a 256 KiB tmpfs, in a
/// mount namespace of its own) exits 1 naming the file and the reason, leaves no summary.json
/// at all rather than an empty or partial one, and trajectory.csv ends with a whole row.
#[test]
fn a_full_disk_is_an_output_failure_with_whole_files() {
    crate::common::require_root();
    crate::common::ensure_built();
    let keep = out_dir("full_disk");
    let script = format!(
        r#"
set -u
D=$(mktemp -d)
mount -t tmpfs -o size=256k tmpfs "$D"
'{bin}' simulate --scenario '{scenario}' --out "$D/out" --t-final 30 >"{keep}/stdout" 2>"{keep}/stderr"
echo $? >"{keep}/rc"
ls "$D/out" >"{keep}/files"
tail -c 1 "$D/out/trajectory.csv" | od -An -c | tr -d ' ' >"{keep}/last_char"
[[ -e "$D/out/summary.json" ]] && cp "$D/out/summary.json" "{keep}/summary.json"
umount "$D"; rmdir "$D"
"#,
        bin = bin("world_node").display(),
        scenario = root().join("scenarios/example2.toml").display(),
        keep = keep.display(),
    );
    let o = Command::new("unshare")
        .args(["--mount", "--propagation", "private", "bash", "-c", &script])
        .output()
        .expect("unshare --mount");
    assert!(o.status.success(), "{o:?}");
    let read = |f: &str| std::fs::read_to_string(keep.join(f)).unwrap_or_default();
    assert_eq!(read("rc").trim(), "1", "stderr: {}", read("stderr"));
    let err = read("stderr");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(err.contains(".csv"), "the error names the file: {err}");
    assert!(
        !read("files").contains("summary.json.tmp"),
        "{}",
        read("files")
    );
    assert_eq!(
        read("last_char").trim(),
        "\\n",
        "trajectory.csv ends mid-row"
    );
    if keep.join("summary.json").exists() {
        read_json(&keep.join("summary.json"));
    }
}
