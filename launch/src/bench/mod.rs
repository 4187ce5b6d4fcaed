//! `uwbnav bench latency`: what the pipeline's latency and CPU cost are, measured in one run
//! against the floors it sits on.
//!
//! For each wake strategy asked for it measures, one after the other on the same machine:
//!
//! 1. **the pipeline**: `uwbnav launch` (the same launch machinery, [`crate::launch::execute`])
//!    on the default mission (`launch/hall-40m.toml`: four anchors ranged one per 25 ms
//!    slot, as the bare chains' source ranges) slowed down so that it runs the whole
//!    measurement without reaching its goal, at the time scale that gives `--rate`
//!    estimates per second, with the strategy set for the uwb-reader, the encoder-reader,
//!    the estimator and the planner. Its figure is the summary's `latency_us`: from the
//!    acquisition of the newest range an estimate used (stamped by the uwb-reader just
//!    before it publishes the range) to the publication of the planner's command;
//! 2. **the bare iceoryx2 chain** ([`chain`]): three processes with the same hops, payloads,
//!    rates, wake-up loop and strategy, doing no work; the same span (the source's
//!    acquisition stamp to the sink's publication), computed by the same tracker;
//! 3. **the same chain over Unix datagram sockets** with serde CDR serialisation.
//!
//! and prints each one's end-to-end percentiles, the CPU time of each process per second of
//! the run, and the ratios. The figures are medians worth quoting on this 2-core VM; its host
//! pauses it at times, so the tails are not.

pub mod chain;
pub mod ros2;

use std::collections::BTreeMap;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use uwbnav_node::Ipc;
use uwbnav_node::iceoryx2::prelude::*;
use uwbnav_recording::channels::AnySample;
use uwbnav_recording::latency::{
    HOP_ESTIMATE_TO_COMMAND, HOP_RANGE_TO_ESTIMATE, LatencyRecord, LatencyReport, LatencyTracker,
    Percentiles,
};
use uwbnav_types::samples::*;
use uwbnav_types::{LaunchFile, WakeStrategy};

use crate::procs::{self, Proc, Spec};
use crate::scenario;
use crate::session::Session;
use chain::{Role, Transport};

/// Benchmarks of the pipeline.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// End-to-end latency and CPU cost of the pipeline against a bare iceoryx2 chain and the
    /// same chain over Unix sockets, measured in one run.
    Latency(LatencyArgs),
    /// The ros2-bridge's added latency (estimate → /uwbnav/pose, command → /cmd_vel), CPU and
    /// memory, against Cyclone DDS's own latency between two processes, in one run.
    Ros2(ros2::Ros2Args),
    /// One process of the baseline chains (started by `bench latency`).
    #[command(hide = true)]
    Chain(chain::ChainArgs),
}

/// Measure the pipeline's end-to-end latency and CPU cost against its floors, in one run.
///
/// For each wake strategy: the pipeline (uwb-reader → obf-estimator → apf-planner, separate
/// processes doing their real work, launched as `uwbnav launch` does), a bare iceoryx2 chain
/// of the same hops doing no work (the floor iceoryx2 allows), and the same chain over Unix
/// datagram sockets with serde CDR (what one would write without shared memory). Progress on
/// standard error; the figures (or `--json`) on standard output.
#[derive(Debug, clap::Args)]
pub struct LatencyArgs {
    /// End-to-end samples per measurement (planner commands).
    #[arg(long, value_name = "N", default_value_t = 300)]
    cycles: u32,
    /// Estimates per second (the paper's rate is 10: Ts = 0.1 s at time scale 1).
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    rate: f64,
    /// Wake strategies to measure, comma separated: event, spin, predictive, or all.
    #[arg(long, value_name = "LIST", default_value = "event")]
    wake: String,
    /// Rounds: each measurement is taken in this many parts, interleaved (pipeline, bare,
    /// socket, pipeline, ...), so that a change of the machine's load falls on all three.
    #[arg(long, value_name = "R", default_value_t = 3)]
    rounds: u32,
    /// SCHED_FIFO priority of every process of the data path in every measurement (not with
    /// `spin`: busy-polling real-time processes would starve the machine); 0: none.
    #[arg(long, value_name = "P", default_value_t = 50)]
    priority: u8,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
}

/// Run a bench command.
pub fn main(args: Args) -> Result<ExitCode> {
    match args.command {
        Command::Latency(a) => latency(a),
        Command::Ros2(a) => ros2::main(a),
        Command::Chain(a) => chain::main(a),
    }
}

/// The CPU time of one process over the measured run.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessCpu {
    /// Process name.
    pub name: String,
    /// CPU time per second of the run, % of one core.
    pub cpu_pct: f64,
}

/// The figures of one measured chain.
#[derive(Debug, Clone, Serialize)]
pub struct ChainFigures {
    /// What was measured.
    pub what: String,
    /// End-to-end median, µs.
    pub p50_us: f64,
    /// 90th percentile, µs.
    pub p90_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// End-to-end samples.
    pub count: u64,
    /// CPU time of the chain's three processes (source/uwb-reader, middle/estimator,
    /// sink/planner) per second of the run, % of one core, summed.
    pub cpu_pct: f64,
    /// Every process, % of one core.
    pub processes: Vec<ProcessCpu>,
    /// Per hop, µs (not for the sockets: their samples are seen only at the end).
    pub hops_us: BTreeMap<String, Percentiles>,
    /// Real time of the measured run, s.
    pub run_s: f64,
}

impl ChainFigures {
    fn new(what: &str, e2e: Percentiles, hops: BTreeMap<String, Percentiles>) -> Self {
        Self {
            what: what.into(),
            p50_us: e2e.p50,
            p90_us: e2e.p90,
            p99_us: e2e.p99,
            p999_us: e2e.p999,
            max_us: e2e.max,
            count: e2e.count,
            cpu_pct: 0.0,
            processes: Vec::new(),
            hops_us: hops,
            run_s: 0.0,
        }
    }
}

/// The three measurements of one wake strategy.
#[derive(Debug, Clone, Serialize)]
pub struct StrategyFigures {
    /// The wake strategy of the chain's processes.
    pub wake: String,
    /// The pipeline.
    pub pipeline: ChainFigures,
    /// The bare iceoryx2 chain.
    pub bare_iceoryx2: ChainFigures,
    /// The Unix-socket chain.
    pub unix_socket: ChainFigures,
    /// Pipeline p50 / bare iceoryx2 p50.
    pub ratio_pipeline_to_bare_p50: f64,
    /// Pipeline p50 / Unix-socket p50.
    pub ratio_pipeline_to_socket_p50: f64,
    /// Pipeline p50 minus bare p50 of the estimator's hop (range → estimate) and of the
    /// planner's (estimate → command), µs: their own work plus what their inputs add.
    pub work_us: BTreeMap<String, f64>,
}

/// The report: the first strategy's figures at the top level, every strategy in `runs`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// End-to-end samples per measurement.
    pub cycles: u32,
    /// Estimates per second.
    pub rate_hz: f64,
    /// The time scale that gives it.
    pub time_scale: f64,
    /// The first strategy measured (the figures at the top level).
    #[serde(flatten)]
    pub first: StrategyFigures,
    /// Every strategy measured.
    pub runs: Vec<StrategyFigures>,
}

fn parse_wakes(list: &str) -> Result<Vec<WakeStrategy>> {
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim) {
        if name == "all" {
            out.extend(WakeStrategy::ALL);
        } else {
            out.push(WakeStrategy::parse(name).ok_or_else(|| {
                anyhow!("bad --wake `{name}`: expected event, spin, predictive or all")
            })?);
        }
    }
    out.dedup();
    if out.is_empty() {
        bail!("--wake names no strategy");
    }
    Ok(out)
}

fn latency(args: LatencyArgs) -> Result<ExitCode> {
    let wakes = parse_wakes(&args.wake)?;
    if args.rounds == 0 || args.cycles < 5 * args.rounds {
        bail!(
            "bad --cycles {} / --rounds {}: at least 5 cycles per round",
            args.cycles,
            args.rounds
        );
    }
    if args.priority > 99 {
        bail!("bad --priority {}: 0 (none) or 1 ..= 99", args.priority);
    }
    let (base, _) = scenario::load(None)?;
    let k = args.rate * base.rates.ts;
    uwbnav_node::check_time_scale(k).with_context(|| {
        format!(
            "bad --rate {}: it needs a time scale of {k} (Ts = {} s)",
            args.rate, base.rates.ts
        )
    })?;
    // the bench's own domain (`bench<pid>`, no process of it) holds its scratch directory (the
    // launch files of its runs): held, it is never taken for a dead run's and swept by a run
    // starting meanwhile
    let session = Session::open(None, "bench")?;
    let r = (|| -> Result<Vec<StrategyFigures>> {
        let mut runs = Vec::new();
        for &wake in &wakes {
            runs.push(measure(&base, wake, k, &args, session.scratch())?);
        }
        Ok(runs)
    })();
    session.close();
    let runs = r?;
    let report = Report {
        cycles: args.cycles,
        rate_hz: args.rate,
        time_scale: k,
        first: runs[0].clone(),
        runs,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
    }
    Ok(ExitCode::SUCCESS)
}

/// The benchmark's launch file: the default mission driven so slowly that the goal is never reached
/// during the measurement (the work per cycle is the same), with `wake` for the chain's three
/// processes (uwb-reader, estimator, planner, whose places the bare chains take) and
/// `priority` (SCHED_FIFO; 0: none) for every process of the data path.
///
/// The encoder-reader always polls (`predictive`): the odometry of an epoch and the range
/// that completes the sweep come from the same ground-truth sample, and the estimator updates
/// when it has both; an encoder woken like the uwb-reader is as often last as first, and then
/// the estimate waits one more wake-up for it (measured: 39 % of the epochs, 59 µs at the
/// median). Polling for the ground truth it makes the odometry come first.
fn bench_launch_file(
    base: &LaunchFile,
    wake: WakeStrategy,
    cycles: u32,
    priority: u8,
) -> LaunchFile {
    let mut lf = base.clone();
    lf.name = format!("bench-{}", wake.name());
    lf.planner.v_max = 0.02;
    lf.planner.gamma_min = 0.001;
    lf.planner.max_steps = cycles + 1000;
    let priority = (priority > 0 && wake != WakeStrategy::Spin).then_some(priority);
    for p in [
        &mut lf.pipeline.robot_sim,
        &mut lf.pipeline.uwb_reader,
        &mut lf.pipeline.encoder_reader,
        &mut lf.pipeline.obf_estimator,
        &mut lf.pipeline.apf_planner,
    ] {
        p.wake = wake;
        p.priority = priority;
    }
    lf.pipeline.robot_sim.wake = WakeStrategy::Event;
    lf.pipeline.encoder_reader.wake = WakeStrategy::Predictive;
    lf
}

/// What the rounds of one measurement add up to.
#[derive(Default)]
struct Pooled {
    records: Vec<LatencyRecord>,
    /// CPU time per process (summed over rounds), s.
    cpu: Vec<(String, f64)>,
    run_s: f64,
}

impl Pooled {
    fn add(&mut self, records: Vec<LatencyRecord>, cpu: &[(String, f64)], run_s: f64) {
        self.records.extend(records);
        for (name, c) in cpu {
            match self.cpu.iter_mut().find(|(n, _)| n == name) {
                Some((_, total)) => *total += c,
                None => self.cpu.push((name.clone(), *c)),
            }
        }
        self.run_s += run_s;
    }

    fn figures(&self, what: &str) -> ChainFigures {
        let report = LatencyReport::from_records(&self.records);
        let hops = report
            .hops_us
            .into_iter()
            .filter(|(_, p)| p.count > 0)
            .collect();
        let mut f = ChainFigures::new(what, report.e2e_us, hops);
        (f.cpu_pct, f.processes) = cpu_figures(&self.cpu, self.run_s);
        f.run_s = self.run_s;
        f
    }
}

fn measure(
    base: &LaunchFile,
    wake: WakeStrategy,
    k: f64,
    args: &LatencyArgs,
    scratch: &Path,
) -> Result<StrategyFigures> {
    let lf = bench_launch_file(base, wake, args.cycles, args.priority);
    let file = scratch.join(format!("bench-{}.toml", wake.name()));
    let text = toml::to_string(&lf).context("the benchmark's launch file")?;
    // what the processes read must be what was meant
    LaunchFile::from_toml_str(&text, &file.display().to_string())?;
    std::fs::write(&file, &text).with_context(|| format!("cannot write {}", file.display()))?;

    let (mut pipe, mut iox, mut sock) = (Pooled::default(), Pooled::default(), Pooled::default());
    let per_round = args.cycles.div_ceil(args.rounds);
    for round in 1..=args.rounds {
        let n = per_round.min(args.cycles - (round - 1) * per_round);
        eprintln!(
            "uwbnav bench: wake {wake}, round {round} of {}: the pipeline, {n} cycles at time \
             scale {k}",
            args.rounds
        );
        let (r, cpu, t) = pipeline(&file, &lf, k, n)?;
        pipe.add(r, &cpu, t);
        eprintln!("uwbnav bench: wake {wake}, round {round}: the bare iceoryx2 chain");
        let (r, cpu, t) = bare_chain(Transport::Iceoryx2, &file, &lf, k, n)?;
        iox.add(r, &cpu, t);
        eprintln!("uwbnav bench: wake {wake}, round {round}: the Unix-socket chain");
        let (r, cpu, t) = bare_chain(Transport::UnixSocket, &file, &lf, k, n)?;
        sock.add(r, &cpu, t);
    }
    let pipeline = pipe.figures("pipeline");
    let bare = iox.figures("bare iceoryx2 chain");
    let socket = sock.figures("unix socket chain (serde CDR)");
    eprintln!(
        "uwbnav bench: wake {wake}: p50 pipeline {:.1} us, bare iceoryx2 {:.1} us, unix socket \
         {:.1} us",
        pipeline.p50_us, bare.p50_us, socket.p50_us
    );
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
    let mut work_us = BTreeMap::new();
    for hop in [HOP_RANGE_TO_ESTIMATE, HOP_ESTIMATE_TO_COMMAND] {
        if let (Some(p), Some(b)) = (pipeline.hops_us.get(hop), bare.hops_us.get(hop)) {
            work_us.insert(hop.to_string(), ((p.p50 - b.p50) * 10.0).round() / 10.0);
        }
    }
    Ok(StrategyFigures {
        wake: wake.name().into(),
        ratio_pipeline_to_bare_p50: ratio(pipeline.p50_us, bare.p50_us),
        ratio_pipeline_to_socket_p50: ratio(pipeline.p50_us, socket.p50_us),
        pipeline,
        bare_iceoryx2: bare,
        unix_socket: socket,
        work_us,
    })
}

/// The chain's processes of a run's, summed (the pipeline's others are listed, not summed).
const CHAIN_PROCESSES: [&str; 6] = [
    "uwb-reader",
    "obf-estimator",
    "apf-planner",
    "bench-source",
    "bench-middle",
    "bench-sink",
];

fn cpu_figures(procs: &[(String, f64)], run_s: f64) -> (f64, Vec<ProcessCpu>) {
    let pct = |cpu: f64| {
        if run_s > 0.0 {
            (1000.0 * cpu / run_s).round() / 10.0
        } else {
            0.0
        }
    };
    let list: Vec<ProcessCpu> = procs
        .iter()
        .map(|(name, cpu)| ProcessCpu {
            name: name.clone(),
            cpu_pct: pct(*cpu),
        })
        .collect();
    let sum = procs
        .iter()
        .filter(|(n, _)| CHAIN_PROCESSES.contains(&n.as_str()))
        .map(|(_, c)| *c)
        .sum();
    (pct(sum), list)
}

/// One measured run: its latency records, the CPU time of each process, its real time.
type Run = (Vec<LatencyRecord>, Vec<(String, f64)>, f64);

/// Periods a pipeline round runs beyond its `cycles`: a command the planner holds at a missed
/// deadline (the host paused a process) carries no latency, so a round runs long enough for
/// `cycles` measured commands through a few such holds, and keeps the first `cycles`.
fn spare_periods(cycles: u32) -> u32 {
    cycles / 5 + 5
}

/// The pipeline through the launch machinery: the first `cycles` commands with a latency.
fn pipeline(file: &Path, lf: &LaunchFile, k: f64, cycles: u32) -> Result<Run> {
    let args = crate::launch::Args {
        file: Some(file.to_path_buf()),
        time_scale: k,
        seed: None,
        // the first command comes one epoch in; a few more cover the start
        duration: Some((f64::from(cycles + spare_periods(cycles)) + 3.0) * lf.rates.ts),
        domain: Some(format!("bench{}p", std::process::id())),
        summary_json: None,
        record: None,
        no_record: true,
        live: None,
    };
    let (s, _) = crate::launch::execute(&args)?;
    if s.ended != "duration" {
        bail!(
            "the benchmark's pipeline ended early ({}): a process failed or the goal was reached",
            s.ended
        );
    }
    let procs: Vec<(String, f64)> = s
        .processes
        .iter()
        .map(|p| (p.name.clone(), p.cpu_run_s))
        .collect();
    let mut records = s.latency_records;
    if records.len() < cycles as usize {
        bail!(
            "the benchmark's pipeline gave {} commands with a latency of the {cycles} asked for, \
             in {} periods: the planner held the others at missed deadlines (is the host \
             overloaded?)",
            records.len(),
            cycles + spare_periods(cycles) + 3
        );
    }
    records.sort_by_key(|r| r.command_seq);
    records.truncate(cycles as usize);
    Ok((records, procs, s.real_time_s))
}

/// How long a chain may take beyond its nominal time before the benchmark gives up.
const CHAIN_SLACK: Duration = Duration::from_secs(20);

/// One of the baseline chains: start its three processes, give the start signal, observe
/// until `cycles` commands, stop them.
fn bare_chain(
    transport: Transport,
    file: &Path,
    lf: &LaunchFile,
    k: f64,
    cycles: u32,
) -> Result<Run> {
    let domain = format!(
        "bench{}{}",
        std::process::id(),
        match transport {
            Transport::Iceoryx2 => "i",
            Transport::UnixSocket => "u",
        }
    );
    // the sockets of the socket chain live in the session's scratch directory
    let session = Session::open(Some(&domain), "bench")?;
    let r = run_chain(transport, file, lf, k, cycles, &session);
    session.close();
    r
}

fn run_chain(
    transport: Transport,
    file: &Path,
    lf: &LaunchFile,
    k: f64,
    cycles: u32,
    session: &Session,
) -> Result<Run> {
    let (domain, socket_dir) = (session.domain(), session.scratch());
    let ipc = session.ipc("bench")?;
    // every service exists before a process opens it (as the launcher does); the data topics
    // are observed by polling, so that observing wakes no process (the pipeline's launcher
    // is woken by the commands only, as here)
    let mut ranges = ipc.poller::<UwbRange>(TOPIC_UWB_RANGE)?;
    let mut ests = ipc.poller::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
    let (l_cmd, mut cmds) = ipc.subscriber::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let (l_health, mut health) = ipc.subscriber::<Health>(TOPIC_HEALTH)?;
    let mut control = ipc.publisher::<Control>(TOPIC_CONTROL)?;
    let collector = match transport {
        Transport::UnixSocket => {
            let p = chain::socket_path(socket_dir, "collector");
            let s = UnixDatagram::bind(&p).with_context(|| format!("bind {}", p.display()))?;
            s.set_read_timeout(Some(Duration::from_millis(5)))?;
            Some(s)
        }
        Transport::Iceoryx2 => None,
    };
    let dir = session.bin_dir();
    let exe: PathBuf = std::env::current_exe().context("cannot find the uwbnav executable")?;
    let specs: Vec<Spec> = Role::ALL
        .iter()
        .map(|&role| Spec {
            program: Some(exe.clone()),
            role: role.name(),
            args: chain::chain_args(role, transport, file, domain, k, socket_dir),
        })
        .collect();
    let mut procs =
        procs::start_connected(&ipc, &l_health, &mut health, dir, &specs, "bench", |_| {})?;
    let r = observe(
        transport,
        &ipc,
        lf,
        k,
        cycles,
        &mut procs,
        &mut control,
        (&mut ranges, &mut ests, &l_cmd, &mut cmds),
        collector.as_ref(),
    );
    procs::stop_all(&mut procs);
    let (records, run_s) = r?;
    let list: Vec<(String, f64)> = procs
        .iter()
        .map(|p| (p.role.to_string(), p.report(0.0).cpu_run_s))
        .collect();
    Ok((records, list, run_s))
}

type Observers<'a> = (
    &'a mut uwbnav_node::Input<UwbRange>,
    &'a mut uwbnav_node::Input<PoseEstimate>,
    &'a uwbnav_node::iceoryx2::port::listener::Listener<ipc::Service>,
    &'a mut uwbnav_node::Input<PlannerCommand>,
);

#[allow(clippy::too_many_arguments)]
fn observe(
    transport: Transport,
    ipc: &Ipc,
    lf: &LaunchFile,
    k: f64,
    cycles: u32,
    procs: &mut [Proc],
    control: &mut uwbnav_node::Output<Control>,
    (ranges, ests, l_cmd, cmds): Observers<'_>,
    collector: Option<&UnixDatagram>,
) -> Result<(Vec<LatencyRecord>, f64)> {
    procs::send_start(control)?;
    for p in procs.iter_mut() {
        p.mark_start();
    }
    let started = Instant::now();
    let nominal = Duration::from_secs_f64((f64::from(cycles) + 2.0) * lf.rates.ts / k);
    let give_up = nominal + CHAIN_SLACK;
    let mut timeline: Vec<AnySample> = Vec::new();
    let mut socket_records: Vec<LatencyRecord> = Vec::new();
    let mut commands = 0u32;
    let mut buf = vec![0u8; 4096];
    let waitset = uwbnav_node::waitset()?;
    let _g = uwbnav_node::attach(&waitset, l_cmd)?;
    let _tick = uwbnav_node::attach_interval(&waitset, Duration::from_millis(5))?;
    let mut last_exit_check = Instant::now();
    while commands < cycles {
        if started.elapsed() > give_up {
            bail!(
                "the {} chain gave {commands} of {cycles} commands in {:.1} s",
                transport.arg(),
                started.elapsed().as_secs_f64()
            );
        }
        match transport {
            Transport::Iceoryx2 => {
                match waitset.wait_and_process_once(|_| CallbackProgression::Continue) {
                    Ok(_) => {}
                    Err(e) => bail!("waitset: {e:?}"),
                }
                ranges.poll(|r| timeline.push(AnySample::Range(r)))?;
                ests.poll(|e| timeline.push(AnySample::Estimate(e)))?;
                cmds.drain(l_cmd, |c| {
                    timeline.push(AnySample::Command(c));
                    commands += 1;
                })?;
            }
            Transport::UnixSocket => {
                let Some(sock) = collector else {
                    bail!("no collector socket");
                };
                match sock.recv(&mut buf) {
                    Ok(n) => {
                        let c: PlannerCommand = cdr::deserialize(&buf[..n])
                            .map_err(|e| anyhow!("a command from the chain: {e}"))?;
                        socket_records.push(LatencyRecord {
                            command_seq: c.header.seq,
                            e2e_ns: c
                                .header
                                .publish_mono_ns
                                .saturating_sub(c.header.origin_mono_ns),
                            ..LatencyRecord::default()
                        });
                        commands += 1;
                    }
                    Err(e) if chain::no_datagram_yet(&e) => {}
                    Err(e) => return Err(e).context("the collector socket"),
                }
                if !uwbnav_node::sleep(ipc, Duration::ZERO) {
                    bail!("interrupted");
                }
            }
        }
        if last_exit_check.elapsed() > Duration::from_millis(100) {
            last_exit_check = Instant::now();
            for p in procs.iter_mut() {
                if p.poll_exit()? {
                    bail!(
                        "{} exited with code {} during the benchmark",
                        p.role,
                        p.exit.unwrap_or(-1)
                    );
                }
            }
        }
    }
    let run_s = started.elapsed().as_secs_f64();
    for p in procs.iter_mut() {
        p.mark_end();
    }
    let records = match transport {
        Transport::Iceoryx2 => {
            // the last ones a command refers to may still be in the queues
            ranges.poll(|r| timeline.push(AnySample::Range(r)))?;
            ests.poll(|e| timeline.push(AnySample::Estimate(e)))?;
            timeline.sort_by_key(|s| (s.header().publish_mono_ns, s.topic()));
            let mut tracker = LatencyTracker::default();
            timeline.iter().filter_map(|s| tracker.observe(s)).collect()
        }
        Transport::UnixSocket => socket_records,
    };
    Ok((records, run_s))
}

fn print_report(r: &Report) {
    println!(
        "uwbnav bench latency: {} cycles at {} estimates/s (time scale {}), µs from the \
         acquisition of the newest range used to the publication of the command",
        r.cycles, r.rate_hz, r.time_scale
    );
    for s in &r.runs {
        println!();
        println!("wake {}", s.wake);
        println!(
            "  {:<16} {:>8} {:>8} {:>8} {:>8} {:>9} {:>6}   cpu % of a core",
            "", "p50", "p90", "p99", "p99.9", "max", "n"
        );
        for f in [&s.pipeline, &s.bare_iceoryx2, &s.unix_socket] {
            let name = match f.what.as_str() {
                "pipeline" => "pipeline",
                w if w.starts_with("bare") => "bare iceoryx2",
                _ => "unix socket",
            };
            let procs: Vec<String> = f
                .processes
                .iter()
                .map(|p| format!("{} {:.1}", p.name, p.cpu_pct))
                .collect();
            println!(
                "  {name:<16} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.1} {:>6}   {:.1} ({})",
                f.p50_us,
                f.p90_us,
                f.p99_us,
                f.p999_us,
                f.max_us,
                f.count,
                f.cpu_pct,
                procs.join(", ")
            );
        }
        println!(
            "  ratio p50: pipeline / bare iceoryx2 {:.2}, pipeline / unix socket {:.2}",
            s.ratio_pipeline_to_bare_p50, s.ratio_pipeline_to_socket_p50
        );
        for (hop, p) in &s.pipeline.hops_us {
            let bare = s.bare_iceoryx2.hops_us.get(hop).map_or(f64::NAN, |b| b.p50);
            println!(
                "  hop {hop:<38} p50 pipeline {:.1} us, bare {:.1} us",
                p.p50, bare
            );
        }
    }
}
