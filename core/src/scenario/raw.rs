//! The scenario file as serde reads it (`deny_unknown_fields`: a misspelt key is an error).
//! Validation is `validate`'s.

use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
    pub(super) name: String,
    #[serde(default)]
    pub(super) description: String,
    pub(super) model: RawModel,
    #[serde(default)]
    pub(super) uncertainty: RawUncertainty,
    pub(super) graph: RawGraph,
    pub(super) formation: RawFormation,
    pub(super) agents: Vec<RawAgent>,
    pub(super) simulation: RawSimulation,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawModel {
    pub(super) dimension: i64,
    pub(super) r_a: f64,
    pub(super) r_s: f64,
    pub(super) r_z: f64,
    pub(super) r_c: f64,
    pub(super) d_s: f64,
    pub(super) epsilon: f64,
    pub(super) mu_1: Option<f64>,
    pub(super) mu_2: Option<f64>,
    pub(super) u_max: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawUncertainty {
    #[serde(default)]
    pub(super) parameters: Vec<String>,
    #[serde(default)]
    pub(super) constraints: Vec<String>,
    pub(super) bounds: Option<Vec<Vec<f64>>>,
    pub(super) theta: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGraph {
    pub(super) default_weight: Option<String>,
    #[serde(default)]
    pub(super) edges: Vec<RawEdge>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEdge {
    pub(super) between: Vec<i64>,
    pub(super) weight: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFormation {
    pub(super) edges: Vec<Vec<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAgent {
    pub(super) position: Vec<f64>,
    pub(super) velocity: Vec<f64>,
    pub(super) offset: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSimulation {
    pub(super) dt: f64,
    pub(super) t_final: f64,
    /// None: the run's default (`formation_world::sim::RunSettings`: 100 Hz of simulated time,
    /// fewer rows when trajectory.csv would exceed its default cap).
    #[serde(default)]
    pub(super) record_every: Option<i64>,
}
