//! What every node binary does before and around its node: the command-line checks, with one
//! message shape (`error: FLAG: REASON`, exit 2, nothing started), and running the node.

use std::path::Path;
use std::process::ExitCode;

use formation_core::{Exit, Scenario};

pub use crate::bad_input::BadInput;
use crate::security::{Security, SecurityEnv};

/// The scenario of `--scenario`, validated (the reason names the field).
pub fn scenario(path: &Path) -> Result<Scenario, BadInput> {
    Scenario::load(path).map_err(|e| BadInput::new("--scenario", e))
}

/// The node's DDS Security from `--enclave` or the `ROS_SECURITY_*` variables
/// ([`crate::security::resolve`]; `node` is the fully qualified node name), its enclave's files
/// checked: a bad one is refused here, before anything exists on the network, naming the
/// setting.
pub fn security(enclave: Option<&Path>, node: &str) -> Result<Security, BadInput> {
    let env =
        SecurityEnv::from_process().with_enclave_arg(crate::ros_args::current().enclave.as_deref());
    crate::security::resolve(enclave, &env, node)
        .map_err(|refusal| BadInput::new(refusal.setting, refusal.reason))
}

/// `v` when it is a finite number > 0.
pub fn positive(flag: &str, v: f64) -> Result<f64, BadInput> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(BadInput::new(
            flag,
            format!("must be a positive number, got {v}"),
        ))
    }
}

/// `v` when it is a finite number >= 0.
pub fn non_negative(flag: &str, v: f64) -> Result<f64, BadInput> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(BadInput::new(
            flag,
            format!("must be a number >= 0, got {v}"),
        ))
    }
}

/// `k` when it is at least 1.
pub fn at_least_one(flag: &str, k: u64) -> Result<u64, BadInput> {
    if k >= 1 {
        Ok(k)
    } else {
        Err(BadInput::new(flag, "must be at least 1"))
    }
}

/// Runs the node's `main` future ([`crate::run_local`]) and exits with its status.
pub fn run_node(node: impl std::future::Future<Output = Exit>) -> ExitCode {
    match crate::run_local(node) {
        Ok(code) => code.into(),
        Err(e) => {
            eprintln!("error: tokio runtime: {e}");
            Exit::Failure.into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_flag_and_the_reason() {
        assert_eq!(positive("--x", 2.0), Ok(2.0));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = positive("--x", bad).unwrap_err();
            assert_eq!(e.flag, "--x");
            assert!(e.reason.starts_with("must be a positive number"), "{e:?}");
        }
        assert_eq!(non_negative("--m", 0.0), Ok(0.0));
        assert!(non_negative("--m", -0.5).is_err());
        assert_eq!(at_least_one("--k", 1), Ok(1));
        assert_eq!(
            at_least_one("--k", 0).unwrap_err().reason,
            "must be at least 1"
        );
        let e = scenario(Path::new("/nonexistent.toml")).unwrap_err();
        assert_eq!(e.flag, "--scenario");
        assert!(e.reason.contains("cannot read"), "{e:?}");
    }
}
