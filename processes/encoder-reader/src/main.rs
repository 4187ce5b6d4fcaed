//! `encoder-reader`: the wheel-odometry process of the pipeline.
//!
//! Why a process of its own: on the robot it owns the wheel encoders; its output is one
//! [`WheelOdometry`] per Ts, the mean twist since the previous one, which the estimator uses
//! to propagate the pose between fixes (and alone, when the ranges stop).
//!
//! The launch file's `[encoder] source` picks where the odometry comes from: `sim` (below) or
//! `serial`, an encoder board on a serial port ([`serial`]).
//!
//! Source `sim`: it integrates the twist robot-sim applied during each
//! step (carried in the ground truth) over the period, and adds the launch file's encoder
//! noise ([`robot_sim::sensors::Sensors::odometry_over`]) from its own random stream
//! `(seed, 2)`. When a sample is due is [`robot_sim::schedule::OdometrySchedule`]'s: at time 0 (`dt = 0`,
//! as the first update of `uwbnav simulate`), then at every period's end; a reader restarted
//! mid-run, or stalled, skips the periods it missed instead of publishing them in a burst.

use anyhow::Result;
use robot_sim::rng::run_rng;
use robot_sim::schedule::OdometrySchedule;
use robot_sim::sensors::Sensors;
use sensor_protocols::encoder::{RateWindow, WheelRates};
use unicycle::Twist;
use uwbnav_node::truth::{Taken, run_on_truth};
use uwbnav_node::{Ipc, NoFlags, NodeArgs, mono_ns};
use uwbnav_types::samples::*;
use uwbnav_types::{EncoderSource, LaunchFile};

mod serial;

pub(crate) const ROLE: &str = "encoder-reader";
/// The random stream of the encoder noise (the UWB reader uses stream 1).
const RNG_STREAM: u64 = 2;

fn run(node: NodeArgs) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &node)?;
    match lf.encoder.source {
        EncoderSource::Sim => run_sim(&node, &lf, &ipc),
        EncoderSource::Serial => serial::run(&lf, &ipc, node.time_scale),
        EncoderSource::Base => anyhow::bail!(
            "encoder.source = \"base\": the motor-driver owns the motor board and publishes \
             the odometry; no encoder-reader runs with this launch file"
        ),
        EncoderSource::Ros2 => anyhow::bail!(
            "encoder.source = \"ros2\": the ros2-bridge brings the ROS 2 robot's odometry; no \
             encoder-reader runs with this launch file"
        ),
    }
}

fn run_sim(node: &NodeArgs, lf: &LaunchFile, ipc: &Ipc) -> Result<()> {
    let seed = node.seed.unwrap_or(lf.seed);
    let mut rng = run_rng(seed, RNG_STREAM);
    let sensors = Sensors::from_config(lf);
    let mut schedule = OdometrySchedule::new(lf.rates.ts);
    let mut out = ipc.publisher::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
    let mut window = RateWindow::default();
    run_on_truth(ROLE, lf, ipc, node.time_scale, |s| {
        if !(s.v.is_finite() && s.omega.is_finite() && s.dt >= 0.0) {
            return Ok(Taken::Rejected);
        }
        window.add(WheelRates {
            v: s.v,
            omega: s.omega,
            dt: s.dt,
        });
        if !schedule.take(s.header.stamp_ns) {
            return Ok(Taken::Published(0));
        }
        // the mean twist since the last sample; none accumulated is no time and no motion
        let (twist, dt) = window
            .take()
            .map_or((Twist::ZERO, 0.0), |r| (Twist::new(r.v, r.omega), r.dt));
        let measured = sensors.odometry_over(twist, dt, &mut rng);
        out.publish(s.header.stamp_ns, mono_ns(), s.header.seq, |header| {
            WheelOdometry {
                header,
                v: measured.v,
                omega: measured.omega,
                dt,
            }
        })?;
        Ok(Taken::Published(1))
    })
}

fn main() -> std::process::ExitCode {
    uwbnav_node::run_process(
        ROLE,
        "The wheel-encoder reader (source: sim or an encoder board on a serial port, per launch \
         file)",
        |node, NoFlags {}| run(node),
    )
}
