//! The process set of a run: start the binaries next to `uwbnav`, watch them, stop them,
//! and clean what their domain left in shared memory.
//!
//! Shared by `uwbnav launch` (the simulated robot's five processes and the recorder) and
//! `uwbnav replay` (estimator, planner, recorder and replayer): both must start processes the
//! same way, reap them without losing their CPU time, and stop them in an order that lets the
//! recorder read every sample before its publisher goes away.
//!
//! Every process is started with the launcher's pid in its environment
//! ([`uwbnav_node::PARENT_PID_ENV`]), so that it dies with the launcher however the launcher
//! ends ([`uwbnav_node::bind_to_parent`]), and with the runtime directory the launcher uses,
//! so that both find the same iceoryx2 root. A process a signal ended is reported by the
//! signal's name (`killed by SIGKILL`).

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nix::sys::signal::{Signal, kill};
use nix::sys::wait::{Id, WaitPidFlag, waitid};
use nix::unistd::Pid;
use serde::Serialize;
use uwbnav_node::iceoryx2::port::listener::Listener;
use uwbnav_node::iceoryx2::prelude::ipc;
use uwbnav_node::{Input, Ipc, Output};
use uwbnav_types::samples::{Control, Health, NAME_LEN, control_command, name_str};

/// How long the processes may take to start and connect.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(20);
/// How long a process may take to exit after SIGTERM before SIGKILL.
pub const STOP_TIMEOUT: Duration = Duration::from_secs(3);

/// CPU time (user + system) of a live or zombie process, s: the scheduler's account to the
/// nanosecond (`/proc/PID/task/*/schedstat`, every thread), or where that is missing the
/// clock ticks of `/proc/PID/stat` (10 ms each: too coarse for a short benchmark).
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    schedstat_seconds(pid).or_else(|| stat_seconds(pid))
}

fn schedstat_seconds(pid: u32) -> Option<f64> {
    let mut ns = 0u64;
    let mut any = false;
    for e in std::fs::read_dir(format!("/proc/{pid}/task"))
        .ok()?
        .flatten()
    {
        let text = std::fs::read_to_string(e.path().join("schedstat")).ok()?;
        ns += text.split_whitespace().next()?.parse::<u64>().ok()?;
        any = true;
    }
    any.then_some(ns as f64 * 1e-9)
}

fn stat_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // after the comm: state is field 3, utime 14, stime 15 (1-based) -> index 11, 12
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    let hz = nix::unistd::sysconf(nix::unistd::SysconfVar::CLK_TCK)
        .ok()
        .flatten()
        .unwrap_or(100) as f64;
    Some(ticks / hz)
}

/// A signal's name (`SIGKILL`), or its number where it has none.
pub fn signal_name(sig: i32) -> String {
    nix::sys::signal::Signal::try_from(sig)
        .map(|s| s.as_str().to_string())
        .unwrap_or_else(|_| format!("signal {sig}"))
}

/// How a process ended: `exited with code 2`, `killed by SIGKILL`, or `running`.
pub fn describe_end(exit: Option<i32>, signal: Option<i32>) -> String {
    match (signal, exit) {
        (Some(s), _) => format!("killed by {}", signal_name(s)),
        (None, Some(c)) => format!("exited with code {c}"),
        (None, None) => "running".into(),
    }
}

/// One process of the run.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessReport {
    /// Role.
    pub name: String,
    /// Process id.
    pub pid: u32,
    /// User + system CPU time, s.
    pub cpu_s: f64,
    /// CPU time per simulated second, s/s (a fraction of one core at 1x).
    pub cpu_per_sim_s: f64,
    /// CPU time from the start signal to the end of the run (not the start-up and the
    /// shutdown; where that was not marked, all of it), s.
    pub cpu_run_s: f64,
    /// Exit code (-1 when killed by a signal).
    pub exit_code: i32,
    /// The signal that ended it (`SIGKILL`, `SIGSEGV`, ...), when one did.
    pub signal: Option<String>,
    /// SIGKILL was needed.
    pub killed: bool,
    /// Times it was restarted by the launcher's supervision.
    pub restarts: u32,
}

impl Proc {
    /// Its line of a summary; `sim_time_s` (0 when there is none) scales the CPU time.
    pub fn report(&self, sim_time_s: f64) -> ProcessReport {
        ProcessReport {
            name: self.role.to_string(),
            pid: self.pid,
            cpu_s: self.cpu_s + self.cpu_earlier_s,
            cpu_per_sim_s: if sim_time_s > 0.0 {
                (self.cpu_s + self.cpu_earlier_s) / sim_time_s
            } else {
                0.0
            },
            cpu_run_s: match self.cpu_marks {
                Some((start, end)) => (end - start).max(0.0),
                None => self.cpu_s,
            },
            exit_code: self.exit.unwrap_or(-1),
            signal: self.signal.map(signal_name),
            killed: self.killed,
            restarts: self.restarts,
        }
    }

    /// Note its CPU time at the start of the measured run.
    pub fn mark_start(&mut self) {
        let c = cpu_seconds(self.pid).unwrap_or(self.cpu_s);
        self.cpu_marks = Some((c, c));
    }

    /// Note its CPU time at the end of the measured run.
    pub fn mark_end(&mut self) {
        let c = cpu_seconds(self.pid).unwrap_or(self.cpu_s);
        if let Some((_, end)) = self.cpu_marks.as_mut() {
            *end = c;
        }
    }

    /// Start it again with `spec` (its previous incarnation has exited and been reaped).
    pub fn respawn(&mut self, dir: &Path, spec: &Spec, who: &str) -> Result<()> {
        let mut new = start(dir, std::slice::from_ref(spec), who)?;
        let Some(n) = new.pop() else {
            bail!("{} was not restarted", spec.role);
        };
        self.cpu_earlier_s += self.cpu_s;
        // the marks were of the previous incarnation: the run's CPU is then all of it
        self.cpu_marks = None;
        self.child = n.child;
        self.pid = n.pid;
        self.cpu_s = 0.0;
        self.exit = None;
        self.signal = None;
        self.killed = false;
        self.restarts += 1;
        self.restart_at = None;
        Ok(())
    }
}

/// A start cut short by SIGINT or SIGTERM: the processes started so far, stopped and
/// reaped, so that the run can still be summarised.
#[derive(Debug)]
pub struct StartInterrupted {
    /// The processes started so far (all exited).
    pub procs: Vec<Proc>,
}

impl std::fmt::Display for StartInterrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted while the processes were starting")
    }
}

impl std::error::Error for StartInterrupted {}

/// A started process.
#[derive(Debug)]
pub struct Proc {
    /// Role (the binary's name).
    pub role: &'static str,
    child: Child,
    /// Process id.
    pub pid: u32,
    /// CPU time so far (final once reaped), s.
    pub cpu_s: f64,
    /// Exit code once reaped (-1 when killed by a signal).
    pub exit: Option<i32>,
    /// The signal that killed it, once reaped (None when it exited).
    pub signal: Option<i32>,
    /// SIGKILL was needed.
    pub killed: bool,
    /// CPU time at the start and the end of the measured run ([`Self::mark_start`]).
    cpu_marks: Option<(f64, f64)>,
    /// Times it was restarted by the launcher's supervision.
    pub restarts: u32,
    /// CPU time of its earlier incarnations, s.
    pub cpu_earlier_s: f64,
    /// When it is to be restarted.
    pub restart_at: Option<Instant>,
    /// Supervision has given up on it and the run goes on without it (a recorder whose file
    /// failed).
    pub retired: bool,
}

impl Proc {
    /// Note how a reaped process ended.
    fn reaped(&mut self, status: std::process::ExitStatus) {
        self.exit = Some(status.code().unwrap_or(-1));
        self.signal = status.signal();
    }

    /// How it ended, for messages: `exited with code 2`, `killed by SIGKILL` (or `running`).
    pub fn how_it_ended(&self) -> String {
        describe_end(self.exit, self.signal)
    }

    /// Reap the process if it has exited, reading its CPU time first (while a zombie).
    pub fn poll_exit(&mut self) -> Result<bool> {
        if self.exit.is_some() {
            return Ok(true);
        }
        let flags = WaitPidFlag::WEXITED | WaitPidFlag::WNOHANG | WaitPidFlag::WNOWAIT;
        match waitid(Id::Pid(Pid::from_raw(self.pid as i32)), flags) {
            Ok(nix::sys::wait::WaitStatus::StillAlive) => {
                if let Some(c) = cpu_seconds(self.pid) {
                    self.cpu_s = c;
                }
                Ok(false)
            }
            Ok(_) | Err(_) => {
                if let Some(c) = cpu_seconds(self.pid) {
                    self.cpu_s = c;
                }
                let status = self.child.wait().context("wait for a process")?;
                self.reaped(status);
                Ok(true)
            }
        }
    }
}

/// A process to start: its role (binary name) and its arguments.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Role: the binary next to `uwbnav`.
    pub role: &'static str,
    /// Command line.
    pub args: Vec<String>,
    /// The program, when it is not the binary named `role` (the benchmark's chain runs
    /// `uwbnav` itself).
    pub program: Option<PathBuf>,
}

/// Start every process of `specs` from `dir`, in order (stopping those started if one
/// cannot be). Standard output goes nowhere; standard error is the user's.
pub fn start(dir: &Path, specs: &[Spec], who: &str) -> Result<Vec<Proc>> {
    let mut procs = Vec::new();
    let runtime = uwbnav_node::domain::runtime_dir()?;
    for spec in specs {
        let exe = spec.program.clone().unwrap_or_else(|| dir.join(spec.role));
        let child = std::process::Command::new(&exe)
            .args(&spec.args)
            // it dies with this launcher, and finds the same private runtime directory
            .env(uwbnav_node::PARENT_PID_ENV, std::process::id().to_string())
            .env(uwbnav_node::domain::RUNTIME_DIR_ENV, &runtime)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn();
        let child = match child {
            Ok(c) => c,
            Err(e) => {
                stop_all(&mut procs);
                bail!(
                    "cannot start {} ({e}): build every binary with `cargo build --release \
                     --workspace`",
                    exe.display()
                );
            }
        };
        let pid = child.id();
        eprintln!("uwbnav {who}: {} pid {pid}", spec.role);
        procs.push(Proc {
            role: spec.role,
            child,
            pid,
            cpu_s: 0.0,
            exit: None,
            signal: None,
            killed: false,
            cpu_marks: None,
            restarts: 0,
            cpu_earlier_s: 0.0,
            restart_at: None,
            retired: false,
        });
    }
    Ok(procs)
}

/// SIGTERM one process (if it is still running).
pub fn terminate(p: &mut Proc) {
    if !p.poll_exit().unwrap_or(true) {
        let _ = kill(Pid::from_raw(p.pid as i32), Signal::SIGTERM);
    }
}

/// SIGTERM every live process, SIGKILL what is left after [`STOP_TIMEOUT`], reap all.
pub fn stop_all(procs: &mut [Proc]) {
    for p in procs.iter_mut() {
        if !p.poll_exit().unwrap_or(true) {
            let _ = kill(Pid::from_raw(p.pid as i32), Signal::SIGTERM);
        }
    }
    let t0 = Instant::now();
    loop {
        let mut all = true;
        for p in procs.iter_mut() {
            all &= p.poll_exit().unwrap_or(true);
        }
        if all {
            return;
        }
        if t0.elapsed() > STOP_TIMEOUT {
            for p in procs.iter_mut() {
                if p.exit.is_none() {
                    eprintln!("uwbnav launch: {} did not stop: SIGKILL", p.role);
                    let _ = kill(Pid::from_raw(p.pid as i32), Signal::SIGKILL);
                    p.killed = true;
                    let _ = p.poll_exit();
                    if p.exit.is_none()
                        && let Ok(s) = p.child.wait()
                    {
                        p.reaped(s);
                    }
                }
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// How long the end of a run waits for its observers to detach ([`wait_for_observers`]).
pub const OBSERVERS_TIMEOUT: Duration = Duration::from_secs(1);

/// Wait until the observers of the domain (`uwbnav top`, `uwbnav topic`: they detach when the
/// lock says the run is ending, within 100 ms) are gone, at most [`OBSERVERS_TIMEOUT`], so
/// that the shared memory the run then removes is its own and the summary's leftover files
/// are the run's. One still attached after it is named; the run ends all the same.
pub fn wait_for_observers(ipc: &Ipc) {
    let t0 = Instant::now();
    loop {
        match ipc.live_observers() {
            Ok(0) => return,
            Ok(n) if t0.elapsed() > OBSERVERS_TIMEOUT => {
                eprintln!(
                    "uwbnav: {n} observer(s) of domain {} did not detach within \
                     {OBSERVERS_TIMEOUT:?}",
                    ipc.domain()
                );
                return;
            }
            Ok(_) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => {
                eprintln!("uwbnav: {e:#}");
                return;
            }
        }
    }
}

/// Stop a run's processes in the order that loses nothing: every process but the recorder
/// first (SIGTERM; `observe` runs meanwhile, to collect their last samples), then the
/// recorder, which reads what they published last before it closes its file. SIGKILL for
/// whatever is left after the timeouts.
pub fn stop_in_order(procs: &mut [Proc], mut observe: impl FnMut() -> Result<()>) -> Result<()> {
    // the observers last: the recorder reads everything published, the fake robot's board
    // receives the motor-driver's last stop
    let last = |p: &Proc| STARTS_ALONE.contains(&p.role);
    for p in procs.iter_mut().filter(|p| !last(p)) {
        terminate(p);
    }
    let t_stop = Instant::now();
    let mut recorder_stopped = false;
    let result = loop {
        if let Err(e) = observe() {
            break Err(e);
        }
        let mut all = true;
        for p in procs.iter_mut().filter(|p| !last(p)) {
            all &= p.poll_exit().unwrap_or(true);
        }
        if (all || t_stop.elapsed() > STOP_TIMEOUT) && !recorder_stopped {
            for p in procs.iter_mut().filter(|p| last(p)) {
                terminate(p);
            }
            recorder_stopped = true;
        }
        if procs.iter_mut().all(|p| p.poll_exit().unwrap_or(true))
            || t_stop.elapsed() > 2 * STOP_TIMEOUT
        {
            break Ok(());
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    stop_all(procs);
    observe()?;
    result
}

/// Wait until every process has created its ports (its first health sample says so); stop
/// them all if one exits first, on Ctrl-C or SIGTERM (a [`StartInterrupted`]), or after
/// [`CONNECT_TIMEOUT`]. `ready` holds the
/// roles known to be ready (it grows); `seen` gets every health sample.
pub fn connect(
    ipc: &Ipc,
    listener: &Listener<ipc::Service>,
    health: &mut Input<Health>,
    procs: &mut [Proc],
    ready: &mut std::collections::BTreeSet<String>,
    mut seen: impl FnMut(&Health),
) -> Result<()> {
    let t0 = Instant::now();
    let roles: std::collections::BTreeSet<&str> = procs.iter().map(|p| p.role).collect();
    let r = (|| -> Result<()> {
        while !roles.iter().all(|r| ready.contains(*r)) {
            if !uwbnav_node::sleep(ipc, Duration::from_millis(2)) {
                return Err(StartInterrupted { procs: Vec::new() }.into());
            }
            health.drain(listener, |h| {
                ready.insert(name_str(&h.process));
                seen(&h);
            })?;
            for p in procs.iter_mut() {
                if p.poll_exit()? {
                    bail!("{} {} while starting", p.role, p.how_it_ended());
                }
            }
            if t0.elapsed() > CONNECT_TIMEOUT {
                bail!(
                    "the processes did not connect within {CONNECT_TIMEOUT:?} (ready: {ready:?})"
                );
            }
        }
        Ok(())
    })();
    if r.is_err() {
        stop_all(procs);
    }
    r
}

/// Send the start signal on the control topic: robot-sim starts simulated time (or the
/// replayer its recording, a benchmark chain its source) on it. Every process subscribed to
/// control before it said it was ready, so the signal cannot pass it.
pub fn send_start(control: &mut Output<Control>) -> Result<()> {
    send_control(control, control_command::START)
}

/// Send `command` ([`control_command`]) on the control topic.
pub fn send_control(control: &mut Output<Control>, command: u32) -> Result<()> {
    control.publish(0, uwbnav_node::mono_ns(), 0, |header| Control {
        header,
        command,
        reserved: 0,
        input: [0; NAME_LEN],
    })?;
    Ok(())
}

/// Start a run's processes and wait until each has connected: the recorder first (when
/// there is one) and alone, so that it is subscribed to every topic before anything is
/// published and records every sample from seq 0; then the fake robot of a HIL run, alone,
/// so that its pseudo-terminals exist before a reader opens them; then the others.
#[allow(clippy::too_many_arguments)]
pub fn start_connected(
    ipc: &Ipc,
    listener: &Listener<ipc::Service>,
    health: &mut Input<Health>,
    dir: &Path,
    specs: &[Spec],
    who: &str,
    mut seen: impl FnMut(&Health),
) -> Result<Vec<Proc>> {
    // the recorder (subscribed before anything is published) and the fake robot (its
    // pseudo-terminals exist before a reader opens them) start alone, each connected first
    let alone = specs
        .iter()
        .take_while(|s| STARTS_ALONE.contains(&s.role))
        .count();
    let mut ready = std::collections::BTreeSet::new();
    let mut procs = Vec::new();
    for stage in specs[..alone]
        .chunks(1)
        .chain(std::iter::once(&specs[alone..]))
    {
        match start(dir, stage, who) {
            Ok(more) => procs.extend(more),
            Err(e) => {
                stop_all(&mut procs);
                return Err(e);
            }
        }
        if let Err(e) = connect(ipc, listener, health, &mut procs, &mut ready, &mut seen) {
            // the processes started so far go with an interruption (they are stopped)
            return Err(if e.is::<StartInterrupted>() {
                StartInterrupted { procs }.into()
            } else {
                e
            });
        }
    }
    Ok(procs)
}

/// The processes that start alone, in this order, before the others: the recorder and the
/// fake robot of a hardware-in-the-loop run. They are also stopped last.
pub const STARTS_ALONE: [&str; 2] = ["recorder", "fake-robot"];

/// The processes that drive real wheels: a stop is theirs to acknowledge, and latched across
/// their restarts (the motor-driver on a board of uwbnav's own, the ros2-bridge on a ROS 2
/// robot's `/cmd_vel`; a pipeline has one at most).
pub const WHEEL_DRIVERS: [&str; 2] = ["motor-driver", "ros2-bridge"];

/// A process that holds an emergency stop, latched across its restarts: the planner and the
/// wheels' drivers.
pub fn latches_estop(role: &str) -> bool {
    role == "apf-planner" || WHEEL_DRIVERS.contains(&role)
}
