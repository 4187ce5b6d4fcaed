//! `uwbnav recover FILE.mcap -o OUT.mcap`: rebuild a readable, indexed recording from a
//! truncated one.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use uwbnav_recording::recover;

/// Rebuild a readable, indexed recording from a truncated or damaged one.
///
/// When a robot loses power or the recorder is killed, the file ends mid-chunk and has no
/// summary or index. Every complete chunk (the recorder closes one at least once a second)
/// is still readable: this writes them, with the metadata, into a new complete file and says
/// how much it kept. The input is never modified.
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
    let r = recover(&args.file, &args.output)?;
    let span = r.span_ns.map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9);
    if r.was_complete {
        println!(
            "{} was already complete: copied {} messages",
            args.file.display(),
            r.messages
        );
    } else {
        println!(
            "kept {} messages in {} complete chunks ({:.3} s of data): {} of {} bytes readable ({:.1} %)",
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
