//! Helpers of the test suites (`tests/ros/`, `tests/cli/`, `tests/repo/`): they drive
//! `launch_scripts/launch.sh` and the node binaries under `target/release/` as a user would,
//! always inside a network namespace of their own (`--isolated`, `launch_scripts/netns.sh`),
//! and wait on exit codes and files with timeouts, never on sleeps.
#![allow(dead_code)]

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Once, PoisonError, RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

use serde_json::Value;

/// The machine, shared by the tests of a suite: cargo runs two at a time (a test thread a
/// core). Every run a test starts ([`launch`], [`in_netns`]) takes a share of it; a test that
/// needs it whole (real time at its pace, 50 agents, DDS Security's handshakes) holds
/// [`whole_machine`] for its length, so it never runs beside another run.
static MACHINE: RwLock<()> = RwLock::new(());

thread_local! {
    /// This test's thread already holds the machine (whole or a share): a run it starts
    /// must not ask again (a read request behind a waiting writer would never be granted).
    static HOLDS_MACHINE: Cell<bool> = const { Cell::new(false) };
}

/// A hold on [`MACHINE`], released when dropped.
pub struct MachineHold {
    _whole: Option<RwLockWriteGuard<'static, ()>>,
    _share: Option<RwLockReadGuard<'static, ()>>,
    outermost: bool,
}

impl Drop for MachineHold {
    fn drop(&mut self) {
        if self.outermost {
            HOLDS_MACHINE.with(|h| h.set(false));
        }
    }
}

/// Holds the whole machine until dropped: no other test's run goes on meanwhile. (A test
/// that failed poisons the lock; the next one runs all the same.)
pub fn whole_machine() -> MachineHold {
    assert!(
        !HOLDS_MACHINE.with(Cell::get),
        "whole_machine() is taken once, first thing in a test"
    );
    let guard = MACHINE.write().unwrap_or_else(PoisonError::into_inner);
    HOLDS_MACHINE.with(|h| h.set(true));
    MachineHold {
        _whole: Some(guard),
        _share: None,
        outermost: true,
    }
}

/// A share of the machine for one run (nothing more if this thread holds it already).
fn machine_share() -> MachineHold {
    if HOLDS_MACHINE.with(Cell::get) {
        return MachineHold {
            _whole: None,
            _share: None,
            outermost: false,
        };
    }
    let guard = MACHINE.read().unwrap_or_else(PoisonError::into_inner);
    HOLDS_MACHINE.with(|h| h.set(true));
    MachineHold {
        _whole: None,
        _share: Some(guard),
        outermost: true,
    }
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `target/release/NAME`.
pub fn bin(name: &str) -> PathBuf {
    root().join("target").join("release").join(name)
}

/// Example 2 with a negative sensing radius, written to DIR/bad.toml: refused by
/// `world_node info` with `model.r_s: must be a positive number`.
pub fn bad_scenario(dir: &Path) -> PathBuf {
    let path = dir.join("bad.toml");
    let text = std::fs::read_to_string(root().join("scenarios/example2.toml"))
        .unwrap()
        .replace("r_s = 8.0", "r_s = -1.0");
    assert!(text.contains("r_s = -1.0"), "the scenario did change");
    std::fs::write(&path, text).unwrap();
    path
}

/// `cargo build --release -q ARGS` in the repository root; panics naming `what` when it fails.
fn cargo_build(args: &[&str], what: &str) {
    let out = Command::new(env!("CARGO"))
        .args(["build", "--release", "-q"])
        .args(args)
        .current_dir(root())
        .output()
        .expect("run cargo build");
    assert!(
        out.status.success(),
        "cargo build --release of {what} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Builds the node binaries, link_impair and the supervisor formation_launch once per test
/// binary (a no-op when up to date).
pub fn ensure_built() {
    static BUILD: Once = Once::new();
    BUILD.call_once(|| {
        cargo_build(
            &[
                "-p",
                "formation_nodes",
                "-p",
                "formation_netem",
                "-p",
                "formation_launch",
            ],
            "the node binaries",
        )
    });
}

/// `target/release/examples/outsider` (`nodes/examples/outsider.rs`: a participant that
/// forges a certificate or commands, for the security tests), built once per test binary.
pub fn outsider_bin() -> PathBuf {
    static BUILD: Once = Once::new();
    ensure_built();
    BUILD.call_once(|| {
        cargo_build(
            &["-p", "formation_nodes", "--example", "outsider"],
            "the outsider example",
        )
    });
    root().join("target/release/examples/outsider")
}

/// The fully qualified names of the nodes of a launch of Example 2: the world, the certifier
/// and the six agents.
pub fn example2_nodes() -> Vec<String> {
    ["/formation/world", "/formation/certifier"]
        .into_iter()
        .map(String::from)
        .chain((1..=6).map(|i| format!("/formation/agent_{i}")))
        .collect()
}

/// `inspect.py list`'s flags to wait for `nodes` and `topics`.
pub fn list_waits(nodes: &[String], topics: &[&str]) -> String {
    let nodes = nodes.iter().map(|n| format!(" --wait-for {n}"));
    let topics = topics.iter().map(|t| format!(" --wait-for-topic {t}"));
    nodes.chain(topics).collect()
}

/// A DDS Security keystore for `scenario` made (or checked and grown) by
/// `launch_scripts/keystore.sh` in `dir`; what the script said on stderr.
pub fn keystore(dir: &Path, scenario: &str) -> String {
    keystore_with(dir, scenario, &[])
}

/// The RTPS protection of a keystore's governance (`ENCRYPT` or
/// `ENCRYPT_WITH_ORIGIN_AUTHENTICATION`), as `keystore.sh` wrote it.
pub fn rtps_protection(keystore: &Path) -> String {
    let xml =
        std::fs::read_to_string(keystore.join("enclaves/governance.xml")).expect("governance.xml");
    let tag = "<rtps_protection_kind>";
    let from = xml.find(tag).expect("rtps_protection_kind") + tag.len();
    let to = from + xml[from..].find('<').expect("closing tag");
    xml[from..to].to_string()
}

/// [`keystore`] with further arguments (`--revoke NAME`).
pub fn keystore_with(dir: &Path, scenario: &str, args: &[&str]) -> String {
    ensure_built();
    let out = Command::new(root().join("launch_scripts/keystore.sh"))
        .arg(dir)
        .arg(root().join(scenario))
        .args(args)
        .output()
        .expect("keystore.sh");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "keystore.sh {args:?}: {stderr}");
    stderr
}

/// The tests isolate every run in a network namespace, which needs root.
pub fn require_root() {
    let out = Command::new("id").arg("-u").output().expect("id -u");
    let uid = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert_eq!(
        uid, "0",
        "the ROS tests run the system in a network namespace (unshare -n): run them as root"
    );
}

/// A fresh output folder `target/ros-tests/NAME`; the files `NAME.*` beside it (where test
/// scripts leave their markers: `NAME.rc`, `NAME.killed`, ...) are removed too, so that no
/// marker of an earlier run can pass for this run's.
pub fn out_dir(name: &str) -> PathBuf {
    let parent = root().join("target").join("ros-tests");
    let dir = parent.join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let prefix = format!("{name}.");
    for entry in std::fs::read_dir(&parent).into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    std::fs::create_dir_all(&dir).expect("create the test output folder");
    dir
}

/// Waits for `child` up to `timeout`; on expiry sends SIGTERM (launch.sh then stops every
/// process it started), waits 15 s more, then SIGKILL, and panics naming `what`.
pub fn wait_with_timeout(mut child: Child, timeout: Duration, what: &str) -> Output {
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait().expect("wait for the child") {
            Some(_) => return child.wait_with_output().expect("collect output"),
            None if Instant::now() >= deadline => {
                let pid = child.id().to_string();
                let _ = Command::new("kill").args(["-TERM", &pid]).status();
                let grace = Instant::now() + Duration::from_secs(15);
                while child.try_wait().ok().flatten().is_none() && Instant::now() < grace {
                    std::thread::sleep(Duration::from_millis(100));
                }
                let _ = child.kill();
                let out = child.wait_with_output().expect("collect output");
                panic!(
                    "{what} did not finish within {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            None => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// The result of one `launch.sh` run.
pub struct Launch {
    pub code: i32,
    pub out: PathBuf,
    pub stdout: String,
    pub stderr: String,
}

impl Launch {
    pub fn json(&self, file: &str) -> Value {
        read_json(&self.out.join(file))
    }
    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.out.join("logs").join(format!("{name}.log")))
            .unwrap_or_default()
    }
    /// Everything worth seeing when an assertion fails.
    pub fn describe(&self) -> String {
        format!(
            "launch.sh exit {}\nstdout:\n{}\nstderr:\n{}\nworld.log (tail):\n{}",
            self.code,
            self.stdout,
            self.stderr,
            tail(&self.log("world"), 30)
        )
    }
}

pub fn tail(text: &str, lines: usize) -> String {
    let v: Vec<&str> = text.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

/// Runs `launch.sh --isolated --no-build --scenario SCENARIO --out OUT ARGS...`.
pub fn launch(scenario: &str, out: &Path, args: &[&str], timeout: Duration) -> Launch {
    launch_with_env(scenario, out, args, &[], timeout)
}

/// `launch.sh --secure --keystore KEYSTORE --t-final T_FINAL` of `scenario` into `out`, with
/// launch.sh's own timeout at `timeout`.
pub fn launch_secured(
    scenario: &str,
    out: &Path,
    keystore: &Path,
    t_final: &str,
    timeout: Duration,
) -> Launch {
    let seconds = timeout.as_secs().to_string();
    let ks = keystore.to_str().expect("a UTF-8 keystore path");
    let args = [
        "--secure",
        "--keystore",
        ks,
        "--t-final",
        t_final,
        "--timeout",
        &seconds,
    ];
    launch(scenario, out, &args, timeout + Duration::from_secs(300))
}

/// [`launch`] with extra environment variables.
pub fn launch_with_env(
    scenario: &str,
    out: &Path,
    args: &[&str],
    env: &[(&str, &Path)],
    timeout: Duration,
) -> Launch {
    ensure_built();
    require_root();
    let _machine = machine_share();
    let child = Command::new(root().join("launch_scripts/launch.sh"))
        .envs(env.iter().map(|(k, v)| (*k, *v)))
        .arg("--isolated")
        .arg("--no-build")
        .arg("--scenario")
        .arg(root().join(scenario))
        .arg("--out")
        .arg(out)
        .args(args)
        .current_dir(root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start launch.sh");
    let output = wait_with_timeout(child, timeout, "launch.sh");
    Launch {
        code: output.status.code().unwrap_or(-1),
        out: out.to_path_buf(),
        stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
    }
}

/// Runs `bash -c SCRIPT` inside a fresh network namespace (`launch_scripts/netns.sh`), in
/// the repository root, with `ROOT` set.
pub fn in_netns(script: &str, timeout: Duration) -> Output {
    ensure_built();
    require_root();
    let _machine = machine_share();
    let child = Command::new(root().join("launch_scripts/netns.sh"))
        .args(["bash", "-c", script])
        .env("ROOT", root())
        .current_dir(root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start netns.sh");
    wait_with_timeout(child, timeout, "the namespaced script")
}

/// `world_node simulate` as a user runs it: its status and what it printed.
pub fn simulate_output(scenario: &str, out: &Path, extra: &[&str]) -> Output {
    ensure_built();
    Command::new(bin("world_node"))
        .arg("simulate")
        .arg("--scenario")
        .arg(root().join(scenario))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run world_node simulate")
}

/// `world_node simulate` on the same scenario (the in-process reference run).
pub fn simulate(scenario: &str, out: &Path, extra: &[&str]) -> Value {
    let run = simulate_output(scenario, out, extra);
    assert!(
        run.status.success(),
        "world_node simulate failed: {}\n{}",
        run.status,
        String::from_utf8_lossy(&run.stderr)
    );
    read_json(&out.join("summary.json"))
}

pub fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A JSON array of numbers.
pub fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

/// A JSON array of non-negative integers (agent ids).
pub fn ids(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_u64().unwrap_or_else(|| panic!("not an id: {x}")))
        .collect()
}

/// A JSON array of arrays of numbers.
pub fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array").iter().map(numbers).collect()
}

/// Largest |a - b| over two equally shaped matrices.
pub fn max_abs_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len(), "different agent counts");
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| {
            assert_eq!(x.len(), y.len(), "different dimensions");
            x.iter().zip(y).map(|(p, q)| (p - q).abs())
        })
        .fold(0.0, f64::max)
}

/// Asserts the objectives of Problem 1 that hold at any horizon: no collision, connected
/// throughout, every formation edge kept, the run complete.
pub fn assert_safe_and_connected(summary: &Value, context: &str) {
    assert_eq!(
        summary["completed"],
        Value::Bool(true),
        "run incomplete: {}\n{context}",
        summary["stop_reason"]
    );
    assert_eq!(
        summary["collision"],
        Value::Bool(false),
        "collision\n{context}"
    );
    assert_eq!(
        summary["connected_throughout"],
        Value::Bool(true),
        "graph disconnected\n{context}"
    );
    assert_eq!(
        summary["formation_edges_kept"],
        Value::Bool(true),
        "a formation edge broke\n{context}"
    );
    let dmin = summary["min_distance"].as_f64().expect("min_distance");
    let ds = summary["d_s"].as_f64().expect("d_s");
    assert!(dmin > ds, "min distance {dmin} <= d_s {ds}\n{context}");
}

/// Every process exited with `code` (processes.json of launch.sh).
pub fn assert_all_exit(l: &Launch, expect: &[(&str, i64)], default: i64) {
    let p = l.json("processes.json");
    let codes = p["exit_codes"].as_object().expect("exit_codes");
    // Every started process has a code: none recorded would make the loop below vacuous.
    assert!(
        !codes.is_empty() && p["processes"].as_u64() == Some(codes.len() as u64),
        "processes.json lists {} exit codes for {} processes\n{}",
        codes.len(),
        p["processes"],
        l.describe()
    );
    for (name, code) in codes {
        let want = expect
            .iter()
            .find(|(n, _)| n == name)
            .map_or(default, |(_, c)| *c);
        assert_eq!(
            code.as_i64(),
            Some(want),
            "process {name} exited {code}, expected {want}\n{}\n{name}.log (tail):\n{}",
            l.describe(),
            tail(&l.log(name), 40)
        );
    }
}

/// A lockstep or real-time launch of Example 2 with a fault injected beside it: see
/// [`launch_with_fault`].
pub struct FaultRun {
    pub out: PathBuf,
    /// launch.sh's exit code, as the script recorded it ("" when it did not get that far).
    pub rc: String,
    /// Everything worth seeing when an assertion fails.
    pub ctx: String,
}

impl FaultRun {
    /// The marker file `OUT.EXT` the fault script left, if any.
    pub fn marker(&self, ext: &str) -> Option<String> {
        std::fs::read_to_string(format!("{}.{ext}", self.out.display())).ok()
    }

    /// launch.sh restarted exactly one process, `name`, after a SIGKILL (exit 137), and the
    /// run completed: exit 0, every final exit code 0. Returns processes.json.
    pub fn assert_one_restart_after_sigkill(&self, name: &str) -> Value {
        assert!(
            self.marker("killed").is_some(),
            "{name} was not killed\n{}",
            self.ctx
        );
        assert_eq!(self.rc, "0", "{}", self.ctx);
        self.assert_nothing_left();
        let procs = read_json(&self.out.join("processes.json"));
        let restarts = procs["restarts"].as_array().expect("restarts");
        assert_eq!(restarts.len(), 1, "{procs}\n{}", self.ctx);
        assert_eq!(restarts[0]["name"], name, "{procs}");
        assert_eq!(restarts[0]["exit_code"], 137, "{procs}");
        for (process, code) in procs["exit_codes"].as_object().expect("exit_codes") {
            assert_eq!(code, 0, "{process}: {procs}\n{}", self.ctx);
        }
        procs
    }

    /// No node process of the run outlived launch.sh.
    pub fn assert_nothing_left(&self) {
        let left = self.marker("left").expect("the script lists what is left");
        assert_eq!(
            left, "",
            "node processes left after launch.sh
{}",
            self.ctx
        );
    }
}

/// Runs, in a fresh network namespace, `launch.sh --scenario scenarios/example2.toml --out
/// target/ros-tests/NAME LAUNCH_ARGS` in the background and then the bash `fault` beside it.
/// The fault script sees `$O` (the out dir; markers go to `$O.EXT`), `$L` (launch.sh's pid,
/// the parent of every node process) and `grown_past BYTES` (waits, up to 30 s, until
/// trajectory.csv is larger: the run is under way); it must not wait for `$L` itself. Then
/// the script waits for launch.sh and lists the node processes left in the namespace
/// ([`FaultRun::assert_nothing_left`]), and those it named in `$O.watch`.
pub fn launch_with_fault(
    name: &str,
    launch_args: &str,
    fault: &str,
    timeout: Duration,
) -> FaultRun {
    let out = out_dir(name);
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O" \
    {launch_args} >"$O.launch.log" 2>&1 &
L=$!
grown_past() {{
  for i in $(seq 1 600); do
    [[ $(stat -c %s "$O/trajectory.csv" 2>/dev/null || echo 0) -gt $1 ]] && return 0
    sleep 0.05
  done
  return 1
}}
{fault}
wait $L; echo $? >"$O.rc"
# What is left of this run: node processes in this network namespace (there must be none).
me=$(readlink /proc/self/ns/net)
for p in $(pgrep -x agent_node; pgrep -x world_node; pgrep -x certifier_node; pgrep -x recorder_node); do
  [[ "$(readlink /proc/$p/ns/net 2>/dev/null)" == "$me" ]] && echo "$p" >>"$O.left"
done
# Processes the fault script asked to see gone ($O.watch, one pid a line, e.g. link_impair
# handlers in hosts of their own): they end with their parents, so allow them 5 s (a zombie
# waiting for init to reap it has ended).
running() {{ local s; s="$(awk '{{ print $3 }}' "/proc/$1/stat" 2>/dev/null)"; [[ -n "$s" && "$s" != Z ]]; }}
for p in $(cat "$O.watch" 2>/dev/null); do
  for i in $(seq 1 100); do running "$p" || break; sleep 0.05; done
  running "$p" && echo "$p" >>"$O.left"
done
touch "$O.left"
"#,
        out = out.display()
    );
    let o = in_netns(&script, timeout);
    let launch_log =
        std::fs::read_to_string(format!("{}.launch.log", out.display())).unwrap_or_default();
    let ctx = format!(
        "stderr:\n{}\nlaunch.log:\n{launch_log}",
        String::from_utf8_lossy(&o.stderr)
    );
    let rc = std::fs::read_to_string(format!("{}.rc", out.display()))
        .unwrap_or_default()
        .trim()
        .to_string();
    FaultRun { out, rc, ctx }
}

/// The distributed run in `out` equals `world_node simulate` of Example 2 with `extra`: every
/// field of summary.json but the wall time and the rejected commands (which only the
/// distributed world has), and trajectory.csv byte for byte. Returns simulate's summary.
pub fn assert_equals_simulate(out: &Path, sim_name: &str, extra: &[&str]) -> Value {
    assert_equals_simulate_of("scenarios/example2.toml", out, sim_name, extra)
}

/// [`assert_equals_simulate`] for another scenario than Example 2.
pub fn assert_equals_simulate_of(
    scenario: &str,
    out: &Path,
    sim_name: &str,
    extra: &[&str],
) -> Value {
    let sim_out = out_dir(sim_name);
    let reference = simulate(scenario, &sim_out, extra);
    let s = read_json(&out.join("summary.json"));
    let fields = reference
        .as_object()
        .expect("simulate's summary is an object");
    for (key, value) in fields {
        if key != "wall_seconds" && key != "rejected_commands" {
            assert_eq!(&s[key], value, "{key} differs from simulate");
        }
    }
    let a = std::fs::read(out.join("trajectory.csv")).expect("trajectory.csv of the run");
    let b = std::fs::read(sim_out.join("trajectory.csv")).expect("simulate's trajectory.csv");
    assert!(a == b, "trajectory.csv differs from world_node simulate's");
    reference
}

/// The Python of the venv of `launch_scripts/setup_venv.sh` (rclpy, the MCAP readers), or
/// None when it is absent and FORMATION_REQUIRE_RCLPY is unset (the test then skips, saying
/// so; CI sets it).
pub fn venv_python() -> Option<PathBuf> {
    let py = root().join(".venv/bin/python");
    if py.exists() {
        return Some(py);
    }
    if std::env::var_os("FORMATION_REQUIRE_RCLPY").is_some() {
        panic!(
            "FORMATION_REQUIRE_RCLPY is set but {} is missing: run launch_scripts/setup_venv.sh",
            py.display()
        );
    }
    eprintln!(
        "SKIPPED: no venv at {} (launch_scripts/setup_venv.sh) and FORMATION_REQUIRE_RCLPY unset",
        py.display()
    );
    None
}
