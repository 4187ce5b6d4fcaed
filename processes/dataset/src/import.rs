//! A dataset as the samples of a uwbnav recording (`uwbnav import`), pure: the shell writes
//! them to MCAP.
//!
//! - `uwb/range`: the ranges are assembled into sweeps with [`SweepAssembler`], exactly as
//!   `uwbnav evaluate` of the dataset does; sweep `k` is epoch `k`, its ranges take slots
//!   `0..len` in time order and `epoch_ns` is the time of the range that closed it. A range
//!   of an anchor that ranged again before its sweep closed is superseded (the sweep keeps the
//!   latest) and is not imported; neither are the ranges after the last closed sweep. Both are
//!   counted. A range without a variance gets `range_std²`.
//! - `odom/wheel`: the odometry (a twist held until the next sample) over the intervals between
//!   its samples, cut at every epoch so that each epoch's odometry is exact; from the first
//!   epoch on (the first sample has `dt = 0`, as in a launch). Without odometry there is no
//!   `odom/wheel` at all, and the launch file says `odometry = "none"` in `[estimator]`: the
//!   estimators then run on ranges alone (the EKF with its constant-velocity model), and an
//!   epoch does not wait for odometry. (Zero twists would tell the filters that the robot
//!   stands still.)
//! - `sim/truth`: every ground-truth pose; without a heading, the direction of travel (held
//!   while the robot stands, 0 before it first moves), `v` and `ω` from the differences.
//!
//! Stamps are the dataset's times in ns; `origin_mono_ns` and `publish_mono_ns` are the same
//! times shifted to start at 1 s (odometry, ranges and truth of one instant in that order),
//! so replay at `--rate 1` keeps the recorded spacing. The launch file the recording carries
//! describes the anchors, the rates (median range spacing as the slot, median sweep as Ts),
//! the noise and the estimator, so that `uwbnav replay` can run the estimator and planner.

use std::fmt::Write as _;

use uwbnav_types::samples::{GroundTruth, Header, UwbRange, WheelOdometry};
use uwbnav_types::{LaunchFile, s_to_ns as ns};

use crate::sweep::{SweepAssembler, mean_twist};
use crate::{Dataset, ParseError};

/// How to import.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// Scenario name of the launch file.
    pub name: String,
    /// What the data is and where it comes from (a comment and the description).
    pub description: String,
    /// Comment lines for the launch file's head (the data's attribution and licence).
    pub attribution: Vec<String>,
    /// σ of ranges without a variance, m; also `noise.range_std`.
    pub range_std: f64,
    /// σv of the odometry, m/s.
    pub v_std: f64,
    /// σω of the odometry, rad/s.
    pub omega_std: f64,
    /// An incomplete sweep is closed after this long, s.
    pub sweep_timeout: f64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            name: "imported".into(),
            description: "imported by uwbnav import".into(),
            attribution: Vec::new(),
            range_std: 0.1,
            v_std: 0.05,
            omega_std: 0.05,
            sweep_timeout: 2.0,
        }
    }
}

/// What an import produced.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The launch file's text.
    pub launch_text: String,
    /// The launch file.
    pub launch: LaunchFile,
    /// Ranges, in time order.
    pub ranges: Vec<UwbRange>,
    /// Odometry, in time order.
    pub odometry: Vec<WheelOdometry>,
    /// Ground truth, in time order.
    pub truth: Vec<GroundTruth>,
    /// Sweeps (epochs).
    pub epochs: u64,
    /// Ranges superseded within their sweep (not imported).
    pub superseded: usize,
    /// Ranges after the last closed sweep (not imported).
    pub trailing: usize,
    /// The dataset had no odometry: none is imported (`estimator.odometry = "none"`).
    pub no_odometry: bool,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// Import a dataset (see the module documentation).
pub fn import(ds: &Dataset, opt: &ImportOptions) -> Result<Imported, ParseError> {
    let err = |message: String| ParseError::new(&opt.name, 0, message);
    if !(opt.range_std.is_finite() && opt.range_std > 0.0) {
        return Err(err(format!("range std must be > 0, got {}", opt.range_std)));
    }
    let t_first = ds
        .ranges
        .iter()
        .map(|r| r.t)
        .chain(ds.odometry.iter().map(|o| o.t))
        .chain(ds.truth.iter().map(|p| p.t))
        .fold(f64::INFINITY, f64::min);
    let base = ns(t_first);
    let mono = |t_ns: i64, order: i64| (t_ns - base + 1_000_000_000 + order).max(0) as u64;
    let header = |seq: u64, t_ns: i64, order: i64| Header {
        seq,
        stamp_ns: t_ns,
        origin_mono_ns: mono(t_ns, order),
        publish_mono_ns: mono(t_ns, order),
        cause_seq: 0,
    };

    // sweeps
    let mut asm = SweepAssembler::of_dataset(ds, opt.sweep_timeout);
    let default_var = opt.range_std * opt.range_std;
    let mut pending: Vec<(usize, usize)> = Vec::new(); // (range index, anchor index)
    let mut sweeps: Vec<(f64, Vec<usize>)> = Vec::new();
    let mut superseded = 0;
    for (k, r) in ds.ranges.iter().enumerate() {
        let Some(ai) = ds.anchor_index(r.anchor) else {
            continue;
        };
        pending.push((k, ai));
        let var = r.variance.unwrap_or(default_var);
        if asm.push(ai, r.t, r.range, var).is_some() {
            // the latest range of each anchor, in time order
            let mut members: Vec<usize> = Vec::new();
            for (i, &(k, ai)) in pending.iter().enumerate() {
                if pending[i + 1..].iter().any(|&(_, aj)| aj == ai) {
                    superseded += 1;
                } else {
                    members.push(k);
                }
            }
            sweeps.push((r.t, members));
            pending.clear();
        }
    }
    let trailing = pending.len();
    let mut ranges = Vec::new();
    let mut seq = 0u64;
    for (epoch, (t_epoch, members)) in sweeps.iter().enumerate() {
        for (slot, &k) in members.iter().enumerate() {
            let r = ds.ranges[k];
            let Some(a) = ds.anchor(r.anchor) else {
                continue;
            };
            ranges.push(UwbRange {
                header: header(seq, ns(r.t), 1),
                anchor_id: r.anchor,
                quality: 0,
                anchor: a.position,
                range: r.range,
                variance: r.variance.unwrap_or(default_var),
                epoch_ns: ns(*t_epoch),
                epoch: epoch as u64,
                slot: slot as u32,
                sweep_len: members.len() as u32,
            });
            seq += 1;
        }
    }
    if sweeps.is_empty() {
        return Err(err(
            "no complete sweep: every anchor must range at least once (or three within the \
             sweep timeout)"
                .into(),
        ));
    }

    // odometry, cut at the epochs
    let epoch_times: Vec<i64> = sweeps.iter().map(|(t, _)| ns(*t)).collect();
    let first_epoch = epoch_times[0];
    let mut cuts: Vec<i64> = epoch_times.clone();
    cuts.extend(
        ds.odometry
            .iter()
            .map(|o| ns(o.t))
            .filter(|t| *t > first_epoch),
    );
    cuts.sort_unstable();
    cuts.dedup();
    let mut odometry = Vec::with_capacity(cuts.len());
    let mut prev: Option<i64> = None;
    if ds.odometry.is_empty() {
        cuts.clear();
    }
    for (k, &t) in cuts.iter().enumerate() {
        let (v, omega, dt) = match prev {
            None => (0.0, 0.0, 0.0),
            Some(p) => {
                let tw = mean_twist(&ds.odometry, p as f64 * 1e-9, t as f64 * 1e-9);
                (tw.v, tw.omega, (t - p) as f64 * 1e-9)
            }
        };
        odometry.push(WheelOdometry {
            header: header(k as u64, t, 0),
            v: if v.is_finite() { v } else { 0.0 },
            omega: if omega.is_finite() { omega } else { 0.0 },
            dt,
        });
        prev = Some(t);
    }

    // truth
    let mut truth = Vec::with_capacity(ds.truth.len());
    let mut heading = 0.0;
    let mut last: Option<(i64, f64, f64, f64)> = None;
    for (k, p) in ds.truth.iter().enumerate() {
        let t = ns(p.t);
        let (mut v, mut omega, mut dt) = (0.0, 0.0, 0.0);
        if let Some((t0, x0, y0, th0)) = last {
            dt = (t - t0) as f64 * 1e-9;
            let d = (p.x - x0).hypot(p.y - y0);
            if p.theta.is_none() && d > 1e-3 {
                heading = (p.y - y0).atan2(p.x - x0);
            }
            if dt > 0.0 {
                v = d / dt;
                let th = p.theta.unwrap_or(heading);
                omega = unicycle::wrap_angle(th - th0) / dt;
            }
        }
        let theta = p.theta.unwrap_or(heading);
        truth.push(GroundTruth {
            header: header(k as u64, t, 2),
            x: p.x,
            y: p.y,
            theta,
            v,
            omega,
            dt,
        });
        last = Some((t, p.x, p.y, theta));
    }

    let launch_text = launch_text(ds, opt, &ranges, &sweeps);
    let launch = LaunchFile::from_toml_str(&launch_text, &format!("{} (imported)", opt.name))
        .map_err(|e| {
            err(format!(
                "the launch file made for the recording is invalid: {e}"
            ))
        })?;
    Ok(Imported {
        launch_text,
        launch,
        ranges,
        no_odometry: ds.odometry.is_empty(),
        odometry,
        truth,
        epochs: sweeps.len() as u64,
        superseded,
        trailing,
    })
}

/// The launch file of an imported recording.
fn launch_text(
    ds: &Dataset,
    opt: &ImportOptions,
    ranges: &[UwbRange],
    sweeps: &[(f64, Vec<usize>)],
) -> String {
    let m = ds.anchors.len();
    let spacing = median(
        ranges
            .windows(2)
            .map(|w| (w[1].header.stamp_ns - w[0].header.stamp_ns) as f64 * 1e-9)
            .collect(),
    )
    .unwrap_or(0.025);
    let ms = |s: f64| (s * 1000.0).round().max(1.0) / 1000.0;
    let slot = ms(spacing);
    let sweep = median(sweeps.windows(2).map(|w| w[1].0 - w[0].0).collect()).unwrap_or(0.1);
    let ts = ((sweep.max(slot * m as f64) * 1000.0).ceil() / 1000.0).max(slot * m as f64);
    let gamma_min = 0.01f64.min(0.5 * ts);
    let centroid = (
        ds.anchors.iter().map(|a| a.position[0]).sum::<f64>() / m.max(1) as f64,
        ds.anchors.iter().map(|a| a.position[1]).sum::<f64>() / m.max(1) as f64,
    );
    let start = ds.truth.first().map_or(centroid, |p| (p.x, p.y));
    let goal = ds.truth.last().map_or(centroid, |p| (p.x, p.y));
    let mut s = String::new();
    let _ = writeln!(s, "# {}", opt.description);
    for a in &opt.attribution {
        let _ = writeln!(s, "# {a}");
    }
    let _ = writeln!(
        s,
        "# Written by uwbnav import: the anchors of the data, its rates (slot: the median \
         spacing of the ranges; ts: the median sweep), start and goal at the first and last \
         ground truth."
    );
    let _ = writeln!(s, "name = {:?}", opt.name);
    let _ = writeln!(s, "description = {:?}", opt.description);
    let _ = writeln!(s, "anchors = [");
    for a in &ds.anchors {
        let _ = writeln!(
            s,
            "  {{ id = {}, x = {:?}, y = {:?}, z = {:?} }},",
            a.id, a.position[0], a.position[1], a.position[2]
        );
    }
    let _ = writeln!(s, "]");
    let _ = writeln!(
        s,
        "start = {{ x = {:?}, y = {:?}, theta = 0.0 }}",
        start.0, start.1
    );
    let _ = writeln!(
        s,
        "goal = {{ x = {:?}, y = {:?}, tolerance = 0.3 }}",
        goal.0, goal.1
    );
    let _ = writeln!(
        s,
        "[noise]\nrange_std = {:?}\nv_std = {:?}\nomega_std = {:?}",
        opt.range_std, opt.v_std, opt.omega_std
    );
    let _ = writeln!(
        s,
        "[rates]\nts = {ts:?}\nuwb_slot = {slot:?}\nranging = \"tdma\""
    );
    let _ = writeln!(s, "[planner]\ngamma_min = {gamma_min:?}");
    let _ = writeln!(s, "[estimator]\nkind = \"obf\"\nalign_tdma = true");
    if ds.odometry.is_empty() {
        let _ = writeln!(
            s,
            "# the data has no odometry: the estimators run on ranges alone\nodometry = \"none\""
        );
    }
    let _ = writeln!(s, "[pipeline]\nsim_step = 0.001");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Anchor, TimedOdometry, TimedPose, TimedRange};

    fn ds() -> Dataset {
        let mut ds = Dataset::default();
        for (i, (x, y)) in [(0.0, 0.0), (6.0, 0.0), (6.0, 6.0), (0.0, 6.0)]
            .into_iter()
            .enumerate()
        {
            ds.anchors.push(Anchor {
                id: 10 + i as u32,
                position: [x, y, 0.0],
            });
        }
        // round robin every 0.1 s, with anchor 11 ranging twice in the second sweep
        let order = [10, 11, 12, 13, 10, 11, 11, 12, 13, 10];
        for (k, id) in order.into_iter().enumerate() {
            ds.ranges.push(TimedRange {
                t: 0.1 * k as f64,
                anchor: id,
                range: 3.0,
                variance: (k != 2).then_some(0.01),
            });
            ds.odometry.push(TimedOdometry {
                t: 0.1 * k as f64 + 0.05,
                v: k as f64,
                omega: 0.0,
            });
            ds.truth.push(TimedPose {
                t: 0.1 * k as f64,
                x: 1.0 + 0.1 * k as f64,
                y: 2.0,
                theta: None,
            });
        }
        ds
    }

    #[test]
    fn sweeps_become_epochs_with_slots_and_the_rest_is_counted() {
        let im = import(&ds(), &ImportOptions::default()).unwrap();
        assert_eq!(im.epochs, 2);
        assert_eq!((im.superseded, im.trailing), (1, 1));
        let e: Vec<(u64, u32, u32, u32)> = im
            .ranges
            .iter()
            .map(|r| (r.epoch, r.slot, r.sweep_len, r.anchor_id))
            .collect();
        assert_eq!(
            e,
            vec![
                (0, 0, 4, 10),
                (0, 1, 4, 11),
                (0, 2, 4, 12),
                (0, 3, 4, 13),
                (1, 0, 4, 10),
                (1, 1, 4, 11),
                (1, 2, 4, 12),
                (1, 3, 4, 13),
            ]
        );
        assert_eq!(
            im.ranges[5].header.stamp_ns, 600_000_000,
            "the later range of 11"
        );
        assert_eq!(im.ranges[3].epoch_ns, 300_000_000);
        assert_eq!(
            im.ranges[2].variance,
            0.1 * 0.1,
            "range_std² without a variance"
        );
        assert!(
            im.ranges
                .windows(2)
                .all(|w| w[0].header.seq + 1 == w[1].header.seq)
        );
        assert_eq!(im.launch.anchors.len(), 4);
        assert!((im.launch.rates.uwb_slot - 0.1).abs() < 1e-12);
    }

    #[test]
    fn odometry_is_cut_at_the_epochs_and_exact_over_each() {
        let d = ds();
        let im = import(&d, &ImportOptions::default()).unwrap();
        let o = &im.odometry;
        assert_eq!(o[0].header.stamp_ns, 300_000_000);
        assert_eq!(o[0].dt, 0.0);
        // the odometry between the two epochs (0.3 s and 0.8 s) integrates to the held twist
        let between: f64 = o
            .iter()
            .filter(|s| s.header.stamp_ns > 300_000_000 && s.header.stamp_ns <= 800_000_000)
            .map(|s| s.v * s.dt)
            .sum();
        let want = mean_twist(&d.odometry, 0.3, 0.8).v * 0.5;
        assert!((between - want).abs() < 1e-9, "{between} vs {want}");
        assert!(
            o.windows(2)
                .all(|w| w[0].header.stamp_ns < w[1].header.stamp_ns)
        );
        assert!(o.iter().all(|s| s.v.is_finite() && s.dt >= 0.0));
    }

    #[test]
    fn truth_gets_the_direction_of_travel_and_the_publication_order_is_fixed() {
        let im = import(&ds(), &ImportOptions::default()).unwrap();
        assert_eq!(im.truth.len(), 10);
        assert_eq!(im.truth[0].theta, 0.0);
        assert!(im.truth[3].theta.abs() < 1e-12 && (im.truth[3].v - 1.0).abs() < 1e-9);
        // at one instant: odometry, then the range, then the truth
        let (o, r) = (&im.odometry[0], &im.ranges[3]);
        assert_eq!(o.header.stamp_ns, r.header.stamp_ns);
        assert!(o.header.publish_mono_ns < r.header.publish_mono_ns);
        assert!(r.header.publish_mono_ns < im.truth[3].header.publish_mono_ns);
        assert_eq!(im.truth[0].header.publish_mono_ns, 1_000_000_002);
    }

    #[test]
    fn without_odometry_none_is_imported_and_the_launch_file_says_so() {
        let mut d = ds();
        d.odometry.clear();
        let im = import(&d, &ImportOptions::default()).unwrap();
        assert!(im.no_odometry);
        assert!(im.odometry.is_empty());
        assert!(!im.launch.uses_odometry(), "{}", im.launch_text);
        assert!(im.launch_text.contains("odometry = \"none\""));
        // with odometry the launch file keeps the default
        let im = import(&ds(), &ImportOptions::default()).unwrap();
        assert!(im.launch.uses_odometry() && !im.odometry.is_empty());
    }
}
