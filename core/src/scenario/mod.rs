//! Scenario files: one TOML file describes a whole run (agent model, uncertainty, initial
//! uncertain graph, desired formation, initial states, integration settings).
//!
//! [`Scenario::from_toml_str`] parses and validates; every error names the offending field
//! (`graph.edges[2].weight`, `agents[4].position`, ...) and says why. Agent ids are 1-based
//! in files, as in the paper, and 0-based in memory.
//!
//! Decisions on the paper's silences (also in the README):
//! - The initial edge set E(t0) is exactly the listed `graph.edges`. A listed edge must be
//!   within sensing range (|x_ij(t0)| < r_s). An unlisted pair closer than r_s - epsilon
//!   would be an edge under the hysteresis of Fig. 2 with no stated weight, so it is an
//!   error unless `graph.default_weight` gives one; an unlisted pair in [r_s - epsilon, r_s)
//!   is legitimately not (yet) an edge.
//! - The realised theta defaults to the midpoint of the sampling box `uncertainty.bounds`
//!   (itself defaulting to [-1, 1] per parameter), and must lie in Omega.
//! - With `uncertainty.constraints = []` the box `uncertainty.bounds` is Omega (one
//!   constraint (hi - t)(t - lo) >= 0 per parameter), not all of R^r.
//! - The formation graph E^f must connect all agents: preserving it is what keeps G(t)
//!   connected (Theorem 2).
//!
//! Layout: [`types`] (the validated scenario), `raw` (the file as serde reads it), `validate`
//! (raw -> validated, every rule of the format), [`design`] (Remark 2's mu defaults, which
//! validation resolves last, and samples of Omega; it reads the types only), `exact_texts`
//! (the polynomials as written, exactly).

use std::path::Path;

pub mod design;
mod exact_texts;
mod raw;
mod types;
mod validate;

pub use types::{AgentInit, MuSource, Radii, Scenario, ScenarioError, UncertainEdge};
pub use validate::{horizon_problem, theta_problem, MAX_STEPS};

use crate::vector::sub;
use types::err;

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).or_else(|e| {
            err(
                path.display().to_string(),
                format!("cannot read the scenario file: {e}"),
            )
        })?;
        Scenario::from_toml_str(&text)
    }

    /// Parses and validates scenario text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let raw: raw::RawScenario = toml::from_str(text).or_else(|e: toml::de::Error| {
            let field = match e.span() {
                Some(span) => {
                    let (line, col) = line_col(text, span.start);
                    format!("scenario (line {line}, column {col})")
                }
                None => "scenario".to_string(),
            };
            err(field, e.message().to_string())
        })?;
        let mut scenario = validate::build(raw)?;
        scenario.digest = digest(text);
        Ok(scenario)
    }

    /// Number of agents N.
    pub fn n_agents(&self) -> usize {
        self.agents.len()
    }

    /// Number of uncertain parameters r.
    pub fn n_params(&self) -> usize {
        self.parameters.len()
    }

    /// The initial weights G_ij(t0, theta) at a given theta, as (i, j, w) with i < j.
    pub fn weights_at(&self, theta: &[f64]) -> Vec<(usize, usize, f64)> {
        self.edges
            .iter()
            .map(|e| (e.i, e.j, e.weight.eval(theta)))
            .collect()
    }

    /// True when theta satisfies every s_i(theta) >= 0.
    pub fn in_omega(&self, theta: &[f64]) -> bool {
        self.constraints.iter().all(|s| s.eval(theta) >= 0.0)
    }

    /// tau_i - tau_j.
    pub fn tau_ij(&self, i: usize, j: usize) -> Vec<f64> {
        sub(&self.agents[i].offset, &self.agents[j].offset)
    }

    /// True when (i, j) is a formation edge (either order).
    pub fn is_formation_edge(&self, i: usize, j: usize) -> bool {
        let key = (i.min(j), i.max(j));
        self.formation_edges.binary_search(&key).is_ok()
    }
}

impl Scenario {
    /// Why `theta` cannot be this scenario's realised theta (see [`theta_problem`]).
    pub fn theta_problem(&self, theta: &[f64]) -> Option<String> {
        theta_problem(
            theta,
            self.n_params(),
            (&self.parameters, &self.constraints, &self.constraint_texts),
        )
    }
}

impl Scenario {
    /// Why a certificate carrying `digest` is not this scenario's (`None` when it is): a
    /// certificate certifies one scenario file, named by its SHA-256.
    pub fn foreign_certificate(&self, digest: &str) -> Option<String> {
        (digest != self.digest).then(|| {
            let shown = if digest.is_empty() { "none" } else { digest };
            format!(
                "its scenario digest {shown} is not this scenario's ({})",
                self.digest
            )
        })
    }
}

/// SHA-256 of `text`, lower-case hex.
pub fn digest(text: &str) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_is_sha256_of_the_text() {
        assert_eq!(
            digest("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let text = include_str!("../../../scenarios/example2.toml");
        let s = Scenario::from_toml_str(text).unwrap();
        assert_eq!(s.digest, digest(text));
        let other = Scenario::from_toml_str(&text.replace("name = \"example2\"", "name = \"x\""));
        let other = other.unwrap();
        assert_ne!(other.digest, s.digest);
        assert_eq!(s.foreign_certificate(&s.digest), None);
        let why = s.foreign_certificate(&other.digest).unwrap();
        assert!(
            why.contains(&other.digest) && why.contains(&s.digest),
            "{why}"
        );
        assert!(s.foreign_certificate("").unwrap().contains("digest none"));
    }

    /// `constraints = []` used to make Omega all of R^r (the certifier's witness search then
    /// "refuted" at theta = (-254, -153)); the bounds define Omega instead.
    #[test]
    fn no_constraints_means_omega_is_the_bounds_box() {
        let text = include_str!("../../../scenarios/example2.toml")
            .replace("constraints = [\"1 - t1^2 - t2^2\"]", "constraints = []")
            .replace(
                "bounds = [[-1, 1], [-1, 1]]",
                "bounds = [[-1, 1], [-0.5, 2]]",
            );
        assert!(text.contains("constraints = []"));
        let s = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(s.constraints.len(), 2);
        assert_eq!(s.constraint_texts[1], "(2 - t2)*(t2 - (-0.5))");
        for (theta, inside) in [
            ([0.0, 0.0], true),
            ([1.0, 2.0], true),
            ([-1.0, -0.5], true),
            ([0.0, -0.6], false),
            ([1.01, 0.0], false),
            ([-254.0, -153.0], false),
        ] {
            assert_eq!(s.in_omega(&theta), inside, "{theta:?}");
        }
    }
}
