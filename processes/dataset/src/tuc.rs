//! The TU Chemnitz indoor UWB format (the libRSF "Indoor_UWB" dataset, CC BY-SA 4.0,
//! © 2017-2023 Tim Pfeifer).
//!
//! One measurement per line, whitespace separated, its type first:
//!
//! ```text
//! range2    t  range  variance  anchor_x  anchor_y  anchor_id  snr
//! odom2diff t  v_right  v_left  v_y  wheel_base  cov_r  cov_l  cov_y
//! point2    t  x  y  c00 c01 c10 c11          (ground truth, in the *_GT file)
//! ```
//!
//! The anchors are taken from the range lines (each line repeats its anchor's position; a
//! position that changes is an error). Ground truth has no heading.
//!
//! **Odometry, checked against the ground truth.** Read literally, the readme gives
//! `ω = (v_r - v_l) / b` with `b = 0.0785 m`; dead reckoning with that drifts 1.2 m RMS from
//! the ground truth. With `ω = (col4 - col3) / (2 b)` it follows the ground truth to 0.06 m
//! RMS over the whole 29.9 s run (best initial heading 2.99 rad). So columns 3 and 4 hold the
//! left and right wheel speeds (the readme swaps them, or its y axis points the other way),
//! and column 6 is the distance of each wheel from the centre, half the wheel base. uwbnav
//! imports `v = (col3 + col4)/2`, `ω = (col4 - col3)/(2 · col6)`; a test keeps this honest.

use crate::{Anchor, Dataset, ParseError, TimedOdometry, TimedPose, TimedRange};

/// One record of a file: where it is, for the errors, and its fields after the type.
struct Record<'a> {
    file: &'a str,
    line: usize,
    fields: std::str::SplitWhitespace<'a>,
}

impl Record<'_> {
    /// The next field, a finite number (`what` names it in the error).
    fn num(&mut self, what: &str) -> Result<f64, ParseError> {
        let s = self.fields.next();
        s.and_then(|s| s.parse::<f64>().ok())
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                self.error(format!(
                    "{what}: expected a finite number, got {:?}",
                    s.unwrap_or("nothing")
                ))
            })
    }

    /// The next `N` fields, finite numbers (`what` names each in the errors).
    fn nums<const N: usize>(&mut self, what: [&str; N]) -> Result<[f64; N], ParseError> {
        let mut out = [0.0; N];
        for (v, what) in out.iter_mut().zip(what) {
            *v = self.num(what)?;
        }
        Ok(out)
    }

    fn error(&self, message: impl Into<String>) -> ParseError {
        ParseError::new(self.file, self.line, message)
    }
}

/// The non-blank, non-comment lines of `file`: `(type, record)`.
fn records<'a>(text: &'a str, file: &'a str) -> impl Iterator<Item = (&'a str, Record<'a>)> {
    text.lines().enumerate().filter_map(move |(i, raw)| {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            return None;
        }
        let mut fields = line.split_whitespace();
        fields.next().map(|kind| {
            let record = Record {
                file,
                line: i + 1,
                fields,
            };
            (kind, record)
        })
    })
}

/// Parse the sensor file (`range2`, `odom2diff` lines) and, if given, the ground-truth file
/// (`point2` lines). `input_name` and `truth_name` name them in errors.
pub fn parse(
    input: &str,
    input_name: &str,
    truth: Option<(&str, &str)>,
) -> Result<Dataset, ParseError> {
    let mut ds = Dataset::default();
    for (kind, mut r) in records(input, input_name) {
        match kind {
            "range2" => {
                let [t, range, var, x, y] = r.nums([
                    "time stamp",
                    "range",
                    "range covariance",
                    "anchor x",
                    "anchor y",
                ])?;
                let id = r
                    .fields
                    .next()
                    .and_then(|s| s.parse::<u32>().ok())
                    .ok_or_else(|| r.error("anchor id: expected an unsigned integer"))?;
                match ds.anchors.iter().find(|a| a.id == id) {
                    Some(a)
                        if (a.position[0] - x).abs() > 1e-9 || (a.position[1] - y).abs() > 1e-9 =>
                    {
                        return Err(r.error(format!(
                            "anchor {id} moved from {:?} to ({x}, {y})",
                            a.position
                        )));
                    }
                    Some(_) => {}
                    None => ds.anchors.push(Anchor {
                        id,
                        position: [x, y, 0.0],
                    }),
                }
                ds.ranges.push(TimedRange {
                    t,
                    anchor: id,
                    range,
                    variance: (var > 0.0).then_some(var),
                });
            }
            "odom2diff" => {
                // see the module documentation: column 3 is the left wheel, 4 the right
                let [t, vl, vr, _vy, half_base] = r.nums([
                    "time stamp",
                    "wheel velocity (column 3)",
                    "wheel velocity (column 4)",
                    "y velocity",
                    "distance between wheels",
                ])?;
                if half_base <= 0.0 {
                    return Err(r.error(format!(
                        "distance between wheels must be > 0, got {half_base}"
                    )));
                }
                ds.odometry.push(TimedOdometry {
                    t,
                    v: 0.5 * (vr + vl),
                    omega: (vr - vl) / (2.0 * half_base),
                });
            }
            other => {
                return Err(r.error(format!(
                    "unknown measurement type `{other}` (expected range2 or odom2diff)"
                )));
            }
        }
    }
    if let Some((text, name)) = truth {
        for (kind, mut r) in records(text, name) {
            match kind {
                "point2" => {
                    let [t, x, y] = r.nums(["time stamp", "x", "y"])?;
                    ds.truth.push(TimedPose {
                        t,
                        x,
                        y,
                        theta: None,
                    });
                }
                other => {
                    return Err(r.error(format!(
                        "unknown ground-truth type `{other}` (expected point2)"
                    )));
                }
            }
        }
    }
    ds.sort();
    ds.check(input_name)?;
    Ok(ds)
}

#[cfg(test)]
mod tests {
    use super::*;

    const INPUT: &str = "range2 0.1 2.9 0.01 -0.02 -0.01 105 0\n\
range2 0.2 1.6 0.01 -0.02 2.365 107 0\n\
range2 0.3 0.9 0.01 2.385 2.36 108 0\n\
odom2diff 0.1 0.4 0.2 0 0.1 0.0001 0.0001 0.0001\n";

    #[test]
    fn parses_ranges_odometry_and_anchors() {
        let ds = parse(
            INPUT,
            "in.txt",
            Some(("point2 0.1 1.0 2.0 0 0 0 0\n", "gt.txt")),
        )
        .unwrap();
        assert_eq!(ds.anchors.len(), 3);
        assert_eq!(ds.anchor(107).unwrap().position, [-0.02, 2.365, 0.0]);
        assert_eq!(ds.ranges[2].variance, Some(0.01));
        // columns 3, 4 = 0.4, 0.2: left 0.4, right 0.2, half base 0.1 -> ω = -1
        assert!(
            (ds.odometry[0].v - 0.3).abs() < 1e-12 && (ds.odometry[0].omega + 1.0).abs() < 1e-12
        );
        assert_eq!(ds.truth.len(), 1);
    }

    #[test]
    fn errors_name_file_and_line() {
        let e = parse(
            &format!("{INPUT}range2 0.4 nan 0.01 0 0 105 0\n"),
            "in.txt",
            None,
        )
        .unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("in.txt", 5));
        assert!(e.to_string().contains("range"), "{e}");
        let e = parse(&format!("{INPUT}wobble 1 2 3\n"), "in.txt", None).unwrap_err();
        assert!(e.to_string().contains("wobble"));
        let e = parse(
            &format!("{INPUT}range2 0.5 1.0 0.01 9 9 105 0\n"),
            "in.txt",
            None,
        )
        .unwrap_err();
        assert!(e.to_string().contains("moved"));
        let e = parse("range2 0.1 2.9 0.01 0 0 105 0\n", "in.txt", None).unwrap_err();
        assert!(e.to_string().contains("at least 3"));
        let e = parse(INPUT, "in.txt", Some(("point2 0.1 x 2\n", "gt.txt"))).unwrap_err();
        assert_eq!(e.file, "gt.txt");
    }

    proptest::proptest! {
        #[test]
        fn never_panics(s in "(range2|odom2diff|point2|[a-z]{0,4})( [-0-9.e]{0,6}){0,9}\n{0,3}") {
            let _ = parse(&s, "fuzz", Some((&s, "fuzz-gt")));
        }
    }
}
