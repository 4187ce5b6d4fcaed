//! The command line of a pipeline process: [`NodeArgs`], which every process takes, the flags
//! some processes add ([`NoFlags`], [`Lockstep`], [`EstopLatched`]), the `--resume` truth of
//! a restarted robot ([`ResumeTruth`]), and the checks of their values.
//!
//! Loading the arguments reads the launch file and resolves its device paths in the domain
//! ([`NodeArgs::load`]), so that every process sees the same file the same way.

use std::path::PathBuf;

use anyhow::{Result, bail};
use uwbnav_types::LaunchFile;

use crate::domain::{self, check_domain};

/// The command line every pipeline process takes.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// Launch file (TOML).
    #[arg(long, value_name = "FILE")]
    pub launch: PathBuf,
    /// Domain: the pipeline this process belongs to (letters, digits, `-`, `_`).
    #[arg(long, value_name = "NAME")]
    pub domain: String,
    /// Simulated time runs this many times faster than real time.
    #[arg(long, value_name = "K", default_value_t = 1.0)]
    pub time_scale: f64,
    /// Seed of the process's random stream (default: the launch file's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The first seq of this process's publisher on TOPIC (repeatable): a restarted process
    /// continues where its predecessor stopped (the launcher gives these).
    #[arg(long = "seq-start", value_name = "TOPIC=N", value_parser = parse_seq_start)]
    pub seq_start: Vec<(String, u64)>,
}

/// `TOPIC=N` of `--seq-start`.
fn parse_seq_start(s: &str) -> std::result::Result<(String, u64), String> {
    let (topic, n) = s
        .split_once('=')
        .ok_or_else(|| format!("expected TOPIC=N, got `{s}`"))?;
    let n = n
        .parse::<u64>()
        .map_err(|e| format!("bad seq `{n}` in `{s}`: {e}"))?;
    Ok((topic.to_string(), n))
}

impl NodeArgs {
    /// Load the launch file and check the arguments.
    pub fn load(&self) -> Result<LaunchFile> {
        check_domain(&self.domain)?;
        check_time_scale(self.time_scale)?;
        let mut lf = LaunchFile::from_path(&self.launch)?;
        resolve_devices(&mut lf, &self.domain)?;
        Ok(lf)
    }
}

/// Resolve `{run_dir}` in the launch file's device paths to the domain's private directory
/// ([`domain::scratch_dir`]), where a hardware-in-the-loop run's pseudo-terminals are.
pub fn resolve_devices(lf: &mut LaunchFile, domain: &str) -> Result<()> {
    if lf.uses_run_dir() {
        let dir = domain::scratch_dir(domain)?;
        lf.resolve_run_dir(&dir.display().to_string());
    }
    Ok(())
}

/// No command-line flags beyond [`NodeArgs`] (see [`run_process`]).
///
/// [`run_process`]: crate::run_process
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct NoFlags {}

/// `--lockstep`, the flag of the processes that act on deadlines (see [`run_process`]).
///
/// [`run_process`]: crate::run_process
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct Lockstep {
    /// Lockstep replay: ignore the wall-clock deadlines of the inputs and act on the
    /// replayer's DEADLINE control samples instead.
    #[arg(long)]
    pub lockstep: bool,
}

/// `--estop-latched`, the flag of the processes that hold the robot on an emergency stop.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct EstopLatched {
    /// Start with the emergency stop engaged (a restart during a stop: the launcher knows).
    #[arg(long)]
    pub estop_latched: bool,
}

/// The time scale must be a finite number in [`MIN_TIME_SCALE`, `MAX_TIME_SCALE`].
pub fn check_time_scale(k: f64) -> Result<()> {
    if !(k.is_finite() && (MIN_TIME_SCALE..=MAX_TIME_SCALE).contains(&k)) {
        bail!(
            "bad --time-scale {k}: expected a number in [{MIN_TIME_SCALE}, {MAX_TIME_SCALE}] \
             (slower than {MIN_TIME_SCALE} the simulator's 5 ms step takes longer than the \
             launcher waits for ground truth)"
        );
    }
    Ok(())
}

/// The slowest time scale: one 5 ms simulator step in 0.5 s of real time, well inside the
/// 10 s the launcher waits for ground truth before it declares a run stuck.
pub const MIN_TIME_SCALE: f64 = 0.01;
/// The fastest time scale.
pub const MAX_TIME_SCALE: f64 = 1000.0;

/// The truth a restarted robot (robot-sim, fake-robot) resumes from: the launcher passes
/// the last `sim/truth` sample it saw as `--resume T_NS,X,Y,THETA`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResumeTruth {
    /// Pipeline time of the truth, ns.
    pub t_ns: i64,
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Heading, rad.
    pub theta: f64,
}

impl std::str::FromStr for ResumeTruth {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> Result<Self> {
        let bad = || anyhow::anyhow!("bad --resume `{s}`: expected T_NS,X,Y,THETA");
        let f: Vec<&str> = s.split(',').map(str::trim).collect();
        let [t, x, y, theta] = f[..] else {
            return Err(bad());
        };
        let t_ns: i64 = t.parse().map_err(|_| bad())?;
        let v = |x: &str| {
            x.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(bad)
        };
        if t_ns < 0 {
            return Err(bad());
        }
        Ok(ResumeTruth {
            t_ns,
            x: v(x)?,
            y: v(y)?,
            theta: v(theta)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resume_truth_is_four_finite_fields_with_a_time_that_is_not_negative() {
        let r: ResumeTruth = "1500000000, -2.5,3,0.25".parse().unwrap();
        assert_eq!(
            r,
            ResumeTruth {
                t_ns: 1_500_000_000,
                x: -2.5,
                y: 3.0,
                theta: 0.25
            }
        );
        for bad in [
            "",
            "1,2,3",
            "1,2,3,4,5",
            "-1,0,0,0",
            "1,NaN,0,0",
            "1,x,0,0",
            "1.5,0,0,0",
        ] {
            let e = bad.parse::<ResumeTruth>().unwrap_err().to_string();
            assert!(e.contains("T_NS,X,Y,THETA"), "{bad}: {e}");
        }
    }
}
