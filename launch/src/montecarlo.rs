//! `uwbnav montecarlo`: run a campaign (or one shard of it) over every core, write its CSVs,
//! `summary.json` and plots; `uwbnav montecarlo merge` joins the shards of a campaign.
//!
//! The engine is the `montecarlo` library; this module is its shell: files, the progress bar
//! and ETA on standard error, and the plots ([`crate::plot`]).

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use montecarlo::analysis;
use montecarlo::lanes::Width;
use montecarlo::rows::{self, Row};
use montecarlo::{Campaign, RunOptions, Shard};
use serde::{Deserialize, Serialize};

/// Run a Monte Carlo campaign, or merge the shards of one.
///
/// A campaign file (launch/campaigns/*.toml) names a base launch file, overrides, and axes
/// whose product is the list of conditions; every condition runs `--runs` closed loops. Run `r`
/// of every condition uses random stream `r` of `--seed`, so the results do not depend on the
/// thread count nor on sharding. Writes DIR/conditions.csv (one row per condition),
/// DIR/runs.csv (one row per run, unless the campaign turns it off), DIR/table.csv (the paper's
/// table, when there is one), DIR/summary.json (the paper's claims, our figures, whether they
/// hold) and DIR/plots/.
///
/// Sharding: `--shard K/N` (K from 0) runs the K-th of N contiguous blocks of conditions and
/// writes only the CSVs and DIR/meta.json; `uwbnav montecarlo merge SHARD_DIR... --out DIR`
/// joins them into what the unsharded run writes, byte for byte in the CSVs.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    merge: Option<Sub>,
    /// The campaign file (TOML).
    #[arg(required = true)]
    pub campaign: Option<PathBuf>,
    /// Runs per condition (default: the campaign's `runs`).
    #[arg(long)]
    pub runs: Option<u32>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<NonZeroUsize>,
    /// Campaign seed (default: the campaign's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run only shard K of N (K = 0..N-1), e.g. `--shard $SLURM_ARRAY_TASK_ID/8`.
    #[arg(long, value_parser = Shard::parse)]
    pub shard: Option<Shard>,
    /// Output directory (created).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Runs that step together in SIMD lanes: `auto` (8 with AVX-512, 4 with AVX2, else 2),
    /// 8, 4, 2, or 1 (the scalar loop). Every width gives the same results, bit for bit.
    #[arg(long, default_value = "auto", value_parser = Width::parse)]
    pub lanes: Width,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    /// Merge the output directories of the shards of one campaign into one.
    Merge(MergeArgs),
}

/// `uwbnav montecarlo merge`.
#[derive(Debug, clap::Args)]
struct MergeArgs {
    /// The shards' output directories, in any order.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where to write the merged campaign.
    #[arg(long)]
    out: PathBuf,
    /// Skip the plots.
    #[arg(long)]
    no_plots: bool,
}

/// What a shard directory records about how it was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Meta {
    campaign: PathBuf,
    seed: u64,
    runs: u32,
    shard: usize,
    shards: usize,
    conditions: usize,
    first_condition: usize,
    end_condition: usize,
    runs_csv: bool,
    /// The lane width the runs used (`f64x4 (AVX2)`, `f64x2`, `scalar`); shards may differ.
    #[serde(default)]
    lanes: String,
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    if let Some(Sub::Merge(m)) = args.merge {
        return merge(m);
    }
    let (Some(path), Some(out)) = (args.campaign, args.out) else {
        bail!("a campaign file and --out DIR are needed");
    };
    let campaign = Campaign::from_path(&path)?;
    let runs = args.runs.unwrap_or(campaign.spec.runs);
    if runs == 0 || runs > montecarlo::campaign::MAX_RUNS {
        bail!(
            "--runs must be in 1..={}, got {runs}",
            montecarlo::campaign::MAX_RUNS
        );
    }
    let seed = args.seed.unwrap_or(campaign.spec.seed);
    let threads = args
        .threads
        .or_else(|| std::thread::available_parallelism().ok())
        .unwrap_or(NonZeroUsize::MIN);
    let shard = args.shard.unwrap_or(Shard::ALL);
    let opts = RunOptions {
        runs,
        seed,
        threads,
        shard,
        keep_runs: campaign.spec.runs_csv,
        width: args.lanes,
    };
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let (lo, hi) = shard.range(campaign.conditions.len());
    let total = (hi - lo) as u64 * runs as u64;
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} runs ({per_sec}, ETA {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t0 = Instant::now();
    let results = montecarlo::run_campaign(&campaign, &opts, |done, _| bar.set_position(done));
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let rows: Vec<Row> = results
        .iter()
        .map(|r| Row::from_result(r, &campaign.conditions[r.index].labels))
        .collect();
    write_csv(
        &out.join("conditions.csv"),
        &rows::conditions_header(&campaign.axes),
        rows.iter().map(rows::condition_line),
    )?;
    if campaign.spec.runs_csv {
        write_csv(
            &out.join("runs.csv"),
            &rows::runs_header(),
            results.iter().flat_map(rows::run_lines),
        )?;
    }
    let meta = Meta {
        campaign: std::fs::canonicalize(&path).unwrap_or(path.clone()),
        seed,
        runs,
        shard: shard.k,
        shards: shard.n,
        conditions: campaign.conditions.len(),
        first_condition: lo,
        end_condition: hi,
        runs_csv: campaign.spec.runs_csv,
        lanes: args.lanes.describe(),
    };
    std::fs::write(
        out.join("meta.json"),
        format!("{}\n", serde_json::to_string_pretty(&meta)?),
    )?;
    eprintln!(
        "uwbnav: {total} trajectories of {} conditions in {secs:.2} s on {threads} thread{}, \
         lanes {} ({:.0} trajectories/s)",
        hi - lo,
        if threads.get() == 1 { "" } else { "s" },
        args.lanes.describe(),
        total as f64 / secs.max(1e-9)
    );
    if shard.n > 1 {
        println!(
            "shard {}/{} of {} written to {} (conditions {lo}..{hi}); join the shards with \
             `uwbnav montecarlo merge DIR... --out DIR`",
            shard.k,
            shard.n,
            campaign.spec.name,
            out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    finish(&campaign, &rows, runs, seed, &out, !args.no_plots)
}

/// summary.json, table.csv and the plots, from the rows alone.
fn finish(
    campaign: &Campaign,
    rows: &[Row],
    runs: u32,
    seed: u64,
    out: &Path,
    plots: bool,
) -> Result<ExitCode> {
    let summary = analysis::summarize(campaign, rows, runs, seed);
    std::fs::write(
        out.join("summary.json"),
        format!("{}\n", serde_json::to_string_pretty(&summary)?),
    )
    .with_context(|| format!("cannot write {}", out.join("summary.json").display()))?;
    if let Some((header, lines)) = analysis::table(campaign, rows) {
        write_csv(&out.join("table.csv"), &header, lines.into_iter())?;
    }
    if plots {
        crate::plot::campaign_plots(campaign, rows, &out.join("plots"))?;
    }
    println!(
        "campaign   {} ({} conditions x {runs} runs, seed {seed})",
        summary.campaign, summary.conditions
    );
    for c in &summary.claims {
        println!(
            "{:<9}  {}: {}\n           ours: {}",
            if c.holds { "HOLDS" } else { "DOES NOT" },
            c.source,
            c.paper,
            c.ours
        );
    }
    println!("written    {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn write_csv(path: &Path, header: &str, lines: impl Iterator<Item = String>) -> Result<()> {
    let f = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = BufWriter::new(f);
    writeln!(w, "{header}")?;
    for l in lines {
        writeln!(w, "{l}")?;
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))
}

fn read_lines(path: &Path) -> Result<(String, Vec<String>)> {
    let f = File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = BufReader::new(f).lines();
    let header = lines
        .next()
        .transpose()?
        .with_context(|| format!("{} is empty", path.display()))?;
    let rest = lines
        .collect::<std::io::Result<Vec<_>>>()
        .with_context(|| format!("cannot read {}", path.display()))?;
    Ok((header, rest))
}

fn merge(m: MergeArgs) -> Result<ExitCode> {
    let mut shards: Vec<(Meta, PathBuf)> = Vec::new();
    for d in &m.dirs {
        let p = d.join("meta.json");
        let text = std::fs::read_to_string(&p)
            .with_context(|| format!("{}: not a campaign output (no meta.json)", d.display()))?;
        let meta: Meta = serde_json::from_str(&text)
            .with_context(|| format!("{}: bad meta.json", p.display()))?;
        shards.push((meta, d.clone()));
    }
    shards.sort_by_key(|(m, _)| m.shard);
    let first = shards[0].0.clone();
    for (meta, d) in &shards {
        if meta.campaign != first.campaign
            || meta.seed != first.seed
            || meta.runs != first.runs
            || meta.shards != first.shards
            || meta.conditions != first.conditions
        {
            bail!(
                "{} is from another campaign run ({} seed {} runs {} of {} shards) than {} \
                 ({} seed {} runs {} of {} shards)",
                d.display(),
                meta.campaign.display(),
                meta.seed,
                meta.runs,
                meta.shards,
                shards[0].1.display(),
                first.campaign.display(),
                first.seed,
                first.runs,
                first.shards
            );
        }
    }
    let ks: Vec<usize> = shards.iter().map(|(m, _)| m.shard).collect();
    let want: Vec<usize> = (0..first.shards).collect();
    if ks != want {
        bail!(
            "shards {ks:?} given; all of 0..{} are needed, once each",
            first.shards
        );
    }
    let campaign = Campaign::from_path(&first.campaign)?;
    if campaign.conditions.len() != first.conditions {
        bail!(
            "{} now has {} conditions, the shards were run with {}",
            first.campaign.display(),
            campaign.conditions.len(),
            first.conditions
        );
    }
    std::fs::create_dir_all(&m.out)
        .with_context(|| format!("cannot create {}", m.out.display()))?;
    let header = rows::conditions_header(&campaign.axes);
    let mut all: Vec<String> = Vec::new();
    let mut parsed: Vec<Row> = Vec::new();
    for (_, d) in &shards {
        let p = d.join("conditions.csv");
        let (h, lines) = read_lines(&p)?;
        if h != header {
            bail!("{}: its header does not match the campaign's", p.display());
        }
        for (i, l) in lines.into_iter().enumerate() {
            let row = rows::parse_condition_line(&l, campaign.axes.len())
                .map_err(|e| anyhow::anyhow!("{} line {}: {e}", p.display(), i + 2))?;
            parsed.push(row);
            all.push(l);
        }
    }
    if parsed.len() != first.conditions || parsed.iter().enumerate().any(|(i, r)| r.index != i) {
        bail!(
            "the shards hold {} condition rows, not the {} conditions 0..{} in order",
            parsed.len(),
            first.conditions,
            first.conditions
        );
    }
    write_csv(&m.out.join("conditions.csv"), &header, all.into_iter())?;
    if first.runs_csv {
        let mut runs_lines = Vec::new();
        for (_, d) in &shards {
            let (_, lines) = read_lines(&d.join("runs.csv"))?;
            runs_lines.extend(lines);
        }
        write_csv(
            &m.out.join("runs.csv"),
            &rows::runs_header(),
            runs_lines.into_iter(),
        )?;
    }
    let meta = Meta {
        shard: 0,
        shards: 1,
        first_condition: 0,
        end_condition: first.conditions,
        ..first.clone()
    };
    std::fs::write(
        m.out.join("meta.json"),
        format!("{}\n", serde_json::to_string_pretty(&meta)?),
    )?;
    finish(
        &campaign,
        &parsed,
        first.runs,
        first.seed,
        &m.out,
        !m.no_plots,
    )
}
