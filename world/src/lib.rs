//! The simulated world of the formation system: the double-integrator dynamics (1) with
//! an exact zero-order-hold step, the switching edge set with the hysteresis of Fig. 2,
//! the run metrics of Problem 1, and the in-process run (`world_node simulate`).
//! Pure computation and file output; the `world_node run` binary adds ROS 2.

pub mod checkpoint;
pub mod commands;
pub mod dynamics;
pub mod edges;
pub mod error;
pub mod generate;
pub mod grid;
pub mod margin;
pub mod markers;
pub mod mcap;
pub mod messages;
pub mod metrics;
pub mod node;
pub mod plot;
pub mod progress;
pub mod realtime;
pub mod recorder;
pub mod report;
pub mod sim;
pub mod sweep;
pub mod tf;
pub mod verlet;
pub mod world;

pub use edges::{EdgeChanges, EdgeSet, Link};
pub use error::SimError;
pub use sim::{simulate, RunSettings, SimOptions, Summary};
pub use world::{World, WorldSnapshot};
