//! Recordings of a run that ROS tools open: MCAP files with `ros2msg` schemas and `cdr`
//! messages, laid out as `ros2 bag record -s mcap` writes them (profile `ros2`, schema names
//! `pkg/msg/Name`, each message's serialized bytes with their 4-byte CDR encapsulation
//! header), so Foxglove, `ros2 bag info/play` and the Python readers (`mcap-ros2-support`,
//! `rosbags`) read them.
//!
//! Each channel carries the QoS its writers offer ([`OfferedQos`]) as rosbag2's
//! `offered_qos_profiles` metadata, so `ros2 bag play` republishes a latched topic
//! transient-local (without it every topic replays volatile, and a late subscriber gets
//! nothing).
//!
//! [`Recording`] is the file; [`StepTracker`] is the recorder node's bookkeeping of what it
//! holds (the lockstep gate of `launch.sh --record`, see `tracker`). Nothing here links DDS:
//! the recorder node (`nodes/src/bin/recorder_node`) feeds it what it receives.

mod qos;
mod tracker;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use formation_msgs::RosMessage;
use serde::Serialize;

pub use qos::OfferedQos;
pub use tracker::{Progress, Sample, StepTracker};

/// The CDR encapsulation header of a little-endian plain-CDR payload (RTPS 9.4.2.12), as
/// rclpy, rclcpp and ros2-client put it in front of every message and rosbag2 stores it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// What went wrong with a recording; names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("a message of {type_name} could not be encoded: {reason}")]
    Encode { type_name: String, reason: String },
}

/// A channel of the recording (a topic with its type), from [`Recording::channel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Channel(u16);

/// How many messages a recording holds, per topic.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RecordCounts {
    pub per_topic: BTreeMap<String, u64>,
}

impl RecordCounts {
    pub fn total(&self) -> u64 {
        self.per_topic.values().sum()
    }
}

/// An MCAP file being written. [`Recording::finish`] writes the summary (index, statistics);
/// a file that was not finished is still readable by streaming readers up to its last
/// complete chunk.
pub struct Recording {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    topics: Vec<String>,
    counts: Vec<u64>,
    /// Per channel: the next sequence number (rosbag2 numbers each topic's messages).
    sequences: Vec<u32>,
}

impl Recording {
    /// Creates (or truncates) `path`.
    pub fn create(path: &Path) -> Result<Recording, RecordError> {
        let file = File::create(path).map_err(|e| file_error(path, e))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .create(BufWriter::new(file))
            .map_err(|e| file_error(path, e))?;
        Ok(Recording {
            path: path.to_path_buf(),
            writer,
            topics: Vec::new(),
            counts: Vec::new(),
            sequences: Vec::new(),
        })
    }

    /// The channel of `topic` carrying `M` (schema `pkg/msg/Name` with its complete ros2msg
    /// definition), whose writers offer `qos` (the channel's `offered_qos_profiles`).
    pub fn channel<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: &OfferedQos,
    ) -> Result<Channel, RecordError> {
        let schema_name = format!("{}/msg/{}", M::PACKAGE, M::NAME);
        let schema = M::ros2msg_schema();
        let schema_id = self
            .writer
            .add_schema(&schema_name, "ros2msg", schema.as_bytes())
            .map_err(|e| file_error(&self.path, e))?;
        let metadata = BTreeMap::from([(
            qos::METADATA_KEY.to_string(),
            OfferedQos::rosbag2_yaml(std::slice::from_ref(qos)),
        )]);
        let id = self
            .writer
            .add_channel(schema_id, topic, "cdr", &metadata)
            .map_err(|e| file_error(&self.path, e))?;
        let index = usize::from(id);
        if self.topics.len() <= index {
            self.topics.resize(index + 1, String::new());
            self.counts.resize(index + 1, 0);
            self.sequences.resize(index + 1, 0);
        }
        self.topics[index] = topic.to_string();
        Ok(Channel(id))
    }

    /// Writes `message` on `channel`: `log_time` when it was received (rosbag2's receive
    /// time), `publish_time` when it was sent, both in nanoseconds.
    pub fn write<M: Serialize + RosMessage>(
        &mut self,
        channel: Channel,
        message: &M,
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), RecordError> {
        let payload = encode_cdr(message)?;
        self.write_payload(channel, &payload, log_time, publish_time)
    }

    /// Writes an already encoded payload (CDR header included).
    pub fn write_payload(
        &mut self,
        channel: Channel,
        payload: &[u8],
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), RecordError> {
        let index = usize::from(channel.0);
        let sequence = self.sequences[index];
        self.sequences[index] = sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel.0,
            sequence,
            log_time,
            publish_time,
        };
        self.writer
            .write_to_known_channel(&header, payload)
            .map_err(|e| file_error(&self.path, e))?;
        self.counts[index] += 1;
        Ok(())
    }

    /// Messages written so far, per topic.
    pub fn counts(&self) -> RecordCounts {
        let mut per_topic = BTreeMap::new();
        for (topic, &count) in self.topics.iter().zip(&self.counts) {
            if !topic.is_empty() {
                *per_topic.entry(topic.clone()).or_insert(0) += count;
            }
        }
        RecordCounts { per_topic }
    }

    /// Writes the summary section and closes the file.
    pub fn finish(mut self) -> Result<RecordCounts, RecordError> {
        let counts = self.counts();
        self.writer
            .finish()
            .map_err(|e| file_error(&self.path, e))?;
        Ok(counts)
    }
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::File {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// `message` as it travels: the CDR encapsulation header, then little-endian plain CDR.
pub fn encode_cdr<M: Serialize + RosMessage>(message: &M) -> Result<Vec<u8>, RecordError> {
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message).map_err(|e| {
        RecordError::Encode {
            type_name: format!("{}/msg/{}", M::PACKAGE, M::NAME),
            reason: e.to_string(),
        }
    })?;
    let mut payload = Vec::with_capacity(CDR_LE_HEADER.len() + body.len());
    payload.extend_from_slice(&CDR_LE_HEADER);
    payload.extend_from_slice(&body);
    Ok(payload)
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation_msgs::builtin_interfaces::Time;
    use formation_msgs::std_msgs::Header;
    use formation_msgs::AgentState;

    fn state(step: u64) -> AgentState {
        AgentState {
            header: Header {
                stamp: Time::from_secs_f64(step as f64 * 0.01),
                frame_id: "world".into(),
            },
            step,
            incarnation: 0,
            id: 1,
            position: vec![1.0, -2.5],
            velocity: vec![0.25, 0.0],
        }
    }

    #[test]
    fn a_recording_reads_back_with_its_schema_topics_and_payloads() {
        let dir = std::env::temp_dir().join(format!("formation_record_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let mut rec = Recording::create(&path).unwrap();
        let a = rec
            .channel::<AgentState>("/formation/agent_1/state", &OfferedQos::LATCHED)
            .unwrap();
        let b = rec
            .channel::<AgentState>("/formation/agent_2/state", &OfferedQos::CLOCK)
            .unwrap();
        for k in 0..3 {
            rec.write(a, &state(k), 10 + k, 10 + k).unwrap();
        }
        rec.write(b, &state(7), 20, 20).unwrap();
        let counts = rec.finish().unwrap();
        assert_eq!(counts.per_topic["/formation/agent_1/state"], 3);
        assert_eq!(counts.per_topic["/formation/agent_2/state"], 1);

        let bytes = std::fs::read(&path).unwrap();
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(messages.len(), 4);
        let first = &messages[0];
        assert_eq!(first.channel.topic, "/formation/agent_1/state");
        assert_eq!(first.channel.message_encoding, "cdr");
        let schema = first.channel.schema.as_ref().unwrap();
        assert_eq!(schema.name, "formation_msgs/msg/AgentState");
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(
            std::str::from_utf8(&schema.data).unwrap(),
            AgentState::ros2msg_schema()
        );
        assert_eq!(
            first.channel.metadata["offered_qos_profiles"],
            OfferedQos::rosbag2_yaml(&[OfferedQos::LATCHED])
        );
        assert!(messages[3].channel.metadata["offered_qos_profiles"].contains("best_effort"));
        assert_eq!(&first.data[..4], &CDR_LE_HEADER);
        let (decoded, _) =
            cdr_encoding::from_bytes::<AgentState, byteorder::LittleEndian>(&first.data[4..])
                .unwrap();
        assert_eq!(decoded, state(0));
        assert_eq!(messages[3].sequence, 0, "sequences count per channel");
        assert_eq!(messages[2].sequence, 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
