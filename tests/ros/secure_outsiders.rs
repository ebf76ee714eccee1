//! DDS Security against outsiders (issue 10): under `launch.sh --secure` the observation
//! topics are readable by anyone (the rclpy tools have no DDS Security plugins), but nothing
//! that steers the team can be written by a participant without the grant for it.
//!
//! The outsiders: rclpy (`launch_scripts/inspect.py`, Fast DDS without security) and a Rust
//! participant without DDS Security (`nodes/examples/outsider.rs`), or with another agent's
//! enclave. Each test also runs the attack against a plain launch where that proves the
//! attack itself works (the forged certificate starts a run, the forged command is applied),
//! so that the secure assertions could fail.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::common::*;
use serde_json::Value;

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

fn code(out: &Path, name: &str) -> String {
    read(&out.join(format!("{name}.rc"))).trim().to_string()
}

/// One JSON line an outsider printed.
fn outsider_report(out: &Path, name: &str) -> Value {
    let text = read(&out.join(format!("{name}.json")));
    serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "{name}.json is not JSON ({e}): '{text}'\nstderr: {}",
            read(&out.join(format!("{name}.err")))
        )
    })
}

/// The script's context for a failed assertion: its stderr, launch.log and the outsiders'.
fn context(out: &Path, o: &std::process::Output, names: &[&str]) -> String {
    let mut ctx = format!(
        "script stderr:\n{}\nlaunch.log:\n{}\n",
        String::from_utf8_lossy(&o.stderr),
        read(&out.join("launch.log"))
    );
    for n in names {
        ctx.push_str(&format!(
            "{n}: rc {} out {} err {}\n",
            code(out, n),
            read(&out.join(format!("{n}.json"))),
            tail(&read(&out.join(format!("{n}.err"))), 10)
        ));
    }
    ctx.push_str(&format!(
        "world.log (tail):\n{}",
        tail(&read(&out.join("run/logs/world.log")), 30)
    ));
    ctx
}

/// The world's log lines of secure discovery at info level (which endpoints it refused),
/// beside the default filter.
const WORLD_LOG: &str = "info,rustdds=warn,rustdds::network::udp_sender=error,ros2_client=warn,\
rustdds::discovery::secure_discovery=info";

/// An outsider never matched a reader of what it forged, although it saw the run (states,
/// the final status): it was there, and refused.
fn assert_refused_outsider(r: &Value, final_status: u64, ctx: &str) {
    assert_eq!(
        r["matched_readers"], 0,
        "a reader took the forgery: {r}\n{ctx}"
    );
    assert_eq!(r["final_status"], final_status, "{r}\n{ctx}");
    assert!(r["published"].as_u64().unwrap_or(0) >= 1, "{r}\n{ctx}");
}

/// rclpy lists and echoes a `--secure` run: every node, the observation topics with their
/// values (the states equal the world's trajectory rows), and nothing of the protected ones:
/// the commands and the certificate are discovered only on DDS Security's secure endpoints,
/// so rclpy does not even see those topics, and subscribing to them yields nothing.
#[test]
fn rclpy_reads_a_secure_run_but_not_its_protected_topics() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let out = out_dir("secure_rclpy_inspect");
    let waits = list_waits(
        &example2_nodes(),
        &[
            "/formation/agent_6/state",
            "/formation/graph",
            "/formation/status",
        ],
    );
    let script = format!(
        r#"
O={out}
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" --out "$O/run" \
    --secure --mode realtime --t-final 120 >"$O/launch.log" 2>&1 &
L=$!
I() {{ local name=$1; shift; {py} "$ROOT/launch_scripts/inspect.py" "$@" >"$O/$name.json" 2>"$O/$name.err"; echo $? >"$O/$name.rc"; }}
I list --timeout 60 list {waits} --json
I state --timeout 30 echo /formation/agent_1/state -n 5 --json
I nbrs --timeout 30 echo /formation/agent_3/neighbors --json
I graph --timeout 30 echo /formation/graph --json
I status --timeout 30 echo /formation/status --json
I rosout --timeout 30 echo /rosout --type rcl_interfaces/msg/Log -n 3 --json
# The run is under way (states of later steps arrived), so the certificate went out long ago
# and a reader allowed to have it would get it, latched, as soon as it matched.
I cert --timeout 5 echo /formation/certificate --type formation_msgs/msg/Certificate --json
I cmd --timeout 5 echo /formation/agent_1/cmd --type formation_msgs/msg/ControlInput --json
kill -TERM $L
wait $L; echo $? >"$O/launch.rc"
"#,
        out = out.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(300));
    let names = [
        "list", "state", "nbrs", "graph", "status", "rosout", "cert", "cmd",
    ];
    let ctx = context(&out, &o, &names);
    for n in ["list", "state", "nbrs", "graph", "status", "rosout"] {
        assert_eq!(code(&out, n), "0", "inspect.py {n}\n{ctx}");
    }
    assert_eq!(
        read_json(&out.join("run/processes.json"))["secure"],
        true,
        "{ctx}"
    );

    let list = read_json(&out.join("list.json"));
    let topics = list["topics"].as_object().expect("topics");
    for i in 1..=6 {
        for t in ["state", "neighbors"] {
            let name = format!("/formation/agent_{i}/{t}");
            assert!(topics.contains_key(&name), "no {name}: {list}");
        }
        let cmd = format!("/formation/agent_{i}/cmd");
        assert!(
            !topics.contains_key(&cmd),
            "rclpy sees the protected {cmd}: {list}"
        );
    }
    for t in [
        "/formation/graph",
        "/formation/status",
        "/formation/markers",
        "/clock",
        "/rosout",
    ] {
        assert!(topics.contains_key(t), "no {t}: {list}");
    }
    assert!(
        !topics.contains_key("/formation/certificate"),
        "rclpy sees the protected certificate topic: {list}"
    );

    // The states rclpy decoded are the world's own record of those steps.
    let traj = read(&out.join("run/trajectory.csv"));
    let rows: Vec<Vec<f64>> = traj
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().expect("number")).collect())
        .collect();
    let states = read_json(&out.join("state.json"));
    let msgs = states["messages"].as_array().expect("messages");
    assert_eq!(msgs.len(), 5, "{states}");
    for m in msgs {
        assert_eq!(m["id"], 1);
        let step = m["step"].as_u64().expect("step") as usize;
        let row = rows
            .get(step)
            .unwrap_or_else(|| panic!("no trajectory row for step {step}\n{ctx}"));
        assert_eq!(
            &row[1..3],
            numbers(&m["position"]).as_slice(),
            "step {step}"
        );
        assert_eq!(
            &row[3..5],
            numbers(&m["velocity"]).as_slice(),
            "step {step}"
        );
    }
    let n = &read_json(&out.join("nbrs.json"))["messages"][0];
    assert_eq!(n["id"], 3, "{n}");
    assert!(!ids(&n["neighbors"]).is_empty(), "{n}");
    let g = &read_json(&out.join("graph.json"))["messages"][0];
    assert_eq!(g["n_agents"], 6, "{g}");
    // The run's status while it runs: waiting or running (transient-local hands a late
    // reader every sample a matched reader has not acknowledged yet, so it may get the first
    // one, of step 0), and running means certified.
    let s = &read_json(&out.join("status.json"))["messages"][0];
    assert_eq!(s["header"]["frame_id"], "world", "{s}");
    match s["status"].as_u64() {
        Some(0) => assert_eq!(s["step"], 0, "{s}"),
        Some(1) => assert_eq!(s["verdict"], "certified", "{s}"),
        _ => panic!("not the status of a running run: {s}\n{ctx}"),
    }

    // Nothing of the protected topics, in the whole wait.
    for n in ["cert", "cmd"] {
        assert_eq!(
            code(&out, n),
            "1",
            "inspect.py echo {n} got something\n{ctx}"
        );
        let got = read_json(&out.join(format!("{n}.json")));
        assert_eq!(got["messages"].as_array().map(Vec::len), Some(0), "{got}");
    }
}

/// The printed Example 2 (refuted by the certifier) under `--secure`, with two outsiders
/// publishing a forged certificate (`certified = true`, the scenario's own digest) before the
/// launch: the run stays refused, 0 steps, every process exits 4, and the certificate the
/// world accepted is the certifier's. The outsiders' writers matched no reader, although the
/// Rust one saw the world's final REFUSED status (an observation topic); the rclpy one sees it
/// when it discovers the world in time (below).
///
/// Control: the same Rust outsider beside a plain launch without a certifier starts the run.
#[test]
fn outsiders_cannot_certify_a_refused_run() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let outsider = outsider_bin();
    let out = out_dir("secure_forged_certificate");
    let script = format!(
        r#"
O={out}
S="$ROOT/scenarios/example2_printed.toml"
{outsider} --timeout 200 certificate --scenario "$S" >"$O/rust.json" 2>"$O/rust.err" &
R=$!
{py} "$ROOT/launch_scripts/inspect.py" --timeout 30 publish-certificate --scenario example2_printed \
    --scenario-file "$S" --marker rclpy-outsider >"$O/rclpy.json" 2>"$O/rclpy.err" &
P=$!
# The rclpy forgery is published before the run starts, as the Rust one (Python takes about
# as long to start as a refused secured run takes to end).
until grep -q '^published' "$O/rclpy.err" 2>/dev/null || ! kill -0 $P 2>/dev/null; do sleep 0.05; done
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$S" --out "$O/run" --secure --timeout 200 \
    >"$O/launch.log" 2>&1; echo $? >"$O/launch.rc"
wait $R; echo $? >"$O/rust.rc"
wait $P; echo $? >"$O/rclpy.rc"
# Control: no DDS Security, no certifier: the forged certificate is the only one.
{outsider} --timeout 200 certificate --scenario "$S" >"$O/control.json" 2>"$O/control.err" &
C=$!
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$S" --out "$O/plain" --no-certifier \
    --t-final 0.5 --timeout 200 >"$O/plain.log" 2>&1; echo $? >"$O/plain.rc"
wait $C; echo $? >"$O/control.rc"
"#,
        out = out.display(),
        outsider = outsider.display(),
        py = py.display(),
    );
    let o = in_netns(&script, Duration::from_secs(600));
    let ctx = context(&out, &o, &["rust", "rclpy", "control"]);

    assert_eq!(code(&out, "launch"), "4", "{ctx}");
    let procs = read_json(&out.join("run/processes.json"));
    assert_eq!(procs["secure"], true, "{ctx}");
    for (name, c) in procs["exit_codes"].as_object().expect("exit codes") {
        assert_eq!(c, 4, "{name} did not end refuted\n{ctx}");
    }
    let s = read_json(&out.join("run/summary.json"));
    assert_eq!(s["steps"], 0, "the world integrated\n{ctx}");
    assert_eq!(s["max_input_norm"].as_f64(), Some(0.0), "{ctx}");
    // What the world accepted (and relayed) is the certifier's refutation.
    let accepted: Value =
        serde_json::from_str(&read(&out.join("run/certificate.json"))).expect("certificate.json");
    assert_eq!(accepted["verdict"], "refuted", "{accepted}\n{ctx}");

    assert_eq!(code(&out, "rust"), "0", "{ctx}");
    assert_refused_outsider(&outsider_report(&out, "rust"), 4, &ctx);
    let r = outsider_report(&out, "rclpy");
    assert_eq!(r["matched_readers"], 0, "{r}\n{ctx}");
    // A refused secured run is over within a second, and the world lingers for its agents,
    // not for observers: beside the suite, the Python outsider may not have discovered the
    // world before it left (2 of 2 full-suite runs), and then it saw no final status (exit 1).
    // If it saw one, it is the refusal. The Rust outsider above always sees it.
    match r["world_final_status"].as_i64() {
        Some(status) => {
            assert_eq!(status, 4, "{r}\n{ctx}");
            assert_eq!(code(&out, "rclpy"), "0", "{ctx}");
        }
        None => assert_eq!(code(&out, "rclpy"), "1", "{r}\n{ctx}"),
    }

    // The control: the forgery works where there is no DDS Security.
    assert_eq!(code(&out, "plain"), "0", "{}", read(&out.join("plain.log")));
    let accepted: Value = serde_json::from_str(&read(&out.join("plain/certificate.json")))
        .expect("plain certificate.json");
    assert_eq!(accepted["source"], "outsider", "{accepted}");
    assert_eq!(read_json(&out.join("plain/summary.json"))["steps"], 50);
    let c = outsider_report(&out, "control");
    assert!(c["matched_readers"].as_u64().unwrap_or(0) >= 1, "{c}");
}

/// The commands the outsiders forge: plausible (finite, in every bound the world checks,
/// agent 1's id, the step and incarnation of agent 1's latest state) but never an input of
/// Example 2, whose largest is 100.9: the run's `max_input_norm` shows a single one applied.
const FORGED_U: &str = "200,0";
const FORGED_NORM: f64 = 200.0;

/// Launches Example 2 with `launch_args` in target/ros-tests/NAME beside both outsiders
/// answering agent 1's states with [`FORGED_U`]: the folder and the context for assertions.
fn steered(name: &str, py: &Path, outsider: &Path, launch_args: &str) -> (PathBuf, String) {
    let out = out_dir(name);
    let script = steer_script(&out, py, outsider, launch_args);
    let o = in_netns(&script, Duration::from_secs(600));
    let ctx = context(&out, &o, &["rust", "rclpy"]);
    (out, ctx)
}

fn steer_script(out: &Path, py: &Path, outsider: &Path, launch_args: &str) -> String {
    format!(
        r#"
O={out}
{outsider} --timeout 200 steer --agent 1 --u {FORGED_U} >"$O/rust.json" 2>"$O/rust.err" &
R=$!
{py} "$ROOT/launch_scripts/inspect.py" --timeout 200 steer --agent 1 --u {FORGED_U} \
    >"$O/rclpy.json" 2>"$O/rclpy.err" &
P=$!
RUST_LOG='{WORLD_LOG}' "$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" \
    --out "$O/run" --timeout 200 {launch_args} >"$O/launch.log" 2>&1; echo $? >"$O/launch.rc"
wait $R; echo $? >"$O/rust.rc"
wait $P; echo $? >"$O/rclpy.rc"
"#,
        out = out.display(),
        outsider = outsider.display(),
        py = py.display(),
    )
}

/// A secured real-time run (1x, to t = 5) while both outsiders answer every state of agent 1
/// with a plausible command of their own on `/formation/agent_1/cmd`: not one is applied. The
/// run meets its objectives as `world_node simulate` does (final formation error within 0.1
/// of its), no applied input reaches the forged one's norm, the world counted no rejected
/// command (none even reached its reader), the outsiders' writers matched no reader although
/// they saw every state, and the world's log names the Rust outsider's participant among the
/// refused.
#[test]
fn outsiders_cannot_steer_a_secure_realtime_run() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let outsider = outsider_bin();
    let args = "--secure --mode realtime --realtime-factor 1 --t-final 5";
    let (out, ctx) = steered("secure_forged_commands_realtime", &py, &outsider, args);
    assert_eq!(code(&out, "launch"), "0", "{ctx}");
    let s = read_json(&out.join("run/summary.json"));
    assert_safe_and_connected(&s, &ctx);
    assert_eq!(s["steps"], 500, "{ctx}");
    assert_eq!(s["rejected_commands"], serde_json::json!({}), "{ctx}");
    let max_u = s["max_input_norm"].as_f64().expect("max_input_norm");
    assert!(
        max_u < FORGED_NORM,
        "a forged command was applied: |u| = {max_u}\n{ctx}"
    );
    // The objectives as the undisturbed in-process run has them at t = 5.
    let sim = simulate(
        "scenarios/example2.toml",
        &out_dir("secure_forged_commands_simulate"),
        &["--t-final", "5"],
    );
    let err = s["final_formation_error"].as_f64().expect("error");
    let sim_err = sim["final_formation_error"].as_f64().expect("error");
    // Real time holds a late agent's older command (39% of agent-steps on a loaded machine
    // gave 0.012 against 0.0056); agent 1 pushed at |u| = 200 is hundreds of units off.
    assert!(
        err < sim_err + 0.1,
        "final formation error {err} against {sim_err} undisturbed\n{ctx}"
    );

    assert_eq!(code(&out, "rust"), "0", "{ctx}");
    let r = outsider_report(&out, "rust");
    assert_refused_outsider(&r, 2, &ctx);
    assert!(r["states_seen"].as_u64().unwrap_or(0) >= 100, "{r}\n{ctx}");
    assert_eq!(code(&out, "rclpy"), "0", "{ctx}");
    let p = outsider_report(&out, "rclpy");
    assert_refused_outsider(&p, 2, &ctx);
    assert!(p["states_seen"].as_u64().unwrap_or(0) >= 100, "{p}\n{ctx}");

    // The world refused the Rust outsider's command writer by name (its GUID prefix).
    let prefix = r["participant"].as_str().expect("participant");
    let log = read(&out.join("run/logs/world.log"));
    let refusal = log.lines().find(|l| {
        l.contains(prefix) && l.contains("rt/formation/agent_1/cmd") && l.contains("protected")
    });
    assert!(
        refusal.is_some(),
        "the world's log does not name the outsider {prefix}\n{ctx}"
    );
}

/// Lockstep without agent 1, so that the forged commands are the only ones for agent 1: a
/// secured world waits at step 0 and ends at its start-up timeout naming agent 1 (exit 5):
/// not one forged command was taken. Control: without DDS Security the same forgery is
/// agent 1's command, the run completes, and the forged input is applied: it breaks the
/// formation, and the run exits 7 (VIOLATED).
#[test]
fn outsiders_cannot_stand_in_for_an_agent() {
    let _machine = whole_machine();
    let Some(py) = venv_python() else { return };
    let outsider = outsider_bin();
    let common = "--without-agent 1 --no-respawn --startup-timeout 10 --t-final 1";
    let secure = format!("--secure {common}");
    let (out, ctx) = steered("secure_forged_commands_lockstep", &py, &outsider, &secure);
    assert_eq!(code(&out, "launch"), "5", "{ctx}");
    let s = read_json(&out.join("run/summary.json"));
    assert_eq!(s["steps"], 0, "{ctx}");
    let reason = s["stop_reason"].as_str().unwrap_or_default();
    assert!(
        reason.contains("agent 1 sent no command for step 0"),
        "{reason}\n{ctx}"
    );
    for n in ["rust", "rclpy"] {
        assert_eq!(code(&out, n), "0", "{ctx}");
        let r = outsider_report(&out, n);
        assert_refused_outsider(&r, 3, &ctx);
        assert!(r["states_seen"].as_u64().unwrap_or(0) >= 1, "{r}\n{ctx}");
    }

    let name = "secure_forged_commands_lockstep_control";
    let (control, ctx) = steered(name, &py, &outsider, common);
    let violated = formation_core::Exit::Violated.code().to_string();
    assert_eq!(code(&control, "launch"), violated, "{ctx}");
    let s = read_json(&control.join("run/summary.json"));
    assert_eq!(s["steps"], 100, "{ctx}");
    let max_u = s["max_input_norm"].as_f64().expect("max_input_norm");
    assert!(
        max_u >= FORGED_NORM,
        "the forgery was not applied: |u| = {max_u}\n{ctx}"
    );
}

/// A participant with agent 2's valid enclave may not publish agent 1's commands: RustDDS's
/// access control refuses to create the topic `rt/formation/agent_1/cmd` for it (agent 2's
/// permissions name only its own cmd topic), before anything is sent. Control: the same
/// enclave gets its own `rt/formation/agent_2/cmd` writer (it then waits for a run that is
/// not there).
#[test]
fn another_agents_enclave_cannot_command_agent_1() {
    let _machine = whole_machine();
    let outsider = outsider_bin();
    let out = out_dir("secure_wrong_enclave");
    let ks = out.join("keystore");
    keystore(&ks, "scenarios/example2.toml");
    let enclave = ks.join("enclaves/formation/agent_2");
    let script = format!(
        r#"
O={out}
{outsider} --enclave {e} --node /formation/agent_2 --timeout 5 steer --agent 1 --u 1,0 \
    >"$O/other.json" 2>"$O/other.err"; echo $? >"$O/other.rc"
{outsider} --enclave {e} --node /formation/agent_2 --timeout 2 steer --agent 2 --u 1,0 \
    >"$O/own.json" 2>"$O/own.err"; echo $? >"$O/own.rc"
"#,
        out = out.display(),
        outsider = outsider.display(),
        e = enclave.display(),
    );
    let o = in_netns(&script, Duration::from_secs(120));
    let ctx = context(&out, &o, &["other", "own"]);
    assert_eq!(code(&out, "other"), "3", "{ctx}");
    let err = read(&out.join("other.err"));
    assert!(
        err.contains("refused: publisher /formation/agent_1/cmd")
            && err.contains("Not allowed to create the topic rt/formation/agent_1/cmd"),
        "{ctx}"
    );
    // Its own topic is granted: the writer exists, then no run ends within 2 s (exit 1).
    assert_eq!(code(&out, "own"), "1", "{ctx}");
    let own = outsider_report(&out, "own");
    assert_eq!(own["final_status"], Value::Null, "{own}");
    assert!(!read(&out.join("own.err")).contains("refused"), "{ctx}");
}
