//! The odometry one update consumes: the mean measured twist since the previous epoch and
//! the time no odometry sample covered.
//!
//! Why a file of its own: the estimators ([`crate::estimate`]), the propagation through the
//! unicycle ([`crate::motion`]), the alignment of TDMA sweeps ([`crate::ranges`]) and the
//! cutting into epochs ([`crate::epochs`]) all take it, and it needs none of them; with it
//! here they depend on it and not on each other.

use unicycle::Twist;

/// Odometry over the interval since the previous update: mean twist over `dt` seconds, and
/// how long no odometry saw the robot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// Mean measured twist.
    pub twist: Twist,
    /// Length of the interval, s (0 for the very first update).
    pub dt: f64,
    /// Time since the previous update that no odometry sample covered, s: the encoders'
    /// samples were lost (their reader restarted, the board did not answer). The robot may
    /// have moved and turned then in any way its limits allow
    /// ([`crate::motion::unobserved_motion`]); 0 when the odometry is complete.
    pub unobserved: f64,
    /// Of the lost stretch `unobserved` belongs to, the time earlier updates already took, s:
    /// a stretch that goes on over several epochs is charged piece by piece, and what the
    /// robot may have done grows with the whole stretch, not with each piece apart.
    pub unobserved_before: f64,
}

impl Odometry {
    /// Odometry of `twist` held for `dt`, complete.
    pub fn new(twist: Twist, dt: f64) -> Self {
        Self {
            twist,
            dt,
            unobserved: 0.0,
            unobserved_before: 0.0,
        }
    }

    /// The same, with `unobserved` seconds that no odometry sample covered, the end of a lost
    /// stretch of which earlier updates took `before` seconds (0: the whole stretch).
    pub fn with_unobserved(self, unobserved: f64, before: f64) -> Self {
        Self {
            unobserved,
            unobserved_before: before,
            ..self
        }
    }
}
