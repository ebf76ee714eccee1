//! Shared vocabulary of the formation system: polynomials in the uncertain parameter
//! theta, scenario files, design constants (Remark 2) and graph algebra.
//!
//! Every node binary (agent, world, certifier) depends on this crate and on nothing of
//! each other's I/O, so the math can be tested without ROS.

pub mod exact;
pub mod exit;
pub mod graph;
pub mod heartbeat;
pub mod poly;
pub mod scenario;
pub mod vector;
pub mod verdict;

pub use exit::Exit;
pub use poly::{ExactPoly, Monomial, Poly, PolyParseError};
pub use scenario::{AgentInit, MuSource, Radii, Scenario, ScenarioError, UncertainEdge};
pub use verdict::Verdict;
