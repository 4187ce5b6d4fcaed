//! `uwbnav import`: real data (the generic CSV files, the TU Chemnitz dataset) to an MCAP
//! recording that replays, evaluates and opens in Foxglove like any other.
//!
//! The shell: it reads the files, parses them with `uwbnav_dataset` (`csv`, `tuc`), turns the
//! dataset into samples with `uwbnav_dataset::import` and writes them with the recording
//! format's own channels (`add_channels`, `write_sample`) and a `uwbnav` metadata record whose
//! `launch_file` describes the anchors, rates, noise and estimator, as the recorder does. The
//! output is read back with the checking reader (every chunk's CRC, every record's bounds)
//! before the command says it is done.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use uwbnav_dataset::import::{ImportOptions, import};
use uwbnav_node::domain::Existing;
use uwbnav_recording::RecordingWriter;
use uwbnav_recording::channels::{AnySample, add_channels, write_sample};

/// The input formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// uwbnav's generic CSV files (--ranges, --anchors, [--odometry], [--truth]).
    Csv,
    /// The TU Chemnitz indoor UWB dataset (--input *_Input.txt, [--truth *_GT.txt]).
    Tuc,
}

/// Import real data into a recording.
///
/// `--format csv`: `--ranges R.csv` (t_s, anchor_id, range_m[, variance_m2]), `--anchors
/// A.csv` (anchor_id, x_m, y_m[, z_m]), optionally `--odometry O.csv` (t_s, v_mps,
/// omega_radps; or t_s, v_left_mps, v_right_mps with `--wheel-base`) and `--truth T.csv` (t_s,
/// x_m, y_m[, theta_rad]). `--format tuc`: `--input Indoor_UWB_Input.txt` and optionally
/// `--truth Indoor_UWB_GT.txt`. The ranges are assembled into sweeps (epochs), the truth
/// goes on `sim/truth`; `uwbnav replay` and `uwbnav evaluate` read the result.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input format.
    #[arg(long, value_enum)]
    pub format: Format,
    /// csv: the ranges.
    #[arg(long, value_name = "R.csv")]
    pub ranges: Option<PathBuf>,
    /// csv: the anchors.
    #[arg(long, value_name = "A.csv")]
    pub anchors: Option<PathBuf>,
    /// csv: the odometry.
    #[arg(long, value_name = "O.csv")]
    pub odometry: Option<PathBuf>,
    /// csv: the odometry columns are the left and right wheel speeds, this far apart (m).
    #[arg(long, value_name = "M")]
    pub wheel_base: Option<f64>,
    /// tuc: the sensor file.
    #[arg(long, value_name = "FILE")]
    pub input: Option<PathBuf>,
    /// The ground truth (csv: T.csv; tuc: the *_GT.txt file).
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// The recording to write.
    #[arg(short, long, value_name = "OUT.mcap")]
    pub output: PathBuf,
    /// Scenario name (default: the output file's stem).
    #[arg(long)]
    pub name: Option<String>,
    /// σ of a range without a variance, m (also the launch file's noise.range_std).
    #[arg(long, value_name = "M", default_value_t = 0.1)]
    pub range_std: f64,
    /// σv of the odometry, m/s (the launch file's noise.v_std).
    #[arg(long, value_name = "MPS", default_value_t = 0.05)]
    pub v_std: f64,
    /// σω of the odometry, rad/s (the launch file's noise.omega_std).
    #[arg(long, value_name = "RADPS", default_value_t = 0.05)]
    pub omega_std: f64,
}

/// The TU Chemnitz dataset's attribution, kept with every recording made from it.
pub const TUC_ATTRIBUTION: &str = "TU Chemnitz indoor UWB dataset (the libRSF Labyrinth \
dataset), © 2017-2023 Tim Pfeifer (TU Chemnitz), licensed CC BY-SA 4.0 \
(https://creativecommons.org/licenses/by-sa/4.0/); imported by uwbnav, values unchanged";

fn read(p: &Path) -> Result<String> {
    std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))
}

fn need<'a>(p: &'a Option<PathBuf>, flag: &str, format: &str) -> Result<&'a PathBuf> {
    p.as_ref()
        .with_context(|| format!("--format {format} needs {flag}"))
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    let name = args.name.clone().unwrap_or_else(|| {
        args.output
            .file_stem()
            .map_or("imported".into(), |s| s.to_string_lossy().into_owned())
    });
    let (ds, description, attribution, sources) = match args.format {
        Format::Csv => {
            if args.input.is_some() {
                bail!("--input is for --format tuc; the csv format takes --ranges and --anchors");
            }
            let rp = need(&args.ranges, "--ranges R.csv", "csv")?;
            let ap = need(&args.anchors, "--anchors A.csv", "csv")?;
            let (r, a) = (read(rp)?, read(ap)?);
            let o = args.odometry.as_deref().map(read).transpose()?;
            let t = args.truth.as_deref().map(read).transpose()?;
            let names = (
                rp.display().to_string(),
                ap.display().to_string(),
                args.odometry.as_ref().map(|p| p.display().to_string()),
                args.truth.as_ref().map(|p| p.display().to_string()),
            );
            let ds = uwbnav_dataset::csv::parse(
                uwbnav_dataset::csv::Input {
                    name: &names.0,
                    text: &r,
                },
                uwbnav_dataset::csv::Input {
                    name: &names.1,
                    text: &a,
                },
                o.as_deref()
                    .zip(names.2.as_deref())
                    .map(|(text, name)| uwbnav_dataset::csv::Input { name, text }),
                t.as_deref()
                    .zip(names.3.as_deref())
                    .map(|(text, name)| uwbnav_dataset::csv::Input { name, text }),
                args.wheel_base,
            )?;
            let mut src = vec![names.0.clone(), names.1.clone()];
            src.extend(names.2.clone());
            src.extend(names.3.clone());
            (
                ds,
                format!("imported from the CSV files {}", src.join(", ")),
                Vec::new(),
                src,
            )
        }
        Format::Tuc => {
            if args.ranges.is_some() || args.anchors.is_some() || args.odometry.is_some() {
                bail!("--ranges, --anchors and --odometry are for --format csv; tuc takes --input");
            }
            if args.wheel_base.is_some() {
                bail!("--wheel-base is for --format csv (the TU Chemnitz files carry theirs)");
            }
            let ip = need(&args.input, "--input Indoor_UWB_Input.txt", "tuc")?;
            let text = read(ip)?;
            let gt = args.truth.as_deref().map(read).transpose()?;
            let gt_name = args.truth.as_ref().map(|p| p.display().to_string());
            let ds = uwbnav_dataset::tuc::parse(
                &text,
                &ip.display().to_string(),
                gt.as_deref().zip(gt_name.as_deref()),
            )?;
            let mut src = vec![ip.display().to_string()];
            src.extend(gt_name);
            (
                ds,
                format!("the TU Chemnitz indoor UWB dataset ({})", src.join(", ")),
                vec![TUC_ATTRIBUTION.to_string()],
                src,
            )
        }
    };
    let opt = ImportOptions {
        name: name.clone(),
        description,
        attribution: attribution.clone(),
        range_std: args.range_std,
        v_std: args.v_std,
        omega_std: args.omega_std,
        ..ImportOptions::default()
    };
    let im = import(&ds, &opt)?;
    let mut all: Vec<AnySample> = im
        .odometry
        .iter()
        .map(|o| AnySample::Odometry(*o))
        .chain(im.ranges.iter().map(|r| AnySample::Range(*r)))
        .chain(im.truth.iter().map(|t| AnySample::Truth(*t)))
        .collect();
    all.sort_by_key(|s| s.header().publish_mono_ns);
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the directory of {}", args.output.display()))?;
    }
    let library = format!("uwbnav-import {}", env!("CARGO_PKG_VERSION"));
    // a recording of yours at the output is replaced; a link or another user's file refused
    let file = uwbnav_node::domain::create_output(&args.output, Existing::ReplaceOurs)?;
    let mut w = RecordingWriter::from_file(file, &args.output, &library)?;
    add_channels(&mut w)?;
    let anchors: Vec<serde_json::Value> = im
        .launch
        .anchors
        .iter()
        .map(|a| serde_json::json!({"id": a.id, "x": a.x, "y": a.y, "z": a.z}))
        .collect();
    let mut meta = BTreeMap::new();
    meta.insert("launch_file".to_string(), im.launch_text.clone());
    meta.insert("launch_path".into(), String::new());
    meta.insert("scenario".into(), name.clone());
    meta.insert("anchors".into(), serde_json::to_string(&anchors)?);
    meta.insert("seed".into(), "0".into());
    meta.insert("time_scale".into(), "1".into());
    meta.insert("domain".into(), "import".into());
    meta.insert(
        "source".into(),
        format!(
            "uwbnav import --format {} {}",
            match args.format {
                Format::Csv => "csv",
                Format::Tuc => "tuc",
            },
            sources.join(" ")
        ),
    );
    meta.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    if !attribution.is_empty() {
        meta.insert("attribution".into(), attribution.join("\n"));
    }
    w.write_metadata("uwbnav", meta)?;
    for s in &all {
        write_sample(&mut w, s)?;
    }
    let messages = w.finish()?;
    // the output is read back with the checking reader: what import wrote is whole
    let back = uwbnav_recording::read_file(&args.output)?;
    if !back.is_intact() || back.messages.len() as u64 != messages {
        bail!(
            "{} does not read back whole ({} of {messages} messages): {}",
            args.output.display(),
            back.messages.len(),
            back.problems().join("; ")
        );
    }
    println!(
        "imported        {} anchors, {} ranges in {} sweeps, {} odometry samples{}, {} truth poses",
        im.launch.anchors.len(),
        im.ranges.len(),
        im.epochs,
        im.odometry.len(),
        if im.no_odometry {
            " (none in the input: the estimators run on ranges alone, odometry = \"none\")"
        } else {
            ""
        },
        im.truth.len()
    );
    if im.superseded + im.trailing > 0 {
        println!(
            "not imported    {} ranges superseded within their sweep, {} after the last sweep",
            im.superseded, im.trailing
        );
    }
    println!(
        "rates           slot {} s, ts {} s",
        im.launch.rates.uwb_slot, im.launch.rates.ts
    );
    for a in &attribution {
        println!("data            {a}");
    }
    println!(
        "recording       {} ({messages} messages)",
        args.output.display()
    );
    Ok(ExitCode::SUCCESS)
}
