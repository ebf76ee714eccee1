//! The enclave checks of `formation_ros::security`, without DDS: keystores made by the real
//! `launch_scripts/keystore.sh` (with a stand-in `world_node` that reports 2 agents), then
//! broken one way at a time. Every refusal must name the file and the reason.

use std::path::{Path, PathBuf};
use std::process::Command;

use formation_ros::security::{check_enclave, resolve, Security, SecurityEnv};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh directory of this test process.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("enclave_checks_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch directory");
    d
}

/// Runs keystore.sh on DIR for a 2-agent team.
fn keystore(dir: &Path) -> std::process::Output {
    keystore_with(dir, &[])
}

/// [`keystore`] with further arguments (`--revoke NAME`).
fn keystore_with(dir: &Path, args: &[&str]) -> std::process::Output {
    let fake = dir.with_extension("world_node");
    std::fs::write(&fake, "#!/bin/sh\necho 'name fake'\necho 'n_agents 2'\n").expect("fake");
    Command::new("chmod")
        .arg("+x")
        .arg(&fake)
        .status()
        .expect("chmod");
    Command::new("bash")
        .arg(root().join("launch_scripts/keystore.sh"))
        .arg(dir)
        .arg(root().join("scenarios/example2.toml"))
        .args(args)
        .env("WORLD_NODE", &fake)
        .output()
        .expect("keystore.sh runs")
}

fn made(dir: &Path) -> PathBuf {
    let out = keystore(dir);
    assert!(
        out.status.success(),
        "keystore.sh: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir.to_path_buf()
}

/// A copy of enclave `name` of keystore `ks`, to break.
fn copy_enclave(ks: &Path, name: &str, to: &Path) -> PathBuf {
    let from = ks.join("enclaves/formation").join(name);
    std::fs::create_dir_all(to).expect("copy dir");
    for f in std::fs::read_dir(&from).expect("enclave") {
        let f = f.expect("entry").path();
        std::fs::copy(&f, to.join(f.file_name().expect("name"))).expect("copy");
    }
    to.to_path_buf()
}

fn refused(dir: &Path, file: &str, reason: &str) {
    let e = check_enclave(dir).expect_err("the enclave must be refused");
    let path = dir.join(file).display().to_string();
    assert!(e.contains(&path), "'{e}' does not name {path}");
    assert!(e.contains(reason), "'{e}' does not say '{reason}'");
}

fn all_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).expect("file");
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn keystore_enclaves_pass_and_are_reused() {
    let ks = made(&scratch("valid"));
    for name in ["certifier", "world", "agent_1", "agent_2"] {
        let dir = ks.join("enclaves/formation").join(name);
        assert_eq!(check_enclave(&dir), Ok(()), "{name}");
    }
    assert!(!ks.join("enclaves/formation/agent_3").exists());
    // Idempotent: a second run changes no file.
    let before = all_files(&ks);
    made(&ks);
    assert_eq!(
        before,
        all_files(&ks),
        "keystore.sh rewrote an existing keystore"
    );
    // The ROS convention finds the node's own enclave.
    let env = SecurityEnv {
        enable: Some("true".into()),
        keystore: Some(ks.display().to_string()),
        strategy: Some("Enforce".into()),
        ..SecurityEnv::default()
    };
    let want = ks.join("enclaves/formation/world");
    assert_eq!(
        resolve(None, &env, "/formation/world"),
        Ok(Security::Enclave(want))
    );
    let other = SecurityEnv {
        enclave_override: Some("/formation/agent_2".into()),
        ..env
    };
    let want = ks.join("enclaves/formation/agent_2");
    assert_eq!(
        resolve(None, &other, "/formation/world"),
        Ok(Security::Enclave(want))
    );
}

#[test]
fn broken_enclaves_are_refused_naming_the_file() {
    let base = scratch("broken");
    let ks = made(&base.join("ks"));
    let other = made(&base.join("other"));

    // One byte of permissions.p7s flipped (in the signed XML).
    let dir = copy_enclave(&ks, "world", &base.join("flipped"));
    let p7s = dir.join("permissions.p7s");
    let mut bytes = std::fs::read(&p7s).expect("p7s");
    let at = String::from_utf8_lossy(&bytes)
        .find("rt/formation/status")
        .expect("the world publishes the status");
    bytes[at + 3] ^= 0x01;
    std::fs::write(&p7s, bytes).expect("write");
    refused(&dir, "permissions.p7s", "does not verify");

    // A missing governance.
    let dir = copy_enclave(&ks, "world", &base.join("missing"));
    std::fs::remove_file(dir.join("governance.p7s")).expect("rm");
    refused(&dir, "governance.p7s", "cannot read");

    // An identity from another keystore (a different identity CA).
    let dir = copy_enclave(&ks, "world", &base.join("foreign_cert"));
    for f in ["cert.pem", "key.pem"] {
        let from = other.join("enclaves/formation/world").join(f);
        std::fs::copy(from, dir.join(f)).expect("copy");
    }
    refused(&dir, "cert.pem", "not signed by the identity CA");

    // Permissions signed by another permissions CA.
    let dir = copy_enclave(&ks, "world", &base.join("foreign_permissions"));
    let from = other.join("enclaves/formation/world/permissions.p7s");
    std::fs::copy(from, dir.join("permissions.p7s")).expect("copy");
    refused(&dir, "permissions.p7s", "does not verify");

    // Agent 1's key beside the world's certificate.
    let dir = copy_enclave(&ks, "world", &base.join("wrong_key"));
    let from = ks.join("enclaves/formation/agent_1/key.pem");
    std::fs::copy(from, dir.join("key.pem")).expect("copy");
    refused(&dir, "key.pem", "not the key of");

    // Agent 2's permissions (validly signed) with the world's certificate: no grant for it.
    let dir = copy_enclave(&ks, "world", &base.join("wrong_grant"));
    let from = ks.join("enclaves/formation/agent_2/permissions.p7s");
    std::fs::copy(from, dir.join("permissions.p7s")).expect("copy");
    refused(
        &dir,
        "permissions.p7s",
        "no grant for the certificate's subject CN=/formation/world",
    );

    // An expired certificate, signed by the right CA for the right key.
    let dir = copy_enclave(&ks, "world", &base.join("expired"));
    std::fs::write(dir.join("cert.pem"), expired_cert(&ks, &dir)).expect("write");
    refused(&dir, "cert.pem", "expired on");

    let _ = std::fs::remove_dir_all(&base);
}

/// `keystore.sh --revoke agent_1`: the list lands in every enclave, the revoked enclave is
/// moved aside and a new agent 1 made; the new one and every other pass, the revoked
/// certificate beside the list is refused naming the list, and a list that the identity CA did
/// not sign is refused. Nothing but agent 1's identity changed.
#[test]
fn a_revoked_certificate_is_refused_and_its_replacement_passes() {
    let base = scratch("revoked");
    let ks = made(&base.join("ks"));
    let before = all_files(&ks.join("enclaves/formation/world"));
    let out = keystore_with(&ks, &["--revoke", "agent_1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "keystore.sh --revoke: {stderr}");
    assert!(
        stderr.contains("revoked /formation/agent_1 (serial "),
        "{stderr}"
    );
    let revoked = std::fs::read_dir(ks.join("revoked"))
        .expect("revoked/")
        .map(|e| e.expect("entry").path())
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("agent_1-"))
        })
        .expect("the revoked enclave, moved aside");
    for name in ["certifier", "world", "recorder", "agent_1", "agent_2"] {
        let dir = ks.join("enclaves/formation").join(name);
        assert!(dir.join("crl.pem").is_file(), "{name} has no crl.pem");
        check_enclave(&dir).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    // The world's files are the same but for the new list.
    let after: Vec<_> = all_files(&ks.join("enclaves/formation/world"))
        .into_iter()
        .filter(|(p, _)| !p.ends_with("crl.pem"))
        .collect();
    assert_eq!(after, before);
    let old = std::fs::read(revoked.join("cert.pem")).expect("old cert");
    let new = std::fs::read(ks.join("enclaves/formation/agent_1/cert.pem")).expect("new cert");
    assert_ne!(old, new, "agent 1 was not given a new certificate");

    // The revoked enclave as its holder has it, with the list beside it.
    let dir = copy_enclave(&ks, "agent_2", &base.join("with_list"));
    for f in ["cert.pem", "key.pem", "permissions.p7s"] {
        std::fs::copy(revoked.join(f), dir.join(f)).expect("copy");
    }
    refused(&dir, "cert.pem", "revoked on");
    let e = check_enclave(&dir).expect_err("revoked");
    assert!(
        e.contains(&dir.join("crl.pem").display().to_string()),
        "{e}"
    );

    // Another keystore's list (another identity CA).
    let other = made(&base.join("other"));
    let out = keystore_with(&other, &["--revoke", "agent_2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dir = copy_enclave(&ks, "agent_2", &base.join("foreign_list"));
    std::fs::copy(other.join("public/crl.pem"), dir.join("crl.pem")).expect("copy");
    refused(&dir, "crl.pem", "not signed by the identity CA");

    // A name that is not an enclave.
    let out = keystore_with(&ks, &["--revoke", "agent_x"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("'agent_x' is not an enclave"));
    let _ = std::fs::remove_dir_all(&base);
}

/// The governance's RTPS protection, as `keystore.sh` wrote it.
fn rtps_protection(ks: &Path) -> String {
    let xml = std::fs::read_to_string(ks.join("enclaves/governance.xml")).expect("governance.xml");
    let from = xml
        .find("<rtps_protection_kind>")
        .expect("rtps_protection_kind")
        + 22;
    let to = from + xml[from..].find('<').expect("closing tag");
    xml[from..to].to_string()
}

/// `keystore.sh --origin-authentication on|off` writes the governance's RTPS protection and
/// signs it (on when not given: docs/decisions.md, Origin authentication by default); run
/// again it keeps what the keystore has, and asking the other value of an existing keystore
/// is refused naming the governance (it is signed once, for every enclave), changing nothing.
#[test]
fn origin_authentication_is_chosen_when_the_keystore_is_made() {
    let base = scratch("origin");
    let default = base.join("default");
    let out = keystore(&default);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        rtps_protection(&default),
        "ENCRYPT_WITH_ORIGIN_AUTHENTICATION"
    );
    for (value, kind) in [
        ("on", "ENCRYPT_WITH_ORIGIN_AUTHENTICATION"),
        ("off", "ENCRYPT"),
    ] {
        let ks = base.join(value);
        let out = keystore_with(&ks, &["--origin-authentication", value]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(rtps_protection(&ks), kind);
        for name in ["world", "agent_2"] {
            check_enclave(&ks.join("enclaves/formation").join(name))
                .unwrap_or_else(|e| panic!("{value} {name}: {e}"));
        }
        // Run again without the option: reused as it is, no warning.
        let out = keystore(&ks);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success() && !stderr.contains("warning"),
            "{stderr}"
        );
        assert_eq!(rtps_protection(&ks), kind);
        // The other value: refused, the governance untouched.
        let before = std::fs::read(ks.join("enclaves/governance.p7s")).expect("p7s");
        let other = if value == "on" { "off" } else { "on" };
        let out = keystore_with(&ks, &["--origin-authentication", other]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("governance.xml has rtps_protection_kind") && stderr.contains(kind),
            "{stderr}"
        );
        assert_eq!(
            std::fs::read(ks.join("enclaves/governance.p7s")).expect("p7s"),
            before
        );
    }
    let out = keystore_with(&base.join("bad"), &["--origin-authentication", "yes"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected on or off, got 'yes'"));
    let _ = std::fs::remove_dir_all(&base);
}

/// The world's certificate again, valid from 2020-01-01 to 2020-01-02.
fn expired_cert(ks: &Path, dir: &Path) -> Vec<u8> {
    use openssl::asn1::Asn1Time;
    use openssl::hash::MessageDigest;
    use openssl::pkey::PKey;
    use openssl::x509::X509;
    let read = |p: PathBuf| std::fs::read(p).expect("pem");
    let ca = X509::from_pem(&read(ks.join("public/identity_ca.cert.pem"))).expect("ca");
    let ca_key =
        PKey::private_key_from_pem(&read(ks.join("private/identity_ca.key.pem"))).expect("key");
    let cert = X509::from_pem(&read(dir.join("cert.pem"))).expect("cert");
    let mut b = X509::builder().expect("builder");
    b.set_version(2).expect("version");
    b.set_subject_name(cert.subject_name()).expect("subject");
    b.set_issuer_name(ca.subject_name()).expect("issuer");
    b.set_pubkey(&cert.public_key().expect("pubkey"))
        .expect("pubkey");
    b.set_serial_number(cert.serial_number()).expect("serial");
    b.set_not_before(&Asn1Time::from_unix(1_577_836_800).expect("t"))
        .expect("nb");
    b.set_not_after(&Asn1Time::from_unix(1_577_923_200).expect("t"))
        .expect("na");
    b.sign(&ca_key, MessageDigest::sha256()).expect("sign");
    b.build().to_pem().expect("pem")
}
