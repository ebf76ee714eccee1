//! The runtime over DDS: every test launches the nodes (launch.sh, netns.sh) inside network
//! namespaces of its own, as a user would, and checks what they leave.
//!
//! One test binary for the whole suite (each test file a module): it links once.

#[path = "../common/mod.rs"]
mod common;

mod certifier_killed;
mod certifier_stops_on_signal_while_solving;
mod crashed_agent_is_restarted;
mod fifty_agents_lockstep;
mod forged_commands_are_rejected;
mod frozen_agent_answers_again;
mod frozen_agent_past_the_timeout;
mod impaired_links;
mod late_joiners_get_certificate;
mod lost_agent_is_named;
mod margin;
mod markers;
mod pingpong;
mod printed_example2_is_refused;
mod rclpy_agents;
mod rclpy_interop;
mod realtime_example2_meets_objectives;
mod recording;
mod ros_args;
mod secure_lockstep;
mod secure_outsiders;
mod secure_revocation;
mod six_agents_lockstep_equals_in_process;
mod supervision;
mod swarmbench;
mod watchdog;
mod world_restarts;
