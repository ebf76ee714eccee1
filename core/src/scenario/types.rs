//! The validated scenario: what every node reads.

use std::fmt;

use crate::poly::Poly;

/// A scenario that failed to load: the field at fault and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ScenarioError {
    pub field: String,
    pub reason: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

pub(crate) fn err<T>(
    field: impl Into<String>,
    reason: impl Into<String>,
) -> Result<T, ScenarioError> {
    Err(ScenarioError {
        field: field.into(),
        reason: reason.into(),
    })
}

/// Radii and distances of the agent model (Fig. 2).
#[derive(Clone, Debug, PartialEq)]
pub struct Radii {
    /// Body radius r_a.
    pub r_a: f64,
    /// Sensing (communication) range r_s.
    pub r_s: f64,
    /// Radius r_z within which collision avoidance is active.
    pub r_z: f64,
    /// Collision-avoidance region r_c.
    pub r_c: f64,
    /// Safety distance d_s.
    pub d_s: f64,
    /// Hysteresis epsilon: edges are added below r_s - epsilon, removed at r_s.
    pub epsilon: f64,
}

/// How mu_1 and mu_2 were obtained.
#[derive(Clone, Debug, PartialEq)]
pub enum MuSource {
    /// Both given in the scenario.
    Given,
    /// Computed from our reading of Remark 2 (see [`super::design::remark2_mu_max`]).
    Remark2 { mu_max: f64 },
}

/// One edge of the initial uncertain graph G(t0, theta), 0-based ends with `i < j`.
#[derive(Clone, Debug, PartialEq)]
pub struct UncertainEdge {
    pub i: usize,
    pub j: usize,
    pub weight: Poly,
    /// The weight as written in the file (or the default weight's text).
    pub weight_text: String,
}

/// Initial state and formation offset tau_i of one agent.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentInit {
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub offset: Vec<f64>,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Position dimension n.
    pub dimension: usize,
    pub radii: Radii,
    pub mu1: f64,
    pub mu2: f64,
    /// A bound on |u_i| that no valid command exceeds (`model.u_max`); when absent the world
    /// derives one from the controller (`formation_agent::controller::input_bound`).
    pub u_max: Option<f64>,
    pub mu_source: MuSource,
    pub parameters: Vec<String>,
    /// The s_i(theta) >= 0 that define Omega (eq. 3).
    pub constraints: Vec<Poly>,
    pub constraint_texts: Vec<String>,
    /// A box known to contain Omega, used for sampling it.
    pub bounds: Vec<(f64, f64)>,
    /// The theta the world applies to the link weights.
    pub theta: Vec<f64>,
    pub agents: Vec<AgentInit>,
    pub edges: Vec<UncertainEdge>,
    /// Formation edges E^f, 0-based with `i < j`, sorted.
    pub formation_edges: Vec<(usize, usize)>,
    pub dt: f64,
    pub t_final: f64,
    /// `simulation.record_every` when the file gives it; else the run picks a bounded default.
    pub record_every: Option<usize>,
    /// Findings that do not refuse the scenario (Assumption 3, errata item 3).
    pub warnings: Vec<String>,
    /// SHA-256 of the scenario text, hex: a certificate carries the digest of the file it
    /// certifies, and a node ignores a certificate for another scenario.
    pub digest: String,
}
