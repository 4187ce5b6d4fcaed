//! Offline evaluation of the estimators on a dataset.
//!
//! The ranges are assembled into sweeps exactly as the estimator process does
//! ([`crate::sweep`]); each sweep is one epoch, fed with the mean odometry since the
//! previous epoch to the ObF and to the EKF (its constant-velocity model when the dataset
//! has no odometry), and with its ranges alone to plain (unweighted) Gauss-Newton least
//! squares. Each estimate is compared with the ground truth interpolated
//! to its epoch. Reported per estimator: position RMSE, and coverage, the share of epochs in
//! which it produced a position (an ObF or EKF estimate with a fix, an LS fix).
//!
//! Options: TDMA alignment (on by default), the outlier gate, and per-anchor range bias
//! corrections ([`calibrate_bias`] estimates them from a static stretch at a known position).

use std::collections::BTreeMap;

use nalgebra::Vector2;
use obf_estimator::ranges::planar;
use obf_estimator::wls::gn_fix;
use obf_estimator::{Ekf, EstimateFlags, Estimator, EstimatorParams, Obf, Odometry};
use serde::Serialize;

use crate::Dataset;
use crate::sweep::{SweepAssembler, mean_twist};

/// How to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluateOptions {
    /// Range standard deviation for ranges that carry no variance, m.
    pub range_std: f64,
    /// σv of the odometry, m/s.
    pub v_std: f64,
    /// σω of the odometry, rad/s.
    pub omega_std: f64,
    /// Align TDMA sweeps to their epochs (ObF and EKF).
    pub align_tdma: bool,
    /// Outlier gate, σ (ObF and EKF).
    pub gate_sigma: Option<f64>,
    /// Per-anchor range corrections subtracted from every range, m (anchor id -> bias).
    pub bias: BTreeMap<u32, f64>,
    /// An incomplete sweep is closed after this long, s.
    pub sweep_timeout: f64,
}

impl Default for EvaluateOptions {
    fn default() -> Self {
        Self {
            range_std: 0.1,
            v_std: 0.05,
            omega_std: 0.05,
            align_tdma: true,
            gate_sigma: None,
            bias: BTreeMap::new(),
            sweep_timeout: 2.0,
        }
    }
}

/// One estimator's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    /// Position RMSE against truth over the epochs with an estimate and truth, m.
    pub rmse_xy_m: f64,
    /// Share of epochs with a position.
    pub coverage: f64,
    /// Epochs scored against truth.
    pub scored: usize,
}

/// The figures of every estimator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Epochs (sweeps).
    pub epochs: usize,
    /// Ranges used.
    pub ranges: usize,
    /// Ranges of anchors the dataset does not know (skipped).
    pub unknown_anchor_ranges: usize,
    /// The ObF.
    pub obf: Score,
    /// The EKF.
    pub ekf: Score,
    /// Plain least squares.
    pub ls: Score,
}

#[derive(Default)]
struct Acc {
    se: f64,
    scored: usize,
    produced: usize,
}

impl Acc {
    fn add(&mut self, ds: &Dataset, t: f64, p: Option<Vector2<f64>>) {
        let Some(p) = p else { return };
        self.produced += 1;
        if let Some((x, y)) = ds.truth_at(t) {
            self.se += (p.x - x).powi(2) + (p.y - y).powi(2);
            self.scored += 1;
        }
    }
    fn score(&self, epochs: usize) -> Score {
        Score {
            rmse_xy_m: if self.scored == 0 {
                f64::NAN
            } else {
                (self.se / self.scored as f64).sqrt()
            },
            coverage: if epochs == 0 {
                0.0
            } else {
                self.produced as f64 / epochs as f64
            },
            scored: self.scored,
        }
    }
}

/// Run the ObF, the EKF and plain least squares over `ds`.
pub fn evaluate(ds: &Dataset, opt: &EvaluateOptions) -> Evaluation {
    let mut asm = SweepAssembler::of_dataset(ds, opt.sweep_timeout);
    let params = EstimatorParams {
        align_tdma: opt.align_tdma,
        gate_sigma: opt.gate_sigma,
        odometry: !ds.odometry.is_empty(),
        ..EstimatorParams::new(opt.v_std, opt.omega_std)
    };
    let mut obf = Obf::new(params);
    let mut ekf = Ekf::new(params);
    let (mut a_obf, mut a_ekf, mut a_ls) = (Acc::default(), Acc::default(), Acc::default());
    let mut prev_epoch: Option<f64> = None;
    let (mut epochs, mut used, mut unknown) = (0, 0, 0);
    let default_var = opt.range_std * opt.range_std;
    for r in &ds.ranges {
        let Some(index) = ds.anchor_index(r.anchor) else {
            unknown += 1;
            continue;
        };
        used += 1;
        let range = r.range - opt.bias.get(&r.anchor).copied().unwrap_or(0.0);
        let Some(sweep) = asm.push(index, r.t, range, r.variance.unwrap_or(default_var)) else {
            continue;
        };
        epochs += 1;
        let odometry = match prev_epoch {
            Some(t0) => Odometry::new(mean_twist(&ds.odometry, t0, sweep.t), sweep.t - t0),
            None => Odometry::default(),
        };
        prev_epoch = Some(sweep.t);
        let fixed = |e: obf_estimator::Estimate| {
            e.flags
                .contains(EstimateFlags::POSITION_FIX)
                .then(|| e.position())
        };
        a_obf.add(ds, sweep.t, fixed(obf.update(&sweep.ranges, odometry)));
        a_ekf.add(ds, sweep.t, fixed(ekf.update(&sweep.ranges, odometry)));
        let plain = planar(&sweep.ranges, 0.0, 1e6);
        a_ls.add(ds, sweep.t, gn_fix(plain.as_slice()).ok().map(|f| f.p));
    }
    Evaluation {
        epochs,
        ranges: used,
        unknown_anchor_ranges: unknown,
        obf: a_obf.score(epochs),
        ekf: a_ekf.score(epochs),
        ls: a_ls.score(epochs),
    }
}

/// Per-anchor range bias from a static stretch: the mean of `range - true distance` over the
/// ranges taken in `[t0, t1]` while the robot stood at `position` (x, y, tag height).
pub fn calibrate_bias(ds: &Dataset, position: [f64; 3], t0: f64, t1: f64) -> BTreeMap<u32, f64> {
    let mut sums: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
    for r in ds.ranges.iter().filter(|r| r.t >= t0 && r.t <= t1) {
        if let Some(a) = ds.anchor(r.anchor) {
            let d = ((a.position[0] - position[0]).powi(2)
                + (a.position[1] - position[1]).powi(2)
                + (a.position[2] - position[2]).powi(2))
            .sqrt();
            let e = sums.entry(r.anchor).or_insert((0.0, 0));
            e.0 += r.range - d;
            e.1 += 1;
        }
    }
    sums.into_iter()
        .map(|(id, (s, n))| (id, s / n as f64))
        .collect()
}

/// The longest stretch at the start of the ground truth during which the robot moved less
/// than `tolerance` metres: `(t_end, position)`, for [`calibrate_bias`].
pub fn static_start(ds: &Dataset, tolerance: f64) -> Option<(f64, [f64; 3])> {
    let first = ds.truth.first()?;
    let mut end = first.t;
    for p in &ds.truth {
        if (p.x - first.x).hypot(p.y - first.y) > tolerance {
            break;
        }
        end = p.t;
    }
    (end > first.t).then_some((end, [first.x, first.y, 0.0]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Anchor, TimedOdometry, TimedPose, TimedRange};

    /// A synthetic TDMA dataset: a robot driving a circle, 4 anchors ranged round robin
    /// every `slot` seconds with a constant bias on one anchor and no noise.
    fn circle(slot: f64, bias: f64) -> Dataset {
        let anchors = [(0.0, 0.0), (6.0, 0.0), (6.0, 6.0), (0.0, 6.0)];
        let mut ds = Dataset::default();
        for (i, &(x, y)) in anchors.iter().enumerate() {
            ds.anchors.push(Anchor {
                id: 10 + i as u32,
                position: [x, y, 0.0],
            });
        }
        let (v, w) = (0.8, 0.4);
        let pose = |t: f64| {
            let th = w * t;
            (3.0 + (v / w) * th.sin(), 1.0 + (v / w) * (1.0 - th.cos()))
        };
        let n = (20.0 / slot) as usize;
        for k in 0..n {
            let t = k as f64 * slot;
            let (x, y) = pose(t);
            let j = k % 4;
            let (ax, ay) = anchors[j];
            let b = if j == 1 { bias } else { 0.0 };
            ds.ranges.push(TimedRange {
                t,
                anchor: 10 + j as u32,
                range: (x - ax).hypot(y - ay) + b,
                variance: Some(1e-4),
            });
            ds.odometry.push(TimedOdometry { t, v, omega: w });
            ds.truth.push(TimedPose {
                t,
                x,
                y,
                theta: None,
            });
        }
        ds
    }

    #[test]
    fn alignment_removes_the_tdma_error_and_least_squares_keeps_it() {
        let ds = circle(0.025, 0.0);
        let mut opt = EvaluateOptions {
            range_std: 0.01,
            v_std: 0.01,
            omega_std: 0.01,
            ..Default::default()
        };
        let aligned = evaluate(&ds, &opt);
        opt.align_tdma = false;
        let stacked = evaluate(&ds, &opt);
        assert!(aligned.epochs > 150);
        assert!(
            aligned.obf.rmse_xy_m < 0.2 * stacked.obf.rmse_xy_m,
            "{aligned:?} vs {stacked:?}"
        );
        assert!(
            aligned.obf.rmse_xy_m < 0.2 * aligned.ls.rmse_xy_m,
            "{aligned:?}"
        );
        assert!(aligned.obf.coverage > 0.99 && aligned.ls.coverage > 0.99);
    }

    #[test]
    fn bias_calibration_from_a_static_stretch() {
        let mut ds = circle(0.025, 0.0);
        // prepend a static second at (2, 3) with a bias of 0.12 m on anchor 11
        let mut st = Dataset {
            anchors: ds.anchors.clone(),
            ..Default::default()
        };
        for k in 0..40 {
            let t = -1.0 + k as f64 * 0.025;
            let j = k % 4;
            let a = ds.anchors[j].position;
            let b = if j == 1 { 0.12 } else { 0.0 };
            st.ranges.push(TimedRange {
                t,
                anchor: 10 + j as u32,
                range: (2.0 - a[0]).hypot(3.0 - a[1]) + b,
                variance: None,
            });
            st.truth.push(TimedPose {
                t,
                x: 2.0,
                y: 3.0,
                theta: None,
            });
        }
        st.ranges.append(&mut ds.ranges);
        st.truth.append(&mut ds.truth);
        let (t_end, pos) = static_start(&st, 0.01).unwrap();
        assert!(t_end < 0.0 && pos == [2.0, 3.0, 0.0]);
        let bias = calibrate_bias(&st, pos, -1.0, t_end);
        assert!((bias[&11] - 0.12).abs() < 1e-12 && bias[&10].abs() < 1e-12);
    }

    #[test]
    fn ranges_of_unknown_anchors_are_counted_and_skipped() {
        let mut ds = circle(0.025, 0.0);
        ds.ranges.insert(
            5,
            TimedRange {
                t: 0.1,
                anchor: 999,
                range: 1.0,
                variance: None,
            },
        );
        let e = evaluate(&ds, &EvaluateOptions::default());
        assert_eq!(e.unknown_anchor_ranges, 1);
    }
}
