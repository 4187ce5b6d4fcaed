//! `uwbnav plot` and the campaign plots, drawn with plotters as PNG and SVG.
//!
//! This module holds the command's arguments and its dispatch: [`main`] draws what a
//! subcommand names (the potential field, `field.rs`; a simulated run, `trajectory.rs`), and
//! [`campaign_plots`] the figures of a campaign's analysis, one function per analysis
//! (`tm_vs_gm.rs`, `alpha.rs`, `tables.rs`, `tdma.rs`, `final_error.rs`). What the figures
//! share, the frame, the legend, the panels, the chart kinds and the font, is `draw.rs`.

mod alpha;
mod draw;
mod field;
mod final_error;
mod tables;
mod tdma;
mod tm_vs_gm;
mod trajectory;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use montecarlo::campaign::{Analysis, Campaign};
use montecarlo::rows::Row;
use uwbnav_types::Potential;

use crate::scenario;
use field::field;
use trajectory::trajectory;

/// The plots of a campaign, from its rows, into `dir`. Returns the files written.
pub fn campaign_plots(c: &Campaign, rows: &[Row], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut written = Vec::new();
    let mut out = |stem: &str| {
        let p = dir.join(stem);
        written.push(p.with_extension("png"));
        written.push(p.with_extension("svg"));
        p
    };
    match c.spec.analysis {
        Analysis::TmVsGm => tm_vs_gm::tm_vs_gm(c, rows, &mut out)?,
        Analysis::AlphaExp => alpha::alpha_exp(c, rows, &mut out)?,
        Analysis::AlphaInfo => alpha::alpha_info(c, rows, &mut out)?,
        Analysis::Optimality => tables::optimality(rows, &mut out)?,
        Analysis::Experiment => tables::experiment(c, rows, &mut out)?,
        Analysis::TdmaAlignment => tdma::tdma_alignment(c, rows, &mut out)?,
        Analysis::None => final_error::final_error(rows, &mut out)?,
    }
    Ok(written)
}

/// Draw plots.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Fig. 3: the uncertainty potential Ṽ over the area, with the anchors, start and goal.
    Field {
        /// Launch file (default: launch/hall-40m.toml).
        file: Option<PathBuf>,
        /// tm, gm or trace (default: the launch file's).
        #[arg(long, value_parser = parse_potential)]
        potential: Option<Potential>,
        /// Output path without extension (default: field-<scenario>-<potential>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A simulated run (the CSV of `uwbnav simulate --trajectory`): truth, estimate with 2σ
    /// ellipses, anchors and goal.
    Trajectory {
        /// The trajectory CSV.
        run: PathBuf,
        /// The launch file the run came from (default: launch/hall-40m.toml).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Output path without extension (default: the CSV's path).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Draw an ellipse every N steps.
        #[arg(long, default_value_t = 5)]
        every: usize,
    },
}

fn parse_potential(s: &str) -> Result<Potential, String> {
    match Potential::parse(s) {
        Some(Potential::None) => Err("`none` has no field to draw: use tm, gm or trace".into()),
        Some(p) => Ok(p),
        None => Err(format!("unknown potential `{s}`: expected tm, gm or trace")),
    }
}

/// Run `uwbnav plot`.
pub fn main(args: Args) -> Result<ExitCode> {
    match args.what {
        What::Field {
            file,
            potential,
            out,
        } => {
            let (lf, _) = scenario::load(file.as_deref())?;
            let pot = potential.unwrap_or(match lf.planner.potential {
                Potential::None => Potential::Tm,
                p => p,
            });
            let stem = out.unwrap_or_else(|| PathBuf::from(format!("field-{}-{pot}", lf.name)));
            field(&lf, pot, &stem)?;
            println!("written {}.png and .svg", stem.display());
        }
        What::Trajectory {
            run,
            scenario: sc,
            out,
            every,
        } => {
            let (lf, _) = scenario::load(sc.as_deref())?;
            let stem = out.unwrap_or_else(|| run.with_extension(""));
            trajectory(&lf, &run, &stem, every.max(1))?;
            println!("written {}.png and .svg", stem.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
