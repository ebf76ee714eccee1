//! Rust types of the `formation_msgs` ROS 2 interface package and of the Jazzy interfaces
//! it publishes besides.
//!
//! The `.msg` files in `msg/msg/` are the one source of truth: `build.rs` parses them
//! ([`codegen`]) and generates the structs of [`msg`] at build time, fields in file order
//! (CDR is positional). The same directory is a regular ament interface package that builds
//! for rclpy (`launch_scripts/setup_venv.sh`).
//!
//! The foreign types come from the Jazzy `.msg` files vendored in `ros_interfaces/<pkg>/msg/`
//! (Apache-2.0, copied from the wheels; a test checks them against the venv): generated like
//! ours, except `builtin_interfaces/Time`, `std_msgs/Header` and `rosgraph_msgs/Clock`, written
//! by hand here (with methods and derives of their own) and checked against the same files.
//!
//! Every type carries its `.msg` text ([`RosMessage::DEFINITION`]) and the types it nests
//! ([`RosMessage::NESTED`]), so [`RosMessage::ros2msg_schema`] gives the complete definition
//! that MCAP and rosbag2 store (encoding `ros2msg`).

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
    /// The `.msg` file's text, verbatim (comments and blank lines included).
    const DEFINITION: &'static str;
    /// The message types the fields nest directly, each once, sorted by full name.
    const NESTED: &'static [MsgType];

    /// The complete `ros2msg` definition as MCAP and rosbag2 store it (see [`ros2msg_schema`]).
    fn ros2msg_schema() -> String
    where
        Self: Sized,
    {
        ros2msg_schema(&MsgType::of::<Self>())
    }
}

/// A message type as data: what [`ros2msg_schema`] walks.
#[derive(Clone, Copy, Debug)]
pub struct MsgType {
    pub package: &'static str,
    pub name: &'static str,
    pub definition: &'static str,
    pub nested: &'static [MsgType],
}

impl MsgType {
    /// The type `M`.
    pub const fn of<M: RosMessage>() -> MsgType {
        MsgType {
            package: M::PACKAGE,
            name: M::NAME,
            definition: M::DEFINITION,
            nested: M::NESTED,
        }
    }

    /// `pkg/Name`, as a `.msg` field and a `MSG:` line spell it.
    pub fn full_name(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }

    /// `pkg/msg/Name`, the ROS 2 type name (DDS discovery, MCAP's schema name).
    pub fn type_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }
}

/// The line of 80 `=` that separates the definitions of a `ros2msg` schema.
pub const SCHEMA_SEPARATOR: &str =
    "================================================================================";

/// The `ros2msg` schema of `root`: its `.msg` text, then each nested type (transitively, each
/// once, depth first in sorted order) as a newline, [`SCHEMA_SEPARATOR`], `MSG: pkg/Name` and
/// its text. This is rosbag2's assembly (`LocalMessageDefinitionSource::get_full_text`), so
/// the text equals what `ros2 bag record -s mcap` writes.
pub fn ros2msg_schema(root: &MsgType) -> String {
    let mut seen = std::collections::BTreeSet::new();
    let mut out = String::new();
    append_definition(root, &mut seen, &mut out);
    out
}

fn append_definition(t: &MsgType, seen: &mut std::collections::BTreeSet<String>, out: &mut String) {
    out.push_str(t.definition);
    let mut nested: Vec<&MsgType> = t.nested.iter().collect();
    nested.sort_by_key(|n| n.full_name());
    for n in nested {
        if seen.insert(n.full_name()) {
            out.push('\n');
            out.push_str(SCHEMA_SEPARATOR);
            out.push_str("\nMSG: ");
            out.push_str(&n.full_name());
            out.push('\n');
            append_definition(n, seen, out);
        }
    }
}

/// The names of the system's topics: the one source of truth for the ROS node shell's topic
/// table (`formation_ros::topics`, which adds each topic's type and QoS) and for recordings
/// made without DDS (`world_node simulate --mcap`).
pub mod topic_names {
    /// The namespace of every node and topic of the system.
    pub const NAMESPACE: &str = "/formation";
    /// The recorder's namespace (its progress topic).
    pub const RECORDER_NAMESPACE: &str = "/formation/recorder";
    /// Under an agent's namespace: its state, neighbour set (both by the world) and command.
    pub const STATE: &str = "state";
    pub const NEIGHBORS: &str = "neighbors";
    pub const CMD: &str = "cmd";
    /// Under [`NAMESPACE`].
    pub const CERTIFICATE: &str = "certificate";
    pub const GRAPH: &str = "graph";
    pub const STATUS: &str = "status";
    pub const MARKERS: &str = "markers";
    pub const EDGE_EVENTS: &str = "edge_events";
    pub const MARGIN: &str = "margin";
    /// Under `/` (the ROS convention).
    pub const CLOCK: &str = "clock";
    /// Under [`RECORDER_NAMESPACE`].
    pub const PROGRESS: &str = "progress";
    /// The transport benchmark's namespace (`pingpong`, issue 11) and its two topics.
    pub const BENCH_NAMESPACE: &str = "/formation/bench";
    pub const PING: &str = "ping";
    pub const PONG: &str = "pong";

    /// Namespace of agent `id`'s topics (1-based).
    pub fn agent_namespace(id: usize) -> String {
        format!("{NAMESPACE}/agent_{id}")
    }

    /// The fully qualified name of `name` in `namespace`.
    pub fn full(namespace: &str, name: &str) -> String {
        match namespace {
            "/" => format!("/{name}"),
            ns => format!("{ns}/{name}"),
        }
    }
}

/// The generated `formation_msgs/msg/*` types.
pub mod msg {
    include!(concat!(env!("OUT_DIR"), "/formation_msgs.rs"));
}

pub use msg::{
    AgentState, Certificate, ControlInput, GraphState, NeighborSet, RecorderProgress, RobustMargin,
    RunStatus,
};

/// `builtin_interfaces/msg/*`: `Duration` generated, `Time` by hand.
pub mod builtin_interfaces {
    use serde::{Deserialize, Serialize};

    include!(concat!(env!("OUT_DIR"), "/ros_builtin_interfaces.rs"));

    /// `builtin_interfaces/msg/Time`: `int32 sec`, `uint32 nanosec`.
    #[derive(
        Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize,
    )]
    pub struct Time {
        pub sec: i32,
        pub nanosec: u32,
    }

    impl crate::RosMessage for Time {
        const PACKAGE: &'static str = "builtin_interfaces";
        const NAME: &'static str = "Time";
        const FIELDS: &'static [(&'static str, &'static str)] =
            &[("sec", "int32"), ("nanosec", "uint32")];
        const DEFINITION: &'static str =
            include_str!("../ros_interfaces/builtin_interfaces/msg/Time.msg");
        const NESTED: &'static [crate::MsgType] = &[];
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

/// `std_msgs/msg/*`: `ColorRGBA` generated, `Header` by hand.
pub mod std_msgs {
    use serde::{Deserialize, Serialize};

    include!(concat!(env!("OUT_DIR"), "/ros_std_msgs.rs"));

    /// `std_msgs/msg/Header`: `builtin_interfaces/Time stamp`, `string frame_id`.
    #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: crate::builtin_interfaces::Time,
        pub frame_id: String,
    }

    impl crate::RosMessage for Header {
        const PACKAGE: &'static str = "std_msgs";
        const NAME: &'static str = "Header";
        const FIELDS: &'static [(&'static str, &'static str)] =
            &[("stamp", "builtin_interfaces/Time"), ("frame_id", "string")];
        const DEFINITION: &'static str = include_str!("../ros_interfaces/std_msgs/msg/Header.msg");
        const NESTED: &'static [crate::MsgType] =
            &[crate::MsgType::of::<crate::builtin_interfaces::Time>()];
    }
}

/// `rosgraph_msgs/msg/*`.
pub mod rosgraph_msgs {
    use serde::{Deserialize, Serialize};

    include!(concat!(env!("OUT_DIR"), "/ros_rosgraph_msgs.rs"));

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
        const DEFINITION: &'static str =
            include_str!("../ros_interfaces/rosgraph_msgs/msg/Clock.msg");
        const NESTED: &'static [crate::MsgType] =
            &[crate::MsgType::of::<crate::builtin_interfaces::Time>()];
    }
}

/// `geometry_msgs/msg/*` (generated): what markers place things with.
pub mod geometry_msgs {
    include!(concat!(env!("OUT_DIR"), "/ros_geometry_msgs.rs"));
}

/// `sensor_msgs/msg/*` (generated): `CompressedImage`, nested in `visualization_msgs/Marker`.
pub mod sensor_msgs {
    include!(concat!(env!("OUT_DIR"), "/ros_sensor_msgs.rs"));
}

/// `visualization_msgs/msg/*` (generated): `Marker`, `MarkerArray` and what they nest.
pub mod visualization_msgs {
    include!(concat!(env!("OUT_DIR"), "/ros_visualization_msgs.rs"));
}

/// `tf2_msgs/msg/TFMessage` (generated): the transforms of `/tf` and `/tf_static`.
pub mod tf2_msgs {
    include!(concat!(env!("OUT_DIR"), "/ros_tf2_msgs.rs"));
}

/// `rcl_interfaces/msg/Log` (generated): the type of `/rosout`, which ros2-client publishes
/// with its own struct of the same layout; here for its schema (recorders).
pub mod rcl_interfaces {
    include!(concat!(env!("OUT_DIR"), "/ros_rcl_interfaces.rs"));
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
        let cases: [(&str, &[(&str, &str)]); 8] = [
            ("AgentState", <AgentState as RosMessage>::FIELDS),
            ("ControlInput", <ControlInput as RosMessage>::FIELDS),
            ("NeighborSet", <NeighborSet as RosMessage>::FIELDS),
            ("Certificate", <Certificate as RosMessage>::FIELDS),
            ("GraphState", <GraphState as RosMessage>::FIELDS),
            ("RunStatus", <RunStatus as RosMessage>::FIELDS),
            ("RecorderProgress", <RecorderProgress as RosMessage>::FIELDS),
            ("RobustMargin", <RobustMargin as RosMessage>::FIELDS),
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

    /// The hand-written foreign types list exactly the fields of their vendored files, and
    /// every generated foreign type is its file.
    #[test]
    fn foreign_types_match_the_vendored_files() {
        let cases = [
            (
                MsgType::of::<builtin_interfaces::Time>(),
                <builtin_interfaces::Time as RosMessage>::FIELDS,
            ),
            (
                MsgType::of::<std_msgs::Header>(),
                <std_msgs::Header as RosMessage>::FIELDS,
            ),
            (
                MsgType::of::<rosgraph_msgs::Clock>(),
                <rosgraph_msgs::Clock as RosMessage>::FIELDS,
            ),
            (
                MsgType::of::<visualization_msgs::Marker>(),
                <visualization_msgs::Marker as RosMessage>::FIELDS,
            ),
            (
                MsgType::of::<rcl_interfaces::Log>(),
                <rcl_interfaces::Log as RosMessage>::FIELDS,
            ),
            (
                MsgType::of::<tf2_msgs::TFMessage>(),
                <tf2_msgs::TFMessage as RosMessage>::FIELDS,
            ),
            (
                MsgType::of::<geometry_msgs::TransformStamped>(),
                <geometry_msgs::TransformStamped as RosMessage>::FIELDS,
            ),
        ];
        for (t, fields) in cases {
            let text = std::fs::read_to_string(vendored(t.package, t.name)).unwrap();
            assert_eq!(t.definition, text, "{}", t.full_name());
            let def = codegen::parse_msg(t.package, t.name, &text).unwrap();
            let want: Vec<(&str, &str)> = def
                .fields
                .iter()
                .map(|f| (f.name.as_str(), f.ros_type.as_str()))
                .collect();
            assert_eq!(fields, want.as_slice(), "{}", t.full_name());
        }
    }

    fn vendored(package: &str, name: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("ros_interfaces")
            .join(package)
            .join("msg")
            .join(format!("{name}.msg"))
    }

    /// A type with nested dependencies: AgentState -> std_msgs/Header -> builtin_interfaces/Time.
    #[test]
    fn agent_state_schema_nests_header_then_time() {
        let sep = "=".repeat(80);
        let want = format!(
            "{}\n{sep}\nMSG: std_msgs/Header\n{}\n{sep}\nMSG: builtin_interfaces/Time\n{}",
            include_str!("../msg/AgentState.msg"),
            include_str!("../ros_interfaces/std_msgs/msg/Header.msg"),
            include_str!("../ros_interfaces/builtin_interfaces/msg/Time.msg"),
        );
        assert_eq!(AgentState::ros2msg_schema(), want);
        assert_eq!(SCHEMA_SEPARATOR, sep);
        assert!(rosgraph_msgs::Clock::ros2msg_schema().ends_with(&format!(
            "\n{sep}\nMSG: builtin_interfaces/Time\n{}",
            builtin_interfaces::Time::DEFINITION
        )));
    }

    /// Each nested type appears once, depth first, in sorted order: MarkerArray's schema.
    #[test]
    fn marker_array_schema_lists_each_type_once() {
        let s = visualization_msgs::MarkerArray::ros2msg_schema();
        let names: Vec<&str> = s.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
        assert_eq!(
            names,
            [
                "visualization_msgs/Marker",
                "builtin_interfaces/Duration",
                "geometry_msgs/Point",
                "geometry_msgs/Pose",
                "geometry_msgs/Quaternion",
                "geometry_msgs/Vector3",
                "sensor_msgs/CompressedImage",
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "std_msgs/ColorRGBA",
                "visualization_msgs/MeshFile",
                "visualization_msgs/UVCoordinate",
            ]
        );
        assert!(s.starts_with(visualization_msgs::MarkerArray::DEFINITION));
    }

    /// The wheels' share directory (`.venv/share`), or None (printed) when there is no venv.
    fn wheel_share() -> Option<std::path::PathBuf> {
        let share = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/share");
        if share.join("visualization_msgs/msg/Marker.msg").exists() {
            return Some(share);
        }
        assert!(
            std::env::var_os("FORMATION_REQUIRE_RCLPY").is_none(),
            "FORMATION_REQUIRE_RCLPY is set but {} has no visualization_msgs: run \
             launch_scripts/setup_venv.sh",
            share.display()
        );
        eprintln!(
            "SKIPPED: no {} with visualization_msgs (launch_scripts/setup_venv.sh)",
            share.display()
        );
        None
    }

    /// Every vendored file is byte for byte the wheel's.
    #[test]
    fn vendored_files_equal_the_wheels() {
        let Some(share) = wheel_share() else { return };
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("ros_interfaces");
        let mut count = 0;
        for pkg in std::fs::read_dir(&root).unwrap().flatten() {
            let dir = pkg.path().join("msg");
            let Ok(files) = std::fs::read_dir(&dir) else {
                continue;
            };
            for f in files.flatten() {
                let rel = f.path().strip_prefix(&root).unwrap().to_path_buf();
                let ours = std::fs::read(f.path()).unwrap();
                let theirs = std::fs::read(share.join(&rel))
                    .unwrap_or_else(|e| panic!("{}: {e}", share.join(&rel).display()));
                assert!(ours == theirs, "{} differs from the wheel's", rel.display());
                count += 1;
            }
        }
        assert_eq!(count, 18);
    }

    /// Our schemas equal rosbag2's assembly done independently on the wheels' installed
    /// files (the algorithm of `local_message_definition_source.cpp`: regex-like scan of
    /// field types, sorted set, depth first), for every type the project publishes.
    #[test]
    fn schemas_equal_rosbag2s_assembly_from_the_wheels() {
        let Some(share) = wheel_share() else { return };
        let cases = [
            ("formation_msgs/AgentState", AgentState::ros2msg_schema()),
            ("formation_msgs/NeighborSet", NeighborSet::ros2msg_schema()),
            (
                "formation_msgs/ControlInput",
                ControlInput::ros2msg_schema(),
            ),
            ("formation_msgs/Certificate", Certificate::ros2msg_schema()),
            ("formation_msgs/GraphState", GraphState::ros2msg_schema()),
            ("formation_msgs/RunStatus", RunStatus::ros2msg_schema()),
            (
                "rosgraph_msgs/Clock",
                rosgraph_msgs::Clock::ros2msg_schema(),
            ),
            ("rcl_interfaces/Log", rcl_interfaces::Log::ros2msg_schema()),
            ("tf2_msgs/TFMessage", tf2_msgs::TFMessage::ros2msg_schema()),
            (
                "visualization_msgs/MarkerArray",
                visualization_msgs::MarkerArray::ros2msg_schema(),
            ),
        ];
        for (name, ours) in cases {
            let mut seen = std::collections::BTreeSet::new();
            assert_eq!(ours, rosbag2_full_text(&share, name, &mut seen), "{name}");
        }
    }

    fn rosbag2_full_text(
        share: &std::path::Path,
        name: &str,
        seen: &mut std::collections::BTreeSet<String>,
    ) -> String {
        let (pkg, ty) = name.split_once('/').unwrap();
        let path = share.join(pkg).join("msg").join(format!("{ty}.msg"));
        let mut text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let deps: std::collections::BTreeSet<String> = text
            .lines()
            .filter_map(|l| {
                let l = l.trim_start();
                let end = l
                    .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/'))
                    .unwrap_or(l.len());
                let (token, rest) = l.split_at(end);
                let rest = match rest.strip_prefix('[') {
                    Some(r) => &r[r.find(']')? + 1..],
                    None => rest,
                };
                (!token.is_empty() && rest.starts_with(char::is_whitespace)).then_some(token)
            })
            .filter(|t| {
                !matches!(
                    *t,
                    "bool"
                        | "byte"
                        | "char"
                        | "float32"
                        | "float64"
                        | "int8"
                        | "uint8"
                        | "int16"
                        | "uint16"
                        | "int32"
                        | "uint32"
                        | "int64"
                        | "uint64"
                        | "string"
                )
            })
            .map(|t| {
                if t.contains('/') {
                    t.to_string()
                } else {
                    format!("{pkg}/{t}")
                }
            })
            .collect();
        for d in deps {
            if seen.insert(d.clone()) {
                text.push_str(&format!("\n{}\nMSG: {d}\n", "=".repeat(80)));
                text += &rosbag2_full_text(share, &d, seen);
            }
        }
        text
    }

    /// rclpy gets every message too: the interface package lists each `.msg` file.
    #[test]
    fn the_interface_package_builds_every_msg_file() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let cmake = std::fs::read_to_string(root.join("CMakeLists.txt")).unwrap();
        for entry in std::fs::read_dir(root.join("msg")).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            if name.ends_with(".msg") {
                assert!(
                    cmake.contains(&format!("\"msg/{name}\"")),
                    "{name} not in CMakeLists.txt"
                );
            }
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
