//! The one shape of a refused input: `error: FLAG: REASON`, exit 2, nothing started.

use std::process::ExitCode;

use formation_core::Exit;

/// A flag (or the scenario) that cannot be used, and why.
#[derive(Debug, PartialEq)]
pub struct BadInput {
    pub flag: String,
    pub reason: String,
}

impl BadInput {
    pub fn new(flag: &str, reason: impl std::fmt::Display) -> BadInput {
        BadInput {
            flag: flag.to_string(),
            reason: reason.to_string(),
        }
    }

    /// Prints `error: FLAG: REASON` and gives the exit status (2).
    pub fn report(self) -> ExitCode {
        eprintln!("error: {}: {}", self.flag, self.reason);
        Exit::BadInput.into()
    }
}
