//! The QoS a topic's writers offer, kept in the recording the way rosbag2 keeps it: channel
//! metadata `offered_qos_profiles`, a YAML list with one profile per writer, in the layout of
//! Jazzy's `rosbag2_storage::serialize_rclcpp_qos_vector` (bag metadata version 9: policies
//! by name, durations as `sec`/`nsec`, an infinite one as `RMW_DURATION_INFINITE`).
//! `ros2 bag play` offers what every recorded writer offered: a topic recorded from
//! transient-local writers replays transient-local, so a late subscriber still gets it.

use std::fmt::Write as _;
use std::time::Duration;

/// The channel metadata key rosbag2 reads the profiles from.
pub const METADATA_KEY: &str = "offered_qos_profiles";

/// A writer's QoS, as far as playback cares (liveliness is always automatic here).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OfferedQos {
    pub reliable: bool,
    pub transient_local: bool,
    /// Keep-last depth; `None` keeps all.
    pub keep_last: Option<usize>,
    /// `None`: infinite (no deadline).
    pub deadline: Option<Duration>,
    /// How long a sample stays valid; `None`: forever.
    pub lifespan: Option<Duration>,
    /// `None`: infinite.
    pub liveliness_lease: Option<Duration>,
}

/// `RMW_DURATION_INFINITE` ({9223372036, 854775807}: `INT64_MAX` nanoseconds), how rosbag2
/// writes a duration that does not end.
const INFINITE: (u64, u64) = (9_223_372_036, 854_775_807);

impl OfferedQos {
    /// Reliable, transient-local, keep-last 1, nothing expires: every topic of the system but
    /// `/clock` and `/rosout` (formation_ros's QoS table).
    pub const LATCHED: OfferedQos = OfferedQos {
        reliable: true,
        transient_local: true,
        keep_last: Some(1),
        deadline: None,
        lifespan: None,
        liveliness_lease: None,
    };

    /// Best-effort, volatile, keep-last 1: `/clock` (rclcpp's `ClockQoS`).
    pub const CLOCK: OfferedQos = OfferedQos {
        reliable: false,
        transient_local: false,
        ..OfferedQos::LATCHED
    };

    /// The `offered_qos_profiles` text of `profiles` (one per writer), byte for byte as
    /// rosbag2 (yaml-cpp's `YAML::Dump`) writes it: no newline at the end, `[]` for none.
    pub fn rosbag2_yaml(profiles: &[OfferedQos]) -> String {
        if profiles.is_empty() {
            return "[]".to_string();
        }
        let mut out = String::new();
        for p in profiles {
            if !out.is_empty() {
                out.push('\n');
            }
            p.write_yaml(&mut out);
        }
        out
    }

    fn write_yaml(&self, out: &mut String) {
        let history = match self.keep_last {
            Some(_) => "keep_last",
            None => "keep_all",
        };
        let reliability = if self.reliable {
            "reliable"
        } else {
            "best_effort"
        };
        let durability = if self.transient_local {
            "transient_local"
        } else {
            "volatile"
        };
        // Writing into a String cannot fail.
        let _ = write!(
            out,
            "- history: {history}\n  depth: {}\n  reliability: {reliability}\n  durability: {durability}\n",
            self.keep_last.unwrap_or(0)
        );
        duration(out, "deadline", self.deadline);
        duration(out, "lifespan", self.lifespan);
        out.push_str("  liveliness: automatic\n");
        duration(out, "liveliness_lease_duration", self.liveliness_lease);
        out.push_str("  avoid_ros_namespace_conventions: false");
    }
}

/// One `name:` entry with its `sec` and `nsec` (`None`: infinite).
fn duration(out: &mut String, name: &str, d: Option<Duration>) {
    let (sec, nsec) = d.map_or(INFINITE, |d| (d.as_secs(), u64::from(d.subsec_nanos())));
    let _ = write!(out, "  {name}:\n    sec: {sec}\n    nsec: {nsec}\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A latched topic as a Jazzy `ros2 bag record` of a transient-local publisher writes it.
    const LATCHED_YAML: &str = "- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false";

    #[test]
    fn a_latched_topic_is_written_as_rosbag2_writes_it() {
        assert_eq!(
            OfferedQos::rosbag2_yaml(&[OfferedQos::LATCHED]),
            LATCHED_YAML
        );
    }

    #[test]
    fn policies_and_durations_by_name_one_profile_per_writer() {
        let rosout = OfferedQos {
            lifespan: Some(Duration::from_millis(10_500)),
            keep_last: None,
            ..OfferedQos::CLOCK
        };
        let text = OfferedQos::rosbag2_yaml(&[OfferedQos::CLOCK, rosout]);
        let profiles: Vec<&str> = text.split("\n- ").collect();
        assert_eq!(profiles.len(), 2, "{text}");
        assert!(profiles[0].starts_with("- history: keep_last\n  depth: 1\n  reliability: best_effort\n  durability: volatile\n"));
        assert!(
            profiles[1].starts_with("history: keep_all\n  depth: 0\n"),
            "{text}"
        );
        assert!(
            profiles[1].contains("  lifespan:\n    sec: 10\n    nsec: 500000000\n"),
            "{text}"
        );
        assert!(!text.ends_with('\n'), "{text}");
    }

    #[test]
    fn no_profiles_is_an_empty_list() {
        assert_eq!(OfferedQos::rosbag2_yaml(&[]), "[]");
    }
}
