//! A keystore's identities over time: a revoked enclave is refused by the team at its
//! handshake (the identity CA's revocation list, `keystore.sh --revoke`, RustDDS patch 26),
//! and a certificate that expires while a run goes on ends nothing, but a node started with it
//! afterwards is refused.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, SystemTime};

use crate::common::*;

const EX2: &str = "scenarios/example2.toml";

fn text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// The enclave `keystore.sh --revoke NAME` moved aside: what the revoked robot still holds
/// (without the revocation list, which it never got).
fn revoked_enclave(ks: &Path, name: &str) -> PathBuf {
    std::fs::read_dir(ks.join("revoked"))
        .expect("revoked/")
        .map(|e| e.expect("entry").path())
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&format!("{name}-")))
        })
        .expect("the revoked enclave")
}

/// Agent 3's enclave revoked: a robot that still holds it (`agent_node --enclave` on the
/// moved-aside copy, which has no revocation list) is refused by the world at the handshake,
/// so its commands never arrive and the secured lockstep world ends at its start-up timeout
/// naming agent 3 (exit 5), its log saying why; every other node had the new list. Control:
/// the replacement enclave `keystore.sh` made for agent 3 runs the team equal to `simulate`,
/// and nothing else in the keystore was reissued.
#[test]
fn a_revoked_agent_is_refused_by_the_team_and_its_replacement_runs() {
    let _machine = whole_machine();
    let out = out_dir("secure_revoked_agent");
    let ks = out.join("keystore");
    keystore(&ks, EX2);
    let world_cert = std::fs::read(ks.join("enclaves/formation/world/cert.pem")).expect("cert");
    let said = keystore_with(&ks, EX2, &["--revoke", "agent_3"]);
    assert!(
        said.contains("revoked /formation/agent_3 (serial "),
        "{said}"
    );
    let revoked = revoked_enclave(&ks, "agent_3");
    assert!(!revoked.join("crl.pem").exists());
    assert_eq!(
        std::fs::read(ks.join("enclaves/formation/world/cert.pem")).expect("cert"),
        world_cert
    );

    let script = format!(
        r#"
O={out}
"$ROOT/target/release/agent_node" --scenario "$ROOT/{EX2}" --id 3 --mode lockstep \
    --enclave {revoked} >"$O/revoked.log" 2>&1 &
A=$!
"$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/{EX2}" --out "$O/run" \
    --secure --keystore {ks} --without-agent 3 --no-respawn --startup-timeout 10 \
    --t-final 1 --timeout 200 >"$O/launch.log" 2>&1; echo $? >"$O/launch.rc"
kill -TERM $A 2>/dev/null; wait $A; echo $? >"$O/revoked.rc"
"#,
        out = out.display(),
        revoked = revoked.display(),
        ks = ks.display(),
    );
    let o = in_netns(&script, Duration::from_secs(400));
    let world_log = text(&out.join("run/logs/world.log"));
    let ctx = format!(
        "netns: {}\nlaunch.log:\n{}\nrevoked agent:\n{}\nworld.log (tail):\n{}",
        String::from_utf8_lossy(&o.stderr),
        tail(&text(&out.join("launch.log")), 20),
        tail(&text(&out.join("revoked.log")), 20),
        tail(&world_log, 30)
    );
    assert_eq!(text(&out.join("launch.rc")).trim(), "5", "{ctx}");
    let s = read_json(&out.join("run/summary.json"));
    assert_eq!(s["steps"], 0, "{ctx}");
    let reason = s["stop_reason"].as_str().unwrap_or_default();
    assert!(
        reason.contains("agent 3 sent no command for step 0"),
        "{reason}\n{ctx}"
    );
    assert!(
        world_log.contains("/formation/agent_3 is revoked by the identity CA's CRL"),
        "{ctx}"
    );

    let run = out_dir("secure_revoked_agent_replaced");
    let l = launch_secured(EX2, &run, &ks, "0.5", Duration::from_secs(200));
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    assert_equals_simulate_of(
        EX2,
        &run,
        "secure_revoked_agent_replaced_simulate",
        &["--t-final", "0.5"],
    );
}

/// Re-signs enclave `name`'s certificate (same key and subject) with the identity CA, valid
/// from a minute ago until `end`, with `openssl ca` in a scratch database.
fn reissue_until(ks: &Path, name: &str, end: SystemTime) {
    let e = ks.join("enclaves/formation").join(name);
    let db = ks.join("private/test_reissue");
    let end = end
        .duration_since(SystemTime::UNIX_EPOCH)
        .expect("after 1970")
        .as_secs();
    let script = format!(
        r#"set -euo pipefail
E={e}; DB={db}; KS={ks}
mkdir -p "$DB/new"; : >"$DB/index.txt"; echo 2000 >"$DB/serial"
printf '[ca]\ndefault_ca = t\n[t]\ndatabase = %s/index.txt\nnew_certs_dir = %s/new\nserial = %s/serial\ndefault_md = sha256\npolicy = p\nunique_subject = no\n[p]\ncommonName = supplied\n' "$DB" "$DB" "$DB" >"$DB/ca.cnf"
openssl x509 -x509toreq -in "$E/cert.pem" -signkey "$E/key.pem" -out "$DB/req.csr" 2>/dev/null
openssl ca -batch -config "$DB/ca.cnf" -cert "$KS/public/identity_ca.cert.pem" \
  -keyfile "$KS/private/identity_ca.key.pem" -notext -in "$DB/req.csr" -out "$E/cert.pem" \
  -startdate "$(date -u -d '-1 min' +%Y%m%d%H%M%SZ)" -enddate "$(date -u -d @{end} +%Y%m%d%H%M%SZ)"
"#,
        e = e.display(),
        db = db.display(),
        ks = ks.display(),
    );
    let o = Command::new("bash")
        .args(["-c", &script])
        .output()
        .expect("bash");
    assert!(
        o.status.success(),
        "reissue: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Agent 3's certificate expires 15 s after it is issued, in the middle of a secured lockstep
/// run of 20,000 steps (25 s or more: secured Example 2 steps at most about 800 a second):
/// DDS Security authenticates at the handshake only, so the run goes on to its end, every node
/// exits 0 and the trajectory equals `simulate`'s. Started after the expiry (as a supervisor's
/// restart would start it), agent 3 refuses its own enclave, exit 2, naming the certificate,
/// before it joins the domain; its peers would refuse it too (the period is checked at the
/// handshake, RustDDS patch 26, unit-tested there).
#[test]
fn a_certificate_that_expires_during_a_run_ends_nothing_and_refuses_a_restart() {
    let _machine = whole_machine();
    let out = out_dir("secure_expiring_certificate");
    let ks = out.join("keystore");
    keystore(&ks, EX2);
    let expiry = SystemTime::now() + Duration::from_secs(15);
    reissue_until(&ks, "agent_3", expiry);
    let run = out_dir("secure_expiring_certificate_run");
    let t_final = "200";
    let l = launch_secured(EX2, &run, &ks, t_final, Duration::from_secs(600));
    assert_eq!(l.code, 0, "{}", l.describe());
    assert!(
        SystemTime::now() > expiry + Duration::from_secs(1),
        "the run ended before agent 3's certificate expired: nothing was shown"
    );
    assert_all_exit(&l, &[], 0);
    let s = assert_equals_simulate_of(
        EX2,
        &run,
        "secure_expiring_certificate_simulate",
        &["--t-final", t_final],
    );
    assert_eq!(s["steps"], 20_000);

    let script = format!(
        r#"
O={out}
"$ROOT/target/release/agent_node" --scenario "$ROOT/{EX2}" --id 3 --mode lockstep \
    --enclave {ks}/enclaves/formation/agent_3 >"$O/restart.log" 2>&1; echo $? >"$O/restart.rc"
"#,
        out = out.display(),
        ks = ks.display(),
    );
    in_netns(&script, Duration::from_secs(60));
    let log = text(&out.join("restart.log"));
    assert_eq!(text(&out.join("restart.rc")).trim(), "2", "{log}");
    assert!(
        log.contains("agent_3/cert.pem: expired on"),
        "the refusal does not name the certificate: {log}"
    );
}
