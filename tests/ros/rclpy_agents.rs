//! The Python peer of `agent_node` (`launch_scripts/rclpy_agent.py`, a plain rclpy node on
//! the Jazzy wheels, the benchmark's baseline of issue 11), run by `launch.sh
//! --rclpy-agents` beside the Rust world and certifier:
//! six of them drive Example 2 in lockstep to the same bits as `world_node simulate`: the
//! protocol (gating on the certificate, the prefetch subscriptions, step-k data only) and
//! (16) as agent_node has them, every sum in the same order.
//!
//! Skips only when the venv is absent and FORMATION_REQUIRE_RCLPY is unset (CI sets it).

use std::time::Duration;

use crate::common::*;

#[test]
fn rclpy_agents_lockstep_equals_simulate() {
    if venv_python().is_none() {
        return;
    }
    let out = out_dir("rclpy_agents_lockstep");
    let l = launch(
        "scenarios/example2.toml",
        &out,
        &["--rclpy-agents", "--t-final", "1", "--no-respawn"],
        Duration::from_secs(300),
    );
    assert_eq!(l.code, 0, "{}", l.describe());
    assert_all_exit(&l, &[], 0);
    for i in 1..=6 {
        let log = l.log(&format!("agent_{i}"));
        assert!(
            log.contains(&format!(
                "agent {i} (rclpy): the world finished at step 100"
            )),
            "agent {i} is not the rclpy agent or did not see the end:\n{log}"
        );
    }
    let reference =
        assert_equals_simulate(&out, "rclpy_agents_lockstep_simulate", &["--t-final", "1"]);
    assert_eq!(reference["steps"], 100);
}
