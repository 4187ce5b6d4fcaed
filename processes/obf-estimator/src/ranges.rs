//! The ranges of one estimation epoch, held in fixed capacity ([`MAX_ANCHORS`]).
//!
//! A range arrives with the 3-D position of its anchor and its variance. Validation turns
//! everything the outside world can send (NaN, infinities, negative or absurd ranges, zero or
//! negative variances, a range shorter than the anchor's height above the tag) into a counted
//! rejection, never into a NaN downstream. Valid ranges are projected onto the tag's plane.
//!
//! # Aligning a TDMA sweep to its epoch
//! On the real devices one anchor is ranged per 25 ms slot, so the ranges of one sweep are
//! taken at different positions of a moving robot; stacking them as if simultaneous costs
//! accuracy at speed (the paper's Table II). [`align_to_epoch`] moves each range to the
//! epoch: a range taken `age` seconds before the epoch, when the robot was at
//! `p(t_e - age) = p(t_e) - δ`, equals the distance from `p(t_e)` to a *virtual anchor* at
//! `a + δ`. `δ` is the unicycle displacement over the last `age` seconds under the odometry,
//! from the previous epoch's heading: `δ = D(dt) - D(dt - age)`, `D(τ)` the chord of eq. (2)
//! after `τ` seconds. Its uncertainty is added to the range variance:
//! `(age σv)² + |δ|² σθ²`.

use nalgebra::{Vector2, Vector3};
use unicycle::displacement;

use crate::MAX_ANCHORS;
use crate::odometry::Odometry;

/// One anchor range.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Range {
    /// The anchor's position in the world frame, m.
    pub anchor: Vector3<f64>,
    /// The measured distance tag-anchor, m.
    pub range: f64,
    /// Its variance, m².
    pub variance: f64,
    /// How long before the epoch the range was taken, s (0 when simultaneous). The
    /// estimators stack a sweep as if simultaneous, as the paper does.
    pub age: f64,
}

impl Range {
    /// A range taken at the epoch.
    pub fn new(anchor: Vector3<f64>, range: f64, variance: f64) -> Self {
        Self {
            anchor,
            range,
            variance,
            age: 0.0,
        }
    }
}

/// Why a range was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// NaN or infinite range, variance or anchor coordinate.
    NotFinite,
    /// Negative range.
    Negative,
    /// Larger than the configured maximum.
    TooLarge,
    /// Variance not strictly positive.
    BadVariance,
    /// Shorter than the anchor's height above the tag: no planar distance exists.
    BelowHeight,
    /// More ranges than [`MAX_ANCHORS`].
    Overflow,
}

/// A planar range after validation and projection.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanarRange {
    /// Anchor position in the plane, m.
    pub anchor: Vector2<f64>,
    /// Horizontal distance, m.
    pub range: f64,
    /// Its variance, m².
    pub variance: f64,
    /// How long before the epoch it was taken, s ([`Range::age`]).
    pub age: f64,
}

impl PlanarRange {
    /// A planar range taken at the epoch.
    pub fn new(anchor: Vector2<f64>, range: f64, variance: f64) -> Self {
        Self {
            anchor,
            range,
            variance,
            age: 0.0,
        }
    }
}

/// Up to [`MAX_ANCHORS`] items on the stack, in the order pushed: the storage of
/// [`RangeSet`] and [`PlanarSet`].
#[derive(Debug, Clone, Copy, Default)]
struct Slots<T> {
    len: usize,
    items: [T; MAX_ANCHORS],
}

impl<T: Copy> Slots<T> {
    /// Add `item`; false (and nothing added) when full.
    #[inline]
    fn push(&mut self, item: T) -> bool {
        if self.len < MAX_ANCHORS {
            self.items[self.len] = item;
            self.len += 1;
            true
        } else {
            false
        }
    }
    fn as_slice(&self) -> &[T] {
        &self.items[..self.len]
    }
    fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.items[..self.len]
    }
}

/// Up to [`MAX_ANCHORS`] ranges, on the stack.
#[derive(Debug, Clone, Copy, Default)]
pub struct RangeSet {
    slots: Slots<Range>,
    overflow: u32,
}

impl RangeSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }
    /// Add a range; past [`MAX_ANCHORS`] it is counted as an overflow and dropped.
    pub fn push(&mut self, r: Range) {
        if !self.slots.push(r) {
            self.overflow += 1;
        }
    }
    /// Remove every range.
    pub fn clear(&mut self) {
        self.slots.len = 0;
        self.overflow = 0;
    }
    /// Number of ranges held.
    pub fn len(&self) -> usize {
        self.slots.len
    }
    /// No range held.
    pub fn is_empty(&self) -> bool {
        self.slots.len == 0
    }
    /// The ranges held.
    pub fn as_slice(&self) -> &[Range] {
        self.slots.as_slice()
    }
    /// Ranges dropped because the set was full.
    pub fn overflow(&self) -> u32 {
        self.overflow
    }
    /// The ranges held, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [Range] {
        self.slots.as_mut_slice()
    }
}

/// Align the ranges of a sweep to its epoch (see the module documentation): each range with
/// `age > 0` gets a virtual anchor shifted by the displacement the robot made since it was
/// taken, and its variance grows by that shift's uncertainty. `heading` and `heading_var` are
/// those of the previous epoch's estimate (the start of the odometry interval); ages beyond
/// the interval are clamped to it. Returns the number of ranges aligned.
pub fn align_to_epoch(
    set: &mut RangeSet,
    heading: f64,
    heading_var: f64,
    odometry: Odometry,
    v_std: f64,
) -> u32 {
    let dt = odometry.dt;
    if !(dt > 0.0 && heading.is_finite() && heading_var.is_finite()) {
        return 0;
    }
    let (ex, ey, _) = displacement(heading, odometry.twist, dt);
    let mut n = 0;
    for r in set.as_mut_slice() {
        if !(r.age > 0.0 && r.age.is_finite()) {
            continue;
        }
        let age = r.age.min(dt);
        let (bx, by, _) = displacement(heading, odometry.twist, dt - age);
        let (dx, dy) = (ex - bx, ey - by);
        r.anchor.x += dx;
        r.anchor.y += dy;
        r.variance += (age * v_std).powi(2) + (dx * dx + dy * dy) * heading_var;
        r.age = 0.0;
        n += 1;
    }
    n
}

/// Valid planar ranges of one epoch, on the stack.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlanarSet {
    slots: Slots<PlanarRange>,
    /// Ranges rejected by validation (including overflow).
    pub rejected: u32,
}

impl PlanarSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }
    /// Add a planar range (dropped and counted past capacity).
    pub fn push(&mut self, r: PlanarRange) {
        if !self.slots.push(r) {
            self.rejected += 1;
        }
    }
    /// The valid ranges.
    pub fn as_slice(&self) -> &[PlanarRange] {
        self.slots.as_slice()
    }
    /// Number held.
    pub fn len(&self) -> usize {
        self.slots.len
    }
    /// None held.
    pub fn is_empty(&self) -> bool {
        self.slots.len == 0
    }
    /// Remove the range at `i` (order of the others kept; the first stays the reference
    /// anchor unless it is the one removed).
    pub fn remove(&mut self, i: usize) {
        let s = &mut self.slots;
        if i < s.len {
            s.items.copy_within(i + 1..s.len, i);
            s.len -= 1;
        }
    }
}

/// Check one range and project it onto the plane of a tag at `tag_height`.
#[inline]
pub fn validate(r: &Range, tag_height: f64, max_range: f64) -> Result<PlanarRange, Rejection> {
    // every value finite (one test on the sum: it is finite exactly when all of them are
    // finite and it does not overflow; the rare overflow falls back to the full test)
    let sum = r.range + r.variance + r.anchor.x + r.anchor.y + r.anchor.z + tag_height;
    let all_finite = sum.is_finite()
        || (r.range.is_finite()
            && r.variance.is_finite()
            && r.anchor.iter().all(|c| c.is_finite())
            && tag_height.is_finite());
    if !all_finite {
        return Err(Rejection::NotFinite);
    }
    if r.range < 0.0 {
        return Err(Rejection::Negative);
    }
    if r.range > max_range {
        return Err(Rejection::TooLarge);
    }
    if r.variance <= 0.0 {
        return Err(Rejection::BadVariance);
    }
    let dz = r.anchor.z - tag_height;
    let (range, variance) = if dz == 0.0 {
        (r.range, r.variance)
    } else {
        let h2 = r.range * r.range - dz * dz;
        if h2 <= 0.0 {
            return Err(Rejection::BelowHeight);
        }
        let h = h2.sqrt();
        // d h / d ρ = ρ / h: first-order variance of the projected range.
        let g = r.range / h;
        (h, r.variance * g * g)
    };
    Ok(PlanarRange {
        anchor: Vector2::new(r.anchor.x, r.anchor.y),
        range,
        variance,
        age: r.age,
    })
}

/// Validate and project every range of a set.
pub fn planar(set: &RangeSet, tag_height: f64, max_range: f64) -> PlanarSet {
    let mut out = PlanarSet::new();
    planar_into(set, tag_height, max_range, &mut out);
    out
}

/// [`planar`] into a set the caller keeps (an estimator's, reused every epoch): only the
/// slots written are touched, where a fresh set would first zero all [`MAX_ANCHORS`].
#[inline]
pub fn planar_into(set: &RangeSet, tag_height: f64, max_range: f64, out: &mut PlanarSet) {
    out.slots.len = 0;
    out.rejected = set.overflow();
    for r in set.as_slice() {
        match validate(r, tag_height, max_range) {
            Ok(p) => out.push(p),
            Err(_) => out.rejected += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(range: f64) -> Range {
        Range::new(Vector3::new(1.0, 2.0, 0.0), range, 0.01)
    }

    #[test]
    fn bad_ranges_are_rejected() {
        assert_eq!(
            validate(&r(f64::NAN), 0.0, 100.0),
            Err(Rejection::NotFinite)
        );
        assert_eq!(
            validate(&r(f64::INFINITY), 0.0, 100.0),
            Err(Rejection::NotFinite)
        );
        assert_eq!(validate(&r(-0.1), 0.0, 100.0), Err(Rejection::Negative));
        assert_eq!(validate(&r(1e6), 0.0, 100.0), Err(Rejection::TooLarge));
        let mut z = r(1.0);
        z.variance = 0.0;
        assert_eq!(validate(&z, 0.0, 100.0), Err(Rejection::BadVariance));
        let mut high = r(1.0);
        high.anchor.z = 2.0;
        assert_eq!(validate(&high, 0.0, 100.0), Err(Rejection::BelowHeight));
    }

    #[test]
    fn projection_onto_the_tag_plane() {
        let mut a = r(5.0);
        a.anchor.z = 3.0;
        let p = validate(&a, 0.0, 100.0).unwrap();
        assert!((p.range - 4.0).abs() < 1e-12);
        assert!((p.variance - 0.01 * (5.0f64 / 4.0).powi(2)).abs() < 1e-15);
    }

    #[test]
    fn aligned_ranges_are_the_distances_from_the_epoch_position() {
        use unicycle::{Pose, Twist};
        let tw = Twist::new(0.8, 0.9);
        let start = Pose::new(2.0, 3.0, 0.4);
        let dt = 0.1;
        let epoch = unicycle::step(start, tw, dt);
        let anchors = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(6.0, 0.0, 0.0),
            Vector3::new(6.0, 6.0, 0.0),
        ];
        let mut s = RangeSet::new();
        for (j, a) in anchors.iter().enumerate() {
            let age = (2 - j) as f64 * 0.025;
            let at = unicycle::step(start, tw, dt - age);
            let mut r = Range::new(*a, (at.x - a.x).hypot(at.y - a.y), 1e-4);
            r.age = age;
            s.push(r);
        }
        let n = align_to_epoch(&mut s, start.theta, 0.0, Odometry::new(tw, dt), 0.0);
        assert_eq!(n, 2, "the newest range (age 0) needs no alignment");
        for r in s.as_slice() {
            let d = (epoch.x - r.anchor.x).hypot(epoch.y - r.anchor.y);
            assert!((d - r.range).abs() < 1e-12, "{d} vs {}", r.range);
        }
        // without odometry nothing is touched
        let before = s;
        assert_eq!(
            align_to_epoch(&mut s, 0.0, 0.0, Odometry::default(), 0.0),
            0
        );
        assert_eq!(before.as_slice(), s.as_slice());
    }

    #[test]
    fn overflow_is_counted() {
        let mut s = RangeSet::new();
        for _ in 0..MAX_ANCHORS + 3 {
            s.push(r(1.0));
        }
        assert_eq!(s.len(), MAX_ANCHORS);
        assert_eq!(s.overflow(), 3);
        let p = planar(&s, 0.0, 100.0);
        assert_eq!(p.len(), MAX_ANCHORS);
        assert_eq!(p.rejected, 3);
    }
}
