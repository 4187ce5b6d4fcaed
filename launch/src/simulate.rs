//! `uwbnav simulate`: one closed-loop run in process (no IPC), the quickest way to see what a
//! launch file does.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use robot_sim::{RunSummary, StepRecord, run_summary};
use serde::Serialize;
use uwbnav_types::samples::{Header, PlannerCommand, command_trigger};
use uwbnav_types::{EstimatorKind, Potential};

use crate::holds::{HoldCount, holds_of, print_holds};
use crate::scenario;

/// What `--json` and `--summary-json` write: the run's summary and its holds.
#[derive(Debug, Serialize)]
struct Summary {
    #[serde(flatten)]
    run: RunSummary,
    /// The planner's holds per reason, as `uwbnav launch` reports them.
    holds: std::collections::BTreeMap<String, HoldCount>,
}

/// The command of a step as the planner process publishes it.
fn command_sample(r: &StepRecord) -> PlannerCommand {
    let header = Header {
        seq: r.k.into(),
        stamp_ns: uwbnav_types::s_to_ns(r.t),
        ..Header::default()
    };
    apf_planner::wire::sample_of(&r.command, header, r.hold, command_trigger::ESTIMATE)
}

/// Run one closed-loop simulation of a launch file in process.
///
/// Truth, simulated sensors, estimator and planner run in one loop at the launch file's
/// period Ts, with the pipeline's rules: the estimates flagged as the estimator process
/// flags them, and the planner holding the robot as the planner process does (a degraded
/// streak, the fence, an implausible estimate). The summary gives whether the goal was
/// reached, the steps taken, the final distance to the goal, the position and heading RMSE
/// against truth, the largest position standard deviation along the path and the holds per
/// reason (as `uwbnav launch` counts them). The same seed always gives the same run.
///
/// Exit code: 0 when the goal was reached, 1 when the run ended at its step limit,
/// 2 on an error (a bad launch file, an unwritable output).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Launch file (TOML). Default: launch/hall-40m.toml, or the built-in copy of it.
    pub file: Option<PathBuf>,
    /// Seed of the run's random streams (default: the launch file's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write the summary as JSON to this file.
    #[arg(long, value_name = "PATH")]
    pub summary_json: Option<PathBuf>,
    /// Override the uncertainty potential: tm, gm, trace or none.
    #[arg(long, value_parser = parse_potential)]
    pub potential: Option<Potential>,
    /// Override the estimator: obf or ekf.
    #[arg(long, value_parser = parse_estimator)]
    pub estimator: Option<EstimatorKind>,
    /// Write every step (truth, estimate with Γ, command, potentials) as CSV to this file.
    #[arg(long, value_name = "PATH")]
    pub trajectory: Option<PathBuf>,
    /// Print only the JSON summary on standard output.
    #[arg(long)]
    pub json: bool,
}

fn parse_potential(s: &str) -> Result<Potential, String> {
    Potential::parse(s)
        .ok_or_else(|| format!("unknown potential `{s}`: expected tm, gm, trace or none"))
}

fn parse_estimator(s: &str) -> Result<EstimatorKind, String> {
    EstimatorKind::parse(s).ok_or_else(|| format!("unknown estimator `{s}`: expected obf or ekf"))
}

/// Header of the `--trajectory` CSV.
pub const TRAJECTORY_HEADER: &str = "k,t_s,x_m,y_m,theta_rad,est_x_m,est_y_m,est_theta_rad,\
cov_xx,cov_xy,cov_xt,cov_yy,cov_yt,cov_tt,flags,v_mps,omega_radps,status,alpha,gamma_m,\
v_goal,v_tilde,grad_x,grad_y";

fn trajectory_row(r: &StepRecord) -> String {
    let e = &r.estimate;
    let c = &r.command;
    format!(
        "{},{:.3},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:?},{},{},{},{},{},{}",
        r.k,
        r.t,
        r.truth.x,
        r.truth.y,
        unicycle::wrap_angle(r.truth.theta),
        e.pose.x,
        e.pose.y,
        e.pose.theta,
        e.cov[(0, 0)],
        e.cov[(0, 1)],
        e.cov[(0, 2)],
        e.cov[(1, 1)],
        e.cov[(1, 2)],
        e.cov[(2, 2)],
        e.flags.0,
        c.twist.v,
        c.twist.omega,
        c.status,
        c.alpha,
        c.gamma,
        c.v_goal,
        c.v_tilde,
        c.grad.x,
        c.grad.y
    )
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    let (mut lf, source) = scenario::load(args.file.as_deref())?;
    if let Some(p) = args.potential {
        lf.planner.potential = p;
    }
    if let Some(e) = args.estimator {
        lf.estimator.kind = e;
    }
    let seed = args.seed.unwrap_or(lf.seed);
    let mut rows: Vec<String> = Vec::new();
    let mut commands: Vec<PlannerCommand> = Vec::new();
    let keep = args.trajectory.is_some();
    let run = run_summary(&lf, seed, 0, |r| {
        commands.push(command_sample(r));
        if keep {
            rows.push(trajectory_row(r));
        }
    });
    let summary = Summary {
        holds: holds_of(&commands),
        run,
    };
    if let Some(path) = &args.trajectory {
        let f = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut w = BufWriter::new(f);
        writeln!(w, "{TRAJECTORY_HEADER}")?;
        for row in &rows {
            writeln!(w, "{row}")?;
        }
        w.flush()
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let json = serde_json::to_string_pretty(&summary)?;
    if let Some(path) = &args.summary_json {
        std::fs::write(path, format!("{json}\n"))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if args.json {
        println!("{json}");
    } else {
        let (summary, holds) = (&summary.run, &summary.holds);
        println!("scenario        {} ({source})", summary.scenario);
        println!(
            "estimator       {}   potential {}   seed {}",
            summary.estimator, summary.potential, seed
        );
        println!(
            "goal reached    {}   after {} steps ({:.1} s, path {:.2} m)",
            if summary.goal_reached { "yes" } else { "NO" },
            summary.steps,
            summary.duration_s,
            summary.path_length_m
        );
        println!(
            "final error     {:.3} m from the goal",
            summary.final_error_m
        );
        println!("RMSE position   {:.4} m", summary.rmse_xy_m);
        println!("RMSE heading    {:.4} rad", summary.rmse_theta_rad);
        println!("max std (xy)    {:.4} m", summary.max_std_xy_m);
        if summary.dead_reckoning_steps > 0 {
            println!("dead reckoning  {} steps", summary.dead_reckoning_steps);
        }
        print_holds(holds);
    }
    let summary = &summary.run;
    if !summary.final_error_m.is_finite() {
        bail!("the run produced a non-finite final error");
    }
    Ok(if summary.goal_reached {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
