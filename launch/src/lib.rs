//! The supervisor of a distributed run (`formation_launch`, which `launch_scripts/launch.sh`
//! execs): the plan it runs ([`plan`]), the supervision rules as a state machine without IO
//! ([`rules`]), what it records ([`record`]: processes.json) and the progress line it shows
//! ([`progress`]).

pub mod plan;
pub mod progress;
pub mod record;
pub mod rules;

pub use plan::{Plan, Policy, ProcessSpec, RunFacts};
pub use rules::{Action, Event, Files, Sig, Supervisor};
