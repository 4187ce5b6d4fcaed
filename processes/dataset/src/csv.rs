//! uwbnav's generic CSV import format.
//!
//! Four comma-separated files, one row per sample; a first row that is not numeric is a
//! header and skipped; blank lines and lines starting with `#` are ignored:
//!
//! | file | columns |
//! | --- | --- |
//! | `ranges.csv` | `t_s, anchor_id, range_m[, variance_m2]` |
//! | `anchors.csv` | `anchor_id, x_m, y_m[, z_m]` |
//! | `odometry.csv` (optional) | `t_s, v_mps, omega_radps`, or with a wheel base given, `t_s, v_left_mps, v_right_mps` |
//! | `truth.csv` (optional) | `t_s, x_m, y_m[, theta_rad]` |
//!
//! Every error names the file and the line. A range from an anchor not in `anchors.csv` is
//! an error (an import is a one-off conversion: better to stop than to drop data silently).

use crate::{Anchor, Dataset, ParseError, TimedOdometry, TimedPose, TimedRange};

/// One named input file's text.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    /// The file's name, for errors.
    pub name: &'a str,
    /// Its text.
    pub text: &'a str,
}

/// Rows of numbers of one file, with their line numbers: the `csv` crate splits the fields
/// (quoting, `#` comments, blank lines, surrounding spaces), this checks their count and that
/// each is a finite number.
fn rows(input: Input<'_>, min: usize, max: usize) -> Result<Vec<(usize, Vec<f64>)>, ParseError> {
    let mut reader = ::csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(::csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(input.text.as_bytes());
    let mut out = Vec::new();
    let mut first = true;
    let mut record = ::csv::StringRecord::new();
    loop {
        let more = reader.read_record(&mut record).map_err(|e| {
            let ln = e.position().map_or(0, |p| p.line() as usize);
            ParseError::new(input.name, ln, format!("not CSV: {e}"))
        })?;
        if !more {
            break;
        }
        let ln = record.position().map_or(0, |p| p.line() as usize);
        // a line of spaces alone is blank; an indented `#` a comment
        if (record.len() == 1 && record[0].is_empty()) || record[0].starts_with('#') {
            continue;
        }
        let parsed: Vec<Option<f64>> = record.iter().map(|f| f.parse::<f64>().ok()).collect();
        if first && parsed.first().is_some_and(|p| p.is_none()) {
            first = false;
            continue; // header row
        }
        first = false;
        if record.len() < min || record.len() > max {
            return Err(ParseError::new(
                input.name,
                ln,
                format!(
                    "expected {} columns, found {}",
                    if min == max {
                        min.to_string()
                    } else {
                        format!("{min} to {max}")
                    },
                    record.len()
                ),
            ));
        }
        let mut vals = Vec::with_capacity(record.len());
        for (k, p) in parsed.iter().enumerate() {
            match p {
                Some(v) if v.is_finite() => vals.push(*v),
                _ => {
                    return Err(ParseError::new(
                        input.name,
                        ln,
                        format!(
                            "column {}: expected a finite number, got {:?}",
                            k + 1,
                            &record[k]
                        ),
                    ));
                }
            }
        }
        out.push((ln, vals));
    }
    Ok(out)
}

fn id(input: Input<'_>, line: usize, v: f64) -> Result<u32, ParseError> {
    if v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64 {
        Ok(v as u32)
    } else {
        Err(ParseError::new(
            input.name,
            line,
            format!("anchor id must be an unsigned integer, got {v}"),
        ))
    }
}

/// Parse the CSV files into a dataset. With `wheel_base` the odometry columns are the left
/// and right wheel speeds, otherwise `v` and `ω`.
pub fn parse(
    ranges: Input<'_>,
    anchors: Input<'_>,
    odometry: Option<Input<'_>>,
    truth: Option<Input<'_>>,
    wheel_base: Option<f64>,
) -> Result<Dataset, ParseError> {
    let mut ds = Dataset::default();
    for (ln, r) in rows(anchors, 3, 4)? {
        ds.anchors.push(Anchor {
            id: id(anchors, ln, r[0])?,
            position: [r[1], r[2], r.get(3).copied().unwrap_or(0.0)],
        });
    }
    if let Some(b) = wheel_base
        && !(b.is_finite() && b > 0.0)
    {
        return Err(ParseError::new(
            odometry.map_or("--wheel-base", |o| o.name),
            0,
            format!("the wheel base must be > 0, got {b}"),
        ));
    }
    for (ln, r) in rows(ranges, 3, 4)? {
        let anchor = id(ranges, ln, r[1])?;
        if ds.anchor(anchor).is_none() {
            return Err(ParseError::new(
                ranges.name,
                ln,
                format!("anchor {anchor} is not in {}", anchors.name),
            ));
        }
        if let Some(&v) = r.get(3)
            && v <= 0.0
        {
            return Err(ParseError::new(
                ranges.name,
                ln,
                format!("variance must be > 0, got {v}"),
            ));
        }
        ds.ranges.push(TimedRange {
            t: r[0],
            anchor,
            range: r[2],
            variance: r.get(3).copied(),
        });
    }
    if let Some(o) = odometry {
        for (_, r) in rows(o, 3, 3)? {
            let (v, omega) = match wheel_base {
                Some(b) => (0.5 * (r[1] + r[2]), (r[2] - r[1]) / b),
                None => (r[1], r[2]),
            };
            ds.odometry.push(TimedOdometry { t: r[0], v, omega });
        }
    }
    if let Some(tr) = truth {
        for (_, r) in rows(tr, 3, 4)? {
            ds.truth.push(TimedPose {
                t: r[0],
                x: r[1],
                y: r[2],
                theta: r.get(3).copied(),
            });
        }
    }
    ds.sort();
    ds.check(ranges.name)?;
    Ok(ds)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ANCHORS: &str = "anchor_id,x_m,y_m,z_m\n1,0,0,0\n2,6,0,0\n3,6,6,1.5\n";
    const RANGES: &str =
        "t_s,anchor_id,range_m,variance_m2\n0.0,1,3.0\n0.025,2,4.0,0.01\n0.05,3,5.0\n";

    fn i<'a>(name: &'a str, text: &'a str) -> Input<'a> {
        Input { name, text }
    }

    /// The error of ranges and anchors alone.
    fn refused(ranges: &str, anchors: &str) -> ParseError {
        parse(
            i("ranges.csv", ranges),
            i("anchors.csv", anchors),
            None,
            None,
            None,
        )
        .unwrap_err()
    }

    #[test]
    fn parses_all_four_files() {
        let ds = parse(
            i("ranges.csv", RANGES),
            i("anchors.csv", ANCHORS),
            Some(i("odometry.csv", "0.0,0.2,0.4\n0.1,0.3,0.3\n")),
            Some(i("truth.csv", "0.0,1,1\n0.1,1.1,1.0,0.5\n")),
            Some(0.4),
        )
        .unwrap();
        assert_eq!(ds.anchors[2].position, [6.0, 6.0, 1.5]);
        assert_eq!(ds.ranges[0].variance, None);
        assert_eq!(ds.ranges[1].variance, Some(0.01));
        assert!(
            (ds.odometry[0].v - 0.3).abs() < 1e-12 && (ds.odometry[0].omega - 0.5).abs() < 1e-12
        );
        assert_eq!(ds.truth[1].theta, Some(0.5));
        let ds = parse(
            i("r", RANGES),
            i("a", ANCHORS),
            Some(i("o", "0,0.2,0.4\n")),
            None,
            None,
        )
        .unwrap();
        assert_eq!((ds.odometry[0].v, ds.odometry[0].omega), (0.2, 0.4));
    }

    #[test]
    fn errors_name_file_line_and_problem() {
        let e = refused("0,9,1.0\n", ANCHORS);
        assert_eq!((e.file.as_str(), e.line), ("ranges.csv", 1));
        assert!(e.message.contains("anchor 9"));
        let e = refused("0,1,abc\n", ANCHORS);
        assert!(e.message.contains("column 3"), "{e}");
        let e = refused("0,1\n", ANCHORS);
        assert!(e.message.contains("columns"), "{e}");
        let e = refused("0,1,1.0\n0.1,2,1.0\n", "1,0,0\n2,1,1\n");
        assert!(e.message.contains("at least 3"), "{e}");
        let e = parse(
            i("r", RANGES),
            i("a", ANCHORS),
            Some(i("o", "0,1,1\n")),
            None,
            Some(-1.0),
        )
        .unwrap_err();
        assert!(e.message.contains("wheel base"), "{e}");
        let e = refused("0,1,2,-0.1\n", ANCHORS);
        assert!(e.message.contains("variance"), "{e}");
    }

    proptest::proptest! {
        #[test]
        fn never_panics(r in "[-0-9.,a-z\n#]{0,120}", a in "[-0-9.,\n]{0,80}") {
            let _ = parse(i("r", &r), i("a", &a), Some(i("o", &r)), Some(i("t", &a)), Some(0.3));
            let _ = parse(i("r", &r), i("a", &a), None, None, None);
        }
    }
}
