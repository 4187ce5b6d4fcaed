//! Plane geometry of the operating area (the fence): convex hull, point in polygon, distance
//! to a polygon's boundary, simple-polygon check, and the [`Fence`] a launch file describes.
//!
//! Pure: no I/O, no clock. [`Fence::clearance`], the test the planner makes on every estimate,
//! allocates nothing; the rest runs once, when a launch file is read.
//!
//! Points are `[x, y]`, m. A polygon is its vertices in order, either orientation, the last
//! joined to the first. Its boundary counts as inside.

/// A point of the plane, `[x, y]`, m.
pub type Point = [f64; 2];

fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}

/// `(a - o) × (b - o)`: positive when `o → a → b` turns counter-clockwise.
fn cross(o: Point, a: Point, b: Point) -> f64 {
    let (u, v) = (sub(a, o), sub(b, o));
    u[0] * v[1] - u[1] * v[0]
}

/// The convex hull of `points`, counter-clockwise, without collinear vertices (Andrew's
/// monotone chain). Degenerate input gives a degenerate hull: one point (all points equal) or
/// two (all on one line: the segment's ends); none for no point. Non-finite points are
/// ignored.
pub fn convex_hull(points: &[Point]) -> Vec<Point> {
    let mut p: Vec<Point> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() <= 2 {
        return p;
    }
    // the lower chain left to right, then the upper chain right to left; each chain's last
    // point is the next one's first
    let mut hull: Vec<Point> = Vec::with_capacity(2 * p.len());
    let chain = |hull: &mut Vec<Point>, q: Point, start: usize| {
        while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
        {
            hull.pop();
        }
        hull.push(q);
    };
    for &q in &p {
        chain(&mut hull, q, 0);
    }
    hull.pop();
    let start = hull.len();
    for &q in p.iter().rev() {
        chain(&mut hull, q, start);
    }
    hull.pop();
    if hull.len() < 3 {
        // every point on one line: its two ends
        return vec![p[0], p[p.len() - 1]];
    }
    hull
}

/// Twice the signed area of `poly`: positive when counter-clockwise.
pub fn doubled_area(poly: &[Point]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    // relative to the first vertex: no cancellation of large coordinates
    let o = poly[0];
    (1..n - 1).map(|i| cross(o, poly[i], poly[i + 1])).sum()
}

/// Distance from `p` to the segment `a b`, m.
pub fn distance_to_segment(p: Point, a: Point, b: Point) -> f64 {
    let (d, w) = (sub(b, a), sub(p, a));
    let len2 = d[0] * d[0] + d[1] * d[1];
    let t = if len2 > 0.0 {
        ((w[0] * d[0] + w[1] * d[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (w[0] - t * d[0]).hypot(w[1] - t * d[1])
}

/// Distance from `p` to the boundary of `poly` (its edges; for one vertex the distance to it,
/// for two to their segment), m; infinite for no vertex.
pub fn distance_to_boundary(poly: &[Point], p: Point) -> f64 {
    match poly.len() {
        0 => f64::INFINITY,
        1 => distance_to_segment(p, poly[0], poly[0]),
        2 => distance_to_segment(p, poly[0], poly[1]),
        n => (0..n)
            .map(|i| distance_to_segment(p, poly[i], poly[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min),
    }
}

/// `p` lies inside `poly` or on its boundary (the crossing-number test; any simple polygon,
/// either orientation). Fewer than three vertices enclose nothing but their boundary.
pub fn contains(poly: &[Point], p: Point) -> bool {
    let n = poly.len();
    if n < 3 {
        return distance_to_boundary(poly, p) == 0.0;
    }
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if distance_to_segment(p, a, b) == 0.0 {
            return true;
        }
        // an edge that straddles the horizontal line through p, crossed to the right of p
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Segments `a b` and `c d` share a point (touching counts).
pub fn segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool {
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: Point, q: Point, r: Point, c: f64| {
        c == 0.0
            && r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    on(c, d, a, d1) || on(c, d, b, d2) || on(a, b, c, d3) || on(a, b, d, d4)
}

/// Why a polygon is not a usable area.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolygonError {
    /// Fewer than three vertices.
    TooFew(usize),
    /// Vertex `i` repeats vertex `j` (`j < i`).
    Repeated(usize, usize),
    /// Edges `i` (from vertex `i`) and `j` cross or touch (not neighbours).
    Crossing(usize, usize),
    /// The vertices enclose no area (all on one line).
    NoArea,
}

impl std::fmt::Display for PolygonError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFew(n) => write!(f, "{n} vertices enclose no area: at least 3 are needed"),
            Self::Repeated(i, j) => write!(f, "vertex {i} repeats vertex {j}"),
            Self::Crossing(i, j) => write!(
                f,
                "edge {i} (from vertex {i}) crosses or touches edge {j}: the polygon is not \
                 simple"
            ),
            Self::NoArea => write!(f, "the vertices enclose no area (they lie on one line)"),
        }
    }
}

/// Check that `poly` is a simple polygon (no repeated vertex, no two edges that cross or touch
/// but at their shared vertex) that encloses an area; either orientation. O(n²), for a launch
/// file's polygon.
pub fn check_simple(poly: &[Point]) -> Result<(), PolygonError> {
    let n = poly.len();
    if n < 3 {
        return Err(PolygonError::TooFew(n));
    }
    for i in 0..n {
        if let Some(j) = poly[..i].iter().position(|q| *q == poly[i]) {
            return Err(PolygonError::Repeated(i, j));
        }
    }
    let edge = |i: usize| (poly[i], poly[(i + 1) % n]);
    for i in 0..n {
        for j in i + 1..n {
            let neighbours = j == i + 1 || (i == 0 && j == n - 1);
            let ((a, b), (c, d)) = (edge(i), edge(j));
            if neighbours {
                // sharing a vertex: they may not fold back over each other
                let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                let back = cross(shared, p, q) == 0.0
                    && (p[0] - shared[0]) * (q[0] - shared[0])
                        + (p[1] - shared[1]) * (q[1] - shared[1])
                        > 0.0;
                if back && n > 3 {
                    return Err(PolygonError::Crossing(i, j));
                }
            } else if segments_intersect(a, b, c, d) {
                return Err(PolygonError::Crossing(i, j));
            }
        }
    }
    let area = doubled_area(poly).abs();
    // relative to the polygon's size: a sliver thinner than 1e-9 of its extent is a line
    let scale = poly
        .iter()
        .map(|q| (q[0] - poly[0][0]).abs().max((q[1] - poly[0][1]).abs()))
        .fold(0.0, f64::max);
    if area.is_nan() || area <= 1e-9 * scale * scale {
        return Err(PolygonError::NoArea);
    }
    Ok(())
}

/// The operating area of a run: where an estimate may be.
#[derive(Debug, Clone, PartialEq)]
pub enum Fence {
    /// No fence (`[fence] enabled = false`): everywhere is inside.
    Off,
    /// The convex `hull` (counter-clockwise; one or two points when degenerate) grown by
    /// `margin` m: a point is inside when it lies in the hull or within `margin` of it.
    Hull {
        /// The hull's vertices.
        hull: Vec<Point>,
        /// How far beyond the hull the area reaches, m.
        margin: f64,
    },
    /// An explicit simple polygon, the area itself.
    Polygon(Vec<Point>),
}

impl Fence {
    /// How far inside the area `p` lies, m: positive inside (the distance to the area's
    /// edge), negative outside (minus the distance to it), `+∞` without a fence, `-∞` for
    /// a non-finite point. Allocates nothing.
    pub fn clearance(&self, p: Point) -> f64 {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return match self {
                Self::Off => f64::INFINITY,
                _ => f64::NEG_INFINITY,
            };
        }
        match self {
            Self::Off => f64::INFINITY,
            Self::Hull { hull, margin } => {
                let d = distance_to_boundary(hull, p);
                if hull.len() >= 3 && contains(hull, p) {
                    margin + d
                } else {
                    margin - d
                }
            }
            Self::Polygon(poly) => {
                let d = distance_to_boundary(poly, p);
                if contains(poly, p) { d } else { -d }
            }
        }
    }

    /// `p` lies in the area (its edge included).
    pub fn contains(&self, p: Point) -> bool {
        self.clearance(p) >= 0.0
    }

    /// `hull+margin`, `polygon` or `off`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Hull { .. } => "hull+margin",
            Self::Polygon(_) => "polygon",
        }
    }

    /// The vertices of the hull or the polygon (none when off).
    pub fn vertices(&self) -> &[Point] {
        match self {
            Self::Off => &[],
            Self::Hull { hull, .. } => hull,
            Self::Polygon(p) => p,
        }
    }

    /// The margin around the hull, m (none for a polygon or no fence).
    pub fn margin(&self) -> Option<f64> {
        match self {
            Self::Hull { margin, .. } => Some(*margin),
            _ => None,
        }
    }

    /// One line for a summary: `hull of 6 points + 3 m`, `polygon of 5 vertices`, `off`.
    pub fn describe(&self) -> String {
        match self {
            Self::Off => "off".into(),
            Self::Hull { hull, margin } => {
                format!("hull of {} points + {margin} m", hull.len())
            }
            Self::Polygon(p) => format!("polygon of {} vertices", p.len()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: [Point; 4] = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];

    #[test]
    fn the_hull_is_counter_clockwise_without_inner_or_collinear_points() {
        let pts = [
            [0.0, 0.0],
            [2.0, 0.0],
            [4.0, 0.0],
            [4.0, 4.0],
            [1.0, 1.0],
            [0.0, 4.0],
            [2.0, 2.0],
            [4.0, 4.0],
        ];
        let h = convex_hull(&pts);
        assert_eq!(h, vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]);
        assert!(doubled_area(&h) > 0.0);
        // degenerate: a segment's ends, a point, nothing
        assert_eq!(
            convex_hull(&[[0.0, 0.0], [1.0, 1.0], [3.0, 3.0], [2.0, 2.0]]),
            vec![[0.0, 0.0], [3.0, 3.0]]
        );
        assert_eq!(convex_hull(&[[1.0, 2.0], [1.0, 2.0]]), vec![[1.0, 2.0]]);
        assert!(convex_hull(&[[f64::NAN, 0.0]]).is_empty());
    }

    #[test]
    fn points_in_and_out_of_convex_and_concave_polygons() {
        for poly in [SQUARE.to_vec(), SQUARE.iter().rev().copied().collect()] {
            assert!(contains(&poly, [2.0, 2.0]));
            assert!(contains(&poly, [0.0, 2.0]), "the boundary is inside");
            assert!(contains(&poly, [4.0, 4.0]), "a vertex is inside");
            assert!(!contains(&poly, [4.1, 2.0]));
            assert!(!contains(&poly, [-1.0, -1.0]));
        }
        // a U: the notch x in (1, 3), y > 1 is outside
        let u = [
            [0.0, 0.0],
            [4.0, 0.0],
            [4.0, 4.0],
            [3.0, 4.0],
            [3.0, 1.0],
            [1.0, 1.0],
            [1.0, 4.0],
            [0.0, 4.0],
        ];
        assert!(contains(&u, [0.5, 3.0]));
        assert!(contains(&u, [3.5, 3.0]));
        assert!(contains(&u, [2.0, 0.5]));
        assert!(!contains(&u, [2.0, 2.0]));
        // a ray through a vertex counts it once
        assert!(contains(&u, [0.5, 1.0]));
        assert!(!contains(&u, [-0.5, 1.0]));
        assert!((distance_to_boundary(&u, [2.0, 2.0]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn distances_to_segments_points_and_boundaries() {
        assert_eq!(
            distance_to_segment([0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]),
            1.0
        );
        assert_eq!(distance_to_segment([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]), 5.0);
        assert_eq!(distance_to_segment([5.0, 4.0], [0.0, 0.0], [2.0, 0.0]), 5.0);
        assert!((distance_to_boundary(&SQUARE, [2.0, 1.5]) - 1.5).abs() < 1e-12);
        assert!((distance_to_boundary(&SQUARE, [7.0, 8.0]) - 5.0).abs() < 1e-12);
        assert_eq!(distance_to_boundary(&[], [0.0, 0.0]), f64::INFINITY);
    }

    #[test]
    fn simple_polygons_pass_and_bad_ones_name_the_fault() {
        assert_eq!(check_simple(&SQUARE), Ok(()));
        let cw: Vec<Point> = SQUARE.iter().rev().copied().collect();
        assert_eq!(check_simple(&cw), Ok(()));
        assert_eq!(
            check_simple(&[[0.0, 0.0], [1.0, 0.0]]),
            Err(PolygonError::TooFew(2))
        );
        // a bow tie
        assert_eq!(
            check_simple(&[[0.0, 0.0], [4.0, 4.0], [4.0, 0.0], [0.0, 4.0]]),
            Err(PolygonError::Crossing(0, 2))
        );
        assert_eq!(
            check_simple(&[[0.0, 0.0], [4.0, 0.0], [0.0, 0.0], [0.0, 4.0]]),
            Err(PolygonError::Repeated(2, 0))
        );
        assert_eq!(
            check_simple(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]),
            Err(PolygonError::NoArea)
        );
        // an edge that folds back along its neighbour
        assert!(check_simple(&[[0.0, 0.0], [4.0, 0.0], [2.0, 0.0], [2.0, 3.0]]).is_err());
        // a vertex touching another edge
        assert!(check_simple(&[[0.0, 0.0], [4.0, 0.0], [2.0, 0.0 + 3.0], [2.0, 0.0]]).is_err());
    }

    #[test]
    fn a_fence_measures_clearance_inside_and_out() {
        let hull = Fence::Hull {
            hull: convex_hull(&SQUARE),
            margin: 1.0,
        };
        assert!((hull.clearance([2.0, 2.0]) - 3.0).abs() < 1e-12);
        assert!((hull.clearance([4.5, 2.0]) - 0.5).abs() < 1e-12);
        assert!((hull.clearance([6.0, 2.0]) + 1.0).abs() < 1e-12);
        // the corner is rounded: (5, 5) is √2 from the hull
        assert!(!hull.contains([5.0, 5.0]));
        assert!(hull.contains([4.7, 4.7]));
        // a degenerate hull: the margin around the segment
        let seg = Fence::Hull {
            hull: convex_hull(&[[0.0, 0.0], [4.0, 0.0]]),
            margin: 1.0,
        };
        assert!((seg.clearance([2.0, 0.5]) - 0.5).abs() < 1e-12);
        assert!(!seg.contains([2.0, 1.5]));
        let poly = Fence::Polygon(SQUARE.to_vec());
        assert!((poly.clearance([1.0, 2.0]) - 1.0).abs() < 1e-12);
        assert!((poly.clearance([-2.0, 2.0]) + 2.0).abs() < 1e-12);
        assert!(!poly.contains([f64::NAN, 1.0]));
        assert!(Fence::Off.contains([1e9, -1e9]));
        assert!(Fence::Off.contains([f64::NAN, 0.0]));
        assert_eq!(
            (hull.kind(), poly.kind(), Fence::Off.kind()),
            ("hull+margin", "polygon", "off")
        );
        assert_eq!(hull.describe(), "hull of 4 points + 1 m");
    }
}
