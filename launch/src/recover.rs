//! `uwbnav recover FILE.mcap -o OUT.mcap`: rebuild an intact, indexed recording from a
//! truncated or damaged one.
//!
//! The checking reader ([`uwbnav_recording::reader`]) does the work: it keeps every chunk
//! whose records match its CRC, before and after a damaged one (it finds the next chunk by the
//! summary's index, or by scanning for a chunk record whose fields agree and whose records
//! match its CRC), and everything before a truncation; this writes what it kept into a new
//! file and says what was dropped.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use uwbnav_node::domain::Existing;
use uwbnav_recording::{RecordingWriter, WriteError, recover_with};

/// Rebuild an intact, indexed recording from a truncated or damaged one.
///
/// When a robot loses power or the recorder is killed, the file ends mid-chunk and has no
/// summary or index; a disk or a copy can damage bytes anywhere. Every chunk whose records
/// match its CRC is still readable, before and after a damaged one (the recorder closes a
/// chunk at least once a second): this writes them, with the metadata, into a new complete
/// file, names each damaged record it dropped (its byte offset, what failed) and says how
/// much it kept. The input is never modified. Exit code 0 when the new file is written, 2 on
/// an error.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The damaged recording.
    pub file: PathBuf,
    /// Where to write the rebuilt recording.
    #[arg(short, long, value_name = "OUT.mcap")]
    pub output: PathBuf,
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    if args.output == args.file {
        bail!(
            "the output must be a new file, not the damaged input {}",
            args.file.display()
        );
    }
    // a recording of yours at the output is replaced; a link or another user's file refused
    let r = recover_with(&args.file, || {
        let file = uwbnav_node::domain::create_output(&args.output, Existing::ReplaceOurs)
            .map_err(|e| WriteError::Create {
                path: args.output.clone(),
                source: std::io::Error::other(format!("{e:#}")),
            })?;
        RecordingWriter::from_file(file, &args.output, "uwbnav recover")
    })?;
    let span = r.span_ns.map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9);
    if r.was_complete {
        println!(
            "{} was already complete and intact: copied {} messages",
            args.file.display(),
            r.messages
        );
    } else {
        for d in &r.damage {
            println!("damaged    {d}");
        }
        if let Some(t) = &r.truncation {
            println!(
                "truncated  at byte {} of {}: {}",
                t.offset, t.file_len, t.reason
            );
        }
        println!(
            "kept {} messages in {} chunks ({:.3} s of data): {} of {} bytes readable ({:.1} %)",
            r.messages,
            r.chunks,
            span,
            r.bytes_kept,
            r.file_len,
            100.0 * r.bytes_kept as f64 / r.file_len.max(1) as f64
        );
    }
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}
