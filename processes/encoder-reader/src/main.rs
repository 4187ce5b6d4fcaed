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
//! noise ([`robot_sim::sensors::Sensors::odometry`]) from its own random stream `(seed, 2)`.
//! The first sample (time 0) has `dt = 0`, as the first update of `uwbnav simulate`.

use anyhow::Result;
use robot_sim::rng::run_rng;
use robot_sim::sensors::Sensors;
use sensor_protocols::encoder::{RateWindow, WheelRates};
use unicycle::Twist;
use uwbnav_node::truth::{Taken, run_on_truth};
use uwbnav_node::{Ipc, NoFlags, NodeArgs, mono_ns, s_to_ns};
use uwbnav_types::samples::*;
use uwbnav_types::{EncoderSource, LaunchFile};

mod serial;

pub(crate) const ROLE: &str = "encoder-reader";
/// The random stream of the encoder noise (the UWB reader uses stream 1).
const RNG_STREAM: u64 = 2;

/// The mean twist the window accumulated and its interval (zero and 0 when empty), starting
/// a new window.
fn take_twist(window: &mut RateWindow) -> (Twist, f64) {
    window
        .take()
        .map_or((Twist::ZERO, 0.0), |r| (Twist::new(r.v, r.omega), r.dt))
}

/// When the next odometry sample is due, at a truth sample of `stamp_ns`, the one due at
/// `due_ns` not yet published: still `due_ns`, unless a whole period has passed since (the
/// reader was restarted mid-run, or stalled), and then the first period end at or after
/// `stamp_ns`.
fn catch_up(stamp_ns: i64, due_ns: i64, ts_ns: i64) -> i64 {
    if stamp_ns < due_ns + ts_ns {
        due_ns
    } else {
        stamp_ns.div_euclid(ts_ns) * ts_ns + if stamp_ns % ts_ns == 0 { 0 } else { ts_ns }
    }
}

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
    let ts_ns = s_to_ns(lf.rates.ts);
    let mut out = ipc.publisher::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
    let mut next_epoch_ns = 0i64;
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
        // periods missed (a reader restarted mid-run, a stall) are skipped, not made up for
        // with a burst of samples: the next sample is at the next period's end
        next_epoch_ns = catch_up(s.header.stamp_ns, next_epoch_ns, ts_ns);
        if s.header.stamp_ns < next_epoch_ns {
            return Ok(Taken::Published(0));
        }
        let (twist, dt) = take_twist(&mut window);
        let measured = if dt > 0.0 {
            sensors.odometry(twist, &mut rng)
        } else {
            Twist::ZERO
        };
        out.publish(s.header.stamp_ns, mono_ns(), s.header.seq, |header| {
            WheelOdometry {
                header,
                v: measured.v,
                omega: measured.omega,
                dt,
            }
        })?;
        next_epoch_ns += ts_ns;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reader_that_missed_periods_skips_them_instead_of_bursting() {
        // on schedule: the sample due is still due
        assert_eq!(catch_up(0, 0, 100), 0);
        assert_eq!(catch_up(95, 100, 100), 100);
        assert_eq!(catch_up(103, 100, 100), 100);
        // restarted at 9.095 s, nothing published since 0: the next is at 9.1 s (not at
        // once, 5 ms before it, and not the 90 periods missed)
        let ts = 100_000_000;
        assert_eq!(catch_up(9_095_000_000, 0, ts), 9_100_000_000);
        // on a period end after missed ones: that one
        assert_eq!(catch_up(900, 100, 100), 900);
        assert_eq!(catch_up(200, 100, 100), 200);
    }

    #[test]
    fn mean_twist_over_the_period() {
        let mut w = RateWindow::default();
        assert_eq!(take_twist(&mut w), (Twist::ZERO, 0.0));
        for k in 0..20 {
            let v = if k < 10 { 1.0 } else { 0.0 };
            w.add(WheelRates {
                v,
                omega: 0.5,
                dt: 0.005,
            });
        }
        let (t, dt) = take_twist(&mut w);
        assert!((dt - 0.1).abs() < 1e-12);
        assert!((t.v - 0.5).abs() < 1e-12 && (t.omega - 0.5).abs() < 1e-12);
        assert_eq!(w, RateWindow::default());
    }
}
