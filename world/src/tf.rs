//! The run's coordinate frames for tf2 (RViz2's TF display, Foxglove's 3D panel, any
//! `tf2_ros` listener): `/tf` carries `world -> agent_I` at each agent's position (identity
//! rotation: the agents are points), `/tf_static` the identity `map -> world`, so that a
//! viewer left at RViz2's default fixed frame `map` shows the run without being told the
//! frame. Pure functions of the world; `world_node run` publishes them.
//!
//! Translations use the first three coordinates (z = 0 in 2-D, y = z = 0 in 1-D), as the
//! markers do ([`crate::markers`]).

use formation_msgs::builtin_interfaces::Time;
use formation_msgs::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
use formation_msgs::std_msgs::Header;
use formation_msgs::tf2_msgs::TFMessage;

use crate::markers::FRAME;
use crate::World;

/// The fixed frame `world` hangs from on `/tf_static` (RViz2's default fixed frame).
pub const MAP_FRAME: &str = "map";

/// The frame of agent `id` (1-based): `agent_I`, like its node.
pub fn agent_frame(id: usize) -> String {
    format!("agent_{id}")
}

/// `world -> agent_I` for every agent at the world's current time.
pub fn agent_transforms(world: &World) -> TFMessage {
    let stamp = Time::from_secs_f64(world.time());
    let transforms = (0..world.n_agents())
        .map(|i| stamped(stamp, FRAME, agent_frame(i + 1), world.position(i)))
        .collect();
    TFMessage { transforms }
}

/// `map -> world`, the identity (stamped at time 0: a static transform holds at all times).
pub fn static_transforms() -> TFMessage {
    TFMessage {
        transforms: vec![stamped(Time::default(), MAP_FRAME, FRAME.to_string(), &[])],
    }
}

/// `child` at `x` (its first three coordinates, missing ones 0) in `parent`, unrotated.
fn stamped(stamp: Time, parent: &str, child: String, x: &[f64]) -> TransformStamped {
    let c = |k: usize| x.get(k).copied().unwrap_or(0.0);
    TransformStamped {
        header: Header {
            stamp,
            frame_id: parent.to_string(),
        },
        child_frame_id: child,
        transform: Transform {
            translation: Vector3 {
                x: c(0),
                y: c(1),
                z: c(2),
            },
            rotation: Quaternion {
                w: 1.0,
                ..Quaternion::default()
            },
        },
    }
}

#[cfg(test)]
mod tests {
    use formation_core::Scenario;

    use super::*;

    fn example2_world() -> World {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/example2.toml");
        let s = Scenario::load(std::path::Path::new(path)).unwrap();
        World::new(&s, &s.theta)
    }

    #[test]
    fn one_transform_per_agent_at_its_position() {
        let w = example2_world();
        let tf = agent_transforms(&w);
        assert_eq!(tf.transforms.len(), w.n_agents());
        for (i, t) in tf.transforms.iter().enumerate() {
            assert_eq!(t.header.frame_id, "world");
            assert_eq!(t.child_frame_id, format!("agent_{}", i + 1));
            assert_eq!(t.header.stamp, Time::from_secs_f64(w.time()));
            let v = &t.transform.translation;
            let x = w.position(i);
            assert_eq!((v.x, v.y, v.z), (x[0], x[1], 0.0), "agent {}", i + 1);
            let q = &t.transform.rotation;
            assert_eq!((q.x, q.y, q.z, q.w), (0.0, 0.0, 0.0, 1.0));
        }
    }

    #[test]
    fn world_hangs_from_map_unmoved() {
        let tf = static_transforms();
        assert_eq!(tf.transforms.len(), 1);
        let t = &tf.transforms[0];
        assert_eq!(
            (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
            ("map", "world")
        );
        let v = &t.transform.translation;
        assert_eq!((v.x, v.y, v.z), (0.0, 0.0, 0.0));
        assert_eq!(t.transform.rotation.w, 1.0);
    }
}
