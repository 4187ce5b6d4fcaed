//! The latency of one command, the record the recorder writes on `sys/latency`, and the keys
//! of its hops.
//!
//! Why a file of its own: [`crate::channels`] records this type on its channel and
//! [`crate::latency`] computes it from the samples of [`crate::channels`]; with the record
//! here both depend on it and neither on the other. Its public path stays
//! `uwbnav_recording::latency::LatencyRecord` (re-exported there, with the hop keys).

use serde::{Deserialize, Serialize};

/// Key of the hop from a range's acquisition to its publication by the uwb reader.
pub const HOP_ACQUISITION_TO_RANGE: &str = "uwb-reader: acquisition -> uwb/range";
/// Key of the hop from the range's publication to the estimate's.
pub const HOP_RANGE_TO_ESTIMATE: &str = "uwb/range -> estimate/pose";
/// Key of the hop from the estimate's publication to the command's.
pub const HOP_ESTIMATE_TO_COMMAND: &str = "estimate/pose -> planner/command";
/// Every hop key, in pipeline order.
pub const HOPS: [&str; 3] = [
    HOP_ACQUISITION_TO_RANGE,
    HOP_RANGE_TO_ESTIMATE,
    HOP_ESTIMATE_TO_COMMAND,
];

uwbnav_types::message! {
    /// The latency of one command (recorded on `sys/latency`). Times in ns; 0 = unknown.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct LatencyRecord {
        /// seq of the planner command.
        #[msg("seq of the planner command")]
        pub command_seq: u64,
        /// seq of the estimate it was planned from.
        #[msg("seq of the estimate it was planned from")]
        pub estimate_seq: u64,
        /// seq of the newest range of that estimate.
        #[msg("seq of the newest range of that estimate")]
        pub range_seq: u64,
        /// Acquisition of that range → publication of the command.
        #[msg("acquisition of that range -> publication of the command, ns")]
        pub e2e_ns: u64,
        /// Acquisition of the range → its publication on `uwb/range` (0: range not seen).
        #[msg("acquisition of the range -> its publication on uwb/range, ns (0: unknown)")]
        pub acquisition_to_range_ns: u64,
        /// Publication of the range → publication of the estimate (0: range not seen).
        #[msg("publication of the range -> publication of the estimate, ns (0: unknown)")]
        pub range_to_estimate_ns: u64,
        /// Publication of the estimate → publication of the command.
        #[msg("publication of the estimate -> publication of the command, ns")]
        pub estimate_to_command_ns: u64,
    }
}

impl LatencyRecord {
    /// The value of a hop by its key ([`HOPS`]).
    pub fn hop_ns(&self, key: &str) -> Option<u64> {
        match key {
            HOP_ACQUISITION_TO_RANGE => Some(self.acquisition_to_range_ns),
            HOP_RANGE_TO_ESTIMATE => Some(self.range_to_estimate_ns),
            HOP_ESTIMATE_TO_COMMAND => Some(self.estimate_to_command_ns),
            _ => None,
        }
    }
}
