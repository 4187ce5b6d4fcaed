//! `uwbnav fig4-headings`: the final headings of the paper's Fig. 4, TM against GM, from
//! fixed-length runs.
//!
//! The paper's Fig. 4 shows TM and GM paths that end with headings 0.7 and -2.79 rad. With a
//! goal stop, both runs end as soon as they reach the goal, so their final headings are those
//! of two nearly equal paths. Run for a fixed number of steps (`planner.stop_at_goal = false`)
//! the robot circles around the equilibrium at the end, and the final headings can differ a
//! lot although the paths agree up to the goal: this command shows both figures side by side.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Result, bail};
use nalgebra::Vector2;
use serde::Serialize;
use uwbnav_types::{LaunchFile, Potential, TmRangeVariance};

/// Final headings of TM and GM runs of a fixed length, and the distance between their paths.
///
/// Both runs use the launch file with `planner.stop_at_goal = false` (so each runs
/// `planner.max_steps` steps whatever its distance to the goal), the same seed and so the same
/// noise. Printed: each run's final pose and the step it first came within `goal.tolerance`
/// of the goal; the largest distance between the two paths step by step up to the first of
/// those steps, and over the whole run; and the difference of the final headings.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Launch file (TOML). Default: launch/paper-fig4.toml.
    pub file: Option<PathBuf>,
    /// Seed of the runs' random streams (default: the launch file's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Steps of each run (default: the launch file's `planner.max_steps`).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100_000_000))]
    pub steps: Option<u32>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// One fixed-length run.
#[derive(Debug, Clone, Serialize)]
pub struct HeadingRun {
    /// `tm` or `gm`.
    pub potential: String,
    /// Steps run.
    pub steps: u32,
    /// True final pose `[x, y, θ]`, m and rad (θ in (-π, π]).
    pub final_pose: [f64; 3],
    /// The first step at which the truth was within `goal.tolerance` of the goal.
    pub goal_step: Option<u32>,
    /// True distance from the goal at the end, m.
    pub final_error_m: f64,
}

/// What the command reports.
#[derive(Debug, Clone, Serialize)]
pub struct Headings {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// TM, then GM.
    pub runs: [HeadingRun; 2],
    /// Largest distance between the two true paths at the same step, up to the first step at
    /// which either came within the goal tolerance (the whole run if neither did), m.
    pub path_distance_to_goal_m: f64,
    /// The same over the whole run, m.
    pub path_distance_m: f64,
    /// GM's final heading minus TM's, wrapped to (-π, π], rad.
    pub final_heading_difference_rad: f64,
}

/// The truth at every step of one fixed-length run of `lf` with potential `pot`.
fn fixed_length_run(lf: &LaunchFile, pot: Potential, seed: u64) -> (HeadingRun, Vec<Vector2<f64>>) {
    let mut lf = lf.clone();
    lf.planner.potential = pot;
    lf.planner.stop_at_goal = false;
    if pot != Potential::Tm {
        // σρ² in TM means nothing to another potential
        lf.planner.tm_range_variance = TmRangeVariance::Dropped;
    }
    let goal = Vector2::new(lf.goal.x, lf.goal.y);
    let mut path = Vec::new();
    let mut goal_step = None;
    let last = robot_sim::run(&lf, seed, 0, |r| {
        let p = Vector2::new(r.truth.x, r.truth.y);
        if goal_step.is_none() && (p - goal).norm() <= lf.goal.tolerance {
            goal_step = Some(r.k);
        }
        path.push(p);
    });
    let end = Vector2::new(last.truth.x, last.truth.y);
    (
        HeadingRun {
            potential: pot.name().to_string(),
            steps: last.k,
            final_pose: [end.x, end.y, unicycle::wrap_angle(last.truth.theta)],
            goal_step,
            final_error_m: (end - goal).norm(),
        },
        path,
    )
}

/// Largest distance between two paths at the same step over their first `n` steps.
fn stepwise_distance(a: &[Vector2<f64>], b: &[Vector2<f64>], n: usize) -> f64 {
    a.iter()
        .zip(b)
        .take(n)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

/// TM and GM runs of `lf` of a fixed length.
pub fn headings(lf: &LaunchFile, seed: u64) -> Headings {
    let (tm, tm_path) = fixed_length_run(lf, Potential::Tm, seed);
    let (gm, gm_path) = fixed_length_run(lf, Potential::Gm, seed);
    let to_goal = match (tm.goal_step, gm.goal_step) {
        (Some(a), Some(b)) => a.min(b),
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => u32::MAX,
    };
    let n = (to_goal as usize).saturating_add(1);
    Headings {
        scenario: lf.name.clone(),
        seed,
        path_distance_to_goal_m: stepwise_distance(&tm_path, &gm_path, n),
        path_distance_m: stepwise_distance(&tm_path, &gm_path, usize::MAX),
        final_heading_difference_rad: unicycle::wrap_angle(gm.final_pose[2] - tm.final_pose[2]),
        runs: [tm, gm],
    }
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    let file = args
        .file
        .unwrap_or_else(|| PathBuf::from("launch/paper-fig4.toml"));
    if !Path::new(&file).is_file() {
        bail!("{}: no such launch file", file.display());
    }
    let mut lf = LaunchFile::from_path(&file)?;
    if let Some(n) = args.steps {
        lf.planner.max_steps = n;
    }
    let seed = args.seed.unwrap_or(lf.seed);
    let h = headings(&lf, seed);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&h)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "scenario   {} ({}), seed {seed}, {} steps each, no goal stop",
        h.scenario,
        file.display(),
        lf.planner.max_steps
    );
    for r in &h.runs {
        println!(
            "{:<3}        final heading {:+.2} rad at ({:.3}, {:.3}), {:.3} m from the goal; \
             within the goal tolerance from step {}",
            r.potential.to_uppercase(),
            r.final_pose[2],
            r.final_pose[0],
            r.final_pose[1],
            r.final_error_m,
            r.goal_step.map_or("(never)".to_string(), |k| k.to_string())
        );
    }
    println!(
        "paths      {:.4} m apart at most up to the goal, {:.4} m over the whole run",
        h.path_distance_to_goal_m, h.path_distance_m
    );
    println!(
        "headings   GM - TM = {:+.2} rad at the end",
        h.final_heading_difference_rad
    );
    Ok(ExitCode::SUCCESS)
}
