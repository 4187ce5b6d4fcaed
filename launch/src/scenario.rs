//! Finding and loading launch files.
//!
//! Without a FILE argument every command uses the default mission, a 40 m hall crossed at
//! 1 m/s (about 30 s of robot time: long enough to watch, and to kill a process in the middle
//! of and see the pipeline recover; the paper's Fig. 4 run is over in 10 s): the file
//! `launch/hall-40m.toml` of the working directory when there is one (so an edited copy in
//! a checkout wins), otherwise the copy built into the binary.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use uwbnav_types::LaunchFile;

/// The default scenario's path relative to the project root.
pub const DEFAULT_SCENARIO: &str = "launch/hall-40m.toml";

/// The built-in copy of the default scenario.
const BUILTIN: &str = include_str!("../hall-40m.toml");

/// The path of the launch file the pipeline's processes read: `file`, or the default
/// scenario's file; when neither exists on disk (the built-in copy), it is written to
/// `scratch/launch.toml`. Absolute, so children started elsewhere find it.
pub fn file_for_children(file: Option<&Path>, scratch: &Path) -> Result<PathBuf> {
    let p = match file {
        Some(p) => p.to_path_buf(),
        None if Path::new(DEFAULT_SCENARIO).is_file() => PathBuf::from(DEFAULT_SCENARIO),
        None => {
            let p = scratch.join("launch.toml");
            uwbnav_node::domain::write_private(&p, BUILTIN.as_bytes())?;
            p
        }
    };
    std::path::absolute(&p).with_context(|| format!("cannot resolve {}", p.display()))
}

/// Load `file`, or the default scenario without one. Returns the launch file and the name
/// of where it came from.
pub fn load(file: Option<&Path>) -> Result<(LaunchFile, String)> {
    match file {
        Some(p) => Ok((LaunchFile::from_path(p)?, p.display().to_string())),
        None => {
            let local = PathBuf::from(DEFAULT_SCENARIO);
            if local.is_file() {
                Ok((LaunchFile::from_path(&local)?, DEFAULT_SCENARIO.to_string()))
            } else {
                let name = format!("<built-in {DEFAULT_SCENARIO}>");
                let mut lf = LaunchFile::from_toml_str(BUILTIN, &name)?;
                if lf.name.is_empty() {
                    lf.name = "hall-40m".into();
                }
                Ok((lf, name))
            }
        }
    }
}
