//! Write a synthetic recording with every channel, for the Python reader check:
//!
//! ```text
//! cargo run --release -p uwbnav-system-tests --example synthetic_recording -- OUT.mcap [LAUNCH.toml] [SECONDS]
//! bash tests/check_recordings.sh OUT.mcap
//! ```
//!
//! Why: the recorder process is not there yet, and the Python check needs a file whose
//! known values (anchors, start pose, seqs) it can compare with the launch file.

use std::path::PathBuf;

use uwbnav_system_tests::recordings::{synthetic_samples, write_recording};
use uwbnav_types::LaunchFile;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1);
    let out = PathBuf::from(
        args.next()
            .ok_or("usage: synthetic_recording OUT.mcap [LAUNCH.toml] [SECONDS]")?,
    );
    let launch = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| uwbnav_system_tests::project_root().join("launch/paper-fig4.toml"));
    let seconds: f64 = match args.next() {
        Some(s) => s.to_string_lossy().parse()?,
        None => 3.0,
    };
    let text =
        std::fs::read_to_string(&launch).map_err(|e| format!("{}: {e}", launch.display()))?;
    let lf = LaunchFile::from_toml_str(&text, &launch.display().to_string())?;
    let samples = synthetic_samples(&lf, seconds);
    write_recording(&out, &text, lf.seed, &samples)?;
    println!("{}: {} samples", out.display(), samples.len());
    Ok(())
}
