//! The discrete-time unicycle of the paper and its inversion.
//!
//! Why this crate exists: the same model is used by three parties that must agree to the last
//! bit: the simulated plant integrates it, the estimator propagates its state with it, and the
//! planner inverts it to turn a wanted displacement into wheel commands. One implementation,
//! tested here, keeps them consistent.
//!
//! # The model, eqs. (2)-(3)
//! With forward speed `v` and turn rate `ω` held constant over one period `Ts`,
//! the exact discretisation is
//!
//! ```text
//! φ = ω Ts / 2,   A = 2 (v / ω) sin(φ)   (A -> v Ts as ω -> 0)
//! x' = x + A cos(θ + φ)
//! y' = y + A sin(θ + φ)
//! θ' = θ + 2 φ
//! ```
//!
//! which is the paper's `Φ cos θ - Ψ sin θ` with `Φ = A cos φ`, `Ψ = A sin φ`, written as a
//! chord of length `A` in direction `θ + φ`. `A` is evaluated as `v Ts sinc(φ)` with a series
//! near zero, so there is no division by a vanishing `ω`.
//!
//! # The inversion, Section III step 4 (see `errata.md`)
//! A wanted displacement `δ` seen from the body frame, `a = cos θ δx + sin θ δy`,
//! `b = -sin θ δx + cos θ δy`, `φ = atan2(b, a)`, gives `ω = 2 φ / Ts` and
//! `v = (|δ| / Ts) φ / sin φ` (limit `|δ| / Ts` as `φ -> 0`). The paper's
//! `γ² arctan(b/a) / (b Ts)` is the same expression; `atan2` keeps the quadrant.
//! It is exact for forward motion `|φ| < π/2`; [`invert`] saturates `ω` to `ω_max`, `φ` to
//! the forward half plane and `v` to `[0, v_max]`, and says which limit was active.
//!
//! `φ` is computed as the world direction of `δ` less the heading, wrapped:
//! `φ = wrap(atan2(δy, δx) - θ)`, the same angle as `atan2(b, a)` without the rotation.
//! The planner knows that direction before it knows the step length ([`invert_polar`]), and
//! the rotation's `sin θ`, `cos θ` were on the closed loop's critical path (estimate →
//! command → plant → ranges → estimate), one library call per step.
//!
//! Pure: no allocation, no clock, no I/O.
#![forbid(unsafe_code)]

use std::f64::consts::{FRAC_PI_2, PI};

/// Planar pose of the mid-point of the wheel axle in the world frame `<W>`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x coordinate, m.
    pub x: f64,
    /// y coordinate, m.
    pub y: f64,
    /// Heading, rad, measured from the x axis.
    pub theta: f64,
}

impl Pose {
    /// A pose from its three coordinates.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }
}

/// Forward and angular velocity held over one sampling period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Forward speed `v`, m/s.
    pub v: f64,
    /// Turn rate `ω`, rad/s.
    pub omega: f64,
}

impl Twist {
    /// A twist from `v` and `ω`.
    pub const fn new(v: f64, omega: f64) -> Self {
        Self { v, omega }
    }
    /// No motion.
    pub const ZERO: Twist = Twist { v: 0.0, omega: 0.0 };
}

/// Velocity limits of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest forward speed, m/s (> 0).
    pub v_max: f64,
    /// Largest turn rate magnitude, rad/s (> 0).
    pub omega_max: f64,
}

/// `sin(x) / x`, 1 at 0.
///
/// Below `|x| = 1/2` (the unicycle's half-turn `ω Ts / 2` always is) its Taylor series to
/// `x¹⁴`, whose first omitted term is under 2·10⁻¹⁹: within an ulp of the correctly rounded
/// value, and on the closed loop's critical path it is half the latency of `sin(x) / x` (a
/// library call and a division), because the polynomial is evaluated by Estrin's scheme
/// (independent pairs of terms) rather than Horner's (one long dependent chain).
#[inline]
pub fn sinc(x: f64) -> f64 {
    // (-1)ⁿ / (2n+1)!, n = 1..7
    const S: [f64; 7] = [
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5_040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
    ];
    if x.abs() < 0.5 {
        let z = x * x;
        let z2 = z * z;
        let z4 = z2 * z2;
        let lo = (S[0] + S[1] * z) + z2 * (S[2] + S[3] * z);
        let hi = (S[4] + S[5] * z) + z2 * S[6];
        1.0 + z * (lo + z4 * hi)
    } else {
        x.sin() / x
    }
}

/// Wrap an angle to `(-π, π]`.
///
/// This is `a.rem_euclid(2π)` shifted down by 2π above π, computed without the remainder
/// (a software `fmod`) when `|a| < 2π`, the usual case: there the remainder is `a` itself
/// (IEEE `fmod` is exact and returns its argument when it is smaller than the divisor), so
/// the result is bit for bit the same.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    const TAU: f64 = 2.0 * PI;
    let r = if a.abs() < TAU { a } else { a % TAU };
    // rem_euclid: a negative remainder is shifted up by the divisor
    let mut w = if r < 0.0 { r + TAU } else { r };
    if w > PI {
        w -= 2.0 * PI;
    }
    w
}

/// Chord of one period, eqs. (2)-(3): the world-frame displacement `(δx, δy)` and the heading
/// change `2φ` produced by `twist` from heading `theta`.
#[inline]
pub fn displacement(theta: f64, twist: Twist, ts: f64) -> (f64, f64, f64) {
    let phi = 0.5 * twist.omega * ts;
    let chord = twist.v * ts * sinc(phi);
    let dir = theta + phi;
    (chord * dir.cos(), chord * dir.sin(), 2.0 * phi)
}

/// One exact step of the unicycle, eqs. (2)-(3). The heading is not wrapped, so a
/// trajectory's heading stays continuous; wrap it with [`wrap_angle`] where needed.
#[inline]
pub fn step(pose: Pose, twist: Twist, ts: f64) -> Pose {
    let (dx, dy, dtheta) = displacement(pose.theta, twist, ts);
    Pose {
        x: pose.x + dx,
        y: pose.y + dy,
        theta: pose.theta + dtheta,
    }
}

/// Which limit shaped the command returned by [`invert`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Saturation {
    /// `|ω|` was cut to `ω_max`.
    pub omega: bool,
    /// The wanted direction lay behind the robot (`|φ| ≥ π/2`): the command turns as far as
    /// forward motion allows instead.
    pub backward: bool,
    /// `v` was cut to `v_max`.
    pub v: bool,
}

impl Saturation {
    /// Any limit active.
    pub fn any(&self) -> bool {
        self.omega || self.backward || self.v
    }
}

/// Largest half-turn `φ` accepted as forward motion: just inside `π/2`, where `v = γ φ / (Ts sin φ)`
/// stays finite.
pub const PHI_FORWARD_MAX: f64 = FRAC_PI_2 - 1e-6;

/// Invert the model: the twist that moves the robot at heading `theta` by the world-frame
/// displacement `(dx, dy)` in one period `ts`, within `limits` (Section III step 4, errata).
///
/// Without saturation `step(pose, invert(..).0, ts)` reproduces the displacement exactly
/// (to rounding). With saturation the chord keeps its length where `v_max` allows, and its
/// direction is the feasible one closest to the wanted one.
pub fn invert(theta: f64, dx: f64, dy: f64, ts: f64, limits: Limits) -> (Twist, Saturation) {
    invert_polar(theta, dx.hypot(dy), dy.atan2(dx), ts, limits)
}

/// [`invert`] for the displacement of length `gamma` in the world direction `heading` (rad):
/// `invert(θ, γ cos h, γ sin h)` up to the rounding of the polar form.
pub fn invert_polar(
    theta: f64,
    gamma: f64,
    heading: f64,
    ts: f64,
    limits: Limits,
) -> (Twist, Saturation) {
    let mut sat = Saturation::default();
    if gamma == 0.0 {
        return (Twist::ZERO, sat);
    }
    let mut phi = wrap_angle(heading - theta);
    if phi.abs() > PHI_FORWARD_MAX {
        phi = PHI_FORWARD_MAX.copysign(phi);
        sat.backward = true;
    }
    let phi_omega = 0.5 * limits.omega_max * ts;
    if phi.abs() > phi_omega {
        phi = phi_omega.copysign(phi);
        sat.omega = true;
    }
    let omega = 2.0 * phi / ts;
    let mut v = gamma / (ts * sinc(phi));
    if v > limits.v_max {
        v = limits.v_max;
        sat.v = true;
    }
    (Twist { v, omega }, sat)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const TS: f64 = 0.1;
    const WIDE: Limits = Limits {
        v_max: 1e9,
        omega_max: 1e9,
    };

    #[test]
    fn straight_line_limit() {
        let p = step(Pose::new(1.0, 2.0, 0.3), Twist::new(0.5, 0.0), TS);
        assert!((p.x - (1.0 + 0.05 * 0.3f64.cos())).abs() < 1e-15);
        assert!((p.y - (2.0 + 0.05 * 0.3f64.sin())).abs() < 1e-15);
        assert_eq!(p.theta, 0.3);
    }

    #[test]
    fn paper_form_of_eq2_agrees() {
        // x' = x + Φ cos θ - Ψ sin θ, y' = y + Ψ cos θ + Φ sin θ with Φ = A cos φ, Ψ = A sin φ.
        let (th, v, w) = (0.7, 0.8, 1.3);
        let phi = w * TS / 2.0;
        let a = 2.0 * v / w * phi.sin();
        let (big_phi, psi) = (a * phi.cos(), a * phi.sin());
        let p = step(Pose::new(0.0, 0.0, th), Twist::new(v, w), TS);
        assert!((p.x - (big_phi * th.cos() - psi * th.sin())).abs() < 1e-15);
        assert!((p.y - (psi * th.cos() + big_phi * th.sin())).abs() < 1e-15);
        assert!((p.theta - (th + w * TS)).abs() < 1e-15);
    }

    #[test]
    fn full_circle_returns_home() {
        // ω = 2π / (n Ts): n steps make a closed polygon inscribed in the circle.
        let n = 40;
        let tw = Twist::new(0.3, 2.0 * PI / (n as f64 * TS));
        let mut p = Pose::new(1.0, -1.0, 0.2);
        for _ in 0..n {
            p = step(p, tw, TS);
        }
        assert!((p.x - 1.0).abs() < 1e-12 && (p.y + 1.0).abs() < 1e-12);
        assert!((wrap_angle(p.theta - 0.2)).abs() < 1e-12);
    }

    #[test]
    fn sinc_is_within_an_ulp_of_sin_over_x_and_continuous_at_the_switch() {
        // sin(x)/x is itself within about an ulp (two roundings of a correctly rounded sin)
        let mut worst = 0.0f64;
        for i in 1..200_000 {
            let x = 0.5 * i as f64 / 200_000.0;
            for x in [x, -x] {
                let ulp = 2f64.powi(-53);
                worst = worst.max((sinc(x) - x.sin() / x).abs() / ulp);
            }
        }
        assert!(worst <= 2.0, "{worst} ulp");
        let (below, above) = (sinc(0.5f64.next_down()), sinc(0.5));
        assert!((below - above).abs() < 1e-15);
        assert_eq!(sinc(0.0), 1.0);
        assert_eq!(sinc(1e-200), 1.0);
    }

    #[test]
    fn invert_tiny_turn_uses_the_series() {
        // φ ~ 1e-12: v must equal γ / Ts to rounding, ω ~ 2e-11.
        let th = 0.4;
        let (dx, dy) = (0.05 * (th + 1e-12f64).cos(), 0.05 * (th + 1e-12f64).sin());
        let (tw, sat) = invert(th, dx, dy, TS, WIDE);
        assert!(!sat.any());
        assert!((tw.v - 0.5).abs() < 1e-12);
        let p = step(Pose::new(0.0, 0.0, th), tw, TS);
        assert!((p.x - dx).abs() < 1e-15 && (p.y - dy).abs() < 1e-15);
    }

    #[test]
    fn saturation_limits_hold() {
        let lim = Limits {
            v_max: 0.4,
            omega_max: 1.0,
        };
        // wanted: 0.1 m to the left of a robot heading +x: φ = π/2 > limits.
        let (tw, sat) = invert(0.0, 0.0, 0.1, TS, lim);
        assert!(sat.omega && sat.backward && sat.v);
        assert!((tw.omega - 1.0).abs() < 1e-15);
        assert!((tw.v - 0.4).abs() < 1e-15);
        // wanted direction behind the robot to the right: turns right at the limit.
        let (tw, _) = invert(0.0, -0.01, -0.001, TS, lim);
        assert!((tw.omega + 1.0).abs() < 1e-15);
        assert!(tw.v > 0.0);
    }

    #[test]
    fn saturated_command_keeps_chord_length_when_v_allows() {
        let lim = Limits {
            v_max: 10.0,
            omega_max: 0.5,
        };
        let (tw, sat) = invert(0.0, 0.03, 0.04, TS, lim);
        assert!(sat.omega && !sat.v);
        let (dx, dy, _) = displacement(0.0, tw, TS);
        assert!((dx.hypot(dy) - 0.05).abs() < 1e-12);
        // direction: the chord points at θ + φ_max, the feasible direction closest to atan2(4,3)
        assert!((dy.atan2(dx) - 0.025).abs() < 1e-12);
    }

    #[test]
    fn zero_displacement_is_zero_twist() {
        assert_eq!(invert(1.0, 0.0, 0.0, TS, WIDE).0, Twist::ZERO);
    }

    /// The definition `wrap_angle` must equal bit for bit.
    fn wrap_by_rem_euclid(a: f64) -> f64 {
        let mut w = a.rem_euclid(2.0 * PI);
        if w > PI {
            w -= 2.0 * PI;
        }
        w
    }

    #[test]
    fn wrap_angle_equals_rem_euclid_bit_for_bit_at_the_edges() {
        let tau = 2.0 * PI;
        for a in [
            0.0,
            -0.0,
            PI,
            -PI,
            tau,
            -tau,
            tau.next_down(),
            (-tau).next_up(),
            PI.next_up(),
            (-PI).next_down(),
            3.0 * PI,
            -3.0 * PI,
            1e-300,
            -1e-300,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(
                wrap_angle(a).to_bits(),
                wrap_by_rem_euclid(a).to_bits(),
                "{a}"
            );
        }
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]
        #[test]
        fn wrap_angle_equals_rem_euclid_bit_for_bit(a in -40.0f64..40.0, big in -1e9f64..1e9) {
            prop_assert_eq!(wrap_angle(a).to_bits(), wrap_by_rem_euclid(a).to_bits());
            prop_assert_eq!(wrap_angle(big).to_bits(), wrap_by_rem_euclid(big).to_bits());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]
        /// step(invert(δ)) == δ to 1e-9 across headings, directions inside the forward half
        /// plane and lengths from 1 µm to 1 m, including φ -> 0.
        #[test]
        fn step_inverts_invert(theta in -10.0f64..10.0, rel in -1.55f64..1.55, gamma in 1e-6f64..1.0,
                               tiny in prop::bool::ANY) {
            let rel = if tiny { rel * 1e-9 } else { rel };
            let dir = theta + rel;
            let (dx, dy) = (gamma * dir.cos(), gamma * dir.sin());
            let (tw, sat) = invert(theta, dx, dy, TS, WIDE);
            prop_assert!(!sat.any());
            let p = step(Pose::new(3.0, -2.0, theta), tw, TS);
            prop_assert!((p.x - 3.0 - dx).abs() < 1e-9);
            prop_assert!((p.y + 2.0 - dy).abs() < 1e-9);
            prop_assert!((p.theta - theta - 2.0 * rel).abs() < 1e-9);
        }

        /// Saturated commands never exceed the limits and always move forward.
        #[test]
        fn limits_are_never_exceeded(theta in -4.0f64..4.0, dx in -1.0f64..1.0, dy in -1.0f64..1.0,
                                     v_max in 0.05f64..2.0, omega_max in 0.1f64..6.0) {
            let (tw, _) = invert(theta, dx, dy, TS, Limits { v_max, omega_max });
            prop_assert!(tw.v >= 0.0 && tw.v <= v_max + 1e-15);
            prop_assert!(tw.omega.abs() <= omega_max + 1e-12);
            prop_assert!(tw.v.is_finite() && tw.omega.is_finite());
        }
    }
}
