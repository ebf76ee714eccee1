//! DDS Security (SROS2-style enclaves) for a node: which enclave, if any, and a check of its
//! files before anything exists on the network.
//!
//! # Which enclave ([`resolve`])
//! - `--enclave DIR`: that enclave directory, always enforced (asked for explicitly).
//! - else the ROS convention, as rcl reads it: security only with `ROS_SECURITY_ENABLE=true`;
//!   the enclave is `ROS_SECURITY_KEYSTORE/enclaves/E` with E `ROS_SECURITY_ENCLAVE_OVERRIDE`,
//!   or the node's fully qualified name (`/formation/world`). Deviation from rcl, whose
//!   default enclave is `/`: our keystore (`launch_scripts/keystore.sh`) has one enclave per
//!   node, named like the node, so the default names the node's own.
//!   `ROS_SECURITY_STRATEGY=Enforce`: a missing keystore or enclave is an error; any other
//!   strategy (rcl's Permissive, the default) runs unsecured when the enclave directory does
//!   not exist, as rcl does, and says so on stderr. An enclave that exists is checked in
//!   both strategies: a broken file is never silently ignored.
//!
//! # What is checked ([`check_enclave`])
//! RustDDS refuses a broken enclave too, but as "Validating local identity failed" or a
//! "not allowed by security" error at participant creation, often without the file, and it
//! does not look at certificate dates at all. So we check first, with OpenSSL (the library
//! RustDDS's plugins use): every file present and parseable; each certificate within its
//! validity period; `cert.pem` signed by `identity_ca.cert.pem`; `key.pem` the key of
//! `cert.pem`; `governance.p7s` and `permissions.p7s` S/MIME documents whose signature and
//! content verify against `permissions_ca.cert.pem`; a grant in the permissions for the
//! certificate's subject, valid now; with the optional `crl.pem`, a revocation list signed
//! by the identity CA that does not list `cert.pem`.

use std::path::{Path, PathBuf};

use openssl::asn1::Asn1Time;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::store::X509StoreBuilder;
use openssl::x509::{CrlStatus, X509Crl, X509};

use ros2_client::dds::rustdds::{DomainParticipantBuilder, DomainParticipantSecurityConfigFiles};

/// The six files of an enclave (SROS2 / rmw_dds_common names, as RustDDS loads them).
pub const IDENTITY_CA: &str = "identity_ca.cert.pem";
pub const CERT: &str = "cert.pem";
pub const KEY: &str = "key.pem";
pub const PERMISSIONS_CA: &str = "permissions_ca.cert.pem";
pub const GOVERNANCE: &str = "governance.p7s";
pub const PERMISSIONS: &str = "permissions.p7s";
/// Optional (rmw_dds_common's name): the identity CA's revocation list, which RustDDS
/// (patch 26) applies to every peer at its handshake, and [`check_enclave`] to the node's own
/// certificate.
pub const CRL: &str = "crl.pem";

/// How a node joins the domain.
#[derive(Debug, Clone, PartialEq)]
pub enum Security {
    /// Plain DDS (no enclave asked for, or Permissive without one).
    Off,
    /// DDS Security with the enclave in this directory (checked by [`check_enclave`]).
    Enclave(PathBuf),
}

/// An enclave that cannot be used, refused before the node starts: the setting that asked for
/// it (`--enclave` or `ROS_SECURITY_KEYSTORE`) and why. The command line reports it like any
/// bad flag (`cli::security`); this module knows nothing of the command line.
#[derive(Debug, PartialEq)]
pub struct Refusal {
    pub setting: &'static str,
    pub reason: String,
}

impl Refusal {
    fn new(setting: &'static str, reason: impl std::fmt::Display) -> Refusal {
        Refusal {
            setting,
            reason: reason.to_string(),
        }
    }
}

/// The `ROS_SECURITY_*` variables that matter (read once, so tests need no environment).
#[derive(Debug, Default, Clone)]
pub struct SecurityEnv {
    pub enable: Option<String>,
    pub keystore: Option<String>,
    pub enclave_override: Option<String>,
    pub strategy: Option<String>,
}

impl SecurityEnv {
    pub fn from_process() -> SecurityEnv {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
        SecurityEnv {
            enable: var("ROS_SECURITY_ENABLE"),
            keystore: var("ROS_SECURITY_KEYSTORE"),
            enclave_override: var("ROS_SECURITY_ENCLAVE_OVERRIDE"),
            strategy: var("ROS_SECURITY_STRATEGY"),
        }
    }

    /// The environment with `--ros-args -e ENCLAVE`: as in rcl, `ROS_SECURITY_ENCLAVE_OVERRIDE`
    /// wins over the argument, which wins over the node's own name.
    pub fn with_enclave_arg(mut self, enclave: Option<&str>) -> SecurityEnv {
        if self.enclave_override.is_none() {
            self.enclave_override = enclave.map(str::to_string);
        }
        self
    }

    fn enabled(&self) -> bool {
        self.enable.as_deref().map(str::trim) == Some("true")
    }

    fn enforce(&self) -> bool {
        self.strategy.as_deref().map(str::trim) == Some("Enforce")
    }
}

/// The node's security: from `--enclave` (`flag`), else from `env`, checked
/// ([`check_enclave`]). `node` is the fully qualified node name (the default enclave).
pub fn resolve(flag: Option<&Path>, env: &SecurityEnv, node: &str) -> Result<Security, Refusal> {
    if let Some(dir) = flag {
        check_enclave(dir).map_err(|e| Refusal::new("--enclave", e))?;
        return Ok(Security::Enclave(dir.to_path_buf()));
    }
    if !env.enabled() {
        return Ok(Security::Off);
    }
    let Some(dir) = env_enclave_dir(env, node)? else {
        return Ok(Security::Off);
    };
    check_enclave(&dir).map_err(|e| Refusal::new("ROS_SECURITY_KEYSTORE", e))?;
    Ok(Security::Enclave(dir))
}

/// The enclave directory named by the environment; `None` when it is absent and the
/// strategy is not Enforce (rcl's Permissive: unsecured, said on stderr).
fn env_enclave_dir(env: &SecurityEnv, node: &str) -> Result<Option<PathBuf>, Refusal> {
    let flag = "ROS_SECURITY_KEYSTORE";
    let enclave = env.enclave_override.as_deref().unwrap_or(node);
    let missing = |why: String| -> Result<Option<PathBuf>, Refusal> {
        if env.enforce() {
            Err(Refusal::new(
                flag,
                format!("{why} (ROS_SECURITY_STRATEGY=Enforce)"),
            ))
        } else {
            eprintln!("warning: {flag}: {why}; running WITHOUT security (strategy not Enforce)");
            Ok(None)
        }
    };
    let Some(keystore) = env.keystore.as_deref() else {
        return missing("ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is unset".into());
    };
    let dir = Path::new(keystore)
        .join("enclaves")
        .join(enclave.trim_start_matches('/'));
    if !dir.is_dir() {
        return missing(format!("no enclave directory {}", dir.display()));
    }
    Ok(Some(dir))
}

/// Checks every file of the enclave in `dir`; the error names the file and the reason.
pub fn check_enclave(dir: &Path) -> Result<(), String> {
    if !dir.is_dir() {
        return Err(format!("{}: not a directory", dir.display()));
    }
    let identity_ca = certificate(dir, IDENTITY_CA)?;
    let permissions_ca = certificate(dir, PERMISSIONS_CA)?;
    let cert = certificate(dir, CERT)?;
    let file = |name: &str| dir.join(name).display().to_string();
    let signed = identity_ca
        .public_key()
        .and_then(|k| cert.verify(&k))
        .map_err(|e| format!("{}: cannot verify its signature: {e}", file(CERT)))?;
    if !signed {
        return Err(format!(
            "{}: not signed by the identity CA {}",
            file(CERT),
            file(IDENTITY_CA)
        ));
    }
    let key = private_key(dir)?;
    let matches = cert
        .public_key()
        .map(|p| p.public_eq(&key))
        .unwrap_or(false);
    if !matches {
        return Err(format!("{}: not the key of {}", file(KEY), file(CERT)));
    }
    not_revoked(dir, &cert, &identity_ca)?;
    signed_document(dir, GOVERNANCE, &permissions_ca)?;
    let permissions = signed_document(dir, PERMISSIONS, &permissions_ca)?;
    check_grant(&permissions, &subject(&cert))
        .map_err(|reason| format!("{}: {reason}", file(PERMISSIONS)))
}

fn read(dir: &Path, name: &str) -> Result<Vec<u8>, String> {
    let path = dir.join(name);
    std::fs::read(&path).map_err(|e| format!("{}: cannot read: {e}", path.display()))
}

/// An X.509 certificate (PEM) valid now.
fn certificate(dir: &Path, name: &str) -> Result<X509, String> {
    let path = dir.join(name).display().to_string();
    let cert = X509::from_pem(&read(dir, name)?)
        .map_err(|e| format!("{path}: not a PEM X.509 certificate: {e}"))?;
    let now = Asn1Time::days_from_now(0).map_err(|e| format!("{path}: the time now: {e}"))?;
    if cert.not_after() < now {
        return Err(format!("{path}: expired on {}", cert.not_after()));
    }
    if cert.not_before() > now {
        return Err(format!("{path}: not valid before {}", cert.not_before()));
    }
    Ok(cert)
}

/// Without `crl.pem`, nothing to check; with it, a list the identity CA signed that does not
/// revoke `cert` (its nextUpdate is not enforced, as RustDDS does not: a stale list still
/// revokes what it lists).
fn not_revoked(dir: &Path, cert: &X509, identity_ca: &X509) -> Result<(), String> {
    let path = dir.join(CRL);
    if !path.exists() {
        return Ok(());
    }
    let shown = path.display().to_string();
    let crl = X509Crl::from_pem(&read(dir, CRL)?)
        .map_err(|e| format!("{shown}: not a PEM X.509 CRL: {e}"))?;
    let signed = identity_ca
        .public_key()
        .and_then(|k| crl.verify(&k))
        .map_err(|e| format!("{shown}: cannot verify its signature: {e}"))?;
    if !signed {
        return Err(format!(
            "{shown}: not signed by the identity CA {}",
            dir.join(IDENTITY_CA).display()
        ));
    }
    if let CrlStatus::Revoked(entry) = crl.get_by_cert(cert) {
        return Err(format!(
            "{}: revoked on {} (serial {}, {shown})",
            dir.join(CERT).display(),
            entry.revocation_date(),
            serial_hex(cert)
        ));
    }
    Ok(())
}

fn serial_hex(cert: &X509) -> String {
    cert.serial_number()
        .to_bn()
        .and_then(|b| b.to_hex_str().map(|h| h.to_string()))
        .unwrap_or_else(|_| "?".into())
}

fn private_key(dir: &Path) -> Result<PKey<Private>, String> {
    PKey::private_key_from_pem(&read(dir, KEY)?).map_err(|e| {
        format!(
            "{}: not an unencrypted PEM private key: {e}",
            dir.join(KEY).display()
        )
    })
}

/// The content of an S/MIME signed document, verified against the permissions CA (the
/// signature and the content's digest; the signer must be that CA's certificate).
fn signed_document(dir: &Path, name: &str, ca: &X509) -> Result<String, String> {
    let path = dir.join(name).display().to_string();
    let bytes = read(dir, name)?;
    let (pkcs7, content) = Pkcs7::from_smime(&bytes)
        .map_err(|e| format!("{path}: not an S/MIME signed document: {e}"))?;
    let Some(content) = content else {
        // RustDDS reads only the multipart/signed (detached, clear-text) layout.
        return Err(format!(
            "{path}: not a multipart/signed S/MIME document (openssl smime -sign -text)"
        ));
    };
    let verified = verify_signed(&pkcs7, &content, ca).map_err(|e| {
        format!("{path}: its signature does not verify against {PERMISSIONS_CA}: {e}")
    })?;
    String::from_utf8(verified).map_err(|_| format!("{path}: the signed content is not UTF-8"))
}

fn verify_signed(
    pkcs7: &Pkcs7,
    content: &[u8],
    ca: &X509,
) -> Result<Vec<u8>, openssl::error::ErrorStack> {
    let mut signers = Stack::new()?;
    signers.push(ca.clone())?;
    let store = X509StoreBuilder::new()?.build();
    let mut out = Vec::new();
    // NOINTERN: the signer is looked up in `signers` only (certificates embedded in the
    // document do not count); NOVERIFY: the signer is the CA itself, nothing to chain; TEXT:
    // strip the text/plain header that `smime -sign -text` added, as RustDDS does.
    let flags = Pkcs7Flags::NOINTERN | Pkcs7Flags::NOVERIFY | Pkcs7Flags::TEXT;
    pkcs7.verify(&signers, &store, Some(content), Some(&mut out), flags)?;
    Ok(out)
}

/// The certificate's subject as the permissions document writes it (`CN=/formation/world`).
fn subject(cert: &X509) -> String {
    cert.subject_name()
        .entries()
        .map(|e| {
            let key = e.object().nid().short_name().unwrap_or("?");
            let value = e.data().to_string().unwrap_or_default();
            format!("{key}={value}")
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// A `<grant>` for `subject` whose validity holds now (a plain text scan: the signature
/// already vouches for the document, this only makes the refusal precise).
fn check_grant(xml: &str, subject: &str) -> Result<(), String> {
    let want = format!("<subject_name>{subject}</subject_name>");
    let Some(grant) = xml.split("<grant").skip(1).find(|g| g.contains(&want)) else {
        return Err(format!("no grant for the certificate's subject {subject}"));
    };
    let field = |tag: &str| {
        let open = format!("<{tag}>");
        let start = grant.find(&open)? + open.len();
        let end = grant[start..].find('<')? + start;
        Some(grant[start..end].trim().to_string())
    };
    let (Some(nb), Some(na)) = (field("not_before"), field("not_after")) else {
        return Err(format!("the grant for {subject} has no validity"));
    };
    let now = now_utc();
    // xs:dateTime in UTC compares as text once cut to YYYY-MM-DDThh:mm:ss.
    let cut = |s: &str| s.chars().take(19).collect::<String>();
    if cut(&na) < now {
        return Err(format!("the grant for {subject} expired on {na}"));
    }
    if cut(&nb) > now {
        return Err(format!("the grant for {subject} is not valid before {nb}"));
    }
    Ok(())
}

/// Now, as `YYYY-MM-DDThh:mm:ss` in UTC.
fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The proleptic Gregorian date of `z` days since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// A RustDDS participant on `domain` with `security` (SROS2 keys are unencrypted: no
/// password), what ros2-client's `Context::with_options` would build.
pub fn participant_builder(domain: u16, security: &Security) -> DomainParticipantBuilder {
    let builder = DomainParticipantBuilder::new(domain);
    match security {
        Security::Off => builder,
        Security::Enclave(dir) => builder.builtin_security(
            DomainParticipantSecurityConfigFiles::with_ros_default_names(dir, String::new()),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_enclave_override_wins_over_the_enclave_argument() {
        let env = |over: Option<&str>| SecurityEnv {
            enable: Some("true".into()),
            keystore: Some("/ks".into()),
            enclave_override: over.map(str::to_string),
            strategy: None,
        };
        let from_arg = env(None).with_enclave_arg(Some("/formation/agent_1"));
        assert_eq!(
            from_arg.enclave_override.as_deref(),
            Some("/formation/agent_1")
        );
        let over = env(Some("/formation/world")).with_enclave_arg(Some("/formation/agent_1"));
        assert_eq!(over.enclave_override.as_deref(), Some("/formation/world"));
        assert_eq!(env(None).with_enclave_arg(None).enclave_override, None);
    }

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_819), (2027, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    #[test]
    fn grants_are_matched_by_subject_and_dates() {
        let grant = |nb: &str, na: &str| {
            format!(
                "<permissions><grant name=\"x\"><subject_name>CN=/formation/world</subject_name>\
                 <validity><not_before>{nb}</not_before><not_after>{na}</not_after></validity>\
                 </grant></permissions>"
            )
        };
        let ok = grant("2020-01-01T00:00:00", "2999-01-01T00:00:00");
        assert_eq!(check_grant(&ok, "CN=/formation/world"), Ok(()));
        let e = check_grant(&ok, "CN=/formation/agent_1").unwrap_err();
        assert!(e.contains("no grant") && e.contains("agent_1"), "{e}");
        let old = grant("2020-01-01T00:00:00", "2021-01-01T00:00:00");
        let e = check_grant(&old, "CN=/formation/world").unwrap_err();
        assert!(e.contains("expired on 2021-01-01"), "{e}");
        let future = grant("2998-01-01T00:00:00Z", "2999-01-01T00:00:00Z");
        let e = check_grant(&future, "CN=/formation/world").unwrap_err();
        assert!(e.contains("not valid before 2998"), "{e}");
    }

    #[test]
    fn environment_follows_rcl() {
        let node = "/formation/world";
        let off = SecurityEnv::default();
        assert_eq!(resolve(None, &off, node), Ok(Security::Off));
        // Without ROS_SECURITY_ENABLE=true the keystore is not looked at.
        let not_enabled = SecurityEnv {
            keystore: Some("/nonexistent".into()),
            strategy: Some("Enforce".into()),
            ..SecurityEnv::default()
        };
        assert_eq!(resolve(None, &not_enabled, node), Ok(Security::Off));
        // Permissive: a missing enclave means unsecured.
        let permissive = SecurityEnv {
            enable: Some("true".into()),
            keystore: Some("/nonexistent".into()),
            ..SecurityEnv::default()
        };
        assert_eq!(resolve(None, &permissive, node), Ok(Security::Off));
        // Enforce: an error naming the directory.
        let enforce = SecurityEnv {
            strategy: Some("Enforce".into()),
            ..permissive.clone()
        };
        let e = resolve(None, &enforce, node).unwrap_err();
        assert_eq!(e.setting, "ROS_SECURITY_KEYSTORE");
        assert!(
            e.reason.contains("/nonexistent/enclaves/formation/world"),
            "{e:?}"
        );
        let no_keystore = SecurityEnv {
            keystore: None,
            ..enforce
        };
        let e = resolve(None, &no_keystore, node).unwrap_err();
        assert!(e.reason.contains("ROS_SECURITY_KEYSTORE is unset"), "{e:?}");
        // An explicit --enclave is always enforced.
        let e = resolve(Some(Path::new("/nonexistent")), &off, node).unwrap_err();
        assert_eq!(e.setting, "--enclave");
        assert!(e.reason.contains("/nonexistent: not a directory"), "{e:?}");
    }
}
