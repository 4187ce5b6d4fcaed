//! `uwb-reader`: the UWB ranging process of the pipeline.
//!
//! Why a process of its own: on the robot it owns the UWB device (one anchor ranged per
//! 25 ms slot, round robin), and a stalled or crashed device must show up as a missed
//! deadline downstream, not take the estimator with it.
//!
//! The launch file's `[uwb] source` picks where the ranges come from: `sim` (below) or
//! `dwm1001`, a real tag on a serial port ([`dwm1001`]).
//!
//! Source `sim`: it subscribes to the ground truth of robot-sim and
//! ranges anchor `j` of `m` at `epoch - (m-1-j)·slot`, one epoch every Ts, exactly as
//! `uwbnav simulate` does with `ranging = "tdma"`, with the launch file's noise
//! ([`robot_sim::sensors::Sensors`]) from its own random stream `(seed, 1)`. Each range says
//! which epoch (sweep) and slot it belongs to, so the estimator knows when a sweep is complete.
//! The ranges of epoch 0 fall before time 0, when the robot stood at its start pose. A range
//! whose time falls in `noise.range_outage` is not published, as `uwbnav simulate` loses it.

use anyhow::Result;
use robot_sim::rng::run_rng;
use robot_sim::sensors::Sensors;
use unicycle::Pose;
use uwbnav_node::truth::{Taken, run_on_truth};
use uwbnav_node::{Ipc, NoFlags, NodeArgs, mono_ns, s_to_ns};
use uwbnav_types::samples::*;
use uwbnav_types::{LaunchFile, UwbSource};

mod dwm1001;

pub(crate) const ROLE: &str = "uwb-reader";
/// The random stream of the UWB noise (the encoder uses stream 2).
const RNG_STREAM: u64 = 1;

/// When each range of the round robin is taken: anchor `j` of epoch `k` at
/// `k·ts - (m-1-j)·slot`, in pipeline nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Schedule {
    m: usize,
    ts_ns: i64,
    slot_ns: i64,
    epoch: u64,
    j: usize,
}

impl Schedule {
    fn new(m: usize, ts: f64, slot: f64) -> Self {
        Self {
            m,
            ts_ns: s_to_ns(ts),
            slot_ns: s_to_ns(slot),
            epoch: 0,
            j: 0,
        }
    }
    fn epoch_ns(&self) -> i64 {
        self.epoch as i64 * self.ts_ns
    }
    fn time_ns(&self) -> i64 {
        self.epoch_ns() - (self.m - 1 - self.j) as i64 * self.slot_ns
    }
    /// Start at the first sweep after `t_ns` when the schedule is more than a sweep behind it
    /// (a reader restarted mid-run resumes at the next epoch instead of ranging every epoch
    /// it missed at once).
    fn catch_up(&mut self, t_ns: i64) {
        if t_ns - self.time_ns() > self.ts_ns {
            self.epoch = (t_ns / self.ts_ns) as u64 + 1;
            self.j = 0;
        }
    }
    fn advance(&mut self) {
        self.j += 1;
        if self.j == self.m {
            self.j = 0;
            self.epoch += 1;
        }
    }
}

fn run(node: NodeArgs) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &node)?;
    match lf.uwb.source {
        UwbSource::Sim => run_sim(&node, &lf, &ipc),
        UwbSource::Dwm1001 => dwm1001::run(&lf, &ipc, node.time_scale),
    }
}

fn run_sim(node: &NodeArgs, lf: &LaunchFile, ipc: &Ipc) -> Result<()> {
    let seed = node.seed.unwrap_or(lf.seed);
    let mut rng = run_rng(seed, RNG_STREAM);
    let sensors = Sensors::from_config(lf);
    let variance = lf.noise.range_std * lf.noise.range_std;
    let outage = lf.noise.range_outage;
    let mut schedule = Schedule::new(sensors.anchors().len(), lf.rates.ts, lf.rates.uwb_slot);
    let mut out = ipc.publisher::<UwbRange>(TOPIC_UWB_RANGE)?;
    run_on_truth(ROLE, lf, ipc, node.time_scale, |s| {
        if !(s.x.is_finite() && s.y.is_finite()) {
            return Ok(Taken::Rejected);
        }
        let pose = Pose::new(s.x, s.y, s.theta);
        schedule.catch_up(s.header.stamp_ns);
        let mut published = 0;
        while schedule.time_ns() <= s.header.stamp_ns {
            let j = schedule.j;
            let a = sensors.anchors()[j];
            let z = sensors.range(j, &pose, &mut rng);
            let (epoch, epoch_ns, t) = (schedule.epoch, schedule.epoch_ns(), schedule.time_ns());
            if outage.is_some_and(|o| o.covers(t as f64 * 1e-9)) {
                // lost in the outage: drawn all the same, so the later ranges are unchanged
                schedule.advance();
                continue;
            }
            out.publish(t, mono_ns(), s.header.seq, |header| UwbRange {
                header,
                anchor_id: a.id,
                quality: 0,
                anchor: [a.position.x, a.position.y, a.position.z],
                range: z,
                variance,
                epoch_ns,
                epoch,
                slot: j as u32,
                sweep_len: schedule.m as u32,
            })?;
            published += 1;
            schedule.advance();
        }
        Ok(Taken::Published(published))
    })
}

fn main() -> std::process::ExitCode {
    uwbnav_node::run_process(
        ROLE,
        "The UWB reader (source: sim or a DWM1001 on a serial port, per launch file)",
        |node, NoFlags {}| run(node),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same instants as `uwbnav simulate --ranging tdma`: anchor j of m at
    /// epoch - (m-1-j)·slot.
    #[test]
    fn tdma_schedule() {
        let mut s = Schedule::new(3, 0.1, 0.025);
        let mut times = Vec::new();
        for _ in 0..6 {
            times.push((s.epoch, s.j, s.time_ns()));
            s.advance();
        }
        assert_eq!(
            times,
            vec![
                (0, 0, -50_000_000),
                (0, 1, -25_000_000),
                (0, 2, 0),
                (1, 0, 50_000_000),
                (1, 1, 75_000_000),
                (1, 2, 100_000_000),
            ]
        );
    }
}
