//! The certifier's answer, shared by the certifier (which decides it), the world and the
//! agents (which read it from `/formation/certificate` and exit with its code).

use crate::exit::Exit;

/// The answer to "is G(t0, theta) connected for every theta in Omega?".
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// A solved, a-posteriori verified certificate (Theorem 1 or the structured margin).
    Certified,
    /// A witness theta in Omega where the graph is not connected.
    Refuted,
    /// Neither: the SDP did not certify and no witness was found (or they contradict).
    Inconclusive,
}

impl Verdict {
    /// As serialised: `certified`, `refuted`, `inconclusive`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Certified => "certified",
            Verdict::Refuted => "refuted",
            Verdict::Inconclusive => "inconclusive",
        }
    }

    /// The verdict of a refusal (a certificate with `certified = false`) as its message
    /// spells it: refuted when it says so, else inconclusive (also for a word this build does
    /// not know, or a contradictory "certified").
    pub fn of_refusal(verdict: &str) -> Verdict {
        match verdict.parse() {
            Ok(Verdict::Refuted) => Verdict::Refuted,
            _ => Verdict::Inconclusive,
        }
    }

    /// The exit status of a process that ends on this verdict.
    pub fn exit(self) -> Exit {
        match self {
            Verdict::Certified => Exit::Ok,
            Verdict::Refuted => Exit::Refuted,
            Verdict::Inconclusive => Exit::Inconclusive,
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Verdict {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Verdict::Certified, Verdict::Refuted, Verdict::Inconclusive]
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| format!("unknown verdict '{s}' (certified, refuted or inconclusive)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts_round_trip_and_map_to_their_exit() {
        for v in [Verdict::Certified, Verdict::Refuted, Verdict::Inconclusive] {
            assert_eq!(v.as_str().parse::<Verdict>(), Ok(v));
        }
        assert!("maybe".parse::<Verdict>().is_err());
        assert_eq!(Verdict::of_refusal("refuted"), Verdict::Refuted);
        for other in ["inconclusive", "certified", "", "maybe"] {
            assert_eq!(Verdict::of_refusal(other), Verdict::Inconclusive, "{other}");
        }
        assert_eq!(Verdict::Refuted.exit().code(), 4);
        assert_eq!(Verdict::Inconclusive.exit().code(), 6);
    }
}
