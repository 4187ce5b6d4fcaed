//! `uwbnav info FILE.mcap`: what a recording holds.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use serde::Serialize;
use uwbnav_recording::read_file;

/// Show a recording's topics, message counts, duration, metadata and whether it is complete.
///
/// A truncated file (a recorder that was killed, a robot that lost power) is reported with
/// the offset where it stops; everything before that is counted. `uwbnav recover` rebuilds
/// an indexed file from it.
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
    complete: bool,
    truncated_at: Option<u64>,
    truncation_reason: Option<String>,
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
        complete: rec.truncation.is_none(),
        truncated_at: rec.truncation.as_ref().map(|t| t.offset),
        truncation_reason: rec.truncation.as_ref().map(|t| t.reason.clone()),
        messages: rec.messages.len(),
        chunks: rec.chunks,
        duration_s,
        topics,
        metadata: rec.metadata.clone(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("file       {} ({} bytes)", info.file, info.bytes);
    println!("profile    {}   library {}", info.profile, info.library);
    match &rec.truncation {
        None => println!("state      complete"),
        Some(t) => println!(
            "state      TRUNCATED at byte {} of {}: {} (everything before is readable; \
             `uwbnav recover` rebuilds an indexed file)",
            t.offset, t.file_len, t.reason
        ),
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
    Ok(ExitCode::SUCCESS)
}
