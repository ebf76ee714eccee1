//! The robust margin live (`launch.sh --margin`): the world publishes every edge event on
//! `/formation/edge_events`, the certifier follows them after its verdict and re-certifies
//! the current uncertain graph beside the team (`certifier_node run --margin`). In lockstep
//! its series equals `world_node simulate --margin`'s, row for row (every column but the
//! compute time) and link for link, and the run still equals `simulate` bit for bit.

use std::time::Duration;

use crate::common::*;

const T_FINAL: &str = "20";

/// margin.csv without its last column (compute_seconds, the one measured figure).
fn without_compute_time(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string())
        .collect()
}

#[test]
fn lockstep_margin_series_equals_simulate() {
    let out = out_dir("margin_lockstep");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--margin", "--t-final", T_FINAL],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_equals_simulate(&out, "margin_lockstep_simulate", &["--t-final", T_FINAL]);
    let sim = out_dir("margin_lockstep_simulate_margin");
    simulate(
        "scenarios/example2.toml",
        &sim,
        &["--t-final", T_FINAL, "--margin"],
    );
    let read = |dir: &std::path::Path, name: &str| {
        std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let (ours, theirs) = (read(&out, "margin.csv"), read(&sim, "margin.csv"));
    let rows = without_compute_time(&ours);
    assert_eq!(rows, without_compute_time(&theirs), "margin.csv");
    // G(t0, theta) and Example 2's edge events to t = 20 (10 of them).
    assert!(rows.len() >= 1 + 1 + 5, "{ours}");
    assert_eq!(
        read(&out, "critical_links.csv"),
        read(&sim, "critical_links.csv"),
        "critical_links.csv"
    );
    // Each row was published on /formation/margin with its lag, and the certifier waited for
    // the world's last edge event before leaving (no warning that it did not come).
    let log = l.log("certifier");
    assert_eq!(
        log.matches("robust margin at step").count(),
        rows.len() - 1,
        "{log}"
    );
    assert!(!log.contains("did not come"), "{log}");
    assert!(!log.contains("not proven positive"), "{log}");
}

/// The printed Example 2 (refuted: lambda_2 <= 0 somewhere in Omega) run anyway with
/// `--allow-uncertified --margin`: the certifier follows the run after its refutation and its
/// series equals `simulate --margin`'s (negative until edges are added). The world reads the
/// margins as they come, beside the run (it never waits for them): each negative one it read
/// is a warning in its log, and its summary's `robust_margin_*` fields come from them. The horizon (3,000 steps, about 3 s) leaves the certifier time for many
/// margins (about 0.1 s each) before the world's end.
#[test]
fn an_uncertified_run_has_its_margins_flagged_by_the_world() {
    const T: &str = "30";
    let out = out_dir("margin_uncertified");
    let l = launch(
        "scenarios/example2_printed.toml",
        &out,
        &["--margin", "--allow-uncertified", "--t-final", T],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    let sim = out_dir("margin_uncertified_simulate");
    let reference = simulate(
        "scenarios/example2_printed.toml",
        &sim,
        &["--t-final", T, "--margin"],
    );
    assert_eq!(reference["robust_margin_not_positive"], true);
    let rows = std::fs::read_to_string(out.join("margin.csv")).expect("margin.csv");
    let theirs = std::fs::read_to_string(sim.join("margin.csv")).expect("simulate's");
    assert_eq!(without_compute_time(&rows), without_compute_time(&theirs));
    // The rows the world warned about, by step, and their bounds.
    let lower_at = lower_by_step(&rows);
    // Negative until edges are added (the margin turns positive about 1 s in).
    assert!(lower_at[&0] < 0.0, "{rows}");
    let world = l.log("world");
    let warned: Vec<(u64, f64)> = world
        .lines()
        .filter_map(|line| {
            let rest = line.split("of the graph of step ").nth(1)?;
            let step: u64 = rest.split(' ').next()?.parse().ok()?;
            Some((
                step,
                *lower_at
                    .get(&step)
                    .expect("a warning for a row of margin.csv"),
            ))
        })
        .collect();
    assert!(warned.iter().all(|w| w.1 <= 0.0), "{warned:?}");
    assert_eq!(
        warned.first().map(|w| w.0),
        Some(0),
        "the first margin:\n{world}"
    );
    let summary = l.json("summary.json");
    assert_eq!(summary["robust_margin_not_positive"], true, "{summary}");
    // G(t0, theta)'s is the run's smallest margin, and the world read it.
    let min = lower_at.values().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(min, lower_at[&0]);
    assert_eq!(
        summary["robust_margin_min"].as_f64(),
        Some(min),
        "{summary}"
    );
    assert_eq!(reference["robust_margin_min"].as_f64(), Some(min));
}

/// The world SIGKILLed amid Example 2's edge events (steps 30-160; killed past about step 70)
/// resumes from its checkpoint (every 10 steps), replays the steps since and publishes their
/// edge events again: the certifier skips what it has followed, and the series still equals
/// `simulate --margin`'s, 11,900 steps past the fault (past RustDDS's 8,192 samples a writer
/// and the killed participant's 3 s lease).
#[test]
fn a_world_restart_leaves_the_margin_series_equal_to_simulate() {
    const T: &str = "120";
    let kill = r#"grown_past 60000
pkill -KILL -P $L -f -- "world_node run --scenario" && echo killed >"$O.killed""#;
    let r = launch_with_fault(
        "margin_world_killed",
        &format!("--margin --t-final {T}"),
        kill,
        Duration::from_secs(300),
    );
    r.assert_one_restart_after_sigkill("world");
    assert_equals_simulate(&r.out, "margin_world_killed_simulate", &["--t-final", T]);
    assert_margin_equals_simulate(&r.out, "margin_world_killed_simulate_margin", T);
}

/// rclpy (the Jazzy wheels) decodes `/formation/margin` during a run, and the world's
/// markers highlight the critical links the certifier named: two readers join about 2,400
/// steps in, long after Example 2's last edge event (step 160) and its margin. The latched
/// margin equals margin.csv's last row; the markers of that moment draw its three weakest
/// links (`critical` id 1; the graph has no bridge left: id 0 is deleted).
#[test]
fn rclpy_reads_the_margins_and_the_markers_highlight_the_critical_links() {
    let Some(py) = venv_python() else { return };
    let echo = format!(
        r#"grown_past 2000000
readers=""
for topic in margin markers; do
  {py} "$ROOT/launch_scripts/inspect.py" --timeout 60 echo /formation/$topic -n 1 --json >"$O.$topic.json" 2>"$O.$topic.err" &
  readers="$readers $!"
done
wait $readers"#,
        py = py.display()
    );
    let r = launch_with_fault(
        "margin_rclpy",
        "--margin --t-final 120",
        &echo,
        Duration::from_secs(300),
    );
    assert_eq!(r.rc, "0", "{}", r.ctx);
    let read = |topic: &str| -> serde_json::Value {
        let base = format!("{}.{topic}", r.out.display());
        let text = std::fs::read_to_string(format!("{base}.json")).unwrap_or_default();
        let err = std::fs::read_to_string(format!("{base}.err")).unwrap_or_default();
        let got: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{topic}: {e}: {text}\n{err}"));
        let messages = got["messages"].as_array().expect("messages");
        assert_eq!(messages.len(), 1, "{got}\n{err}");
        messages[0].clone()
    };
    let rows = std::fs::read_to_string(r.out.join("margin.csv")).expect("margin.csv");
    let lower_at = lower_by_step(&rows);
    let (&last_step, &last_lower) = lower_at.last_key_value().expect("a row");
    let m = read("margin");
    assert_eq!(m["step"].as_u64(), Some(last_step), "{m}");
    assert_eq!(m["lower"].as_f64(), Some(last_lower), "{m}");
    assert_eq!(
        (&m["certified"], &m["method"]),
        (&true.into(), &"cells".into())
    );
    assert_eq!(m["bridge_i"], serde_json::json!([]), "{m}");
    assert_eq!(m["critical_i"].as_array().map(Vec::len), Some(3), "{m}");
    let array = read("markers");
    let critical = |id: u64| {
        array["markers"]
            .as_array()
            .expect("markers")
            .iter()
            .find(|k| k["ns"] == "critical" && k["id"].as_u64() == Some(id))
            .unwrap_or_else(|| panic!("no critical/{id}: {array}"))
            .clone()
    };
    // visualization_msgs/Marker: ADD = 0, DELETE = 2.
    assert_eq!(critical(0)["action"], 2, "no bridge left");
    let weakest = critical(1);
    assert_eq!(weakest["action"], 0);
    assert_eq!(
        weakest["points"].as_array().map(Vec::len),
        Some(6),
        "{weakest}"
    );
}

/// `launch.sh --secure --margin`: the keystore grants the world `/formation/edge_events` and
/// the certifier `/formation/margin`; the secured series equals `simulate --margin`'s and
/// nothing was denied.
#[test]
fn a_secured_runs_margin_series_equals_simulate() {
    const T: &str = "3";
    let _machine = whole_machine();
    let out = out_dir("margin_secure");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--secure", "--margin", "--t-final", T, "--timeout", "120"],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_eq!(l.json("processes.json")["secure"], true);
    assert_equals_simulate(&out, "margin_secure_simulate", &["--t-final", T]);
    assert_margin_equals_simulate(&out, "margin_secure_simulate_margin", T);
    for name in ["world", "certifier"] {
        let log = l.log(name);
        assert!(
            !log.contains("not allowed by security"),
            "{name}:\n{}",
            tail(&log, 20)
        );
    }
}

/// The run's margin.csv equals `simulate --margin`'s on Example 2 to `t_final` (every column
/// but the compute time).
fn assert_margin_equals_simulate(out: &std::path::Path, name: &str, t_final: &str) {
    let sim = out_dir(name);
    simulate(
        "scenarios/example2.toml",
        &sim,
        &["--t-final", t_final, "--margin"],
    );
    let read = |dir: &std::path::Path| {
        without_compute_time(&std::fs::read_to_string(dir.join("margin.csv")).unwrap())
    };
    assert_eq!(read(out), read(&sim));
}

/// margin.csv's certified lower bound of each row, by step.
fn lower_by_step(margin_csv: &str) -> std::collections::BTreeMap<u64, f64> {
    margin_csv
        .lines()
        .skip(1)
        .map(|r| {
            let f: Vec<&str> = r.split(',').collect();
            (f[1].parse().unwrap(), f[2].parse().unwrap())
        })
        .collect()
}
