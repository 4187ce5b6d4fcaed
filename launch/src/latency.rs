//! `uwbnav latency FILE.mcap`: the latency figures of a recorded run.
//!
//! Why from the exact samples and not from `sys/latency`: any recording (a recorder that
//! predates the latency channel, an imported one, a replay) carries the samples' monotonic
//! stamps, and [`uwbnav_recording::LatencyTracker`] is the same computation as the
//! launcher's summary and the recorder's, so the three agree by construction.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use serde::Serialize;
use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_recording::latency::{HOPS, histogram_ascii};
use uwbnav_recording::{LatencyRecord, LatencyReport, LatencyTracker, Percentiles, read_file};
use uwbnav_types::samples::{MAX_STREAMS, name_str};

/// Show a recording's end-to-end and per-hop latency, its histogram, and deadline misses.
///
/// End to end: from the acquisition of the newest range an estimate used to the publication
/// of the command planned from it, for every command planned from a normal estimate (not
/// holds, not deadline-triggered commands, not dead-reckoned or uwb-deadline estimates).
/// Hops: acquisition -> uwb/range (in the uwb reader), uwb/range -> estimate/pose,
/// estimate/pose -> planner/command. Percentiles p50, p90, p99, p99.9 and the maximum, in µs
/// (hdrhistogram, 3 significant digits), then an ASCII histogram of the end-to-end latency
/// on log-spaced bins. Deadline misses per `process:stream` come from the last health
/// sample of each process. Computed from the samples themselves, so any uwbnav recording
/// works; a truncated one is read up to where it stops (with a note). A damaged one (a chunk
/// whose CRC does not match, a record past its bounds) is refused, naming each damaged
/// record, unless --allow-damaged.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording.
    pub file: PathBuf,
    /// Print JSON (e2e_us, hops_us, deadline_misses, deadline_misses_total) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Compute the figures from every record of a damaged recording that checks instead of
    /// refusing it (with a note naming what was dropped).
    #[arg(long)]
    pub allow_damaged: bool,
}

/// The JSON output.
#[derive(Debug, Serialize)]
pub struct LatencyOutput {
    /// End to end, µs.
    pub e2e_us: Percentiles,
    /// Per hop, µs.
    pub hops_us: BTreeMap<String, Percentiles>,
    /// Deadline misses per "process:stream", from each process's last health sample.
    pub deadline_misses: BTreeMap<String, u64>,
    /// Their sum.
    pub deadline_misses_total: u64,
}

/// Latency records of samples in publish order.
pub fn records(samples: &[AnySample]) -> Vec<LatencyRecord> {
    let mut t = LatencyTracker::default();
    samples.iter().filter_map(|s| t.observe(s)).collect()
}

/// Deadline misses per "process:stream" from the last health sample of each process.
pub fn deadline_misses(samples: &[AnySample]) -> BTreeMap<String, u64> {
    let mut last = BTreeMap::new();
    for s in samples {
        if let AnySample::Health(h) = s {
            last.insert(name_str(&h.process), *h);
        }
    }
    let mut out = BTreeMap::new();
    for (name, h) in &last {
        for st in &h.streams[..(h.n_streams as usize).min(MAX_STREAMS)] {
            out.insert(
                format!("{name}:{}", name_str(&st.name)),
                st.missed_deadlines,
            );
        }
    }
    out
}

fn line(p: &Percentiles) -> String {
    if p.count == 0 {
        return "no values".into();
    }
    format!(
        "p50 {:.1} us  p90 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}  (n = {})",
        p.p50, p.p90, p.p99, p.p999, p.max, p.count
    )
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    let rec = read_file(&args.file)?;
    let accept = crate::damage::Accept {
        truncated: true,
        damaged: args.allow_damaged,
    };
    let doing = ("measure the latency of", "measuring the latency of");
    crate::damage::check(&rec, &args.file, "latency", doing, accept)?;
    let s = samples(&rec).with_context(|| format!("cannot decode {}", args.file.display()))?;
    let recs = records(&s);
    let report = LatencyReport::from_records(&recs);
    let misses = deadline_misses(&s);
    let total = misses.values().sum();
    if args.json {
        let out = LatencyOutput {
            e2e_us: report.e2e_us,
            hops_us: report.hops_us,
            deadline_misses: misses,
            deadline_misses_total: total,
        };
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    let commands = s
        .iter()
        .filter(|x| matches!(x, AnySample::Command(_)))
        .count();
    println!(
        "recording       {} ({} of {} commands counted)",
        args.file.display(),
        recs.len(),
        commands
    );
    println!("latency e2e     {}", line(&report.e2e_us));
    for k in HOPS {
        let p = report.hops_us.get(k).copied().unwrap_or_default();
        println!("  {k:<38} {}", line(&p));
    }
    if !recs.is_empty() {
        println!("e2e histogram");
        print!("{}", histogram_ascii(&recs, 50));
    }
    if misses.is_empty() {
        println!("deadline misses (no health samples in the recording)");
    } else {
        println!("deadline misses {total}");
        for (k, n) in &misses {
            println!("  {k:<38} {n}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
