//! Rust types of the `formation_msgs` ROS 2 interface package.
//!
//! The `.msg` files in `msg/msg/` are the one source of truth: `build.rs` parses them
//! ([`codegen`]) and generates the structs of [`msg`] at build time, fields in file order
//! (CDR is positional). The same directory is a regular ament interface package that builds
//! for rclpy (`launch_scripts/setup_venv.sh`).
//!
//! The few foreign types the messages use are written by hand here, with the field layout of
//! their Jazzy definitions: `builtin_interfaces/Time`, `std_msgs/Header` and
//! `rosgraph_msgs/Clock`.

#[doc(hidden)]
pub mod codegen;

/// A ROS 2 message type: its package, its name and its fields. The generated types implement
/// it (as trait constants, so that a `.msg` constant may be called `NAME` or `PACKAGE` too);
/// the ROS node shell derives every topic's type name from it.
pub trait RosMessage {
    /// The ROS package, e.g. `formation_msgs`.
    const PACKAGE: &'static str;
    /// The message name, e.g. `AgentState`.
    const NAME: &'static str;
    /// (field name, type as written in the .msg file), in file (wire) order.
    const FIELDS: &'static [(&'static str, &'static str)];
}

/// The generated `formation_msgs/msg/*` types.
pub mod msg {
    include!(concat!(env!("OUT_DIR"), "/formation_msgs.rs"));
}

pub use msg::{AgentState, Certificate, ControlInput, GraphState, NeighborSet, RunStatus};

/// `builtin_interfaces/msg/*`.
pub mod builtin_interfaces {
    use serde::{Deserialize, Serialize};

    /// `builtin_interfaces/msg/Time`: `int32 sec`, `uint32 nanosec`.
    #[derive(
        Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize,
    )]
    pub struct Time {
        pub sec: i32,
        pub nanosec: u32,
    }

    impl Time {
        /// The time `t` seconds (t >= 0; saturates at i32::MAX seconds).
        pub fn from_secs_f64(t: f64) -> Time {
            if !(t.is_finite() && t > 0.0) {
                return Time::default();
            }
            let total_ns = (t * 1e9).round();
            let max = i32::MAX as f64 * 1e9;
            let total_ns = total_ns.min(max);
            let sec = (total_ns / 1e9).floor();
            let nanosec = (total_ns - sec * 1e9).clamp(0.0, 999_999_999.0);
            Time {
                sec: sec as i32,
                nanosec: nanosec as u32,
            }
        }

        /// Seconds as f64.
        pub fn as_secs_f64(&self) -> f64 {
            self.sec as f64 + self.nanosec as f64 * 1e-9
        }
    }
}

/// `std_msgs/msg/*`.
pub mod std_msgs {
    use serde::{Deserialize, Serialize};

    /// `std_msgs/msg/Header`: `builtin_interfaces/Time stamp`, `string frame_id`.
    #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: crate::builtin_interfaces::Time,
        pub frame_id: String,
    }
}

/// `rosgraph_msgs/msg/*`.
pub mod rosgraph_msgs {
    use serde::{Deserialize, Serialize};

    /// `rosgraph_msgs/msg/Clock`: `builtin_interfaces/Time clock`.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
    pub struct Clock {
        pub clock: crate::builtin_interfaces::Time,
    }

    impl crate::RosMessage for Clock {
        const PACKAGE: &'static str = "rosgraph_msgs";
        const NAME: &'static str = "Clock";
        const FIELDS: &'static [(&'static str, &'static str)] =
            &[("clock", "builtin_interfaces/Time")];
    }
}

/// Generated from `testdata/Collisions.msg`, whose constants are named like the trait's:
/// compiling this module is the test that the generator's output compiles.
#[cfg(test)]
mod testdata {
    include!(concat!(env!("OUT_DIR"), "/testdata_msgs.rs"));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generated structs list exactly the .msg fields, in order.
    #[test]
    fn generated_types_match_the_msg_files() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
        let cases: [(&str, &[(&str, &str)]); 6] = [
            ("AgentState", <AgentState as RosMessage>::FIELDS),
            ("ControlInput", <ControlInput as RosMessage>::FIELDS),
            ("NeighborSet", <NeighborSet as RosMessage>::FIELDS),
            ("Certificate", <Certificate as RosMessage>::FIELDS),
            ("GraphState", <GraphState as RosMessage>::FIELDS),
            ("RunStatus", <RunStatus as RosMessage>::FIELDS),
        ];
        for (name, fields) in cases {
            let text = std::fs::read_to_string(dir.join(format!("{name}.msg"))).unwrap();
            let def = codegen::parse_msg("formation_msgs", name, &text).unwrap();
            let want: Vec<(&str, &str)> = def
                .fields
                .iter()
                .map(|f| (f.name.as_str(), f.ros_type.as_str()))
                .collect();
            assert_eq!(fields, want.as_slice(), "{name}");
        }
    }

    #[test]
    fn every_message_has_a_header_and_step_where_required() {
        for fields in [
            <AgentState as RosMessage>::FIELDS,
            <ControlInput as RosMessage>::FIELDS,
            <NeighborSet as RosMessage>::FIELDS,
            <GraphState as RosMessage>::FIELDS,
        ] {
            assert_eq!(fields[0], ("header", "std_msgs/Header"));
            assert_eq!(fields[1], ("step", "uint64"));
        }
        assert_eq!(
            <Certificate as RosMessage>::FIELDS[0],
            ("header", "std_msgs/Header")
        );
    }

    #[test]
    fn constants_and_type_names() {
        // The status codes are the same on /formation/status and /formation/graph.
        let pairs = [
            (
                RunStatus::STATUS_WAITING_FOR_CERTIFICATE,
                GraphState::STATUS_WAITING_FOR_CERTIFICATE,
            ),
            (RunStatus::STATUS_RUNNING, GraphState::STATUS_RUNNING),
            (RunStatus::STATUS_FINISHED, GraphState::STATUS_FINISHED),
            (RunStatus::STATUS_ABORTED, GraphState::STATUS_ABORTED),
            (RunStatus::STATUS_REFUSED, GraphState::STATUS_REFUSED),
        ];
        for (k, (a, b)) in pairs.into_iter().enumerate() {
            assert_eq!((a, b), (k as u8, k as u8));
        }
        assert_eq!(<AgentState as RosMessage>::NAME, "AgentState");
        assert_eq!(<AgentState as RosMessage>::PACKAGE, "formation_msgs");
    }

    /// A `.msg` constant may share a name with the trait's constants: both are reachable.
    #[test]
    fn msg_constants_named_like_the_trait_compile() {
        use testdata::Collisions;
        assert_eq!(Collisions::NAME, "collides");
        assert_eq!(Collisions::PACKAGE, 7);
        assert_eq!(Collisions::FIELDS, 2.5);
        assert_eq!(<Collisions as RosMessage>::NAME, "Collisions");
        assert_eq!(
            <Collisions as RosMessage>::PACKAGE,
            "formation_msgs_testdata"
        );
        assert_eq!(
            <Collisions as RosMessage>::FIELDS,
            &[("header", "std_msgs/Header"), ("values", "float64[]")]
        );
        let c = Collisions::default();
        assert!(c.values.is_empty());
    }

    #[test]
    fn time_conversion() {
        let t = builtin_interfaces::Time::from_secs_f64(1.25);
        assert_eq!((t.sec, t.nanosec), (1, 250_000_000));
        assert_eq!(
            builtin_interfaces::Time::from_secs_f64(-1.0),
            builtin_interfaces::Time::default()
        );
        assert!((t.as_secs_f64() - 1.25).abs() < 1e-12);
    }
}
