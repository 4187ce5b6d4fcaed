//! `uwb-reader`: the UWB ranging process of the pipeline.
//!
//! Why a process of its own: on the robot it owns the UWB device (one anchor ranged per
//! 25 ms slot, round robin), and a stalled or crashed device must show up as a missed
//! deadline downstream, not take the estimator with it.
//!
//! The launch file's `[uwb] source` picks where the ranges come from: `sim` (below) or
//! `dwm1001`, a real tag on a serial port ([`dwm1001`]).
//!
//! Source `sim`: it subscribes to the ground truth of robot-sim and ranges one anchor per
//! slot, round robin, at the instants of [`robot_sim::schedule`] (anchor `j` of `m` at
//! `epoch - (m-1-j)·slot`, one epoch every Ts, epoch 0 before time 0), the schedule
//! `uwbnav simulate` steps with `ranging = "tdma"`, with the launch file's noise
//! ([`robot_sim::sensors::Sensors`]) from its own random stream `(seed, 1)`. The schedule's
//! [`RoundRobin`] decides which ranges a truth sample brings, where a restarted reader
//! resumes, and which ranges `noise.range_outage` loses: those are drawn and not published,
//! as `uwbnav simulate` loses them. Each range says which epoch (sweep) and slot it belongs
//! to, so the estimator knows when a sweep is complete.

use anyhow::Result;
use robot_sim::rng::run_rng;
use robot_sim::schedule::{RangeSchedule, RoundRobin};
use robot_sim::sensors::Sensors;
use unicycle::Pose;
use uwbnav_node::truth::{Taken, run_on_truth};
use uwbnav_node::{Ipc, NoFlags, NodeArgs, mono_ns};
use uwbnav_types::samples::*;
use uwbnav_types::{LaunchFile, UwbSource};

mod dwm1001;

pub(crate) const ROLE: &str = "uwb-reader";
/// The random stream of the UWB noise (the encoder uses stream 2).
const RNG_STREAM: u64 = 1;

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
    let mut schedule = RoundRobin::new(RangeSchedule::one_per_slot(lf));
    let m = schedule.schedule().m() as u32;
    let mut out = ipc.publisher::<UwbRange>(TOPIC_UWB_RANGE)?;
    run_on_truth(ROLE, lf, ipc, node.time_scale, |s| {
        if !(s.x.is_finite() && s.y.is_finite()) {
            return Ok(Taken::Rejected);
        }
        let pose = Pose::new(s.x, s.y, s.theta);
        schedule.catch_up(s.header.stamp_ns);
        let mut published = 0;
        while let Some(due) = schedule.next_due(s.header.stamp_ns) {
            let a = sensors.anchors()[due.slot];
            // drawn even when lost, so the later ranges are those of a run without the outage
            let z = sensors.range(due.slot, &pose, &mut rng);
            if due.lost {
                continue;
            }
            out.publish(due.time_ns, mono_ns(), s.header.seq, |header| UwbRange {
                header,
                anchor_id: a.id,
                quality: 0,
                anchor: [a.position.x, a.position.y, a.position.z],
                range: z,
                variance,
                epoch_ns: due.epoch_ns,
                epoch: due.epoch,
                slot: due.slot as u32,
                sweep_len: m,
            })?;
            published += 1;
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
