//! Drive `AgentNode` in a custom loop: the six agents of Example 2 as the sans-IO state
//! machines the `agent_node` binary wraps, fed the messages a world would publish, their
//! commands applied to `formation_world::World`. No DDS: the loop is the transport. The result is
//! that of the world applying its own controller (what `simulate` does), bit for bit: the
//! agents compute u_i (eq. 16) from what they are sent exactly as the world would.
//!
//!     cargo run --release --example agent_loop

use std::collections::BTreeSet;

use formation_agent::{Action, AgentNode, Event, Mode};
use formation_core::Scenario;
use formation_msgs::Certificate;
use formation_world::{messages, World};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/example2.toml");
    let scenario = Scenario::load(&path)?;
    let n = scenario.n_agents();
    let mut world = World::new(&scenario, &scenario.theta);
    let mut reference = World::new(&scenario, &scenario.theta);
    let mut agents: Vec<AgentNode> = (0..n)
        .map(|i| AgentNode::new(scenario.clone(), i, Mode::Lockstep, false))
        .collect();
    // Whose states each agent asked for (Action::Subscribe / Unsubscribe).
    let mut subscribed = vec![BTreeSet::new(); n];
    // The certifier's verdict, as the certificate topic would carry it.
    let certificate = Certificate {
        scenario_digest: scenario.digest.clone(),
        certified: true,
        verdict: "certified".into(),
        ..Certificate::default()
    };
    for a in agents.iter_mut() {
        a.handle(Event::Certificate(certificate.clone()));
    }
    let dim = scenario.dimension;
    let (mut inputs, mut within) = (vec![0.0; n * dim], Vec::new());
    let mut reference_inputs = vec![0.0; n * dim];
    let steps = 500; // 5 s at dt = 0.01
    for _ in 0..steps {
        for i in 0..n {
            let set = messages::neighbor_set(&world, i, scenario.radii.r_s, 0, &mut within);
            let mut actions = agents[i].handle(Event::NeighborSet(set));
            apply_subscriptions(&actions, &mut subscribed[i]);
            let own = messages::agent_state(&world, i, 0);
            actions.extend(agents[i].handle(Event::OwnState(own)));
            apply_subscriptions(&actions, &mut subscribed[i]);
            for &j in &subscribed[i].clone() {
                let state = messages::agent_state(&world, j, 0);
                actions.extend(agents[i].handle(Event::NeighborState(j, state)));
            }
            let u = actions.iter().find_map(|a| match a {
                Action::Publish(command) => Some(command.u.clone()),
                _ => None,
            });
            let u = u.ok_or_else(|| format!("agent {} sent no command", i + 1))?;
            inputs[i * dim..(i + 1) * dim].copy_from_slice(&u);
        }
        world.step(&inputs);
        reference.all_inputs(&mut reference_inputs);
        reference.step(&reference_inputs);
    }
    let same =
        world.positions() == reference.positions() && world.velocities() == reference.velocities();
    println!(
        "t = {:.2}: agent 1 at {:?}; equal to the world's own controller, bit for bit: {same}",
        world.time(),
        world.position(0),
    );
    if !same {
        return Err("the agents' commands differ from the world's own controller".into());
    }
    Ok(())
}

/// Follows an agent's subscription requests.
fn apply_subscriptions(actions: &[Action], subscribed: &mut BTreeSet<usize>) {
    for action in actions {
        match action {
            Action::Subscribe(j) => {
                subscribed.insert(*j);
            }
            Action::Unsubscribe(j) => {
                subscribed.remove(j);
            }
            _ => {}
        }
    }
}
