//! Which remote readers each local writer has matched, kept from the participant's discovery
//! events: what a node asks when it lingers until its readers have left
//! ([`crate::RosNode::subscription_count`]).
//!
//! ros2-client keeps this table in its `Spinner`, but 0.12.1's spinner also subscribes
//! `/clock` as `builtin_interfaces/msg/Time` in every node (`node.rs`, `Node::spinner`),
//! whatever `use_sim_time` says. Beside the world's `rosgraph_msgs/msg/Clock` writer that is
//! two types on one topic: ROS tools list both and echo nothing without a type, and every
//! participant that sees the world's writer and reader under one name logs RustDDS's
//! `Inconsistent topic update` error. The nodes use no sim time, no parameter services and
//! no graph events (the rest of what the spinner serves), so they keep this table instead of
//! running the spinner.

use std::collections::{BTreeMap, BTreeSet};

use ros2_client::dds::rustdds::{DomainParticipantStatusEvent as Event, GUID};

/// The remote readers matched by each local writer.
#[derive(Debug, Default)]
pub struct MatchedReaders {
    by_writer: BTreeMap<GUID, BTreeSet<GUID>>,
}

impl MatchedReaders {
    /// Takes one discovery event into account: a reader matched by a local writer is added;
    /// a lost reader, or every reader of a lost participant, is removed from every writer.
    pub fn apply(&mut self, event: &Event) {
        match event {
            Event::RemoteReaderMatched {
                local_writer,
                remote_reader,
            } => {
                self.by_writer
                    .entry(*local_writer)
                    .or_default()
                    .insert(*remote_reader);
            }
            Event::ReaderLost { guid, .. } => {
                for readers in self.by_writer.values_mut() {
                    readers.remove(guid);
                }
            }
            Event::ParticipantLost { id, .. } => {
                for readers in self.by_writer.values_mut() {
                    readers.retain(|r| r.prefix != *id);
                }
            }
            _ => {}
        }
    }

    /// How many remote readers `writer` has matched and not lost.
    pub fn count(&self, writer: GUID) -> usize {
        self.by_writer.get(&writer).map_or(0, BTreeSet::len)
    }
}

#[cfg(test)]
mod tests {
    use ros2_client::dds::rustdds::LostReason;

    use super::*;

    /// A GUID of participant `participant`, entity `entity`.
    fn guid(participant: u8, entity: u8) -> GUID {
        let mut bytes = [0u8; 16];
        bytes[0] = participant;
        bytes[15] = entity;
        GUID::from_bytes(bytes)
    }

    fn matched(writer: GUID, reader: GUID) -> Event {
        Event::RemoteReaderMatched {
            local_writer: writer,
            remote_reader: reader,
        }
    }

    #[test]
    fn counts_the_readers_each_writer_matched() {
        let (w1, w2) = (guid(1, 1), guid(1, 2));
        let mut table = MatchedReaders::default();
        assert_eq!(table.count(w1), 0);
        table.apply(&matched(w1, guid(2, 1)));
        table.apply(&matched(w1, guid(3, 1)));
        // A repeated match is one reader.
        table.apply(&matched(w1, guid(3, 1)));
        table.apply(&matched(w2, guid(2, 1)));
        assert_eq!(table.count(w1), 2);
        assert_eq!(table.count(w2), 1);
        // Events about other things change nothing.
        table.apply(&Event::TopicLost {
            name: "rt/clock".into(),
        });
        assert_eq!(table.count(w1), 2);
    }

    #[test]
    fn a_lost_reader_leaves_every_writer() {
        let (w1, w2, r) = (guid(1, 1), guid(1, 2), guid(2, 1));
        let mut table = MatchedReaders::default();
        table.apply(&matched(w1, r));
        table.apply(&matched(w2, r));
        table.apply(&matched(w2, guid(3, 1)));
        table.apply(&Event::ReaderLost {
            guid: r,
            reason: LostReason::Disposed,
        });
        assert_eq!(table.count(w1), 0);
        assert_eq!(table.count(w2), 1);
    }

    #[test]
    fn a_lost_participant_takes_all_its_readers() {
        let w = guid(1, 1);
        let mut table = MatchedReaders::default();
        table.apply(&matched(w, guid(2, 1)));
        table.apply(&matched(w, guid(2, 2)));
        table.apply(&matched(w, guid(3, 1)));
        table.apply(&Event::ParticipantLost {
            id: guid(2, 0).prefix,
            reason: LostReason::Disposed,
        });
        assert_eq!(table.count(w), 1);
    }
}
