//! DDS Security (issue 10): Example 2 in lockstep with `launch.sh --secure` (every node
//! authenticated with its own enclave, access control per topic, RTPS protection with origin
//! authentication) equals `world_node simulate` bit for bit; a tampered enclave (a flipped
//! byte in permissions.p7s, an identity or permissions signed by another CA) is refused at
//! start, exit 2, naming the file, by the node itself and by launch.sh, with nothing
//! started. Example 3 (50 agents) under `--secure` equals `simulate` too, and a keystore
//! grows with its team without reissuing anything.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use crate::common::*;

const T_FINAL: &str = "1.0";

/// Example 2 lockstep under `--secure` equals `simulate`, and every node leaves on the
/// world's final `/formation/status` (exit 0, not launch.sh's SIGTERM). It used to stall at
/// start-up with no certificate delivered in about half the launches, and the status never
/// arrived: one RustDDS bug, an encrypted payload whose length is not a multiple of 4 never
/// decrypted (third_party/rustdds/PATCHES.md section 7).
#[test]
fn secure_lockstep_equals_simulate() {
    let _machine = whole_machine();
    let out = out_dir("secure_lockstep");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--secure", "--t-final", T_FINAL, "--timeout", "120"],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    let procs = l.json("processes.json");
    assert_eq!(procs["secure"], true, "{}", l.describe());
    // The keystore launch.sh made has the default protection, origin authentication.
    assert_eq!(
        rtps_protection(&out.join("keystore")),
        "ENCRYPT_WITH_ORIGIN_AUTHENTICATION"
    );
    // The final status reached everyone: each node ended on it, none was stopped by launch.sh.
    for name in [
        "world",
        "certifier",
        "agent_1",
        "agent_2",
        "agent_3",
        "agent_4",
        "agent_5",
        "agent_6",
    ] {
        assert_eq!(procs["exit_codes"][name], 0, "{name}: {}", l.describe());
    }
    // The keystore was created beside the run, one enclave per node.
    for name in ["certifier", "world", "agent_1", "agent_6"] {
        let e = out.join("keystore/enclaves/formation").join(name);
        assert!(e.join("permissions.p7s").is_file(), "no enclave {name}");
    }
    let commands = std::fs::read_to_string(out.join("commands.txt")).expect("commands.txt");
    assert_eq!(commands.matches("--enclave").count(), 8, "{commands}");
    assert_eq!(l.json("certificate_report.json")["certified"], true);
    let summary = assert_equals_simulate(&out, "secure_lockstep_simulate", &["--t-final", T_FINAL]);
    assert_eq!(summary["steps"], 100);
    // Nothing the nodes create was denied by their permissions.
    for name in ["world", "certifier", "agent_1", "agent_6"] {
        let log = l.log(name);
        assert!(
            !log.contains("not allowed by security"),
            "{name}:\n{}",
            tail(&log, 20)
        );
    }
    assert_no_first_message_dropped(&l);
}

/// No node's writer dropped a message addressed to a reader it had not matched yet. A
/// handshake message written at discovery used to race the match of the peer's stateless
/// reader, now and then lose it, and wait a second for its resend (RustDDS patch 29).
fn assert_no_first_message_dropped(l: &Launch) {
    assert_no_log_has(
        l,
        "a proxy for this reader was not provided",
        "dropped a message for an unmatched reader",
    );
}

/// No node of the launch logged `needle`.
fn assert_no_log_has(l: &Launch, needle: &str, what: &str) {
    let procs = l.json("processes.json");
    for name in procs["exit_codes"].as_object().expect("exit_codes").keys() {
        let log = l.log(name);
        assert!(!log.contains(needle), "{name} {what}:\n{}", tail(&log, 20));
    }
}

/// Example 3 under `--secure` (52 participants, each authenticating the world and the
/// certifier) equals `simulate`, every node ending on the world's final status, and no
/// message failed to decrypt. It used to stall at step 0: the world's key-exchange reader
/// kept 64 samples, read or not, and a team authenticating at once pushed some agents'
/// crypto tokens out before Discovery read them (RustDDS patch 25), so the world never
/// decoded those agents.
#[test]
fn secure_example3_lockstep_equals_simulate() {
    let _machine = whole_machine();
    let out = out_dir("secure_example3_lockstep");
    let l = launch(
        "scenarios/example3.toml",
        &out,
        &["--secure", "--t-final", T_FINAL, "--timeout", "900"],
        Duration::from_secs(1200),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    let procs = l.json("processes.json");
    assert_eq!(procs["secure"], true, "{}", l.describe());
    assert_eq!(procs["processes"], 52, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    let summary = assert_equals_simulate_of(
        "scenarios/example3.toml",
        &out,
        "secure_example3_lockstep_simulate",
        &["--t-final", T_FINAL],
    );
    assert_eq!(summary["steps"], 100);
    assert_no_log_has(&l, "'Unspecified' error", "failed to decrypt");
    assert_no_first_message_dropped(&l);
}

/// A keystore grows with its team: `keystore.sh` on a scenario of more agents creates only
/// the new agents' enclaves (every file already there stays byte for byte, and nothing warns
/// that a grant differs), and the grown keystore runs both the larger team and Example 2,
/// each equal to `simulate`. This keystore is made without origin authentication (ENCRYPT
/// only), so the suite also runs the protection a keystore made before it became the default
/// has; every other secured test runs the default.
#[test]
fn a_keystore_grows_with_its_team_and_serves_each_scenario() {
    let _machine = whole_machine();
    let out = out_dir("secure_keystore_grows");
    let ks = out.join("keystore");
    keystore_with(
        &ks,
        "scenarios/example2.toml",
        &["--origin-authentication", "off"],
    );
    assert_eq!(rtps_protection(&ks), "ENCRYPT");
    let before = files_under(&ks);
    let team = out.join("team8.toml");
    let g = Command::new(bin("world_node"))
        .args(["generate", "--agents", "8", "--out"])
        .arg(&team)
        .output()
        .expect("world_node generate");
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let team = team.to_str().expect("a UTF-8 path");
    let said = keystore(&ks, team);
    assert!(!said.contains("warning"), "{said}");
    let after = files_under(&ks);
    for (path, bytes) in &before {
        assert!(after.get(path) == Some(bytes), "{path} changed");
    }
    for path in after.keys().filter(|p| !before.contains_key(*p)) {
        assert!(
            path.starts_with("enclaves/formation/agent_7/")
                || path.starts_with("enclaves/formation/agent_8/"),
            "{path} is new"
        );
    }
    assert!(ks
        .join("enclaves/formation/agent_8/permissions.p7s")
        .is_file());

    for (scenario, name, agents) in [(team, "team8", 8), ("scenarios/example2.toml", "ex2", 6)] {
        let run = out_dir(&format!("secure_keystore_grows_{name}"));
        let l = launch_secured(scenario, &run, &ks, "0.5", Duration::from_secs(300));
        assert_eq!(l.code, 0, "{name}: {}", l.describe());
        assert_eq!(l.json("processes.json")["agents"], agents, "{name}");
        assert_all_exit(&l, &[], 0);
        assert!(!l.stderr.contains("warning"), "{name}: {}", l.stderr);
        let sim = format!("secure_keystore_grows_{name}_simulate");
        assert_equals_simulate_of(scenario, &run, &sim, &["--t-final", "0.5"]);
    }
}

/// Every file under `dir`, by its path relative to `dir`.
fn files_under(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    walkdir::WalkDir::new(dir)
        .into_iter()
        .map(|e| e.expect("walk the keystore"))
        .filter(|e| e.file_type().is_file())
        .map(|e| {
            let rel = e.path().strip_prefix(dir).expect("under dir");
            let bytes = std::fs::read(e.path()).expect("read");
            (rel.to_string_lossy().into_owned(), bytes)
        })
        .collect()
}

fn flip_byte_in(file: &Path, near: &str) {
    let mut bytes = std::fs::read(file).expect("read");
    let at = String::from_utf8_lossy(&bytes).find(near).expect("marker");
    bytes[at] ^= 0x01;
    std::fs::write(file, bytes).expect("write");
}

#[test]
fn tampered_enclaves_refuse_to_start() {
    let out = out_dir("secure_tampered");
    let ks = out.join("keystore");
    keystore(&ks, "scenarios/example2.toml");
    let other = out.join("other_keystore");
    keystore(&other, "scenarios/example2.toml");
    let agent1 = ks.join("enclaves/formation/agent_1");
    flip_byte_in(&agent1.join("permissions.p7s"), "rt/formation/agent_1/cmd");
    // The world's identity from another keystore: signed by a different identity CA.
    let world = ks.join("enclaves/formation/world");
    for f in ["cert.pem", "key.pem"] {
        let from = other.join("enclaves/formation/world").join(f);
        std::fs::copy(from, world.join(f)).expect("copy");
    }
    // The certifier's permissions from another keystore: signed by a different permissions
    // CA (the same grant, validly signed there).
    let certifier = ks.join("enclaves/formation/certifier");
    let from = other.join("enclaves/formation/certifier/permissions.p7s");
    std::fs::copy(from, certifier.join("permissions.p7s")).expect("copy");

    // Each node refuses its enclave before it joins the domain (in a namespace all the same,
    // should it not). The world's --out is not even created.
    let script = format!(
        "target/release/agent_node --scenario scenarios/example2.toml --id 1 --enclave {a}; \
         echo \"agent rc=$?\"; \
         target/release/world_node run --scenario scenarios/example2.toml --out {o} \
           --enclave {w}; echo \"world rc=$?\"; \
         target/release/certifier_node run --scenario scenarios/example2.toml --enclave {c}; \
         echo \"certifier rc=$?\"",
        a = agent1.display(),
        w = world.display(),
        c = certifier.display(),
        o = out.join("world_out").display()
    );
    let r = in_netns(&script, Duration::from_secs(60));
    let stdout = String::from_utf8_lossy(&r.stdout);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(stdout.contains("agent rc=2"), "{stdout}\n{stderr}");
    assert!(stdout.contains("world rc=2"), "{stdout}\n{stderr}");
    assert!(stdout.contains("certifier rc=2"), "{stdout}\n{stderr}");
    let foreign = certifier.join("permissions.p7s").display().to_string();
    assert!(
        stderr.contains(&format!(
            "error: --enclave: {foreign}: its signature does not verify against \
             permissions_ca.cert.pem"
        )),
        "{stderr}"
    );
    let p7s = agent1.join("permissions.p7s").display().to_string();
    assert!(
        stderr.contains(&format!(
            "error: --enclave: {p7s}: its signature does not verify"
        )),
        "{stderr}"
    );
    let cert = world.join("cert.pem").display().to_string();
    assert!(
        stderr.contains(&format!(
            "error: --enclave: {cert}: not signed by the identity CA"
        )),
        "{stderr}"
    );
    assert!(
        !out.join("world_out").exists(),
        "the refused world created --out"
    );

    // launch.sh --secure on that keystore: refused before any node starts (keystore.sh checks
    // the certifier's enclave first).
    let run = out.join("run");
    let l = launch(
        "scenarios/example2.toml",
        &run,
        &["--secure", "--keystore", &ks.display().to_string()],
        Duration::from_secs(60),
    );
    assert_eq!(l.code, 2, "{}", l.describe());
    assert!(
        l.stderr
            .contains(&format!("{foreign}: its signature does not verify")),
        "{}",
        l.describe()
    );
    assert!(
        !run.join("processes.json").exists(),
        "launch.sh started nodes"
    );
}
