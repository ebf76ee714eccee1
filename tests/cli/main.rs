//! The commands without DDS (`world_node simulate`, `sweep`, `generate`, launch.sh's refusals
//! and its run without cargo) and the documented exit codes.
//!
//! One test binary for the whole suite (each test file a module): it links once.

#[path = "../common/mod.rs"]
mod common;

mod exit_codes_are_documented;
mod generate_swarm;
mod launch_needs_no_cargo;
mod launch_refuses_a_bad_scenario;
mod ros_args;
mod simulate_examples;
mod sweep_examples;
