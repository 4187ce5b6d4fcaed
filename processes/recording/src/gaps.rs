//! Gaps in each publisher's `seq`: the samples a recording lost.
//!
//! One place for the rule, used by the recorder while it records and by the launcher when it
//! accounts for a recording in several parts (a restarted recorder).

use std::collections::HashMap;

use uwbnav_types::samples::NAME_LEN;

use crate::channels::AnySample;

/// Gaps in each publisher's seq. Publishers are told apart by topic and, on the topics every
/// process publishes (health, progress), by the process's name; a seq going backwards is a
/// new publisher (a restarted process), not a loss. With `from_zero`, a publisher's first
/// sample seen with seq k means k were lost (the launchers start the recorder before every
/// other process, so every publisher starts after it, from seq 0).
#[derive(Debug, Default)]
pub struct SeqGaps {
    from_zero: bool,
    last: HashMap<(&'static str, [u8; NAME_LEN]), u64>,
    lost: HashMap<&'static str, u64>,
}

impl SeqGaps {
    /// Counting from seq 0 (`from_zero`) or from the first sample seen.
    pub fn new(from_zero: bool) -> Self {
        Self {
            from_zero,
            ..Self::default()
        }
    }

    /// Take the next sample (in the order received).
    pub fn observe(&mut self, s: &AnySample) {
        let who = match s {
            AnySample::Health(h) => h.process,
            AnySample::Progress(p) => p.process,
            _ => [0; NAME_LEN],
        };
        let seq = s.header().seq;
        let topic = s.topic();
        let lost = match self.last.insert((topic, who), seq) {
            Some(last) if seq > last + 1 => seq - last - 1,
            Some(_) => 0,
            None if self.from_zero => seq,
            None => 0,
        };
        if lost > 0 {
            *self.lost.entry(topic).or_default() += lost;
        }
    }

    /// Samples of `topic` lost so far.
    pub fn lost(&self, topic: &str) -> u64 {
        self.lost.get(topic).copied().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_scene::testing::truth;

    #[test]
    fn gaps_are_counted_and_a_restarted_publisher_is_not_a_loss() {
        let mut g = SeqGaps::new(true);
        for s in [2, 3, 5, 6, 0, 1] {
            g.observe(&AnySample::Truth(truth(s, 0.0, 0.0)));
        }
        // 0 and 1 before the first, 4; the restart at 0 is no loss
        assert_eq!(g.lost("sim/truth"), 3);
        let mut g = SeqGaps::new(false);
        for s in [2, 3, 5] {
            g.observe(&AnySample::Truth(truth(s, 0.0, 0.0)));
        }
        assert_eq!(g.lost("sim/truth"), 1);
    }
}
