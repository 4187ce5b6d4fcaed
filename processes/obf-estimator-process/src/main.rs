//! `obf-estimator`: the estimation process of the pipeline.
//!
//! It collects the ranges of one sweep (one per slot, as the uwb-reader ranges them: one
//! anchor per slot in simulation, a whole `lec` line from the DWM1001) and the wheel
//! odometry, cut into epochs by the library's [`EpochCollector`] (the same cutting `uwbnav
//! evaluate` applies to a recording), and runs the launch file's estimator (ObF or EKF, the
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
//! Without odometry (`estimator.odometry = "none"`: nothing publishes `odom/wheel`) a sweep is
//! complete with its last range, and the odometry stream has no deadline.
//!
//! After every update the estimate's range residuals go into the library's χ² test over the
//! last `fence.window` epochs ([`ResidualTest`], `obf_estimator::plausibility`); while it
//! fails, the estimate is flagged `IMPLAUSIBLE` (the planner holds on it).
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
//!
//! **Restart** (`--resumed`, from the launcher's supervision): a restarted estimator resumes
//! from the last estimate its predecessor published (`--resume-estimate`, the sample as
//! JSON), never from nothing: the filter continues from that estimate's state
//! ([`obf_estimator::Estimator::resume`]) with a fresh epoch collector, and takes no input that
//! estimate had already received. The odometry published while no estimator ran is lost: the
//! collector counts it from that estimate on as unobserved motion
//! ([`EpochCollector::resume_at`]), so that the heading is trusted no more than it can be.
//! It says so in its first watermarks: [`PROGRESS_RESUME`]
//! (the estimate it resumed from), then, at the first sample of each input, the highest seq
//! of that input it does not use ([`PROGRESS_SKIP_RANGE`], [`PROGRESS_SKIP_ODOMETRY`]: what
//! its predecessor took, and what was published while no estimator ran). A lockstep replay
//! repeats exactly that with [`control_command::RESUME`] and [`control_command::SKIP`]. A
//! stopped run's last inputs, which the recorded estimator had no time to take (the readers
//! publish while everything stops), are not taken in the replay either
//! ([`control_command::END_OF_INPUT`]: from the recorded estimator's last watermarks).
//!
//! A deadline with nothing new (no range of a sweep, no odometry not yet taken: every input
//! has stopped) publishes nothing: the planner's own deadline then holds the robot. An
//! estimate's stamp is never earlier than the previous one's.

use anyhow::{Context, Result};
use obf_estimator::epochs::{EpochCollector, EpochInputs, Trigger};
use obf_estimator::{Estimate, ResidualTest, wire};
use uwbnav_node::{
    FirstError, HealthReporter, NodeArgs, Output, Waker, Watch, Watermarks, deadline, mono_ns,
    run_result_text,
};
use uwbnav_types::samples::*;

const ROLE: &str = "obf-estimator";

/// The estimator's flags.
#[derive(Debug, Clone, clap::Args)]
struct Flags {
    /// Lockstep replay: ignore the wall-clock deadlines of the inputs and act on the
    /// replayer's DEADLINE, RESUME and SKIP control samples instead.
    #[arg(long)]
    lockstep: bool,
    /// A restart (the launcher's supervision): resume, from --resume-estimate when given,
    /// and announce what is resumed and skipped.
    #[arg(long)]
    resumed: bool,
    /// The last estimate the previous incarnation published, as JSON: resume from it.
    #[arg(long, value_name = "JSON", requires = "resumed")]
    resume_estimate: Option<String>,
}

/// The higher of two seqs, [`NO_SEQ`] being "none".
fn highest(a: u64, b: u64) -> u64 {
    match (a, b) {
        (NO_SEQ, b) => b,
        (a, NO_SEQ) => a,
        (a, b) => a.max(b),
    }
}

/// What a resumed estimator does not take of one input stream.
#[derive(Debug, Clone, Copy)]
struct Skip {
    /// Samples up to this seq are not used ([`NO_SEQ`]: none).
    up_to: u64,
    /// Samples after this seq are not used ([`NO_SEQ`]: none): a lockstep replay's end of
    /// the input the recorded estimator took before it was stopped.
    after: u64,
    /// The highest seq skipped so far (a watermark: processed, by not using it).
    skipped: u64,
    /// The threshold is still to be announced at the stream's first sample.
    announce: bool,
}

impl Skip {
    const NONE: Skip = Skip {
        up_to: NO_SEQ,
        after: NO_SEQ,
        skipped: NO_SEQ,
        announce: false,
    };

    /// Skip up to `up_to`; `announce` at the first sample.
    fn from(up_to: u64, announce: bool) -> Skip {
        Skip {
            up_to,
            after: NO_SEQ,
            skipped: NO_SEQ,
            announce,
        }
    }

    /// At a sample of seq `seq`: the threshold to announce, if this is the first (what
    /// came before it was never received: it is skipped too).
    fn first(&mut self, seq: u64) -> Option<u64> {
        if !self.announce {
            return None;
        }
        self.announce = false;
        if let Some(before) = seq.checked_sub(1) {
            self.up_to = highest(self.up_to, before);
        }
        Some(self.up_to)
    }

    /// The sample of seq `seq` is not to be used.
    fn skips(&mut self, seq: u64) -> bool {
        let skip = (self.up_to != NO_SEQ && seq <= self.up_to)
            || (self.after != NO_SEQ && seq > self.after);
        if skip {
            self.skipped = highest(self.skipped, seq);
        }
        skip
    }
}

struct State {
    estimator: Box<dyn obf_estimator::Estimator + Send>,
    /// The χ² test of the range residuals over the last `fence.window` epochs.
    plausibility: ResidualTest,
    epochs: EpochCollector,
    out: Output<PoseEstimate>,
    updates: u64,
    /// The last estimate published: a lockstep RESUME resumes from it.
    last: Option<PoseEstimate>,
    /// The stamp of the last estimate published: the next is never earlier.
    last_stamp: i64,
    skip_range: Skip,
    skip_odometry: Skip,
    /// The odometry time lost in the stretch going on (epochs in a row with unobserved
    /// time), s: told once the stretch ends.
    unobserved_s: f64,
}

impl State {
    /// Resume from `from` (None: afresh): the filter where that estimate leaves it, a fresh
    /// epoch collector, no input that estimate had received.
    fn resume(
        &mut self,
        lf: &uwbnav_types::LaunchFile,
        from: Option<PoseEstimate>,
        announce: bool,
    ) {
        match &from {
            Some(e) => self.estimator.resume(wire::estimate_of(e)),
            None => self.estimator.reset(),
        }
        self.epochs = EpochCollector::new(lf);
        if let Some(e) = &from {
            // the odometry the predecessor had not taken died with it
            self.epochs.resume_at(e.header.stamp_ns);
        }
        let ends = (self.skip_range.after, self.skip_odometry.after);
        // a restarted process's window starts empty (a lockstep replay of it too)
        self.plausibility.reset();
        self.skip_range = Skip::from(from.map_or(NO_SEQ, |e| e.last_range_seq), announce);
        self.skip_odometry = Skip::from(from.map_or(NO_SEQ, |e| e.last_odometry_seq), announce);
        (self.skip_range.after, self.skip_odometry.after) = ends;
        if let Some(e) = from {
            self.last_stamp = self.last_stamp.max(e.header.stamp_ns);
            self.last = Some(e);
        }
    }

    /// The highest range seq processed (used or skipped).
    fn range_watermark(&self) -> u64 {
        highest(self.epochs.last_range_seq(), self.skip_range.skipped)
    }

    /// The highest odometry seq processed (used or skipped).
    fn odometry_watermark(&self) -> u64 {
        highest(self.epochs.last_odometry_seq(), self.skip_odometry.skipped)
    }

    /// Take a range into the sweep (updating first with an incomplete sweep it closes);
    /// false when it is rejected.
    fn on_range(&mut self, r: UwbRange) -> Result<bool> {
        let (accepted, closed) = self.epochs.on_range(r);
        if let Some(inputs) = closed {
            self.publish(inputs)?;
        }
        Ok(accepted)
    }

    /// Update when the sweep is complete and the odometry has caught up with its epoch.
    fn try_complete(&mut self) -> Result<()> {
        if let Some(inputs) = self.epochs.try_complete() {
            self.publish(inputs)?;
        }
        Ok(())
    }

    /// Close the epoch on a deadline and update; nothing when nothing arrived since the last
    /// epoch (every input has stopped: a repeated estimate would say nothing new).
    fn update(&mut self, trigger: Trigger) -> Result<()> {
        if !self.epochs.has_news() {
            return Ok(());
        }
        let inputs = self.epochs.close(trigger);
        self.publish(inputs)
    }

    /// Run the estimator on an epoch's inputs and publish the estimate.
    fn publish(&mut self, inputs: EpochInputs) -> Result<()> {
        let est: Estimate = self.estimator.update(&inputs.ranges, inputs.odometry);
        match inputs.odometry.unobserved {
            0.0 if self.unobserved_s > 0.0 => {
                tracing::warn!(
                    "{ROLE}: odometry lost for {:.2} s (no sample covered it): the motion \
                     then taken as unknown within the robot's limits",
                    self.unobserved_s
                );
                self.unobserved_s = 0.0;
            }
            u => self.unobserved_s += u,
        }
        let mut flags = (est.flags.0 & pose_flags::ESTIMATOR_MASK) | inputs.pipeline_flags();
        if self.plausibility.push(self.estimator.residual()) {
            flags |= pose_flags::IMPLAUSIBLE;
        }
        let epoch = inputs.epoch.unwrap_or(0) as u32;
        let origin = inputs.newest.map_or_else(mono_ns, |(o, _)| o);
        let cause = inputs.newest.map_or(
            if inputs.last_odometry_seq == NO_SEQ {
                0
            } else {
                inputs.last_odometry_seq
            },
            |(_, seq)| seq,
        );
        let trigger = inputs.trigger;
        let stamp = inputs.stamp_ns.max(self.last_stamp);
        let fields = wire::sample_of(&est, Header::default());
        if wire::is_finite(&fields) {
            self.last_stamp = stamp;
            let mut sent = None;
            self.out.publish(stamp, origin, cause, |header| {
                let e = PoseEstimate {
                    header,
                    oldest_origin_mono_ns: inputs.oldest_origin_mono_ns.unwrap_or(0),
                    flags,
                    epoch,
                    trigger: trigger.code(),
                    last_range_seq: inputs.last_range_seq,
                    last_odometry_seq: inputs.last_odometry_seq,
                    ..fields
                };
                sent = Some(e);
                e
            })?;
            self.last = sent;
        } else {
            // never publish a NaN: the estimator reports its state, it does not invent one
            tracing::warn!("{ROLE}: non-finite estimate not published ({trigger:?})");
        }
        self.updates += 1;
        Ok(())
    }
}

fn run(node: NodeArgs, flags: Flags) -> Result<()> {
    let lockstep = flags.lockstep;
    let resume_from = flags
        .resume_estimate
        .as_deref()
        .map(serde_json::from_str::<PoseEstimate>)
        .transpose()
        .context("bad --resume-estimate: expected an estimate/pose sample as JSON")?;
    let (lf, ipc) = uwbnav_node::start(ROLE, &node)?;
    let k = node.time_scale;
    let tol = lf.pipeline.deadline_tolerance;
    // the longest gap between two ranges: of the round robin, or of the device's lines
    let uwb_gap = lf.uwb_gap();
    let ts = lf.rates.ts;
    let (uwb_listener, mut uwb) = ipc.subscriber::<UwbRange>(TOPIC_UWB_RANGE)?;
    let (odo_listener, mut odo) = ipc.subscriber::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
    let (ctl_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let mut progress = Watermarks::new(&ipc, ROLE)?;
    let mut st = State {
        estimator: obf_estimator::from_config(&lf),
        plausibility: ResidualTest::from_config(&lf),
        epochs: EpochCollector::new(&lf),
        out: ipc.publisher(TOPIC_POSE_ESTIMATE)?,
        updates: 0,
        last: None,
        last_stamp: i64::MIN,
        skip_range: Skip::NONE,
        skip_odometry: Skip::NONE,
        unobserved_s: 0.0,
    };
    if flags.resumed {
        // announced before anything is taken: a lockstep replay repeats it at this point
        st.resume(&lf, resume_from, true);
        let from = resume_from.map_or(NO_SEQ, |e| e.header.seq);
        let stamp = resume_from.map_or(0, |e| e.header.stamp_ns);
        progress.publish(PROGRESS_RESUME, from, st.out.next_seq(), stamp)?;
        match resume_from {
            Some(e) => tracing::warn!(
                "{ROLE}: restarted: resuming from estimate {} ({:.3}, {:.3}) at {:.3} s",
                e.header.seq,
                e.x,
                e.y,
                e.header.stamp_ns as f64 * 1e-9
            ),
            None => tracing::warn!("{ROLE}: restarted before any estimate: starting afresh"),
        }
    }
    let mut health = HealthReporter::new(&ipc, ROLE)?;
    health.publish(health_state::READY, 0, &[uwb.health, odo.health])?;

    let waitset = uwbnav_node::waitset()?;
    // the wake strategy predicts the ranges of a sweep (simulated: one per slot, the pattern
    // repeating every Ts; a DWM1001: a line's ranges at once, every update period) and
    // odometry every Ts (real time)
    let mut waker = Waker::new(&waitset, uwbnav_node::wake_strategy(&lf, ROLE));
    let real = |s: f64| std::time::Duration::from_secs_f64(s / k);
    let uwb_period = match lf.uwb.source {
        uwbnav_types::UwbSource::Sim => ts,
        uwbnav_types::UwbSource::Dwm1001 => lf.uwb_update_period(),
    };
    let g_uwb = waker.attach(
        &uwb_listener,
        &uwb,
        Watch::periodic(real(uwb_period), deadline(uwb_gap, tol, k)),
    )?;
    // without odometry (`estimator.odometry = "none"`) nothing publishes it: no deadline
    let g_odo = waker.attach(
        &odo_listener,
        &odo,
        if lf.uses_odometry() {
            Watch::periodic(real(ts), deadline(ts, tol, k))
        } else {
            Watch::plain()
        },
    )?;
    // the control topic matters only in lockstep replay; live, its notifications (the
    // launcher's start signal) are drained and ignored
    let g_ctl = waker.attach(&ctl_listener, &control, Watch::plain())?;
    let g_tick = waker.interval(std::time::Duration::from_secs(1))?;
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
                    if !lockstep {
                        continue;
                    }
                    match (c.command, name_str(&c.input).as_str()) {
                        // a deadline of another process's input is not ours
                        (control_command::DEADLINE, TOPIC_UWB_RANGE) => uwb_missed = true,
                        (control_command::DEADLINE, TOPIC_WHEEL_ODOMETRY) => odo_missed = true,
                        (control_command::RESUME, _) => {
                            let from = c.header.cause_seq;
                            let last = st.last.filter(|e| e.header.seq == from);
                            if from != NO_SEQ && last.is_none() {
                                anyhow::bail!(
                                    "lockstep: told to resume from estimate {from}, but the \
                                     last one published is {:?}: the replay has diverged",
                                    st.last.map(|e| e.header.seq)
                                );
                            }
                            st.resume(&lf, last, false);
                        }
                        (control_command::SKIP, TOPIC_UWB_RANGE) => {
                            st.skip_range.up_to = c.header.cause_seq;
                        }
                        (control_command::SKIP, TOPIC_WHEEL_ODOMETRY) => {
                            st.skip_odometry.up_to = c.header.cause_seq;
                        }
                        (control_command::END_OF_INPUT, TOPIC_UWB_RANGE) => {
                            st.skip_range.after = c.header.cause_seq;
                        }
                        (control_command::END_OF_INPUT, TOPIC_WHEEL_ODOMETRY) => {
                            st.skip_odometry.after = c.header.cause_seq;
                        }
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
            // both queues when a sample woke us: a sample already sent on the other stream,
            // whose notification is still on its way, may be older than the one that woke us
            // and must be taken first, as the recording's (publication) order has it and
            // lockstep replay feeds it (two real readers publish independently). Its
            // notification is left to the WaitSet (it resets that deadline). A deadline (or a
            // control sample) takes nothing from the stream that missed it: the recorded
            // deadline event is repeated at the inputs the estimator had then.
            let data = id.has_event_from(g_odo) || id.has_event_from(g_uwb);
            if id.has_event_from(g_odo) {
                odo.drain(&odo_listener, |o| obuf.push(o))?;
            } else if data && !odo_missed {
                odo.poll(|o| obuf.push(o))?;
            }
            if id.has_event_from(g_uwb) {
                uwb.drain(&uwb_listener, |r| rbuf.push(r))?;
            } else if data && !uwb_missed {
                uwb.poll(|r| rbuf.push(r))?;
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
                    let seq = obuf[i].header.seq;
                    if let Some(w) = st.skip_odometry.first(seq) {
                        progress.publish(PROGRESS_SKIP_ODOMETRY, w, st.out.next_seq(), 0)?;
                    }
                    if !st.skip_odometry.skips(seq) && !st.epochs.on_odometry(obuf[i]) {
                        odo.reject();
                    }
                    i += 1;
                } else {
                    let seq = rbuf[j].header.seq;
                    if let Some(w) = st.skip_range.first(seq) {
                        progress.publish(PROGRESS_SKIP_RANGE, w, st.out.next_seq(), 0)?;
                    }
                    if !st.skip_range.skips(seq) && !st.on_range(rbuf[j])? {
                        uwb.reject();
                    }
                    j += 1;
                }
                st.try_complete()?;
            }
            if !id.has_event_from(g_odo)
                && odo_missed
                && odo.missed_deadline()
                && st.epochs.sweep_complete()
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
            let stamp = st.epochs.input_stamp().max(0);
            if odo.health.received != odo_n {
                let seq = st.odometry_watermark();
                progress.publish(TOPIC_WHEEL_ODOMETRY, seq, outputs, stamp)?;
            }
            if uwb.health.received != uwb_n {
                let seq = st.range_watermark();
                progress.publish(TOPIC_UWB_RANGE, seq, outputs, stamp)?;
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
                    st.epochs.input_stamp().max(0),
                    &[uwb.health, odo.health],
                )?;
            }
            Ok(())
        })();
        err.check(r)
    })?;
    tracing::info!("{ROLE}: {}", run_result_text(&result));
    health.finish(st.epochs.input_stamp().max(0), &[uwb.health, odo.health]);
    err.into_result()
}

fn main() -> std::process::ExitCode {
    uwbnav_node::run_process(
        ROLE,
        "The estimator process (ObF or EKF per launch file)",
        run,
    )
}
