//! The latency of the pipeline, computed one way for every tool.
//!
//! Why here: the launcher's summary, the recorder (which writes `sys/latency`) and
//! `uwbnav latency` (which reads any recording) must agree on what "the latency" is, so
//! there is one [`LatencyTracker`] fed with samples in publish order, and one
//! [`LatencyReport`] of its records.
//!
//! What counts: a command planned from a normal estimate, that is a [`PlannerCommand`] with
//! `hold_reason == NONE` and `trigger == ESTIMATE` whose estimate (its `cause_seq`) was seen
//! and is flagged neither `DEGRADED` nor `UWB_DEADLINE`. Holds and dead-reckoned estimates
//! are wall-clock events (a deadline fired), not the latency of the data path. For such a
//! command the end-to-end latency is the command's `publish_mono_ns - origin_mono_ns` (the
//! acquisition of the newest range used to the command on the wire), and the hops are
//! acquisition → `uwb/range`, `uwb/range` → `estimate/pose`, `estimate/pose` →
//! `planner/command`. Differences saturate at 0; a 0 in a record means unknown (the range
//! was not seen) or negative (clocks of two hosts), and the report leaves zeros out.

use std::collections::BTreeMap;

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use uwbnav_types::samples::{command_trigger, hold_reason, pose_flags};

use crate::channels::AnySample;
// the record and its hop keys live in latency_record.rs (channels.rs records it on
// `sys/latency` and this file reads samples through channels.rs); their path is still here
pub use crate::latency_record::{
    HOP_ACQUISITION_TO_RANGE, HOP_ESTIMATE_TO_COMMAND, HOP_RANGE_TO_ESTIMATE, HOPS, LatencyRecord,
};

/// How far back (in seq) the tracker remembers ranges and estimates. A command refers to the
/// estimate just before it and an estimate to the range just before it; a few thousand
/// covers any stall of a consumer while keeping the memory bounded.
pub const WINDOW: u64 = 4096;

#[derive(Debug, Clone, Copy)]
struct RangeSeen {
    origin: u64,
    publish: u64,
}

#[derive(Debug, Clone, Copy)]
struct EstimateSeen {
    publish: u64,
    range_seq: u64,
    normal: bool,
}

/// Turns samples (in publish order) into [`LatencyRecord`]s, one per counted command.
#[derive(Debug, Default, Clone)]
pub struct LatencyTracker {
    ranges: BTreeMap<u64, RangeSeen>,
    estimates: BTreeMap<u64, EstimateSeen>,
}

/// Insert at `seq` and forget what lies more than [`WINDOW`] away from it (on either side:
/// a publisher that restarted from 0 must not keep its old entries alive).
fn remember<V>(map: &mut BTreeMap<u64, V>, seq: u64, v: V) {
    map.insert(seq, v);
    while let Some((&first, _)) = map.first_key_value() {
        if first.saturating_add(WINDOW) < seq {
            map.pop_first();
        } else {
            break;
        }
    }
    while let Some((&last, _)) = map.last_key_value() {
        if last > seq.saturating_add(WINDOW) {
            map.pop_last();
        } else {
            break;
        }
    }
}

impl LatencyTracker {
    /// Feed one sample; returns the latency record when it is a counted command.
    pub fn observe(&mut self, s: &AnySample) -> Option<LatencyRecord> {
        match s {
            AnySample::Range(r) => {
                remember(
                    &mut self.ranges,
                    r.header.seq,
                    RangeSeen {
                        origin: r.header.origin_mono_ns,
                        publish: r.header.publish_mono_ns,
                    },
                );
                None
            }
            AnySample::Estimate(e) => {
                remember(
                    &mut self.estimates,
                    e.header.seq,
                    EstimateSeen {
                        publish: e.header.publish_mono_ns,
                        range_seq: e.header.cause_seq,
                        normal: e.flags & (pose_flags::DEGRADED | pose_flags::UWB_DEADLINE) == 0,
                    },
                );
                None
            }
            AnySample::Command(c) => {
                if c.hold_reason != hold_reason::NONE || c.trigger != command_trigger::ESTIMATE {
                    return None;
                }
                let e = self.estimates.get(&c.header.cause_seq)?;
                if !e.normal {
                    return None;
                }
                let publish = c.header.publish_mono_ns;
                let (acquisition_to_range_ns, range_to_estimate_ns) =
                    match self.ranges.get(&e.range_seq) {
                        Some(r) => (
                            r.publish.saturating_sub(r.origin),
                            e.publish.saturating_sub(r.publish),
                        ),
                        None => (0, 0),
                    };
                Some(LatencyRecord {
                    command_seq: c.header.seq,
                    estimate_seq: c.header.cause_seq,
                    range_seq: e.range_seq,
                    e2e_ns: publish.saturating_sub(c.header.origin_mono_ns),
                    acquisition_to_range_ns,
                    range_to_estimate_ns,
                    estimate_to_command_ns: publish.saturating_sub(e.publish),
                })
            }
            _ => None,
        }
    }

    /// Ranges and estimates remembered (bounded by about 2 × [`WINDOW`] each).
    pub fn remembered(&self) -> (usize, usize) {
        (self.ranges.len(), self.estimates.len())
    }
}

/// Percentiles of a latency, µs rounded to 0.1 µs (hdrhistogram, 3 significant digits).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
    /// Values counted.
    pub count: u64,
}

/// Lowest and highest value the histograms hold, ns (1 ns .. 60 s).
const HIST_BOUNDS_NS: (u64, u64) = (1, 60_000_000_000);

/// A histogram of ns values: 1 ns .. 60 s, 3 significant digits.
pub fn histogram_ns() -> Option<Histogram<u64>> {
    Histogram::new_with_bounds(HIST_BOUNDS_NS.0, HIST_BOUNDS_NS.1, 3).ok()
}

/// Percentiles of a histogram of ns values.
pub fn percentiles(h: &Histogram<u64>) -> Percentiles {
    if h.is_empty() {
        return Percentiles::default();
    }
    let us = |ns: u64| (ns as f64 / 100.0).round() / 10.0;
    Percentiles {
        p50: us(h.value_at_quantile(0.5)),
        p90: us(h.value_at_quantile(0.9)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
        count: h.len(),
    }
}

/// Percentiles of ns values; zeros (unknown) are left out, values past 60 s count as 60 s.
pub fn percentiles_of(values_ns: impl IntoIterator<Item = u64>) -> Percentiles {
    let Some(mut h) = histogram_ns() else {
        return Percentiles::default();
    };
    for v in values_ns.into_iter().filter(|&v| v > 0) {
        h.saturating_record(v);
    }
    percentiles(&h)
}

/// The latency figures of a set of records.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LatencyReport {
    /// End to end: acquisition of the newest range used → publication of the command, µs.
    pub e2e_us: Percentiles,
    /// Per hop ([`HOPS`]), µs.
    pub hops_us: BTreeMap<String, Percentiles>,
}

impl LatencyReport {
    /// The report of `records` (zeros, i.e. unknown hops, left out).
    pub fn from_records(records: &[LatencyRecord]) -> Self {
        let hops_us = HOPS
            .iter()
            .map(|&k| {
                let p = percentiles_of(records.iter().filter_map(|r| r.hop_ns(k)));
                (k.to_string(), p)
            })
            .collect();
        Self {
            e2e_us: percentiles_of(records.iter().map(|r| r.e2e_ns)),
            hops_us,
        }
    }
}

/// Bins per decade of the ASCII histogram.
const BINS_PER_DECADE: f64 = 10.0;

/// An ASCII histogram of the records' end-to-end latency: log-spaced bins in µs (10 per
/// decade), one line per bin from the lowest to the highest value, a bar of `#` scaled to
/// `width` characters for the fullest bin, and the count.
pub fn histogram_ascii(records: &[LatencyRecord], width: usize) -> String {
    ascii_histogram_ns(records.iter().map(|r| r.e2e_ns), width)
}

/// [`histogram_ascii`] of any ns values (zeros left out).
pub fn ascii_histogram_ns(values_ns: impl IntoIterator<Item = u64>, width: usize) -> String {
    let bin = |ns: u64| -> i64 {
        let us = ns as f64 / 1000.0;
        // the epsilon keeps exact edges (1000 µs: log10 = 2.9999999999999996) in their bin
        (BINS_PER_DECADE * us.log10() + 1e-9).floor() as i64
    };
    let mut counts: BTreeMap<i64, u64> = BTreeMap::new();
    for v in values_ns.into_iter().filter(|&v| v > 0) {
        *counts.entry(bin(v)).or_insert(0) += 1;
    }
    let (Some((&lo, _)), Some((&hi, _))) = (counts.first_key_value(), counts.last_key_value())
    else {
        return "  (no values)\n".to_string();
    };
    let fullest = counts.values().copied().max().unwrap_or(1).max(1);
    let edge = |k: i64| 10f64.powf(k as f64 / BINS_PER_DECADE);
    let fmt = |us: f64| {
        if us >= 100.0 {
            format!("{us:.0}")
        } else if us >= 10.0 {
            format!("{us:.1}")
        } else {
            format!("{us:.2}")
        }
    };
    let mut out = String::new();
    for k in lo..=hi {
        let n = counts.get(&k).copied().unwrap_or(0);
        let mut bar = ((n as f64 / fullest as f64) * width as f64).round() as usize;
        if n > 0 {
            bar = bar.max(1);
        }
        out.push_str(&format!(
            "  {:>8} .. {:>8} us  {:<width$}  {n}\n",
            fmt(edge(k)),
            fmt(edge(k + 1)),
            "#".repeat(bar),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_scene::testing;
    use uwbnav_types::samples::{Header, PoseEstimate, UwbRange, estimate_trigger};

    fn header(seq: u64, origin: u64, publish: u64, cause: u64) -> Header {
        Header {
            seq,
            stamp_ns: 0,
            origin_mono_ns: origin,
            publish_mono_ns: publish,
            cause_seq: cause,
        }
    }

    fn range(seq: u64, origin: u64, publish: u64) -> AnySample {
        AnySample::Range(UwbRange {
            header: header(seq, origin, publish, 0),
            ..testing::range(1, [0.0; 3], 1.0, 0, 0)
        })
    }

    fn estimate(seq: u64, origin: u64, publish: u64, range_seq: u64, flags: u32) -> AnySample {
        AnySample::Estimate(PoseEstimate {
            header: header(seq, origin, publish, range_seq),
            oldest_origin_mono_ns: origin,
            flags,
            trigger: estimate_trigger::COMPLETE,
            last_range_seq: range_seq,
            ..testing::estimate(0.0, 0.0, [0.0; 9])
        })
    }

    fn command(seq: u64, origin: u64, publish: u64, est: u64, hold: u8, trigger: u8) -> AnySample {
        AnySample::Command(testing::command(
            header(seq, origin, publish, est),
            hold,
            trigger,
        ))
    }

    #[test]
    fn a_normal_command_gives_its_e2e_and_hops() {
        let mut t = LatencyTracker::default();
        assert_eq!(t.observe(&range(7, 1_000, 1_003)), None);
        assert_eq!(t.observe(&estimate(2, 1_000, 1_050, 7, 0)), None);
        let r = t
            .observe(&command(2, 1_000, 1_130, 2, hold_reason::NONE, 0))
            .unwrap();
        assert_eq!(
            r,
            LatencyRecord {
                command_seq: 2,
                estimate_seq: 2,
                range_seq: 7,
                e2e_ns: 130,
                acquisition_to_range_ns: 3,
                range_to_estimate_ns: 47,
                estimate_to_command_ns: 80,
            }
        );
    }

    #[test]
    fn holds_deadline_commands_and_degraded_estimates_are_not_counted() {
        let mut t = LatencyTracker::default();
        t.observe(&range(1, 100, 110));
        t.observe(&estimate(1, 100, 150, 1, pose_flags::DEGRADED));
        t.observe(&estimate(2, 100, 160, 1, pose_flags::UWB_DEADLINE));
        t.observe(&estimate(3, 100, 170, 1, pose_flags::ODOMETRY_STALE));
        assert_eq!(t.observe(&command(0, 100, 200, 1, 0, 0)), None);
        assert_eq!(t.observe(&command(1, 100, 200, 2, 0, 0)), None);
        assert_eq!(
            t.observe(&command(2, 100, 200, 3, hold_reason::DEGRADED, 0)),
            None
        );
        assert_eq!(
            t.observe(&command(
                3,
                100,
                200,
                3,
                0,
                command_trigger::ESTIMATE_DEADLINE
            )),
            None
        );
        assert_eq!(t.observe(&command(4, 100, 200, 9, 0, 0)), None, "unknown");
        // odometry-stale is a normal estimate for latency
        assert!(t.observe(&command(5, 100, 200, 3, 0, 0)).is_some());
    }

    #[test]
    fn an_unknown_range_leaves_its_hops_zero_and_negative_differences_saturate() {
        let mut t = LatencyTracker::default();
        t.observe(&estimate(0, 500, 400, 3, 0));
        let r = t.observe(&command(0, 500, 450, 0, 0, 0)).unwrap();
        assert_eq!(r.e2e_ns, 0, "publish before origin saturates");
        assert_eq!((r.acquisition_to_range_ns, r.range_to_estimate_ns), (0, 0));
        assert_eq!(r.estimate_to_command_ns, 50);
        let rep = LatencyReport::from_records(&[r]);
        assert_eq!(rep.e2e_us.count, 0, "zeros are left out");
        assert_eq!(rep.hops_us[HOP_ESTIMATE_TO_COMMAND].count, 1);
    }

    #[test]
    fn memory_stays_bounded_and_a_restarted_publisher_is_followed() {
        let mut t = LatencyTracker::default();
        for s in 0..50_000u64 {
            t.observe(&range(s, s, s + 1));
            t.observe(&estimate(s, s, s + 2, s, 0));
        }
        let (r, e) = t.remembered();
        assert!(r <= 2 * WINDOW as usize + 1 && e <= 2 * WINDOW as usize + 1);
        // seq restarts at 0: the old entries go, the new ones are found
        t.observe(&range(0, 10, 20));
        t.observe(&estimate(0, 10, 30, 0, 0));
        assert!(t.remembered().0 <= WINDOW as usize + 1);
        let r = t.observe(&command(0, 10, 40, 0, 0, 0)).unwrap();
        assert_eq!(
            (r.acquisition_to_range_ns, r.range_to_estimate_ns),
            (10, 10)
        );
    }

    #[test]
    fn known_records_give_known_percentiles() {
        // e2e 1 .. 1000 µs, one each; hop estimate->command 10 µs for all
        let recs: Vec<LatencyRecord> = (1..=1000u64)
            .map(|i| LatencyRecord {
                command_seq: i,
                e2e_ns: i * 1000,
                estimate_to_command_ns: 10_000,
                ..Default::default()
            })
            .collect();
        let r = LatencyReport::from_records(&recs);
        // hdrhistogram with 3 significant digits: within 0.1 % (plus the 0.1 µs rounding)
        let near = |got: f64, want: f64| (got - want).abs() <= want * 1e-3 + 0.05;
        let e = r.e2e_us;
        assert_eq!(e.count, 1000);
        for (got, want) in [
            (e.p50, 500.0),
            (e.p90, 900.0),
            (e.p99, 990.0),
            (e.p999, 999.0),
        ] {
            assert!(near(got, want), "{got} vs {want}: {e:?}");
        }
        assert!(near(e.max, 1000.0), "{e:?}");
        assert_eq!(r.hops_us.len(), 3);
        let h = r.hops_us[HOP_ESTIMATE_TO_COMMAND];
        assert_eq!((h.p50, h.max, h.count), (10.0, 10.0, 1000));
        assert_eq!(r.hops_us[HOP_ACQUISITION_TO_RANGE].count, 0);
        assert_eq!(
            LatencyReport::from_records(&[]).e2e_us,
            Percentiles::default()
        );
    }

    #[test]
    fn the_ascii_histogram_has_log_bins_and_counts() {
        let recs: Vec<LatencyRecord> = [100u64, 101, 150, 1000, 1000, 1000]
            .iter()
            .map(|us| LatencyRecord {
                e2e_ns: us * 1000,
                ..Default::default()
            })
            .collect();
        let h = histogram_ascii(&recs, 30);
        let lines: Vec<&str> = h.lines().collect();
        // 100 µs .. 1000 µs: bins 20 ..= 30 of 10 per decade, 11 lines
        assert_eq!(lines.len(), 11, "{h}");
        assert!(
            lines[0].contains("100 ..") && lines[0].ends_with(" 2"),
            "{h}"
        );
        assert!(lines[1].ends_with(" 1"), "150 µs is in [126, 158): {h}");
        assert!(
            lines[10].contains("1000 ..") && lines[10].ends_with(" 3"),
            "{h}"
        );
        assert_eq!(lines[10].matches('#').count(), 30, "{h}");
        assert_eq!(lines[0].matches('#').count(), 20, "{h}");
        assert_eq!(lines[5].matches('#').count(), 0, "{h}");
        assert!(histogram_ascii(&[], 30).contains("no values"));
    }
}
