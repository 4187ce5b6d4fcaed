//! The closed loop of one simulated run, once per period Ts:
//!
//! 1. the sensors measure the truth: the ranges of the sweep that ends at this epoch
//!    (all at the epoch when ranging is simultaneous; with TDMA, anchor `j` of `m` at
//!    `(m-1-j) · slot` before the epoch, where the robot was elsewhere) and the odometry of the
//!    last period;
//! 2. the estimator (ObF or EKF) turns them into an estimate with Γ, flagged as the pipeline
//!    flags it ([`obf_estimator::EpochStep`]: `DEGRADED` with fewer than three ranges,
//!    `IMPLAUSIBLE` while the χ² test of the residuals fails);
//! 3. the planner turns the estimate into a command with the pipeline planner's rules
//!    ([`apf_planner::PlannerNode`]: the degraded streak, the fence and the implausible
//!    estimates hold the robot, as in the pipeline);
//! 4. the truth moves under the command for Ts (the exact unicycle step).
//!
//! When each range is taken and whether `noise.range_outage` loses it is decided by the
//! [`RangeSchedule`] that the pipeline's simulated uwb-reader walks too. A lost range's noise
//! is drawn all the same, so the rest of the run draws what it would without the outage. An
//! epoch with every range is closed as complete; with some, as the next sweep would close it
//! in the pipeline; with none, as the uwb deadline would.
//!
//! The run ends when the planner reports the goal reached or its step limit, or after
//! `planner.max_steps` periods in any case (a planner that holds does not count its steps).
//! Nothing here allocates per step; [`run`] hands each [`StepRecord`] to an observer
//! closure, and [`run_summary`] folds them into a [`RunSummary`].

use apf_planner::{Command, Guard, PlanStatus, Planner, PlannerNode, PlannerParams};
use obf_estimator::epochs::Trigger;
use obf_estimator::{
    Ekf, EpochStep, Estimate, EstimateFlags, Estimator, EstimatorParams, Obf, Odometry, Range,
    RangeSet, Residual, ResidualTest,
};
use serde::Serialize;
use unicycle::{Pose, Twist, wrap_angle};
use uwbnav_types::samples::{Header, hold_reason};
use uwbnav_types::{EstimatorKind, LaunchFile, RangeOutage, RangingMode};

use crate::rng::{Noise, run_rng};
use crate::schedule::RangeSchedule;
use crate::sensors::Sensors;

/// Everything known about one step of a run.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord {
    /// Step index.
    pub k: u32,
    /// Time of the epoch, s.
    pub t: f64,
    /// True pose at the epoch.
    pub truth: Pose,
    /// The measurements of the epoch: the sweep of ranges (with their ages under TDMA).
    pub ranges: RangeSet,
    /// The measured odometry of the period that ended at the epoch.
    pub odometry: Odometry,
    /// The estimate.
    pub estimate: Estimate,
    /// The estimate's flags as the pipeline publishes them (`pose_flags`).
    pub flags: u32,
    /// The planner's command for the next period.
    pub command: Command,
    /// Why the planner held the robot (`hold_reason`; `NONE` when it planned).
    pub hold: u8,
}

/// Short summary of a run, as `uwbnav simulate --summary-json` writes it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Estimator name.
    pub estimator: String,
    /// Potential name.
    pub potential: String,
    /// Seed of the run.
    pub seed: u64,
    /// The planner stopped at the goal (its estimate within the goal tolerance).
    pub goal_reached: bool,
    /// Planner steps taken.
    pub steps: u32,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// True distance from the goal at the end, m.
    pub final_error_m: f64,
    /// RMS position error of the estimate against truth over the run, m.
    pub rmse_xy_m: f64,
    /// RMS heading error over the steps whose heading was known, rad.
    pub rmse_theta_rad: f64,
    /// Largest position standard deviation `sqrt(Tr Ξ)` along the path, m.
    pub max_std_xy_m: f64,
    /// Path length of the truth, m.
    pub path_length_m: f64,
    /// Steps in which the estimator dead-reckoned.
    pub dead_reckoning_steps: u32,
    /// Steps in which the planner probed for the heading.
    pub probing_steps: u32,
    /// Steps in which the planner held the robot for one of the pipeline's rules (a
    /// degraded streak, the fence, an implausible estimate).
    pub held_steps: u32,
    /// Final true pose.
    pub final_pose: [f64; 3],
}

/// The estimator of a run, without a box: both kinds, dispatched by a match.
#[derive(Debug, Clone)]
enum RunEstimator {
    Obf(Obf),
    Ekf(Ekf),
}

impl Estimator for RunEstimator {
    #[inline]
    fn update(&mut self, ranges: &RangeSet, odometry: Odometry) -> Estimate {
        match self {
            Self::Obf(e) => e.update(ranges, odometry),
            Self::Ekf(e) => e.update(ranges, odometry),
        }
    }
    fn reset(&mut self) {
        match self {
            Self::Obf(e) => e.reset(),
            Self::Ekf(e) => e.reset(),
        }
    }
    fn resume(&mut self, last: Estimate) {
        match self {
            Self::Obf(e) => e.resume(last),
            Self::Ekf(e) => e.resume(last),
        }
    }
    fn name(&self) -> &'static str {
        match self {
            Self::Obf(e) => e.name(),
            Self::Ekf(e) => e.name(),
        }
    }
    fn last(&self) -> Estimate {
        match self {
            Self::Obf(e) => e.last(),
            Self::Ekf(e) => e.last(),
        }
    }
    #[inline]
    fn residual(&self) -> Residual {
        match self {
            Self::Obf(e) => e.residual(),
            Self::Ekf(e) => e.residual(),
        }
    }
}

/// The closed loop of a launch file, prepared once and run many times (a campaign runs each
/// condition hundreds of times): sensors, estimator and planner parameters taken from the
/// launch file once. [`run`] is `ClosedLoop::new(lf).run(&mut run_rng(seed, stream), ..)`.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    sensors: Sensors,
    estimator: EstimatorKind,
    estimator_params: EstimatorParams,
    planner: PlannerParams,
    guard: Guard,
    plausibility: ResidualTest,
    max_degraded: u32,
    schedule: RangeSchedule,
    ts: f64,
    var: f64,
    start: Pose,
    max_steps: u32,
}

impl ClosedLoop {
    /// The closed loop `lf` describes.
    pub fn new(lf: &LaunchFile) -> Self {
        Self::with_plausibility(lf, ResidualTest::from_config(lf))
    }

    /// The closed loop `lf` describes, with `plausibility` as its χ² test (the test of `lf`'s
    /// `[fence] window` and `significance`, made once for many conditions: its quantiles take
    /// longer to compute than a run).
    pub fn with_plausibility(lf: &LaunchFile, plausibility: ResidualTest) -> Self {
        Self {
            sensors: Sensors::from_config(lf),
            estimator: lf.estimator.kind,
            estimator_params: EstimatorParams::from_config(lf),
            planner: PlannerParams::from_config(lf),
            guard: Guard::from_config(lf),
            plausibility,
            max_degraded: lf.pipeline.max_degraded_estimates,
            schedule: RangeSchedule::from_config(lf),
            ts: lf.rates.ts,
            var: lf.noise.range_std * lf.noise.range_std,
            start: Pose::new(lf.start.x, lf.start.y, lf.start.theta),
            max_steps: lf.planner.max_steps,
        }
    }

    /// The planner's parameters (goal, limits, ...).
    pub fn planner_params(&self) -> &PlannerParams {
        &self.planner
    }

    /// The planner's guard (the fence; with `[fence] enabled = false`, none).
    pub fn guard(&self) -> &Guard {
        &self.guard
    }

    /// The plausibility test of the estimates (`[fence] window`, `significance`).
    pub fn plausibility(&self) -> &ResidualTest {
        &self.plausibility
    }

    /// `noise.range_outage`.
    pub fn range_outage(&self) -> Option<RangeOutage> {
        self.schedule.outage()
    }

    /// When each range is taken and which the outage loses.
    pub fn range_schedule(&self) -> &RangeSchedule {
        &self.schedule
    }

    /// The sensor models.
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }

    /// Which estimator runs.
    pub fn estimator_kind(&self) -> EstimatorKind {
        self.estimator
    }

    /// The estimator's parameters.
    pub fn estimator_params(&self) -> &EstimatorParams {
        &self.estimator_params
    }

    /// How the anchors are ranged.
    pub fn ranging(&self) -> RangingMode {
        self.schedule.ranging()
    }

    /// The variance every range is reported with, m² (σρ²).
    pub fn range_variance(&self) -> f64 {
        self.var
    }

    /// The true start pose.
    pub fn start(&self) -> Pose {
        self.start
    }

    /// The period Ts, s.
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// The most periods a run lasts.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// The most normals one run can draw when it draws nothing else (no NLOS outliers): one
    /// per anchor at each of at most `max_steps + 1` epochs, two per period between them.
    pub fn max_normals(&self) -> usize {
        let epochs = self.max_steps as usize + 1;
        (self.sensors.anchors().len() + 2) * epochs
    }

    /// The run draws nothing but normals: it can be fed from a
    /// [`NoiseTape`](crate::rng::NoiseTape).
    pub fn draws_only_normals(&self) -> bool {
        self.sensors.nlos_probability <= 0.0
    }

    /// One run with the random numbers of `noise`, calling `observe` once per step. Returns
    /// the last record. The record is updated in place: nothing is copied or allocated per
    /// step.
    pub fn run<N: Noise>(&self, noise: &mut N, mut observe: impl FnMut(&StepRecord)) -> StepRecord {
        let sensors = &self.sensors;
        let estimator = match self.estimator {
            EstimatorKind::Obf => RunEstimator::Obf(Obf::new(self.estimator_params)),
            EstimatorKind::Ekf => RunEstimator::Ekf(Ekf::new(self.estimator_params)),
        };
        let mut estimator = EpochStep::new(estimator, self.plausibility.clone());
        let mut planner = PlannerNode::new(
            Planner::new(self.planner),
            self.guard.clone(),
            self.max_degraded,
            false,
            false,
        );
        let (ts, var, schedule) = (self.ts, self.var, &self.schedule);
        let m = sensors.anchors().len();
        // the command applied during the last period, and the pose at its start
        let mut applied = Twist::ZERO;
        let mut prev_truth = self.start;
        let mut rec = StepRecord {
            k: 0,
            t: 0.0,
            truth: self.start,
            ranges: RangeSet::new(),
            odometry: Odometry::new(Twist::ZERO, 0.0),
            estimate: Estimate::none(),
            flags: 0,
            command: Command::stop(PlanStatus::Holding, 0),
            hold: hold_reason::NONE,
        };
        let mut k = 0u32;
        loop {
            let truth = rec.truth;
            rec.ranges.clear();
            for (j, a) in sensors.anchors().iter().enumerate() {
                let age = schedule.age(j);
                let at = if age == 0.0 || k == 0 {
                    truth
                } else {
                    unicycle::step(prev_truth, applied, ts - age)
                };
                let z = sensors.range_with(j, &at, noise);
                if schedule.is_lost(k.into(), j) {
                    continue;
                }
                let mut r = Range::new(a.position, z, var);
                r.age = age;
                rec.ranges.push(r);
            }
            let trigger = match rec.ranges.len() {
                n if n == m => Trigger::Complete,
                0 => Trigger::UwbDeadline,
                _ => Trigger::NextSweep,
            };
            let stepped = estimator.update(&rec.ranges, rec.odometry, trigger);
            rec.k = k;
            rec.t = k as f64 * ts;
            let header = Header {
                seq: k.into(),
                stamp_ns: uwbnav_types::s_to_ns(rec.t),
                ..Header::default()
            };
            let decision = planner
                .on_estimate(&stepped.sample(header))
                .expect("a live planner takes every estimate");
            (rec.estimate, rec.flags) = (stepped.estimate, stepped.flags);
            (rec.command, rec.hold) = (decision.publish.command, decision.publish.hold);
            observe(&rec);
            // The planner counts only the steps it moves; a run in which it holds (the
            // position is too uncertain) must still end, so the loop also stops after
            // `max_steps` periods. Without holding both counts agree and this changes nothing.
            if matches!(
                rec.command.status,
                PlanStatus::Reached | PlanStatus::StepLimit
            ) || k >= self.max_steps
            {
                return rec;
            }
            prev_truth = truth;
            applied = rec.command.twist;
            rec.truth = unicycle::step(truth, applied, ts);
            // drawn either way, so a run without odometry keeps the random stream of one with
            let measured = sensors.odometry_with(applied, noise);
            let twist = if self.estimator_params.odometry {
                measured
            } else {
                Twist::ZERO // `estimator.odometry = "none"`: only the time that passed
            };
            rec.odometry = Odometry::new(twist, ts);
            k += 1;
        }
    }
}

/// Run one closed loop of the launch file `lf` with random stream `(seed, stream)`,
/// calling `observe` once per step. Returns the last record.
pub fn run(
    lf: &LaunchFile,
    seed: u64,
    stream: u64,
    observe: impl FnMut(&StepRecord),
) -> StepRecord {
    ClosedLoop::new(lf).run(&mut run_rng(seed, stream), observe)
}

/// Accumulates the statistics of a run, step by step, without allocating.
#[derive(Debug, Clone, Copy, Default)]
pub struct SummaryAccumulator {
    n_xy: u32,
    se_xy: f64,
    n_theta: u32,
    se_theta: f64,
    max_std: f64,
    path: f64,
    last_truth: Option<Pose>,
    dead: u32,
    probing: u32,
    held: u32,
}

impl SummaryAccumulator {
    /// Fold in one step.
    pub fn add(&mut self, r: &StepRecord) {
        if let Some(prev) = self.last_truth {
            self.path += (r.truth.x - prev.x).hypot(r.truth.y - prev.y);
        }
        self.last_truth = Some(r.truth);
        let e = &r.estimate;
        if e.is_valid() {
            self.n_xy += 1;
            self.se_xy += (e.pose.x - r.truth.x).powi(2) + (e.pose.y - r.truth.y).powi(2);
            self.max_std = self.max_std.max(e.xi().trace().max(0.0).sqrt());
            if !e.flags.contains(EstimateFlags::HEADING_UNKNOWN) {
                self.n_theta += 1;
                self.se_theta += wrap_angle(e.pose.theta - r.truth.theta).powi(2);
            }
            if e.flags.contains(EstimateFlags::DEAD_RECKONING) {
                self.dead += 1;
            }
        }
        if r.command.status == PlanStatus::Probing {
            self.probing += 1;
        }
        if r.hold != hold_reason::NONE {
            self.held += 1;
        }
    }

    /// RMS position error so far, m.
    pub fn rmse_xy(&self) -> f64 {
        if self.n_xy == 0 {
            f64::NAN
        } else {
            (self.se_xy / self.n_xy as f64).sqrt()
        }
    }

    /// RMS heading error so far, rad.
    pub fn rmse_theta(&self) -> f64 {
        if self.n_theta == 0 {
            f64::NAN
        } else {
            (self.se_theta / self.n_theta as f64).sqrt()
        }
    }

    /// Largest `sqrt(Tr Ξ)` so far, m.
    pub fn max_std(&self) -> f64 {
        self.max_std
    }
}

/// Run one closed loop and summarise it; `observe` still sees every step.
pub fn run_summary(
    lf: &LaunchFile,
    seed: u64,
    stream: u64,
    mut observe: impl FnMut(&StepRecord),
) -> RunSummary {
    let mut acc = SummaryAccumulator::default();
    let last = run(lf, seed, stream, |r| {
        acc.add(r);
        observe(r);
    });
    let goal = (lf.goal.x, lf.goal.y);
    RunSummary {
        scenario: lf.name.clone(),
        estimator: lf.estimator.kind.name().to_string(),
        potential: lf.planner.potential.name().to_string(),
        seed,
        goal_reached: last.command.status == PlanStatus::Reached,
        steps: last.k,
        duration_s: last.t,
        final_error_m: (last.truth.x - goal.0).hypot(last.truth.y - goal.1),
        rmse_xy_m: acc.rmse_xy(),
        rmse_theta_rad: acc.rmse_theta(),
        max_std_xy_m: acc.max_std(),
        path_length_m: acc.path,
        dead_reckoning_steps: acc.dead,
        probing_steps: acc.probing,
        held_steps: acc.held,
        final_pose: [last.truth.x, last.truth.y, wrap_angle(last.truth.theta)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::NoiseTape;

    fn lf(extra: &str) -> LaunchFile {
        LaunchFile::from_toml_str(
            &format!(
                r#"
            name = "t"
            anchors = [ {{ id = 1, x = 0.0, y = 0.0 }}, {{ id = 2, x = 10.0, y = 0.0 }},
                        {{ id = 3, x = 10.0, y = 10.0 }}, {{ id = 4, x = 0.0, y = 10.0 }} ]
            start = {{ x = 1.0, y = 1.0 }}
            goal = {{ x = 9.0, y = 8.0 }}
            {extra}
            "#
            ),
            "t.toml",
        )
        .unwrap()
    }

    #[test]
    fn same_seed_same_run_other_seed_other_run() {
        let l = lf("");
        let a = run_summary(&l, 5, 0, |_| {});
        let b = run_summary(&l, 5, 0, |_| {});
        let c = run_summary(&l, 5, 1, |_| {});
        assert_eq!(a, b);
        assert_ne!(a.rmse_xy_m, c.rmse_xy_m);
    }

    #[test]
    fn reaches_the_goal_with_both_estimators_and_every_potential() {
        for est in ["obf", "ekf"] {
            for pot in ["tm", "gm", "trace", "none"] {
                let l = lf(&format!(
                    "[estimator]\nkind = \"{est}\"\n[planner]\npotential = \"{pot}\"\nalpha = {{ schedule = \"exponential\", phi = 0.5, tau = 0.1 }}\n"
                ));
                let s = run_summary(&l, 1, 0, |_| {});
                assert!(s.goal_reached, "{est}/{pot}: {s:?}");
                assert!(s.final_error_m < 0.5, "{est}/{pot}: {s:?}");
                assert!(
                    s.rmse_xy_m < 0.1 && s.rmse_theta_rad.is_finite(),
                    "{est}/{pot}: {s:?}"
                );
            }
        }
    }

    #[test]
    fn tdma_ranges_are_taken_along_the_path_and_alignment_recovers_the_accuracy() {
        // a fast robot: stacking TDMA ranges as if simultaneous costs accuracy (Table II);
        // aligning them to the epoch with odometry wins most of it back
        let common = "[planner]\nv_max = 2.0\n[noise]\nrange_std = 0.01\n";
        let stacked =
            format!("{common}[rates]\nranging = \"tdma\"\n[estimator]\nalign_tdma = false\n");
        let aligned = format!("{common}[rates]\nranging = \"tdma\"\n");
        let (mut st, mut al, mut si) = (0.0, 0.0, 0.0);
        for s in 0..8 {
            st += run_summary(&lf(&stacked), s, 0, |_| {}).rmse_xy_m;
            al += run_summary(&lf(&aligned), s, 0, |_| {}).rmse_xy_m;
            si += run_summary(&lf(common), s, 0, |_| {}).rmse_xy_m;
        }
        assert!(st > 1.5 * si, "stacked {st} vs simultaneous {si}");
        assert!(al < 0.75 * st, "aligned {al} vs stacked {st}");
    }

    #[test]
    fn gating_rejects_nlos_outliers_in_both_estimators() {
        // the estimators alone: no fence nor implausible holds, which would stop the robot
        // on the outliers the plain filters take
        let nlos = "[noise]\nrange_std = 0.02\nnlos_probability = 0.1\nnlos_max = 2.0\n\
                    [fence]\nenabled = false\n";
        for est in ["obf", "ekf"] {
            let (mut plain, mut gated) = (0.0, 0.0);
            for s in 0..10 {
                let base = format!("{nlos}[estimator]\nkind = \"{est}\"\n");
                plain += run_summary(&lf(&base), s, 0, |_| {}).rmse_xy_m;
                gated +=
                    run_summary(&lf(&format!("{base}gate_sigma = 4.0\n")), s, 0, |_| {}).rmse_xy_m;
            }
            assert!(
                gated < 0.85 * plain,
                "{est}: gated {gated} vs plain {plain}"
            );
        }
    }

    #[test]
    fn a_run_fed_from_a_tape_is_the_run_fed_from_its_stream() {
        for extra in [
            "",
            "[estimator]\nkind = \"ekf\"\n",
            "[planner]\npotential = \"gm\"\n[rates]\nranging = \"tdma\"\n",
            "[noise]\nrange_std = 5.0\n[planner]\nmax_steps = 40\n",
        ] {
            let l = lf(extra);
            let cl = ClosedLoop::new(&l);
            assert!(cl.draws_only_normals());
            for stream in 0..4 {
                let mut steps = Vec::new();
                let want = cl.run(&mut run_rng(9, stream), |r| steps.push(format!("{r:?}")));
                // a full tape, and one too short, whose run goes on from the stream
                for len in [cl.max_normals(), 7] {
                    let mut normals = vec![0.0; len];
                    let rest = NoiseTape::record(run_rng(9, stream), &mut normals);
                    let mut tape = NoiseTape::new(&normals, rest);
                    let mut i = 0;
                    let got = cl.run(&mut tape, |r| {
                        assert_eq!(format!("{r:?}"), steps[i], "{extra} step {i}");
                        i += 1;
                    });
                    assert_eq!(i, steps.len());
                    assert_eq!(format!("{got:?}"), format!("{want:?}"), "{extra}");
                }
            }
        }
    }

    #[test]
    fn a_run_whose_planner_holds_still_ends() {
        // σρ = 5 m: sqrt(Tr Ξ) is far above the planner's 2 m hold threshold
        let l = lf("[noise]\nrange_std = 5.0\n[planner]\nmax_steps = 40\n");
        let mut n = 0;
        let last = run(&l, 1, 0, |_| n += 1);
        assert_eq!(last.command.status, PlanStatus::Holding);
        assert_eq!(n, 41);
    }

    #[test]
    fn records_are_consistent() {
        let l = lf("[noise]\nrange_std = 1e-9\nv_std = 1e-9\nomega_std = 1e-9\n");
        let mut last_k = None;
        let mut steps = 0;
        run(&l, 2, 0, |r| {
            // the measurements are those of the truth at the epoch (noise-free here)
            assert_eq!(r.ranges.len(), 4);
            for (rg, a) in r.ranges.as_slice().iter().zip(&l.anchors) {
                let d = (r.truth.x - a.x).hypot(r.truth.y - a.y);
                assert!(
                    (rg.range - d).abs() < 1e-6,
                    "k {}: {} vs {d}",
                    r.k,
                    rg.range
                );
            }
            assert_eq!(r.odometry.dt, if r.k == 0 { 0.0 } else { 0.1 });
            assert_eq!(r.k, last_k.map_or(0, |k: u32| k + 1));
            last_k = Some(r.k);
            steps += 1;
            assert!(r.estimate.cov.iter().all(|c| c.is_finite()));
            assert!(r.command.twist.v.is_finite());
        });
        assert!(steps > 10);
    }
}
