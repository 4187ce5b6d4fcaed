//! The ranges of one estimation epoch, held in fixed capacity ([`MAX_ANCHORS`]).
//!
//! A range arrives with the 3-D position of its anchor and its variance. Validation turns
//! everything the outside world can send (NaN, infinities, negative or absurd ranges, zero or
//! negative variances, a range shorter than the anchor's height above the tag) into a counted
//! rejection, never into a NaN downstream. Valid ranges are projected onto the tag's plane.

use nalgebra::{Vector2, Vector3};

use crate::MAX_ANCHORS;

/// One anchor range.
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarRange {
    /// Anchor position in the plane, m.
    pub anchor: Vector2<f64>,
    /// Horizontal distance, m.
    pub range: f64,
    /// Its variance, m².
    pub variance: f64,
}

impl PlanarRange {
    /// A planar range.
    pub fn new(anchor: Vector2<f64>, range: f64, variance: f64) -> Self {
        Self {
            anchor,
            range,
            variance,
        }
    }
}

/// Up to [`MAX_ANCHORS`] ranges, on the stack.
#[derive(Debug, Clone, Copy)]
pub struct RangeSet {
    len: usize,
    items: [Range; MAX_ANCHORS],
    overflow: u32,
}

impl Default for RangeSet {
    fn default() -> Self {
        Self::new()
    }
}

impl RangeSet {
    /// An empty set.
    pub const fn new() -> Self {
        const EMPTY: Range = Range {
            anchor: Vector3::new(0.0, 0.0, 0.0),
            range: 0.0,
            variance: 0.0,
            age: 0.0,
        };
        Self {
            len: 0,
            items: [EMPTY; MAX_ANCHORS],
            overflow: 0,
        }
    }
    /// Add a range; past [`MAX_ANCHORS`] it is counted as an overflow and dropped.
    pub fn push(&mut self, r: Range) {
        if self.len < MAX_ANCHORS {
            self.items[self.len] = r;
            self.len += 1;
        } else {
            self.overflow += 1;
        }
    }
    /// Remove every range.
    pub fn clear(&mut self) {
        self.len = 0;
        self.overflow = 0;
    }
    /// Number of ranges held.
    pub fn len(&self) -> usize {
        self.len
    }
    /// No range held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The ranges held.
    pub fn as_slice(&self) -> &[Range] {
        &self.items[..self.len]
    }
    /// Ranges dropped because the set was full.
    pub fn overflow(&self) -> u32 {
        self.overflow
    }
}

/// Valid planar ranges of one epoch, on the stack.
#[derive(Debug, Clone, Copy)]
pub struct PlanarSet {
    len: usize,
    items: [PlanarRange; MAX_ANCHORS],
    /// Ranges rejected by validation (including overflow).
    pub rejected: u32,
}

impl Default for PlanarSet {
    fn default() -> Self {
        Self::new()
    }
}

impl PlanarSet {
    /// An empty set.
    pub const fn new() -> Self {
        const EMPTY: PlanarRange = PlanarRange {
            anchor: Vector2::new(0.0, 0.0),
            range: 0.0,
            variance: 0.0,
        };
        Self {
            len: 0,
            items: [EMPTY; MAX_ANCHORS],
            rejected: 0,
        }
    }
    /// Add a planar range (dropped and counted past capacity).
    pub fn push(&mut self, r: PlanarRange) {
        if self.len < MAX_ANCHORS {
            self.items[self.len] = r;
            self.len += 1;
        } else {
            self.rejected += 1;
        }
    }
    /// The valid ranges.
    pub fn as_slice(&self) -> &[PlanarRange] {
        &self.items[..self.len]
    }
    /// Number held.
    pub fn len(&self) -> usize {
        self.len
    }
    /// None held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Check one range and project it onto the plane of a tag at `tag_height`.
pub fn validate(r: &Range, tag_height: f64, max_range: f64) -> Result<PlanarRange, Rejection> {
    if !(r.range.is_finite()
        && r.variance.is_finite()
        && r.anchor.iter().all(|c| c.is_finite())
        && tag_height.is_finite())
    {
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
    })
}

/// Validate and project every range of a set.
pub fn planar(set: &RangeSet, tag_height: f64, max_range: f64) -> PlanarSet {
    let mut out = PlanarSet::new();
    out.rejected = set.overflow();
    for r in set.as_slice() {
        match validate(r, tag_height, max_range) {
            Ok(p) => out.push(p),
            Err(_) => out.rejected += 1,
        }
    }
    out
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
