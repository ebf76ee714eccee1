//! One agent of the formation: the barrier functions (13), (14) and the distributed
//! controller (16), and the agent's node logic as a DDS-free state machine ([`node`]). The
//! `agent_node` binary (package `formation_nodes`) wraps it in a ROS 2 node.

pub mod barrier;
pub mod bound;
pub mod controller;
pub mod node;

pub use bound::input_bound;
pub use controller::{control_input, ControllerParams, Neighbor, OwnState};
pub use node::{Action, AgentNode, Event, Mode, Outcome};
