//! The observability-based filter (ObF), eqs. (5)-(13).
//!
//! Each epoch with at least three valid, non-degenerate ranges:
//! 1. Position: the WLS fix of eqs. (8)-(10) with covariance Ξ (9) ([`crate::wls`]). It needs
//!    no prior: this is the global observability the paper builds on, and why the ObF
//!    re-acquires from any initial state (after a restart, a wrong initialisation, a dropout).
//! 2. Heading from the chord of the last two positions (eq. 11, as corrected in
//!    processes/README.md): the exact unicycle chord points at `θ_k + φ̄`, `φ̄ = ω̂ Ts / 2`, so
//!    `θ̂_{k+1} = atan2(Δy, Δx) + φ̄` (taking `atan2` alone would bias the heading by `φ̄`). Its
//!    variance is (19): `σθ² = 5 σω² Ts² / 4 + B (Ξ_k + Ξ_{k+1}) Bᵀ / A⁴`, `B = [δy, -δx]`,
//!    `A² = δx² + δy²`: unobservable when the robot stands still (the term grows like `1/A²`).
//! 3. Γ (13): the position block is Ξ; the heading-position cross term is the first-order
//!    covariance `cov(ξ_{k+1}, θ̃) = -Ξ_{k+1} Bᵀ / A²`, since `∂θ/∂p_{k+1} = -B / A²`. The paper
//!    prints `Ξ Bᵀ`, which is not dimensionally a covariance (m³ instead of m·rad); we use the
//!    derivative it stands for.
//!
//! With [`HeadingMode::Fused`] (the default) the chord heading is fused, by inverse variance
//! on the circle, with the previous heading propagated by odometry (`θ̂ + ω̂ Ts`, variance
//! `+ σω² Ts²`). The paper's memoryless heading is [`HeadingMode::Chord`], which is also what
//! the ObF uses without odometry (`estimator.odometry = "none"`: it is given zero twists,
//! and a prediction that never turns would hold the heading back). Fusion treats the
//! successive chords as independent although they share a fix; that error is small and
//! conservative in practice (the chords' errors are negatively correlated).
//!
//! Fused, after lost odometry ([`Odometry::unobserved`], whose possible turn the heading's
//! variance takes in) the filter re-acquires its heading: it takes no chord of one epoch (a
//! standing robot's chord of fix noise, fused with a heading made unknown, would claim a
//! heading with a confidence the next chords cannot undo) until the chord from the first fix
//! after the loss to a later one is long enough by the distance the odometry drove
//! ([`INIT_HEADING_STD`], as the EKF initialises its heading); that chord is fused with the
//! prediction and tracking resumes. Normal runs never enter it.
//!
//! Fewer than three valid ranges, or degenerate geometry: the pose is predicted with
//! odometry and Γ inflated by the motion noise ([`crate::motion::propagate`]); the estimate is
//! flagged [`EstimateFlags::DEAD_RECKONING`].
//!
//! [`Estimator::residual`] of a fix is the residual of the ranges it used (after the gate) at
//! their least-squares position ([`crate::plausibility::fix_residual`]), computed when asked.

use nalgebra::{Matrix2, RowVector2, Vector2};
use unicycle::{Pose, wrap_angle};
use uwbnav_types::HeadingMode;

use crate::estimate::{
    Estimate, EstimateFlags, Estimator, EstimatorParams, UNKNOWN_HEADING_VAR, pose_covariance,
    sweep_for_update,
};
use crate::motion::{STANDING_STILL, Travel, propagate};
use crate::odometry::Odometry;
use crate::plausibility::{Residual, fix_residual};
use crate::ranges::{PlanarSet, RangeSet, planar_into};
use crate::wls::{FixError, PositionFix, gated_wls_fix, wls_fix};

/// Smallest chord length squared that still says something about the heading, m².
pub const MIN_CHORD_SQ: f64 = 1e-12;

/// A heading found from one long chord (the EKF's initialisation, the fused ObF's
/// re-acquisition after lost odometry) waits until the distance driven between its two fixes
/// makes the chord's heading standard deviation (`√tr(Ξ₁ + Ξ₂)` over the distance) smaller
/// than this, rad.
pub const INIT_HEADING_STD: f64 = 0.3;

/// How the fused ObF finds its heading.
#[derive(Debug, Clone, Copy)]
enum Heading {
    /// Each epoch's chord fused with the heading the odometry predicts.
    Tracking,
    /// After lost odometry: no chord of one epoch is taken (with the heading's variance grown
    /// by the turn nobody saw, a standing robot's chord of fix noise would pass for its
    /// heading, with a confidence that the next chords can no longer undo). The heading
    /// follows the odometry until the chord from the fix held here to a later one is long
    /// enough by the distance the odometry drove ([`driven_chord`]); that chord is fused
    /// with the prediction, and tracking resumes. `None`: no fix since the loss yet.
    Reacquiring(Option<(PositionFix, Travel)>),
}

/// The ObF. Holds only the previous estimate, how it finds its heading (after lost odometry:
/// the fix its re-acquisition chord starts from) and a scratch set for the epoch's valid
/// ranges, reused so that an epoch writes only the ranges it has: O(1) state, no allocation.
#[derive(Debug, Clone)]
pub struct Obf {
    params: EstimatorParams,
    last: Estimate,
    valid: PlanarSet,
    heading: Heading,
}

impl Obf {
    /// A filter that knows nothing yet.
    pub fn new(params: EstimatorParams) -> Self {
        Self {
            params,
            last: Estimate::none(),
            valid: PlanarSet::new(),
            heading: Heading::Tracking,
        }
    }

    /// A filter whose previous estimate is `last`: where [`Estimator::update`] would be
    /// after returning `last`. The batched closed loop of the Monte Carlo engine hands a
    /// trajectory's rare epochs (a degenerate fix, a rejected range) to the scalar filter this
    /// way.
    pub fn resume(params: EstimatorParams, last: Estimate) -> Self {
        Self {
            params,
            last,
            valid: PlanarSet::new(),
            heading: Heading::Tracking,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }
}

/// Heading from the chord of two fixes (eqs. 11, 19) and the cross term of (13).
/// Returns `(θ̂_{k+1}, σθ², cov(ξ_{k+1}, θ̃))` or `None` when the chord is too short.
pub fn chord_heading(
    p_prev: Vector2<f64>,
    xi_prev: &Matrix2<f64>,
    p: Vector2<f64>,
    xi: &Matrix2<f64>,
    odometry: Odometry,
    omega_std: f64,
) -> Option<(f64, f64, Vector2<f64>)> {
    let d = p - p_prev;
    let a2 = d.norm_squared();
    if a2 < MIN_CHORD_SQ {
        return None;
    }
    let phi_bar = 0.5 * odometry.twist.omega * odometry.dt;
    let theta = wrap_angle(unicycle::atan2(d.y, d.x) + phi_bar);
    let b = RowVector2::new(d.y, -d.x);
    let geo = (b * (xi_prev + xi) * b.transpose())[0] / (a2 * a2);
    let var = 1.25 * omega_std * omega_std * odometry.dt * odometry.dt + geo;
    let cross = -(xi * b.transpose()) / a2;
    Some((theta, var, cross))
}

/// The heading from the chord of `first` to `fix` with the odometry `travel` driven between
/// them (eq. 19 over the whole travel), once that distance makes the chord's heading standard
/// deviation smaller than [`INIT_HEADING_STD`]; `None` before. Long enough by the odometry's
/// distance, not by the measured chord: noise that lengthens a chord also turns it, and
/// choosing the chords that look long would pick the wrong ones. Driving backwards, the
/// chord points against the heading.
pub(crate) fn driven_chord(
    first: &PositionFix,
    fix: &PositionFix,
    travel: &Travel,
    omega_std: f64,
) -> Option<(f64, f64, Vector2<f64>)> {
    let spread = (first.xi + fix.xi).trace();
    if spread >= (INIT_HEADING_STD * travel.v_dt).powi(2) {
        return None;
    }
    let (theta, var, cross) = chord_heading(
        first.p,
        &first.xi,
        fix.p,
        &fix.xi,
        travel.odometry(),
        omega_std,
    )?;
    let theta = if travel.v_dt < 0.0 {
        wrap_angle(theta + std::f64::consts::PI)
    } else {
        theta
    };
    Some((theta, var, cross))
}

/// The predicted heading `pred_theta` (variance `pred_var`, capped at the unknown heading's)
/// fused on the circle by inverse variance with a chord's `(θ, σθ², cross term)`.
fn fuse(
    pred_theta: f64,
    pred_var: f64,
    (tc, rc, cc): (f64, f64, Vector2<f64>),
) -> (f64, f64, Vector2<f64>) {
    let pv = pred_var.min(UNKNOWN_HEADING_VAR);
    let k = pv / (pv + rc);
    let theta = wrap_angle(pred_theta + k * wrap_angle(tc - pred_theta));
    (theta, (1.0 - k) * pv, k * cc)
}

impl Estimator for Obf {
    fn update(&mut self, ranges: &RangeSet, odometry: Odometry) -> Estimate {
        let aligned = sweep_for_update(&self.params, &self.last, ranges, odometry);
        let sweep = aligned.as_ref().unwrap_or(ranges);
        let valid = &mut self.valid;
        planar_into(sweep, self.params.tag_height, self.params.max_range, valid);
        let mut flags = EstimateFlags::default();
        if valid.rejected > 0 {
            flags.insert(EstimateFlags::RANGES_REJECTED);
        }
        let fix = match self.params.gate_sigma {
            Some(gate) => {
                let (fix, kept, dropped) = gated_wls_fix(valid, gate);
                if dropped > 0 {
                    flags.insert(EstimateFlags::RANGES_GATED);
                }
                *valid = kept;
                valid.rejected += dropped;
                fix
            }
            None => wls_fix(valid.as_slice()),
        };
        // the ranges the fix used
        let valid = &self.valid;
        // without odometry there is no prediction to fuse the chord with
        let mode = if self.params.odometry {
            self.params.heading
        } else {
            HeadingMode::Chord
        };
        let est = match fix {
            Ok(fix) => {
                flags.insert(EstimateFlags::POSITION_FIX);
                let had = self.last.is_valid();
                let dt = odometry.dt;
                // the odometry's noise, and the turn it may have missed
                let q_theta = (self.params.omega_std * dt).powi(2)
                    + self.params.unobserved_motion(odometry)[(2, 2)];
                let pred_theta = self.last.pose.theta + odometry.twist.omega * dt;
                let pred_var = self.last.var_theta() + q_theta;
                let fused = had && mode == HeadingMode::Fused;
                if fused && odometry.unobserved > 0.0 {
                    // what the heading was is no longer known well: find it again
                    self.heading = Heading::Reacquiring(None);
                }
                let (theta, var, cross) = match (&mut self.heading, fused) {
                    (Heading::Reacquiring(from), true) => {
                        let long = from.as_mut().and_then(|(first, travel)| {
                            travel.add(odometry);
                            driven_chord(first, &fix, travel, self.params.omega_std)
                        });
                        match long {
                            Some(chord) => {
                                self.heading = Heading::Tracking;
                                fuse(pred_theta, pred_var, chord)
                            }
                            None => {
                                // standing (or only turning), or the first fix since the
                                // loss: the chord starts here
                                if from.is_none_or(|(_, t)| t.v_dt.abs() < STANDING_STILL) {
                                    *from = Some((fix, Travel::default()));
                                }
                                (
                                    wrap_angle(pred_theta),
                                    pred_var.min(UNKNOWN_HEADING_VAR),
                                    Vector2::zeros(),
                                )
                            }
                        }
                    }
                    _ => {
                        let chord = if had {
                            chord_heading(
                                self.last.position(),
                                &self.last.xi(),
                                fix.p,
                                &fix.xi,
                                odometry,
                                self.params.omega_std,
                            )
                        } else {
                            None
                        };
                        match (had, chord, mode) {
                            (false, _, _) => (0.0, UNKNOWN_HEADING_VAR, Vector2::zeros()),
                            (true, Some(c), HeadingMode::Chord) => c,
                            (true, Some(chord), HeadingMode::Fused) => {
                                fuse(pred_theta, pred_var, chord)
                            }
                            (true, None, _) => (
                                wrap_angle(pred_theta),
                                pred_var.min(UNKNOWN_HEADING_VAR),
                                Vector2::zeros(),
                            ),
                        }
                    }
                };
                flags.insert(self.params.heading_flag(var));
                Estimate {
                    pose: Pose::new(fix.p.x, fix.p.y, theta),
                    cov: pose_covariance(&fix.xi, cross, var),
                    flags,
                    ranges_used: valid.len() as u32,
                    ranges_rejected: valid.rejected,
                }
            }
            Err(e) => {
                if e == FixError::Degenerate {
                    flags.insert(EstimateFlags::DEGENERATE_GEOMETRY);
                }
                if self.last.is_valid() {
                    if mode == HeadingMode::Fused {
                        match &mut self.heading {
                            _ if odometry.unobserved > 0.0 => {
                                self.heading = Heading::Reacquiring(None);
                            }
                            // the chord's travel goes on through the epochs without a fix
                            Heading::Reacquiring(Some((_, travel))) => travel.add(odometry),
                            _ => {}
                        }
                    }
                    let (mut pose, cov) = propagate(
                        self.last.pose,
                        self.last.cov,
                        odometry.twist,
                        odometry.dt,
                        self.params.v_std,
                        self.params.omega_std,
                    );
                    let cov = cov + self.params.unobserved_motion(odometry);
                    pose.theta = wrap_angle(pose.theta);
                    flags.insert(EstimateFlags::DEAD_RECKONING);
                    flags.insert(self.params.heading_flag(cov[(2, 2)]));
                    Estimate {
                        pose,
                        cov,
                        flags,
                        ranges_used: 0,
                        ranges_rejected: valid.rejected,
                    }
                } else {
                    let mut none = Estimate::none();
                    none.flags.insert(flags);
                    none.ranges_rejected = valid.rejected;
                    none
                }
            }
        };
        self.last = est;
        est
    }

    fn reset(&mut self) {
        self.last = Estimate::none();
        self.heading = Heading::Tracking;
    }

    fn resume(&mut self, last: Estimate) {
        self.heading = Heading::Tracking;
        // the ObF's state is its last estimate (eqs. 11-13 need nothing else)
        self.last = if last.is_valid() {
            last
        } else {
            Estimate::none()
        };
    }

    fn name(&self) -> &'static str {
        "obf"
    }

    fn last(&self) -> Estimate {
        self.last
    }

    /// The fix's residual: the ranges it used (after the gate), at their least-squares
    /// position refined from the fix ([`fix_residual`]).
    fn residual(&self) -> Residual {
        if self.last.flags.contains(EstimateFlags::POSITION_FIX) {
            fix_residual(self.valid.as_slice(), self.last.position())
        } else {
            Residual::NONE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ranges::Range;
    use nalgebra::Vector3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use unicycle::Twist;

    const ANCHORS: [(f64, f64); 4] = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];
    const TS: f64 = 0.1;

    fn params(heading: HeadingMode) -> EstimatorParams {
        EstimatorParams {
            heading,
            ..EstimatorParams::new(0.01, 0.01)
        }
    }

    fn sweep(p: Pose, sigma: f64, rng: &mut ChaCha8Rng) -> RangeSet {
        crate::testutil::sweep(p, &ANCHORS, sigma, rng)
    }

    #[test]
    fn first_fix_has_unknown_heading_and_needs_no_prior() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut f = Obf::new(params(HeadingMode::Fused));
        let e = f.update(
            &sweep(Pose::new(3.0, 4.0, 1.0), 0.01, &mut rng),
            Odometry::default(),
        );
        assert!(e.flags.contains(EstimateFlags::POSITION_FIX));
        assert!(e.flags.contains(EstimateFlags::HEADING_UNKNOWN));
        assert!((e.position() - Vector2::new(3.0, 4.0)).norm() < 0.05);
    }

    #[test]
    fn chord_heading_is_exact_on_an_arc_without_noise() {
        // exact ranges on a turning path: θ̂ must equal the true heading (not atan2 alone)
        for mode in [HeadingMode::Chord, HeadingMode::Fused] {
            let mut p = params(mode);
            p.omega_std = 0.0; // exact odometry: the chord and the prediction agree exactly
            let mut f = Obf::new(p);
            let mut truth = Pose::new(2.0, 3.0, 0.4);
            let tw = Twist::new(0.8, 1.5);
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            f.update(&sweep(truth, 1e-12, &mut rng), Odometry::default());
            for _ in 0..10 {
                truth = unicycle::step(truth, tw, TS);
                let e = f.update(&sweep(truth, 1e-12, &mut rng), Odometry::new(tw, TS));
                assert!(
                    wrap_angle(e.pose.theta - truth.theta).abs() < 1e-8,
                    "{mode:?}"
                );
                assert!(!e.flags.contains(EstimateFlags::HEADING_UNKNOWN));
            }
        }
    }

    #[test]
    fn reacquires_from_any_state_after_reset_and_garbage() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut f = Obf::new(params(HeadingMode::Fused));
        let mut truth = Pose::new(5.0, 5.0, -2.0);
        let tw = Twist::new(0.5, 0.3);
        // feed a wildly wrong history, then the truth
        f.update(
            &sweep(Pose::new(-50.0, 80.0, 0.0), 0.05, &mut rng),
            Odometry::default(),
        );
        f.reset();
        f.update(&sweep(truth, 0.02, &mut rng), Odometry::default());
        let mut e = f.last();
        for _ in 0..2 {
            truth = unicycle::step(truth, tw, TS);
            e = f.update(&sweep(truth, 0.02, &mut rng), Odometry::new(tw, TS));
        }
        assert!((e.position() - Vector2::new(truth.x, truth.y)).norm() < 0.1);
    }

    #[test]
    fn dead_reckons_with_too_few_ranges_and_inflates_gamma() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut f = Obf::new(params(HeadingMode::Fused));
        let mut truth = Pose::new(3.0, 3.0, 0.0);
        let tw = Twist::new(1.0, 0.0);
        f.update(&sweep(truth, 0.01, &mut rng), Odometry::default());
        for _ in 0..5 {
            truth = unicycle::step(truth, tw, TS);
            f.update(&sweep(truth, 0.01, &mut rng), Odometry::new(tw, TS));
        }
        let before = f.last();
        let mut two = RangeSet::new();
        for r in sweep(truth, 0.01, &mut rng).as_slice().iter().take(2) {
            two.push(*r);
        }
        let e = f.update(&two, Odometry::new(tw, TS));
        assert!(e.flags.contains(EstimateFlags::DEAD_RECKONING));
        assert!(!e.flags.contains(EstimateFlags::POSITION_FIX));
        assert!(e.cov.trace() > before.cov.trace());
        let expect = unicycle::step(before.pose, tw, TS);
        assert!((e.pose.x - expect.x).abs() < 1e-12 && (e.pose.y - expect.y).abs() < 1e-12);
        assert!(e.cov.iter().all(|c| c.is_finite()));
    }

    #[test]
    fn nan_ranges_are_counted_not_propagated() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut f = Obf::new(params(HeadingMode::Fused));
        let mut s = sweep(Pose::new(3.0, 3.0, 0.0), 0.01, &mut rng);
        s.push(Range::new(Vector3::new(5.0, 5.0, 0.0), f64::NAN, 0.01));
        s.push(Range::new(Vector3::new(5.0, 5.0, 0.0), -1.0, 0.01));
        let e = f.update(&s, Odometry::default());
        assert_eq!(e.ranges_used, 4);
        assert_eq!(e.ranges_rejected, 2);
        assert!(e.flags.contains(EstimateFlags::RANGES_REJECTED));
        assert!(e.pose.x.is_finite() && e.cov.iter().all(|c| c.is_finite()));
    }

    #[test]
    fn collinear_view_is_flagged_degenerate() {
        let mut f = Obf::new(params(HeadingMode::Fused));
        let mut s = RangeSet::new();
        for x in [0.0, 5.0, 10.0] {
            s.push(Range::new(
                Vector3::new(x, 0.0, 0.0),
                (x - 2.0f64).hypot(3.0),
                0.01,
            ));
        }
        let e = f.update(&s, Odometry::default());
        assert!(e.flags.contains(EstimateFlags::DEGENERATE_GEOMETRY));
        assert!(e.flags.contains(EstimateFlags::NO_ESTIMATE));
    }

    /// Monte Carlo check of the heading variance (19) and cross term of (13) in chord mode:
    /// the sample variance of the chord heading lies within 10 % of the predicted (19)
    /// (minus the conservative odometry term, which this noise-free odometry does not have),
    /// and the sample cross-covariance matches -Ξ Bᵀ / A² within 10 %.
    #[test]
    fn monte_carlo_chord_heading_and_cross_covariance() {
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let p0 = Pose::new(4.0, 3.0, 0.7);
        let tw = Twist::new(2.0, 0.5);
        let p1 = unicycle::step(p0, tw, TS);
        let n = 4000;
        let sigma = 0.01;
        let (mut sum_t, mut sum_t2) = (0.0, 0.0);
        let mut sum_cross = Vector2::zeros();
        let mut pred_var = 0.0;
        let mut pred_cross = Vector2::zeros();
        let mut p = params(HeadingMode::Chord);
        p.omega_std = 0.0;
        for _ in 0..n {
            let mut f = Obf::new(p);
            f.update(&sweep(p0, sigma, &mut rng), Odometry::default());
            let e = f.update(&sweep(p1, sigma, &mut rng), Odometry::new(tw, TS));
            let et = wrap_angle(e.pose.theta - p1.theta);
            sum_t += et;
            sum_t2 += et * et;
            sum_cross += (e.position() - Vector2::new(p1.x, p1.y)) * et;
            pred_var += e.cov[(2, 2)];
            pred_cross += Vector2::new(e.cov[(0, 2)], e.cov[(1, 2)]);
        }
        let nf = n as f64;
        let var = sum_t2 / nf - (sum_t / nf).powi(2);
        let pred_var = pred_var / nf;
        assert!(
            (var / pred_var - 1.0).abs() < 0.1,
            "heading var {var} vs {pred_var}"
        );
        let cross = sum_cross / nf;
        let pred_cross = pred_cross / nf;
        assert!(
            (cross - pred_cross).norm() < 0.1 * pred_cross.norm(),
            "{cross:?} vs {pred_cross:?}"
        );
    }

    /// Heading error at the end of a drive whose odometry is lost for a second while the
    /// robot turns by 1.2 rad, with the lost time told to the filter (`told`) or not.
    fn heading_error_after_a_lost_turn(told: bool, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut f = Obf::new(EstimatorParams::new(0.05, 0.05));
        let mut truth = Pose::new(2.0, 5.0, 0.0);
        let straight = Twist::new(0.5, 0.0);
        let turn = Twist::new(0.5, -1.2);
        f.update(&sweep(truth, 0.1, &mut rng), Odometry::default());
        let mut last = f.last();
        for k in 0..60 {
            let (tw, odo) = match k {
                // 2 s straight, seen
                0..20 => (straight, Odometry::new(straight, TS)),
                // 1 s turning, unseen
                20..30 if told => (
                    turn,
                    Odometry::new(Twist::ZERO, 0.0).with_unobserved(TS, (k - 20) as f64 * TS),
                ),
                20..30 => (turn, Odometry::new(Twist::ZERO, 0.0)),
                // 3 s straight, seen again
                _ => (straight, Odometry::new(straight, TS)),
            };
            truth = unicycle::step(truth, tw, TS);
            last = f.update(&sweep(truth, 0.1, &mut rng), odo);
        }
        wrap_angle(last.pose.theta - truth.theta).abs()
    }

    #[test]
    fn a_turn_no_odometry_saw_is_recovered_from_the_chords() {
        // over 20 noisy drives (ranges σ = 0.1 m): told of the lost second, the filter lets
        // the chords decide the heading again; not told, it keeps much of the heading of
        // before the turn for the whole 3 s (the chords are weak next to odometry), which is
        // what the estimator did before it counted lost odometry
        let mean = |told| {
            (0..20)
                .map(|s| heading_error_after_a_lost_turn(told, s))
                .sum::<f64>()
                / 20.0
        };
        let (told, untold) = (mean(true), mean(false));
        assert!(told < 0.25, "mean heading error {told} rad");
        assert!(
            untold > 0.45 && untold > 2.5 * told,
            "mean heading error {untold} rad untold, {told} told"
        );
    }

    /// A robot turns about (π rad) while its odometry is lost for a second, stands 3 s (its
    /// fixes scatter by σ = 0.2 m ranges), then drives 3 m the way it faces now. Returns
    /// whether a heading was claimed known while it stood, and the final heading error.
    fn standing_after_a_lost_turn(seed: u64) -> (bool, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut f = Obf::new(EstimatorParams::new(0.05, 0.05));
        let mut truth = Pose::new(3.0, 5.0, 0.0);
        let ahead = Twist::new(1.0, 0.0);
        let about = Twist::new(0.1, std::f64::consts::PI);
        f.update(&sweep(truth, 0.2, &mut rng), Odometry::default());
        let mut claimed = false;
        let mut last = f.last();
        for k in 0..90 {
            let (tw, odo) = match k {
                0..20 => (ahead, Odometry::new(ahead, TS)),
                20..30 => (
                    about,
                    Odometry::new(Twist::ZERO, 0.0).with_unobserved(TS, (k - 20) as f64 * TS),
                ),
                30..60 => (Twist::ZERO, Odometry::new(Twist::ZERO, TS)),
                _ => (ahead, Odometry::new(ahead, TS)),
            };
            truth = unicycle::step(truth, tw, TS);
            last = f.update(&sweep(truth, 0.2, &mut rng), odo);
            if (30..60).contains(&k) && !last.flags.contains(EstimateFlags::HEADING_UNKNOWN) {
                claimed = true;
            }
        }
        (claimed, wrap_angle(last.pose.theta - truth.theta).abs())
    }

    #[test]
    fn a_standing_robot_s_fix_noise_does_not_settle_a_heading_lost_with_the_odometry() {
        // each chord of a standing robot is fix noise, some of it as long as a real step:
        // fused one epoch at a time with a heading made unknown by the lost turn, one such
        // chord claimed a heading (σθ 0.09 rad in the kill-all run) that the later chords of
        // the drive could not undo. Re-acquired from one chord the odometry drove, the heading
        // stays unknown while the robot stands and is right after the drive.
        let mut errors = Vec::new();
        for seed in 0..20 {
            let (claimed, err) = standing_after_a_lost_turn(seed);
            assert!(!claimed, "seed {seed}: a heading claimed while standing");
            errors.push(err);
        }
        let worst = errors.iter().cloned().fold(0.0, f64::max);
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!(mean < 0.2 && worst < 0.6, "heading errors {errors:?}");
    }
}
