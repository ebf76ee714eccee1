//! Supervision: no node outlives its supervisor, and a signal to the process the user
//! started stops the run cleanly, in every mode.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::*;

/// `launch_scripts/SCRIPT ARGS --no-build --scenario scenarios/example2.toml --out OUT`,
/// started with its output captured, and SIGINT at its default disposition, as a terminal's
/// foreground job has it: a test run started in the background of a non-interactive shell
/// (`cargo test &`) inherits SIGINT ignored, and bash can neither trap nor reset a signal
/// ignored at its start, so the Ctrl-C cases would test the harness, not the launch.
fn start_on_example2(script: &str, args: &[&str], out: &std::path::Path) -> std::process::Child {
    on_example2(script, args, out)
        .spawn()
        .unwrap_or_else(|e| panic!("start {script}: {e}"))
}

/// The command of [`start_on_example2`].
fn on_example2(script: &str, args: &[&str], out: &std::path::Path) -> Command {
    let mut command = Command::new("env");
    command
        .arg("--default-signal=INT")
        .arg(root().join("launch_scripts").join(script))
        .args(args)
        .arg("--no-build")
        .arg("--scenario")
        .arg(root().join("scenarios/example2.toml"))
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    command
}

/// No node outlives its supervisor: launch.sh SIGKILLed mid-run (an OOM kill, a stray
/// signal) cannot stop its nodes itself, but each node asked the kernel for SIGTERM at its
/// parent's death (PR_SET_PDEATHSIG), so within 2 s none is left, and the world, ending as
/// on any SIGTERM, leaves a whole summary.json.
#[test]
fn a_killed_supervisor_leaves_no_node_behind() {
    let _machine = whole_machine();
    let fault = r#"
grown_past 200000
kill -KILL $L && echo killed >"$O.killed"
me=$(readlink /proc/self/ns/net)
nodes() {
  for p in $(pgrep -x agent_node; pgrep -x world_node; pgrep -x certifier_node); do
    s="$(awk '{ print $3 }' "/proc/$p/stat" 2>/dev/null)"
    [[ -n "$s" && "$s" != Z && "$(readlink /proc/$p/ns/net 2>/dev/null)" == "$me" ]] && echo "$p"
  done
}
for i in $(seq 1 40); do [[ -z "$(nodes)" ]] && break; sleep 0.05; done
nodes >"$O.after2s"
for i in $(seq 1 200); do [[ -z "$(nodes)" ]] && break; sleep 0.05; done
"#;
    let r = launch_with_fault(
        "supervisor_killed",
        "--t-final 600",
        fault,
        Duration::from_secs(120),
    );
    assert_eq!(r.rc, "137", "{}", r.ctx);
    let summary = assert_none_left_after_2s(&r);
    assert!(
        summary["stop_reason"]
            .as_str()
            .is_some_and(|s| s.contains("signal")),
        "{summary}"
    );
}

/// SIGTERM and SIGINT to the pid the user started (`launch.sh` with `mode`, which execs into
/// netns.sh and, inside the namespace, the supervisor formation_launch) stop the run cleanly:
/// the code of the signal, processes.json and report.txt written, summary.json whole.
fn a_signal_stops_the_run_cleanly(mode: &[&str], tag: &str) {
    ensure_built();
    require_root();
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let out = out_dir(&format!("{tag}_sig{signal}"));
        let args = [mode, &["--t-final", "600"]].concat();
        let child = start_on_example2("launch.sh", &args, &out);
        let trajectory = out.join("trajectory.csv");
        let until = Instant::now() + Duration::from_secs(90);
        while std::fs::metadata(&trajectory).map_or(0, |m| m.len()) < 200_000 {
            assert!(Instant::now() < until, "the run did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        let pid = child.id().to_string();
        assert!(Command::new("kill")
            .args([&format!("-{signal}"), &pid])
            .status()
            .unwrap()
            .success());
        let o = wait_with_timeout(child, Duration::from_secs(60), "launch.sh after a signal");
        let ctx = format!(
            "{mode:?}\nstdout:\n{}\nstderr:\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(o.status.code(), Some(code), "SIG{signal}\n{ctx}");
        let procs = read_json(&out.join("processes.json"));
        assert_eq!(procs["exit_code"], code, "{procs}");
        assert!(out.join("report.txt").exists(), "{ctx}");
        let summary = read_json(&out.join("summary.json"));
        assert_eq!(summary["completed"], false, "{summary}");
        assert!(!out.join("netns.pid").exists(), "netns.pid left behind");
    }
}

#[test]
fn a_signal_to_an_isolated_launch_stops_it_cleanly() {
    let _machine = whole_machine();
    a_signal_stops_the_run_cleanly(&["--isolated"], "isolated");
}

#[test]
fn a_signal_to_a_launch_with_hosts_stops_it_cleanly() {
    let _machine = whole_machine();
    a_signal_stops_the_run_cleanly(&["--hosts"], "hosts");
}

#[test]
fn a_signal_to_a_secure_launch_stops_it_cleanly() {
    let _machine = whole_machine();
    a_signal_stops_the_run_cleanly(&["--isolated", "--secure"], "secure");
}

/// SIGKILL of the supervisor itself (formation_launch, inside the run's namespace, where an
/// OOM kill or a stray signal would hit it) in `mode`: its children, the nodes (in hosts of
/// their own with --hosts), asked the kernel for SIGTERM at its death, so within 2 s none is
/// left, and the world, ending as on any SIGTERM, leaves a whole summary.json.
fn a_killed_supervisor_in_a_mode_leaves_no_node_behind(mode: &str, tag: &str) {
    let fault = r#"
grown_past 200000
S=$(pgrep -f -- "formation_launch $O/plan.json")
kids=$(pgrep -P "$S" | tr '\n' ' ')
echo "$kids" >"$O.kids"
kill -KILL $S && echo killed >"$O.killed"
running() { local s; s="$(awk '{ print $3 }' "/proc/$1/stat" 2>/dev/null)"; [[ -n "$s" && "$s" != Z ]]; }
left() { for p in $kids; do running $p && echo $p; done; }
for i in $(seq 1 40); do [[ -z "$(left)" ]] && break; sleep 0.05; done
left >"$O.after2s"
for i in $(seq 1 200); do [[ -z "$(left)" ]] && break; sleep 0.05; done
"#;
    let r = launch_with_fault(
        tag,
        &format!("{mode} --t-final 600"),
        fault,
        Duration::from_secs(180),
    );
    let kids = r.marker("kids").unwrap_or_default();
    assert!(
        kids.split_whitespace().count() >= 8,
        "the supervisor's children: {kids}\n{}",
        r.ctx
    );
    assert_none_left_after_2s(&r);
}

/// The supervisor was SIGKILLed, no node process was left 2 s later (nor at the end), and the
/// world's summary.json is whole, of an incomplete run; returns it.
fn assert_none_left_after_2s(r: &FaultRun) -> serde_json::Value {
    assert!(r.marker("killed").is_some(), "not killed\n{}", r.ctx);
    assert_eq!(
        r.marker("after2s").as_deref(),
        Some(""),
        "node processes 2 s after the supervisor's SIGKILL\n{}",
        r.ctx
    );
    r.assert_nothing_left();
    let summary = read_json(&r.out.join("summary.json"));
    assert_eq!(summary["completed"], false, "{summary}");
    summary
}

#[test]
fn a_killed_supervisor_with_hosts_leaves_no_node_behind() {
    let _machine = whole_machine();
    a_killed_supervisor_in_a_mode_leaves_no_node_behind("--hosts", "supervisor_killed_hosts");
}

#[test]
fn a_killed_secure_supervisor_leaves_no_node_behind() {
    let _machine = whole_machine();
    a_killed_supervisor_in_a_mode_leaves_no_node_behind(
        "--isolated --secure",
        "supervisor_killed_secure",
    );
}

/// The chaos harness's short schedule: Example 2 in lockstep to t = 300 (30,000 steps) under
/// four faults drawn from seed 1 (`launch_scripts/chaos.sh`): the run passes its own checks
/// (exit 0, trajectory.csv equal to simulate byte for byte, no node left, memory and file
/// descriptors flat), and chaos.json lists what was done.
#[test]
fn a_short_chaos_schedule_passes() {
    let _machine = whole_machine();
    ensure_built();
    require_root();
    let out = out_dir("chaos_seed1");
    let args = ["--seed", "1", "--faults", "4", "--t-final", "300"];
    let child = start_on_example2("chaos.sh", &args, &out);
    let o = wait_with_timeout(child, Duration::from_secs(300), "chaos.sh");
    let ctx = format!(
        "stderr:\n{}\nlaunch:\n{}",
        String::from_utf8_lossy(&o.stderr),
        tail(
            &std::fs::read_to_string(out.join("chaos.launch.log")).unwrap_or_default(),
            30
        )
    );
    let report = read_json(&out.join("chaos.json"));
    assert_eq!(report["passed"], true, "{ctx}");
    assert_eq!(o.status.code(), Some(0), "{ctx}");
    assert_eq!(report["exit_code"], 0, "{ctx}");
    assert_eq!(report["equal_to_simulate"], true, "{ctx}");
    assert_eq!(report["orphans"].as_array().map(Vec::len), Some(0), "{ctx}");
    let faults = report["faults"].as_array().expect("faults");
    assert_eq!(faults.len(), 4, "{report}");
    assert!(
        report["samples"].as_array().is_some_and(|s| !s.is_empty()),
        "no memory samples"
    );
}

/// chaos.sh stopped from outside stops injecting, shuts the run down as launch.sh does on the
/// signal and still writes chaos.json: interrupted, not passed, launch.sh's code, and no node
/// left. SIGTERM to its pid (a timeout), and Ctrl-C: SIGINT to its whole process group, its
/// own subshells and launch.sh among them.
#[test]
fn an_interrupted_chaos_run_still_reports() {
    let _machine = whole_machine();
    ensure_built();
    require_root();
    for (signal, group, code) in [("TERM", false, 143), ("INT", true, 130)] {
        let out = out_dir(&format!("chaos_interrupted_{signal}"));
        let args = ["--seed", "2", "--faults", "100", "--t-final", "600"];
        let child = start_chaos_in_own_group(&args, &out);
        // Mid-schedule: once its first fault is done.
        let faults = out.join("chaos.faults");
        let until = Instant::now() + Duration::from_secs(120);
        while std::fs::metadata(&faults).map_or(0, |m| m.len()) == 0 {
            assert!(Instant::now() < until, "no fault was injected");
            std::thread::sleep(Duration::from_millis(50));
        }
        let target = if group {
            format!("-{}", child.id())
        } else {
            child.id().to_string()
        };
        assert!(Command::new("kill")
            .args([&format!("-{signal}"), "--", &target])
            .status()
            .unwrap()
            .success());
        let o = wait_with_timeout(child, Duration::from_secs(120), "chaos.sh after a signal");
        let ctx = format!(
            "SIG{signal}\nstderr:\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(o.status.code(), Some(1), "{ctx}");
        let report = read_json(&out.join("chaos.json"));
        assert_eq!(report["interrupted"], true, "{ctx}");
        assert_eq!(report["passed"], false, "{ctx}");
        assert_eq!(report["exit_code"], code, "{ctx}");
        assert_eq!(report["orphans"].as_array().map(Vec::len), Some(0), "{ctx}");
        let injected = report["faults"].as_array().map_or(0, Vec::len);
        assert!((1..100).contains(&injected), "{injected} faults\n{ctx}");
        assert!(
            !String::from_utf8_lossy(&o.stderr).contains("No such file"),
            "{ctx}"
        );
    }
}

/// chaos.sh on Example 2 as [`start_on_example2`] starts a script, but as the leader of a
/// process group of its own, as a terminal's foreground job is (Ctrl-C signals the group).
fn start_chaos_in_own_group(args: &[&str], out: &std::path::Path) -> std::process::Child {
    use std::os::unix::process::CommandExt;
    on_example2("chaos.sh", args, out)
        .process_group(0)
        .spawn()
        .unwrap_or_else(|e| panic!("start chaos.sh: {e}"))
}
