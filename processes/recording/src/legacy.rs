//! Samples of older layouts, as recordings made by earlier uwbnav versions hold them.
//!
//! Why: a recording is an archive. A field added to a sample, or an array grown, must not
//! make the recordings made before it unreadable. Each channel carries its full schema text,
//! so a reader knows which layout a file holds; this module decodes the older ones into
//! today's samples (and encodes them back, so that a file's messages can still be checked
//! byte for byte).
//!
//! - `sys/health` with four streams (`uwbnav_msgs/StreamHealth[4] streams`): uwbnav before
//!   the ros2-bridge, whose health has six streams. Today's [`Health`] holds
//!   [`MAX_STREAMS`]; the older one's entries come first, the rest are empty.

use serde::{Deserialize, Serialize};
use uwbnav_types::samples::{Header, Health, MAX_STREAMS, NAME_LEN, StreamHealth};

/// The streams of the older `sys/health`.
pub const HEALTH_V1_STREAMS: usize = 4;

/// What marks the older `sys/health` in its channel's schema text.
pub const HEALTH_V1_MARK: &str = "uwbnav_msgs/StreamHealth[4] streams";

/// `sys/health` with four streams, field for field as it was written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HealthV1 {
    header: Header,
    process: [u8; NAME_LEN],
    pid: u32,
    n_streams: u32,
    streams: [StreamHealth; HEALTH_V1_STREAMS],
    cycle_overruns: u64,
    cycles: u64,
    state: u32,
    reserved: u32,
}

const _: () = assert!(HEALTH_V1_STREAMS <= MAX_STREAMS);

impl From<HealthV1> for Health {
    fn from(h: HealthV1) -> Self {
        let mut streams = [StreamHealth::default(); MAX_STREAMS];
        streams[..HEALTH_V1_STREAMS].copy_from_slice(&h.streams);
        Health {
            header: h.header,
            process: h.process,
            pid: h.pid,
            n_streams: h.n_streams.min(HEALTH_V1_STREAMS as u32),
            streams,
            cycle_overruns: h.cycle_overruns,
            cycles: h.cycles,
            state: h.state,
            reserved: h.reserved,
        }
    }
}

impl HealthV1 {
    /// The older sample of `h`; none when `h` has more streams than it held.
    pub fn of(h: &Health) -> Option<Self> {
        if h.n_streams as usize > HEALTH_V1_STREAMS
            || h.streams[HEALTH_V1_STREAMS..]
                .iter()
                .any(|s| *s != StreamHealth::default())
        {
            return None;
        }
        let mut streams = [StreamHealth::default(); HEALTH_V1_STREAMS];
        streams.copy_from_slice(&h.streams[..HEALTH_V1_STREAMS]);
        Some(Self {
            header: h.header,
            process: h.process,
            pid: h.pid,
            n_streams: h.n_streams,
            streams,
            cycle_overruns: h.cycle_overruns,
            cycles: h.cycles,
            state: h.state,
            reserved: h.reserved,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_types::samples::fixed_name;

    #[test]
    fn an_older_health_reads_as_todays_and_writes_back_to_its_bytes() {
        let mut streams = [StreamHealth::default(); HEALTH_V1_STREAMS];
        streams[1] = StreamHealth {
            name: fixed_name("uwb/range"),
            received: 7,
            missed_deadlines: 1,
            rejected: 2,
            lost: 3,
        };
        let old = HealthV1 {
            header: Header::default(),
            process: fixed_name("obf-estimator"),
            pid: 42,
            n_streams: 2,
            streams,
            cycle_overruns: 5,
            cycles: 9,
            state: 2,
            reserved: 0,
        };
        let bytes = crate::ros2::encode(&old).unwrap();
        let back: HealthV1 = crate::ros2::decode(&bytes).unwrap();
        let now = Health::from(back);
        assert_eq!((now.pid, now.n_streams, now.cycles), (42, 2, 9));
        assert_eq!(now.streams[1], streams[1]);
        assert!(
            now.streams[HEALTH_V1_STREAMS..]
                .iter()
                .all(|s| *s == StreamHealth::default())
        );
        let again = crate::ros2::encode(&HealthV1::of(&now).unwrap()).unwrap();
        assert_eq!(again, bytes);
        // today's layout is longer: the older one's bytes are not today's
        assert!(crate::ros2::decode::<Health>(&bytes).is_err());
        let mut more = now;
        more.n_streams = 5;
        assert_eq!(HealthV1::of(&more), None);
    }
}
