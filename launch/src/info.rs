//! `uwbnav info FILE.mcap`: what a recording holds, and the integrity check a user runs.
//!
//! It reads the file with the checking reader ([`uwbnav_recording::reader`]): every chunk's
//! CRC, every record's bounds and layout, the data section's and the summary's CRC. Exit
//! code 0 when the file is complete and every check holds, 1 when it is damaged or truncated
//! (each damaged record named with its offset and what failed, the truncation with where it
//! stops; everything else is counted), 2 when it cannot be read at all.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use serde::Serialize;
use uwbnav_recording::{Damage, read_file};

/// Show a recording's topics, message counts, duration, metadata and whether it is complete
/// and intact: the integrity check of a recording.
///
/// Every chunk's CRC, every record's bounds and layout, and the data section's and the
/// summary's CRC are checked. A damaged record is named (its byte offset, what failed) and is
/// the only thing left out of the counts; a truncated file (a recorder that was killed, a
/// robot that lost power) is reported with the offset where it stops, everything before it
/// counted. `uwbnav recover` rebuilds an intact, indexed file from either.
///
/// Exit code: 0 when the file is complete and every check holds, 1 when it is damaged or
/// truncated, 2 when it cannot be read (not MCAP, no such file).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording.
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct TopicInfo {
    topic: String,
    schema: String,
    messages: usize,
    rate_hz: f64,
}

#[derive(Debug, Serialize)]
struct Info {
    file: String,
    bytes: u64,
    profile: String,
    library: String,
    /// Complete and every check holds.
    complete: bool,
    truncated_at: Option<u64>,
    truncation_reason: Option<String>,
    /// The damaged records, in file order.
    damage: Vec<Damage>,
    messages: usize,
    chunks: u64,
    duration_s: f64,
    topics: Vec<TopicInfo>,
    metadata: Vec<(String, std::collections::BTreeMap<String, String>)>,
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    let rec = read_file(&args.file)?;
    let bytes = std::fs::metadata(&args.file).map(|m| m.len()).unwrap_or(0);
    let (t0, t1) = rec.messages.iter().fold((u64::MAX, 0), |(a, b), m| {
        (a.min(m.log_time), b.max(m.log_time))
    });
    let duration_s = if rec.messages.is_empty() {
        0.0
    } else {
        (t1 - t0) as f64 * 1e-9
    };
    let topics = rec
        .channels
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let n = rec.messages.iter().filter(|m| m.channel == i).count();
            TopicInfo {
                topic: c.topic.clone(),
                schema: c.schema_name.clone(),
                messages: n,
                rate_hz: if duration_s > 0.0 {
                    n as f64 / duration_s
                } else {
                    0.0
                },
            }
        })
        .collect();
    let info = Info {
        file: args.file.display().to_string(),
        bytes,
        profile: rec.profile.clone(),
        library: rec.library.clone(),
        complete: rec.is_intact(),
        truncated_at: rec.truncation.as_ref().map(|t| t.offset),
        truncation_reason: rec.truncation.as_ref().map(|t| t.reason.clone()),
        damage: rec.damage.clone(),
        messages: rec.messages.len(),
        chunks: rec.chunks,
        duration_s,
        topics,
        metadata: rec.metadata.clone(),
    };
    // 1: the check failed (damaged or truncated), whatever else is printed
    let code = if rec.is_intact() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(code);
    }
    println!("file       {} ({} bytes)", info.file, info.bytes);
    println!("profile    {}   library {}", info.profile, info.library);
    if rec.is_intact() {
        println!(
            "state      complete, every check holds (chunk CRCs, record bounds, data and summary CRCs)"
        );
    }
    if !rec.damage.is_empty() {
        println!(
            "state      DAMAGED: {} damaged record{} (what is dropped is not in the counts \
             below; `uwbnav recover` rebuilds an intact file)",
            rec.damage.len(),
            if rec.damage.len() == 1 { "" } else { "s" }
        );
        for d in &rec.damage {
            println!("  damaged  {d}");
        }
    }
    if let Some(t) = &rec.truncation {
        println!(
            "state      TRUNCATED at byte {} of {}: {} (everything before is readable; \
             `uwbnav recover` rebuilds an indexed file)",
            t.offset, t.file_len, t.reason
        );
    }
    println!(
        "messages   {} in {} chunks over {:.3} s",
        info.messages, info.chunks, info.duration_s
    );
    println!("topics");
    for t in &info.topics {
        println!(
            "  {:<32} {:>8} msgs {:>9.2} Hz  {}",
            t.topic, t.messages, t.rate_hz, t.schema
        );
    }
    for (name, entries) in &info.metadata {
        println!("metadata   {name}");
        for (k, v) in entries {
            let first = v.lines().next().unwrap_or("");
            let more = if v.lines().count() > 1 {
                format!(" … ({} lines)", v.lines().count())
            } else {
                String::new()
            };
            println!("  {k:<16} {first}{more}");
        }
    }
    Ok(code)
}
