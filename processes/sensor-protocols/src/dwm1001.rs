//! The DWM1001 `lec` stream.
//!
//! In its UART shell (`\r\r` to enter, then `lec` to start the stream) the DWM1001 tag
//! prints one line per position update:
//!
//! ```text
//! DIST,4,AN0,1C2B,0.00,0.00,2.00,3.21,AN1,9A04,6.00,0.00,2.00,4.02,...,POS,1.23,2.34,0.00,87
//! ```
//!
//! `DIST,<n>` then `n` groups `AN<i>,<id>,<x>,<y>,<z>,<dist>` (the anchor's short id in hex,
//! its configured position and the measured distance, m), and optionally
//! `POS,<x>,<y>,<z>,<qf>`: the device's own position estimate and its quality factor
//! (0-100). [`parse_lec`] accepts exactly that, rejects everything else with a
//! [`LecError`] saying why, and never panics. A distance that is not a finite number is an
//! error for the whole line: a device that prints garbage in one field is not trusted for the
//! others.
//!
//! What the uwb-reader takes of a line is decided here too: [`sweep_of`], its ranges of the
//! launch file's anchors, in the order printed (their slots); [`SweepEpochs`], which epoch
//! that sweep is.

use uwbnav_types::MAX_ANCHORS;

/// One anchor group of a `lec` line.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LecAnchor {
    /// Anchor short id (printed in hex by the device).
    pub id: u32,
    /// Anchor position as configured in the device, m.
    pub position: [f64; 3],
    /// Measured distance, m.
    pub distance: f64,
}

/// The device's own position estimate (the optional `POS` group).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LecPosition {
    /// Position, m.
    pub position: [f64; 3],
    /// Quality factor, 0-100.
    pub quality: u8,
}

/// One parsed `lec` line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LecLine {
    anchors: [LecAnchor; MAX_ANCHORS],
    count: usize,
    /// The device's own position, if printed.
    pub position: Option<LecPosition>,
}

impl LecLine {
    /// The anchor groups, in the order printed.
    pub fn anchors(&self) -> &[LecAnchor] {
        &self.anchors[..self.count]
    }
}

/// Why a line was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LecError {
    /// The line does not start with `DIST`.
    #[error("not a DIST line")]
    NotDist,
    /// The anchor count is missing or not a number.
    #[error("bad anchor count")]
    BadCount,
    /// More anchor groups than [`MAX_ANCHORS`].
    #[error("more than {MAX_ANCHORS} anchors")]
    TooManyAnchors,
    /// An anchor group is cut short or its label is not `AN<i>`.
    #[error("anchor group {0} is malformed")]
    BadAnchor(usize),
    /// A number of anchor group `{0}` did not parse or is not finite.
    #[error("anchor group {0} has a bad number")]
    BadNumber(usize),
    /// The `POS` group is malformed.
    #[error("bad POS group")]
    BadPosition,
    /// Fields after the last group.
    #[error("trailing fields")]
    Trailing,
}

fn finite(s: Option<&str>) -> Option<f64> {
    let v: f64 = s?.trim().parse().ok()?;
    v.is_finite().then_some(v)
}

/// Parse one `lec` line (without its line end).
pub fn parse_lec(line: &str) -> Result<LecLine, LecError> {
    let mut f = line.trim().split(',');
    if f.next().map(str::trim) != Some("DIST") {
        return Err(LecError::NotDist);
    }
    let n: usize = f
        .next()
        .and_then(|s| s.trim().parse().ok())
        .ok_or(LecError::BadCount)?;
    if n > MAX_ANCHORS {
        return Err(LecError::TooManyAnchors);
    }
    let mut out = LecLine {
        anchors: [LecAnchor::default(); MAX_ANCHORS],
        count: n,
        position: None,
    };
    for i in 0..n {
        let label = f.next().map(str::trim).ok_or(LecError::BadAnchor(i))?;
        if label
            .strip_prefix("AN")
            .and_then(|d| d.parse::<usize>().ok())
            != Some(i)
        {
            return Err(LecError::BadAnchor(i));
        }
        let id = f
            .next()
            .and_then(|s| u32::from_str_radix(s.trim(), 16).ok())
            .ok_or(LecError::BadAnchor(i))?;
        let x = finite(f.next()).ok_or(LecError::BadNumber(i))?;
        let y = finite(f.next()).ok_or(LecError::BadNumber(i))?;
        let z = finite(f.next()).ok_or(LecError::BadNumber(i))?;
        let d = finite(f.next()).ok_or(LecError::BadNumber(i))?;
        out.anchors[i] = LecAnchor {
            id,
            position: [x, y, z],
            distance: d,
        };
    }
    match f.next().map(str::trim) {
        None => {}
        Some("POS") => {
            let x = finite(f.next()).ok_or(LecError::BadPosition)?;
            let y = finite(f.next()).ok_or(LecError::BadPosition)?;
            let z = finite(f.next()).ok_or(LecError::BadPosition)?;
            let q: u8 = f
                .next()
                .and_then(|s| s.trim().parse().ok())
                .filter(|q| *q <= 100)
                .ok_or(LecError::BadPosition)?;
            out.position = Some(LecPosition {
                position: [x, y, z],
                quality: q,
            });
        }
        Some(_) => return Err(LecError::Trailing),
    }
    if f.next().is_some() {
        return Err(LecError::Trailing);
    }
    Ok(out)
}

/// An anchor the launch file lists: its id (the device's short id) and its position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownAnchor {
    /// Short id.
    pub id: u32,
    /// Position, m (the launch file's, which wins over what the device reports).
    pub position: [f64; 3],
}

/// One range of a line as the reader publishes it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SweepRange {
    /// Anchor short id.
    pub anchor_id: u32,
    /// The anchor's position, m.
    pub position: [f64; 3],
    /// Measured distance, m.
    pub distance: f64,
}

/// The ranges of one `lec` line that the pipeline takes, in the order printed (their slots
/// in the sweep), and what was dropped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSweep {
    ranges: [SweepRange; MAX_ANCHORS],
    count: usize,
    /// Ranges of anchors the launch file does not list, dropped (policy `ignore`).
    pub unknown: usize,
    /// Ranges of an anchor already in the line, dropped.
    pub duplicate: usize,
}

impl LineSweep {
    /// The ranges taken; range `i` goes in slot `i` of a sweep of `len()`.
    pub fn ranges(&self) -> &[SweepRange] {
        &self.ranges[..self.count]
    }
}

/// The sweep of one line: every range of a listed anchor, at the launch file's position;
/// with `adopt_unknown`, also the ranges of other anchors, at the position the device
/// reports for them; otherwise those are counted in [`LineSweep::unknown`]. A second range
/// of the same anchor in one line is counted and dropped.
pub fn sweep_of(line: &LecLine, known: &[KnownAnchor], adopt_unknown: bool) -> LineSweep {
    let mut out = LineSweep {
        ranges: [SweepRange::default(); MAX_ANCHORS],
        count: 0,
        unknown: 0,
        duplicate: 0,
    };
    for a in line.anchors() {
        if out.ranges().iter().any(|r| r.anchor_id == a.id) {
            out.duplicate += 1;
            continue;
        }
        let position = match known.iter().find(|k| k.id == a.id) {
            Some(k) => k.position,
            None if adopt_unknown => a.position,
            None => {
                out.unknown += 1;
                continue;
            }
        };
        // a line holds at most MAX_ANCHORS groups, so this always fits
        if let Some(slot) = out.ranges.get_mut(out.count) {
            *slot = SweepRange {
                anchor_id: a.id,
                position,
                distance: a.distance,
            };
            out.count += 1;
        }
    }
    out
}

/// The epochs of a tag's sweeps: each line that brings at least one range is the next
/// epoch, numbered from 0 in the order the lines arrive and never reset (a reopened device
/// continues the count, so the estimator never sees an epoch twice); a line that brings no
/// range is no epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SweepEpochs {
    next: u64,
}

impl SweepEpochs {
    /// The epoch of `sweep`, none when it brings no range.
    pub fn number(&mut self, sweep: &LineSweep) -> Option<u64> {
        if sweep.ranges().is_empty() {
            return None;
        }
        let epoch = self.next;
        self.next += 1;
        Some(epoch)
    }
}

/// A line of the UART shell itself (its prompt, the echo of a command, a blank line), not
/// a malformed measurement.
pub fn is_shell_chatter(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with("dwm>") || t == "lec"
}

/// A `lec` line as the tag prints it, line end (CR LF) included: the anchor groups in order,
/// then the `POS` group when given. For the fakes of the tag (the hardware-in-the-loop robot,
/// the tests); [`parse_lec`] reads it back.
pub fn format_lec(anchors: &[LecAnchor], position: Option<LecPosition>) -> String {
    use std::fmt::Write;
    let mut s = format!("DIST,{}", anchors.len());
    for (i, a) in anchors.iter().enumerate() {
        let [x, y, z] = a.position;
        let _ = write!(
            s,
            ",AN{i},{:04X},{x:.2},{y:.2},{z:.2},{:.3}",
            a.id, a.distance
        );
    }
    if let Some(p) = position {
        let [x, y, z] = p.position;
        let _ = write!(s, ",POS,{x:.2},{y:.2},{z:.2},{}", p.quality);
    }
    s.push_str("\r\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_formatted_line_parses_back() {
        let anchors = [
            LecAnchor {
                id: 0x1C2B,
                position: [-3.0, -3.0, 0.0],
                distance: 4.2421,
            },
            LecAnchor {
                id: 0x0A3F,
                position: [3.0, 3.0, 1.5],
                distance: 0.5,
            },
        ];
        let pos = LecPosition {
            position: [0.25, -1.0, 0.0],
            quality: 80,
        };
        let line = format_lec(&anchors, Some(pos));
        assert!(line.ends_with("\r\n"));
        let parsed = parse_lec(line.trim_end()).expect("the tag's own format");
        assert_eq!(parsed.anchors().len(), 2);
        assert_eq!(parsed.anchors()[0].id, 0x1C2B);
        assert!((parsed.anchors()[0].distance - 4.242).abs() < 1e-12);
        assert_eq!(parsed.anchors()[1].position, [3.0, 3.0, 1.5]);
        assert_eq!(parsed.position, Some(pos));
    }
    use proptest::prelude::*;

    const LINE: &str = "DIST,4,AN0,1C2B,0.00,0.00,2.00,3.21,AN1,9A04,6.00,0.00,2.00,4.02,\
AN2,0A3F,6.00,6.00,2.00,5.10,AN3,D2E1,0.00,6.00,2.00,4.44,POS,2.31,2.05,0.00,87";

    #[test]
    fn parses_a_full_line() {
        let l = parse_lec(LINE).unwrap();
        assert_eq!(l.anchors().len(), 4);
        assert_eq!(l.anchors()[0].id, 0x1C2B);
        assert_eq!(l.anchors()[1].position, [6.0, 0.0, 2.0]);
        assert_eq!(l.anchors()[3].distance, 4.44);
        assert_eq!(l.position.unwrap().quality, 87);
    }

    #[test]
    fn parses_without_pos_and_with_spaces() {
        let l = parse_lec(" DIST, 1, AN0, 00FF, 1.5, -2.0, 0.0, 2.5 ").unwrap();
        assert_eq!(l.anchors()[0].id, 0xFF);
        assert!(l.position.is_none());
        assert_eq!(parse_lec("DIST,0").unwrap().anchors().len(), 0);
    }

    #[test]
    fn rejects_what_is_wrong() {
        use LecError::*;
        for (line, why) in [
            ("dwm> ", NotDist),
            ("DIST,x", BadCount),
            ("DIST,99", TooManyAnchors),
            ("DIST,2,AN0,1,0,0,0,1.0", BadAnchor(1)),
            ("DIST,1,AN1,1,0,0,0,1.0", BadAnchor(0)),
            ("DIST,1,AN0,zz,0,0,0,1.0", BadAnchor(0)),
            ("DIST,1,AN0,1,0,0,0,nan", BadNumber(0)),
            ("DIST,1,AN0,1,0,0,0,inf", BadNumber(0)),
            ("DIST,1,AN0,1,0,0,0,1.0,POS,1,2", BadPosition),
            ("DIST,1,AN0,1,0,0,0,1.0,POS,1,2,3,101", BadPosition),
            ("DIST,1,AN0,1,0,0,0,1.0,XYZ", Trailing),
            ("DIST,1,AN0,1,0,0,0,1.0,POS,1,2,3,4,5", Trailing),
        ] {
            assert_eq!(parse_lec(line), Err(why), "{line:?}");
        }
        // a line cut mid-way (the device was unplugged)
        assert!(parse_lec(&LINE[..60]).is_err());
    }

    #[test]
    fn a_line_becomes_a_sweep_of_the_known_anchors() {
        let known = [
            KnownAnchor {
                id: 0x1C2B,
                position: [0.5, 0.5, 2.0],
            },
            KnownAnchor {
                id: 0x0A3F,
                position: [6.0, 6.0, 2.0],
            },
            KnownAnchor {
                id: 0xD2E1,
                position: [0.0, 6.0, 2.0],
            },
        ];
        let l = parse_lec(LINE).unwrap();
        let s = sweep_of(&l, &known, false);
        let ids: Vec<u32> = s.ranges().iter().map(|r| r.anchor_id).collect();
        assert_eq!(ids, vec![0x1C2B, 0x0A3F, 0xD2E1], "in the order printed");
        assert_eq!(
            s.ranges()[0].position,
            [0.5, 0.5, 2.0],
            "the launch file's position"
        );
        assert_eq!(s.ranges()[2].distance, 4.44);
        assert_eq!((s.unknown, s.duplicate), (1, 0));
        let s = sweep_of(&l, &known, true);
        assert_eq!(s.ranges().len(), 4);
        assert_eq!(
            s.ranges()[1].position,
            [6.0, 0.0, 2.0],
            "the device's position"
        );
        let dup = parse_lec("DIST,2,AN0,1C2B,0,0,0,1.0,AN1,1C2B,0,0,0,2.0").unwrap();
        let s = sweep_of(&dup, &known, false);
        assert_eq!((s.ranges().len(), s.duplicate), (1, 1));
        assert!(is_shell_chatter("dwm> ") && is_shell_chatter("") && is_shell_chatter("dwm> lec"));
        assert!(!is_shell_chatter("DIST,1"));
    }

    #[test]
    fn every_line_with_a_range_is_the_next_epoch_and_one_without_is_none() {
        let known = [KnownAnchor {
            id: 0x1C2B,
            position: [0.5, 0.5, 2.0],
        }];
        let taken = sweep_of(
            &parse_lec("DIST,1,AN0,1C2B,0,0,0,1.0").unwrap(),
            &known,
            false,
        );
        let unlisted = sweep_of(
            &parse_lec("DIST,1,AN0,0A3F,0,0,0,1.0").unwrap(),
            &known,
            false,
        );
        let mut e = SweepEpochs::default();
        assert_eq!(e.number(&taken), Some(0));
        assert_eq!(e.number(&unlisted), None);
        assert_eq!(e.number(&taken), Some(1));
        assert_eq!(e.number(&taken), Some(2));
    }

    proptest! {
        #[test]
        fn never_panics(s in ".{0,300}") {
            let _ = parse_lec(&s);
        }
        #[test]
        fn never_panics_on_mutated_lines(cut in 0usize..200, junk in "[ -~]{0,8}") {
            let mut s = LINE.to_string();
            let at = cut.min(s.len());
            s.insert_str(at, &junk);
            if let Ok(l) = parse_lec(&s) {
                for a in l.anchors() {
                    prop_assert!(a.distance.is_finite());
                }
            }
        }
        #[test]
        fn round_trips_printed_lines(ds in prop::collection::vec(0.0f64..100.0, 0..16), ids in prop::collection::vec(0u32..0xFFFF, 16)) {
            let mut s = format!("DIST,{}", ds.len());
            for (i, d) in ds.iter().enumerate() {
                s.push_str(&format!(",AN{i},{:04X},1.00,2.00,0.50,{d:.3}", ids[i]));
            }
            let l = parse_lec(&s).unwrap();
            prop_assert_eq!(l.anchors().len(), ds.len());
            for (i, a) in l.anchors().iter().enumerate() {
                prop_assert_eq!(a.id, ids[i]);
                prop_assert!((a.distance - ds[i]).abs() < 1e-3);
            }
        }
    }
}
