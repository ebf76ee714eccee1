//! The one exit-status table of the system. Every binary (`world_node`, `agent_node`,
//! `certifier_node`) and `launch.sh` exits with one of these codes, and a code means the same
//! thing wherever it appears. Each process's table (help texts, README) is generated from
//! [`Process::codes`], so the documentation cannot drift from the code.

use std::fmt::Write as _;

/// An exit status. `code()` is the process's exit code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Exit {
    /// The process did its part: the run completed, or the topology is certified.
    Ok,
    /// Anything unexpected: ROS start-up, output files, a solver that could not be set up.
    Failure,
    /// Bad command line or scenario; the message names the flag or field and the reason.
    BadInput,
    /// The run stopped early on a non-finite input or state (nothing after it was applied).
    Stopped,
    /// The certificate refuted the initial topology: a witness theta in Omega where
    /// G(t0, theta) is disconnected. No control was applied.
    Refuted,
    /// A process was lost: a missing command past the step timeout, no state from the world,
    /// no certificate in time, or a certifier that died without a verdict.
    Lost,
    /// The certificate is inconclusive: neither certified nor refuted. No control was applied.
    Inconclusive,
    /// The run completed but an objective of Problem 1 failed: two agents collided, the
    /// graph lost connectivity, or a formation edge broke (the report says VIOLATED, with the
    /// first time and pair).
    Violated,
    /// `launch.sh --timeout` expired.
    Timeout,
    /// Stopped by SIGINT (128 + 2).
    Sigint,
    /// Stopped by SIGTERM (128 + 15).
    Sigterm,
}

impl Exit {
    /// Every status, in code order.
    pub const ALL: [Exit; 11] = [
        Exit::Ok,
        Exit::Failure,
        Exit::BadInput,
        Exit::Stopped,
        Exit::Refuted,
        Exit::Lost,
        Exit::Inconclusive,
        Exit::Violated,
        Exit::Timeout,
        Exit::Sigint,
        Exit::Sigterm,
    ];

    /// The exit code.
    pub const fn code(self) -> u8 {
        match self {
            Exit::Ok => 0,
            Exit::Failure => 1,
            Exit::BadInput => 2,
            Exit::Stopped => 3,
            Exit::Refuted => 4,
            Exit::Lost => 5,
            Exit::Inconclusive => 6,
            Exit::Violated => 7,
            Exit::Timeout => 124,
            Exit::Sigint => 130,
            Exit::Sigterm => 143,
        }
    }

    /// The status of an exit code, if it is one of the table's.
    pub fn from_code(code: i32) -> Option<Exit> {
        Exit::ALL.into_iter().find(|e| i32::from(e.code()) == code)
    }

    /// What the status means, whichever process ends with it.
    pub const fn meaning(self) -> &'static str {
        match self {
            Exit::Ok => "the run completed, the world finished, or the topology is certified",
            Exit::Failure => "any other failure (ROS start-up, output files, solver set-up)",
            Exit::BadInput => "bad flag or scenario; the message names it and the reason",
            Exit::Stopped => "the run stopped on a non-finite input or state (agent and step named)",
            Exit::Refuted => {
                "refuted: a witness theta in Omega where G(t0, theta) is disconnected; no control applied"
            }
            Exit::Lost => {
                "a process was lost: a missing command past the step timeout (agent and step named), \
                 nothing from the world or no certificate in time, a certifier that died without a verdict"
            }
            Exit::Inconclusive => {
                "the certificate is inconclusive (neither certified nor refuted); no control applied"
            }
            Exit::Violated => {
                "the run completed but an objective failed: a collision, lost connectivity or a \
                 broken formation edge (report: VIOLATED, first time and pair)"
            }
            Exit::Timeout => "launch.sh --timeout expired",
            Exit::Sigint => "stopped by SIGINT",
            Exit::Sigterm => "stopped by SIGTERM",
        }
    }

    /// The shell variable `launch.sh` reads the code from (`EXIT_LOST`, ...).
    pub const fn shell_name(self) -> &'static str {
        match self {
            Exit::Ok => "EXIT_OK",
            Exit::Failure => "EXIT_FAILURE",
            Exit::BadInput => "EXIT_BAD_INPUT",
            Exit::Stopped => "EXIT_STOPPED",
            Exit::Refuted => "EXIT_REFUTED",
            Exit::Lost => "EXIT_LOST",
            Exit::Inconclusive => "EXIT_INCONCLUSIVE",
            Exit::Violated => "EXIT_VIOLATED",
            Exit::Timeout => "EXIT_TIMEOUT",
            Exit::Sigint => "EXIT_SIGINT",
            Exit::Sigterm => "EXIT_SIGTERM",
        }
    }

    /// `EXIT_OK=0` ... one assignment a line, for `eval` in `launch.sh`.
    pub fn shell_assignments() -> String {
        Exit::ALL
            .iter()
            .map(|e| format!("{}={}\n", e.shell_name(), e.code()))
            .collect()
    }
}

impl From<Exit> for std::process::ExitCode {
    fn from(e: Exit) -> Self {
        std::process::ExitCode::from(e.code())
    }
}

/// The processes of the system, each with the statuses it can end with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Process {
    WorldRun,
    WorldSimulate,
    Agent,
    CertifierRun,
    CertifierCertify,
    Recorder,
    Launch,
}

impl Process {
    /// Every process, in the order of the README's table.
    pub const ALL: [Process; 7] = [
        Process::WorldRun,
        Process::WorldSimulate,
        Process::Agent,
        Process::CertifierRun,
        Process::CertifierCertify,
        Process::Recorder,
        Process::Launch,
    ];

    /// How the process is invoked.
    pub const fn command(self) -> &'static str {
        match self {
            Process::WorldRun => "world_node run",
            Process::WorldSimulate => "world_node simulate",
            Process::Agent => "agent_node",
            Process::CertifierRun => "certifier_node run",
            Process::CertifierCertify => "certifier_node certify",
            Process::Recorder => "recorder_node",
            Process::Launch => "launch.sh",
        }
    }

    /// The statuses this process ends with, each with what it means for this process.
    pub fn codes(self) -> Vec<(Exit, &'static str)> {
        const BAD: &str = "bad flag or scenario (the message names it)";
        const VIOLATED: &str =
            "the run completed with a collision, lost connectivity or a broken formation edge";
        const SIGNALS: [(Exit, &str); 2] = [(Exit::Sigint, "SIGINT"), (Exit::Sigterm, "SIGTERM")];
        let mut codes = match self {
            Process::WorldRun => vec![
                (Exit::Ok, "the run completed"),
                (Exit::BadInput, BAD),
                (Exit::Stopped, "stopped on a non-finite input"),
                (Exit::Refuted, "the certificate refuted the initial topology"),
                (
                    Exit::Lost,
                    "a missing command past the step timeout (agent and step named), or no certificate in time",
                ),
                (Exit::Inconclusive, "the certificate is inconclusive"),
                (Exit::Violated, VIOLATED),
            ],
            Process::WorldSimulate => vec![
                (Exit::Ok, "the run completed"),
                (Exit::BadInput, BAD),
                (Exit::Stopped, "stopped on a non-finite state"),
                (Exit::Violated, VIOLATED),
            ],
            Process::Agent => vec![
                (Exit::Ok, "the world finished"),
                (Exit::BadInput, BAD),
                (Exit::Refuted, "the certificate refuted the initial topology"),
                (
                    Exit::Lost,
                    "the world aborted the run, or nothing from it for --idle-timeout",
                ),
                (Exit::Inconclusive, "the certificate is inconclusive"),
            ],
            Process::CertifierRun | Process::CertifierCertify => vec![
                (Exit::Ok, "certified"),
                (Exit::BadInput, "bad input (unreadable or invalid scenario, invalid options)"),
                (
                    Exit::Refuted,
                    "refuted: a witness theta in Omega where G(t0, theta) is disconnected",
                ),
                (Exit::Inconclusive, "inconclusive: neither certified nor refuted"),
            ],
            Process::Recorder => vec![
                (Exit::Ok, "the world's final status and graph are recorded"),
                (Exit::BadInput, BAD),
                (Exit::Lost, "nothing from the world for --idle-timeout"),
            ],
            // The world's code, and its own for what only the launcher sees.
            Process::Launch => {
                let mut c = Process::WorldRun.codes();
                // Its own meanings of these (the signals and failure are added below).
                c.retain(|(e, _)| {
                    !matches!(
                        e,
                        Exit::BadInput | Exit::Lost | Exit::Failure | Exit::Sigint | Exit::Sigterm
                    )
                });
                c.extend([
                    (Exit::BadInput, "a bad launch.sh argument, or the world's"),
                    (
                        Exit::Lost,
                        "the certifier died without a verdict, a node froze for good (--watchdog), or the world's",
                    ),
                    (Exit::Timeout, "--timeout expired"),
                ]);
                c
            }
        };
        if !matches!(self, Process::WorldSimulate | Process::CertifierCertify) {
            codes.extend(SIGNALS);
        }
        codes.push((
            Exit::Failure,
            "any other failure (ROS start-up, output files)",
        ));
        codes.sort_by_key(|(e, _)| e.code());
        codes
    }

    /// The table as a help text: `Exit status: 0 = ..., 2 = ...`.
    pub fn help(self) -> String {
        let items: Vec<String> = self
            .codes()
            .iter()
            .map(|(e, what)| format!("{} = {what}", e.code()))
            .collect();
        format!("Exit status: {}.", items.join("; "))
    }
}

/// The README's exit-code table: one row a code, with the processes that end with it.
pub fn markdown_table() -> String {
    let mut s = String::from("| code | meaning | ends |\n|---|---|---|\n");
    for e in Exit::ALL {
        let who: Vec<String> = Process::ALL
            .iter()
            .filter(|p| p.codes().iter().any(|(c, _)| *c == e))
            .map(|p| format!("`{}`", p.command()))
            .collect();
        let _ = writeln!(s, "| {} | {} | {} |", e.code(), e.meaning(), who.join(", "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_distinct_and_round_trip() {
        for e in Exit::ALL {
            assert_eq!(Exit::from_code(i32::from(e.code())), Some(e));
            let same: Vec<_> = Exit::ALL.iter().filter(|x| x.code() == e.code()).collect();
            assert_eq!(same.len(), 1, "{e:?}");
        }
        assert_eq!(Exit::from_code(8), None);
        assert_eq!(Exit::from_code(-1), None);
    }

    #[test]
    fn shell_assignments_name_every_code() {
        let s = Exit::shell_assignments();
        assert_eq!(s.lines().count(), Exit::ALL.len());
        assert!(s.contains("EXIT_LOST=5\n") && s.contains("EXIT_SIGTERM=143\n"));
    }

    #[test]
    fn each_process_lists_a_code_once_with_failure() {
        for p in Process::ALL {
            let codes = p.codes();
            assert!(codes.iter().any(|(e, _)| *e == Exit::Failure), "{p:?}");
            for (e, _) in &codes {
                assert_eq!(
                    codes.iter().filter(|(c, _)| c == e).count(),
                    1,
                    "{p:?} {e:?}"
                );
            }
        }
    }

    #[test]
    fn help_and_table_show_the_certifier_codes() {
        let h = Process::CertifierCertify.help();
        assert!(h.starts_with("Exit status: 0 = certified; 1 = "), "{h}");
        assert!(
            h.contains("4 = refuted") && h.contains("6 = inconclusive"),
            "{h}"
        );
        let t = markdown_table();
        assert_eq!(t.lines().count(), 2 + Exit::ALL.len());
        let row = t.lines().find(|l| l.starts_with("| 6 |")).unwrap();
        assert!(
            row.contains("`agent_node`") && row.contains("`certifier_node certify`"),
            "{row}"
        );
        assert!(!row.contains("`world_node simulate`"), "{row}");
    }
}
