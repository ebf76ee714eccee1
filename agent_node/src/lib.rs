//! One agent of the formation: the barrier functions (13), (14) and the distributed
//! controller (16). Pure math; the `agent_node` binary wraps it in a ROS 2 node.

pub mod barrier;
pub mod controller;

pub use controller::{control_input, ControllerParams, Neighbor, OwnState};
