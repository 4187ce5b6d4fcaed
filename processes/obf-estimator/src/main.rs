//! `obf-estimator`: the estimation process of the pipeline.
//!
//! It collects the ranges of one sweep (one per anchor, as the uwb-reader ranges them one slot
//! at a time) and the wheel odometry, and runs the launch file's estimator (ObF or EKF, the
//! library's [`obf_estimator::from_config`]) once per sweep:
//!
//! - **complete sweep**: when the last anchor of the sweep has arrived and the odometry up to
//!   the sweep's epoch too: a normal update;
//! - **next sweep started** before this one completed (a range was lost): update with what
//!   there is, flagged `UWB_DEADLINE`;
//! - **the uwb stream missed its deadline** (nothing for 1.5 × its longest gap): update now
//!   with the fresh ranges: with at least 3 the estimator makes a fix; with fewer it
//!   dead-reckons on odometry and the estimate is flagged `DEGRADED` (the planner holds after
//!   `pipeline.max_degraded_estimates` of them in a row);
//! - **the odometry stream missed its deadline** with a complete sweep waiting: update with
//!   the odometry there is, flagged `ODOMETRY_STALE`.
//!
//! It publishes the [`PoseEstimate`] (header: the epoch, the acquisition of the newest range
//! used, that range's seq; body: the trigger and the last seq of each input received, which
//! locate a deadline-triggered update in the input streams) and, after every wake-up that
//! brought an input, a [`Progress`] watermark per input (highest seq processed, estimates
//! published so far).
//!
//! **Lockstep replay** (`--lockstep`): the wall-clock deadlines are not acted on, because
//! replay time is not the recorded run's time. The replayer instead sends a
//! [`control_command::DEADLINE`] on `sys/control` at the point of the input streams where
//! the recorded run's deadline fired, and the estimator acts on it exactly as it did then;
//! that is what makes the replayed estimates bit-identical to the recorded ones.

use std::collections::VecDeque;

use anyhow::Result;
use clap::Parser;
use nalgebra::Vector3;
use obf_estimator::{Estimate, Odometry, Range, RangeSet};
use unicycle::Twist;
use uwbnav_node::iceoryx2::prelude::*;
use uwbnav_node::{
    FirstError, HealthReporter, NodeArgs, Output, Waker, Watch, Watermarks, deadline, exit_code,
    mono_ns, run_result_text,
};
use uwbnav_types::samples::*;
use uwbnav_types::{LaunchFile, MAX_ANCHORS};

const ROLE: &str = "obf-estimator";

/// The estimator process (ObF or EKF per launch file).
#[derive(Debug, Parser)]
#[command(name = "obf-estimator", version, about)]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
    /// Lockstep replay: ignore the wall-clock deadlines and act on the replayer's DEADLINE
    /// control samples instead.
    #[arg(long)]
    lockstep: bool,
}

/// Why an update runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Trigger {
    Complete,
    NextSweep,
    UwbDeadline,
    OdometryDeadline,
}

struct State {
    estimator: Box<dyn obf_estimator::Estimator + Send>,
    lf: LaunchFile,
    m: usize,
    /// The sweep being collected: its epoch, its epoch time, and one range per slot.
    sweep: Option<(u64, i64)>,
    slots: [Option<UwbRange>; MAX_ANCHORS],
    last_epoch_done: Option<u64>,
    odometry: VecDeque<WheelOdometry>,
    odo_stamp: i64,
    /// Highest seq received per input ([`NO_SEQ`] before the first).
    last_range_seq: u64,
    last_odo_seq: u64,
    out: Output<PoseEstimate>,
    updates: u64,
}

impl Trigger {
    fn code(self) -> u32 {
        match self {
            Trigger::Complete => estimate_trigger::COMPLETE,
            Trigger::NextSweep => estimate_trigger::NEXT_SWEEP,
            Trigger::UwbDeadline => estimate_trigger::UWB_DEADLINE,
            Trigger::OdometryDeadline => estimate_trigger::ODOMETRY_DEADLINE,
        }
    }
}

/// The highest of two seqs where [`NO_SEQ`] is below every seq.
fn max_seq(a: u64, b: u64) -> u64 {
    if a == NO_SEQ { b } else { a.max(b) }
}

impl State {
    /// Take a range into the sweep; false when it is rejected.
    fn on_range(&mut self, r: UwbRange) -> Result<bool> {
        self.last_range_seq = max_seq(self.last_range_seq, r.header.seq);
        let valid_anchor = self
            .lf
            .anchor(r.anchor_id)
            .is_some_and(|(i, _)| i == r.slot as usize);
        if !valid_anchor
            || r.sweep_len as usize != self.m
            || self.last_epoch_done.is_some_and(|e| r.epoch <= e)
            || !(r.range.is_finite() && r.variance.is_finite())
        {
            return Ok(false);
        }
        if let Some((e, _)) = self.sweep
            && r.epoch != e
        {
            if r.epoch < e {
                return Ok(false);
            }
            self.update(Trigger::NextSweep)?;
        }
        if self.sweep.is_none() {
            self.sweep = Some((r.epoch, r.epoch_ns));
        }
        self.slots[r.slot as usize] = Some(r);
        Ok(true)
    }

    /// Queue an odometry sample; false when it is rejected.
    fn on_odometry(&mut self, o: WheelOdometry) -> bool {
        self.last_odo_seq = max_seq(self.last_odo_seq, o.header.seq);
        if !(o.v.is_finite() && o.omega.is_finite() && o.dt.is_finite() && o.dt >= 0.0) {
            return false;
        }
        if self.odometry.len() == self.odometry.capacity() {
            self.odometry.pop_front();
        }
        self.odo_stamp = self.odo_stamp.max(o.header.stamp_ns);
        self.odometry.push_back(o);
        true
    }

    fn fresh(&self) -> usize {
        self.slots[..self.m].iter().flatten().count()
    }

    /// Update when the sweep is complete and the odometry has caught up with its epoch.
    fn try_complete(&mut self) -> Result<()> {
        if let Some((_, epoch_ns)) = self.sweep
            && self.fresh() == self.m
            && self.odo_stamp >= epoch_ns
        {
            self.update(Trigger::Complete)?;
        }
        Ok(())
    }

    fn update(&mut self, trigger: Trigger) -> Result<()> {
        let stamp = match self.sweep {
            Some((_, epoch_ns)) if trigger != Trigger::UwbDeadline => epoch_ns,
            Some((_, epoch_ns)) => epoch_ns.max(self.odo_stamp),
            None => self.odo_stamp,
        };
        // the odometry up to the stamp: mean twist over its intervals
        let (mut v_dt, mut w_dt, mut dt) = (0.0, 0.0, 0.0);
        while let Some(o) = self.odometry.front() {
            if o.header.stamp_ns > stamp {
                break;
            }
            v_dt += o.v * o.dt;
            w_dt += o.omega * o.dt;
            dt += o.dt;
            self.odometry.pop_front();
        }
        let odometry = if dt > 0.0 {
            Odometry::new(Twist::new(v_dt / dt, w_dt / dt), dt)
        } else {
            Odometry::new(Twist::ZERO, 0.0)
        };
        let mut ranges = RangeSet::new();
        let (mut newest, mut oldest, mut cause) = (None::<u64>, None::<u64>, None::<u64>);
        for r in self.slots[..self.m].iter().flatten() {
            let mut range = Range::new(
                Vector3::new(r.anchor[0], r.anchor[1], r.anchor[2]),
                r.range,
                r.variance,
            );
            range.age = ((stamp - r.header.stamp_ns) as f64 * 1e-9).max(0.0);
            ranges.push(range);
            let o = r.header.origin_mono_ns;
            if newest.is_none_or(|n| o > n) {
                newest = Some(o);
                cause = Some(r.header.seq);
            }
            oldest = Some(oldest.map_or(o, |x: u64| x.min(o)));
        }
        let fresh = ranges.len();
        let est: Estimate = self.estimator.update(&ranges, odometry);
        let mut flags = est.flags.0 & pose_flags::ESTIMATOR_MASK;
        if matches!(trigger, Trigger::NextSweep | Trigger::UwbDeadline) {
            flags |= pose_flags::UWB_DEADLINE;
        }
        if fresh < 3 {
            flags |= pose_flags::DEGRADED;
        }
        if trigger == Trigger::OdometryDeadline {
            flags |= pose_flags::ODOMETRY_STALE;
        }
        let epoch = self.sweep.map_or(0, |(e, _)| e) as u32;
        let origin = newest.unwrap_or_else(mono_ns);
        let cause = cause.unwrap_or(if self.last_odo_seq == NO_SEQ {
            0
        } else {
            self.last_odo_seq
        });
        let c = est.cov;
        let cov = [
            c[(0, 0)],
            c[(0, 1)],
            c[(0, 2)],
            c[(1, 0)],
            c[(1, 1)],
            c[(1, 2)],
            c[(2, 0)],
            c[(2, 1)],
            c[(2, 2)],
        ];
        let finite = est.pose.x.is_finite()
            && est.pose.y.is_finite()
            && est.pose.theta.is_finite()
            && cov.iter().all(|v| v.is_finite());
        let (last_range_seq, last_odometry_seq) = (self.last_range_seq, self.last_odo_seq);
        if finite {
            self.out
                .publish(stamp, origin, cause, |header| PoseEstimate {
                    header,
                    x: est.pose.x,
                    y: est.pose.y,
                    theta: est.pose.theta,
                    cov,
                    oldest_origin_mono_ns: oldest.unwrap_or(0),
                    flags,
                    ranges_used: est.ranges_used,
                    ranges_rejected: est.ranges_rejected,
                    epoch,
                    trigger: trigger.code(),
                    reserved: 0,
                    last_range_seq,
                    last_odometry_seq,
                })?;
        } else {
            // never publish a NaN: the estimator reports its state, it does not invent one
            tracing::warn!("{ROLE}: non-finite estimate not published ({trigger:?})");
        }
        self.updates += 1;
        if let Some((e, _)) = self.sweep.take() {
            self.last_epoch_done = Some(e);
        }
        self.slots = [None; MAX_ANCHORS];
        Ok(())
    }
}

fn run(cli: Cli) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &cli.node)?;
    let k = cli.node.time_scale;
    let tol = lf.pipeline.deadline_tolerance;
    let m = lf.anchors.len();
    // the longest gap between two ranges of the round robin
    let uwb_gap = lf
        .rates
        .uwb_slot
        .max(lf.rates.ts - (m as f64 - 1.0) * lf.rates.uwb_slot);
    let (uwb_listener, mut uwb) = ipc.subscriber::<UwbRange>(TOPIC_UWB_RANGE)?;
    let (odo_listener, mut odo) = ipc.subscriber::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
    let (ctl_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let mut progress = Watermarks::new(&ipc, ROLE)?;
    let mut st = State {
        estimator: obf_estimator::from_config(&lf),
        m,
        sweep: None,
        slots: [None; MAX_ANCHORS],
        last_epoch_done: None,
        odometry: VecDeque::with_capacity(64),
        odo_stamp: i64::MIN,
        last_range_seq: NO_SEQ,
        last_odo_seq: NO_SEQ,
        out: ipc.publisher(TOPIC_POSE_ESTIMATE)?,
        updates: 0,
        lf,
    };
    let mut health = HealthReporter::new(&ipc, ROLE)?;
    health.publish(health_state::READY, 0, &[uwb.health, odo.health])?;

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    // the wake strategy predicts the ranges of a sweep (one per slot, the pattern repeating
    // every Ts) and odometry every Ts (real time)
    let mut waker = Waker::new(&waitset, uwbnav_node::wake_strategy(&st.lf, ROLE));
    let real = |s: f64| std::time::Duration::from_secs_f64(s / k);
    let g_uwb = waker.attach(
        &uwb_listener,
        &uwb,
        Watch::periodic(real(st.lf.rates.ts), deadline(uwb_gap, tol, k)),
    )?;
    let g_odo = waker.attach(
        &odo_listener,
        &odo,
        Watch::periodic(real(st.lf.rates.ts), deadline(st.lf.rates.ts, tol, k)),
    )?;
    // the control topic matters only in lockstep replay; live, its notifications (the
    // launcher's start signal) are drained and ignored
    let g_ctl = waker.attach(&ctl_listener, &control, Watch::plain())?;
    let g_tick = waker.interval(std::time::Duration::from_secs(1))?;
    let lockstep = cli.lockstep;
    // reused every wake-up: no allocation once they have grown to the queue depth
    let mut rbuf: Vec<UwbRange> = Vec::with_capacity(uwbnav_node::BUFFER);
    let mut obuf: Vec<WheelOdometry> = Vec::with_capacity(uwbnav_node::BUFFER);
    let mut cbuf: Vec<Control> = Vec::with_capacity(uwbnav_node::BUFFER);
    let mut err = FirstError::default();
    let result = waker.run(|id| {
        let r = (|| -> Result<()> {
            // a deadline: live, from the WaitSet; in lockstep, from the replayer
            let (mut odo_missed, mut uwb_missed) = (false, false);
            let mut last_control = None;
            if id.has_event_from(g_ctl) {
                cbuf.clear();
                control.drain(&ctl_listener, |c| cbuf.push(c))?;
                for c in cbuf.iter() {
                    last_control = Some(c.header.seq);
                    if !lockstep || c.command != control_command::DEADLINE {
                        continue;
                    }
                    // a deadline of another process's input is not ours
                    match name_str(&c.input).as_str() {
                        TOPIC_UWB_RANGE => uwb_missed = true,
                        TOPIC_WHEEL_ODOMETRY => odo_missed = true,
                        _ => {}
                    }
                }
            }
            if !lockstep {
                odo_missed = id.has_missed_deadline(g_odo);
                uwb_missed = id.has_missed_deadline(g_uwb);
            }
            let (odo_n, uwb_n) = (odo.health.received, uwb.health.received);
            let misses = odo.health.missed_deadlines + uwb.health.missed_deadlines;
            obuf.clear();
            rbuf.clear();
            if id.has_event_from(g_odo) {
                odo.drain(&odo_listener, |o| obuf.push(o))?;
            }
            if id.has_event_from(g_uwb) {
                uwb.drain(&uwb_listener, |r| rbuf.push(r))?;
            }
            // one sample at a time, in publication order, each followed by the completion
            // check: a wake-up that brings several samples (a reader catching up after a
            // stall) has the same outcome as samples arriving one by one, which is what
            // lockstep replay feeds
            let (mut i, mut j) = (0, 0);
            while i < obuf.len() || j < rbuf.len() {
                let odo_first = j == rbuf.len()
                    || (i < obuf.len()
                        && obuf[i].header.publish_mono_ns <= rbuf[j].header.publish_mono_ns);
                if odo_first {
                    if !st.on_odometry(obuf[i]) {
                        odo.reject();
                    }
                    i += 1;
                } else {
                    if !st.on_range(rbuf[j])? {
                        uwb.reject();
                    }
                    j += 1;
                }
                st.try_complete()?;
            }
            if !id.has_event_from(g_odo)
                && odo_missed
                && odo.missed_deadline()
                && st.sweep.is_some()
                && st.fresh() == st.m
            {
                st.update(Trigger::OdometryDeadline)?;
            }
            if !id.has_event_from(g_uwb) && uwb_missed && uwb.missed_deadline() {
                st.update(Trigger::UwbDeadline)?;
            }
            st.try_complete()?;
            health.cycles = st.updates;
            // the watermarks, after the outputs they may have caused
            let outputs = st.out.next_seq();
            let stamp = st.odo_stamp.max(0);
            if odo.health.received != odo_n {
                progress.publish(TOPIC_WHEEL_ODOMETRY, st.last_odo_seq, outputs, stamp)?;
            }
            if uwb.health.received != uwb_n {
                progress.publish(TOPIC_UWB_RANGE, st.last_range_seq, outputs, stamp)?;
            }
            if let Some(seq) = last_control {
                progress.publish(TOPIC_CONTROL, seq, outputs, stamp)?;
            }
            // once a second, and at once on a missed deadline (so a supervisor sees the miss
            // even if this process dies before its next tick)
            if id.has_fired(g_tick)
                || odo.health.missed_deadlines + uwb.health.missed_deadlines != misses
            {
                health.publish(
                    health_state::RUNNING,
                    st.odo_stamp.max(0),
                    &[uwb.health, odo.health],
                )?;
            }
            Ok(())
        })();
        err.check(r)
    })?;
    tracing::info!("{ROLE}: {}", run_result_text(&result));
    health.finish(st.odo_stamp.max(0), &[uwb.health, odo.health]);
    err.into_result()
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    exit_code(ROLE, run(cli))
}
