//! The baselines of `uwbnav bench latency`: the pipeline's chain of hops with no work in it,
//! three real processes (`uwbnav bench chain --role source|middle|sink`, hidden).
//!
//! Why: a latency figure means little without the floor it sits on. The chain has the
//! pipeline's shape and nothing else: the source publishes a [`UwbRange`] (112 B) at the
//! instants the uwb-reader ranges (anchor j of m at `epoch - (m-1-j)·slot`, one epoch every
//! Ts, divided by the time scale), stamping its acquisition just before publication as the
//! reader does; the middle forwards a [`PoseEstimate`] (184 B) on the last range of a sweep;
//! the sink answers every estimate with a [`PlannerCommand`] (112 B). Each role waits the way
//! its counterpart in the pipeline's launch file says (`[pipeline.uwb_reader|obf_estimator|
//! apf_planner] wake`), with that counterpart's real-time settings and deadlines, so the
//! comparison is with the same wake-up strategy. Two transports:
//!
//! - **iceoryx2**: the pipeline's own services, ports and wake-up loop (the node shell's
//!   [`Waker`]: notifier + listener + WaitSet, or polling), zero-copy, no serialisation: what
//!   the pipeline would cost if estimator and planner did nothing;
//! - **unix-socket**: Unix datagram sockets, each sample serialised with serde as CDR (the
//!   `cdr` crate the recorder uses, little endian): what one would write without shared
//!   memory. The same three strategies: a blocking `recv` (the kernel wakes the receiver, as
//!   the iceoryx2 listener's socket does), a non-blocking `recv` loop, or a blocking `recv`
//!   with a timeout up to shortly before the next datagram is due, then the loop.
//!
//! The control plane (readiness, the start signal) is the pipeline's iceoryx2 health and
//! control topics in both cases; it is not on the measured path.

use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use uwbnav_node::iceoryx2::prelude::*;
use uwbnav_node::wake::{POLL_EVERY, PREDICT_LEAD, PREDICT_WINDOW, Pattern, WakeStrategy};
use uwbnav_node::{
    FirstError, HealthReporter, Ipc, NodeArgs, Waker, Watch, deadline, mono_ns, run_result_text,
    s_to_ns,
};
use uwbnav_types::LaunchFile;
use uwbnav_types::samples::*;

/// A process of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    /// Publishes a range per TDMA slot (the uwb-reader's place).
    Source,
    /// Forwards an estimate on the last range of a sweep (the estimator's place).
    Middle,
    /// Answers each estimate with a command (the planner's place).
    Sink,
}

impl Role {
    /// Every role, in start order (consumers first, so the source's first sample is seen).
    pub const ALL: [Role; 3] = [Role::Sink, Role::Middle, Role::Source];

    /// The process name (health, `ps`).
    pub fn name(self) -> &'static str {
        match self {
            Role::Source => "bench-source",
            Role::Middle => "bench-middle",
            Role::Sink => "bench-sink",
        }
    }
    /// The pipeline process in its place, whose launch-file settings it takes.
    pub fn counterpart(self) -> &'static str {
        match self {
            Role::Source => "uwb-reader",
            Role::Middle => "obf-estimator",
            Role::Sink => "apf-planner",
        }
    }
    fn arg(self) -> &'static str {
        match self {
            Role::Source => "source",
            Role::Middle => "middle",
            Role::Sink => "sink",
        }
    }
}

/// How the chain's samples travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// iceoryx2 shared memory, the pipeline's ports.
    Iceoryx2,
    /// Unix datagram sockets, serde CDR.
    UnixSocket,
}

impl Transport {
    /// The name on the command line.
    pub fn arg(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::UnixSocket => "unix-socket",
        }
    }
}

/// One process of the benchmark's baseline chain (started by `uwbnav bench latency`).
#[derive(Debug, clap::Args)]
pub struct ChainArgs {
    #[command(flatten)]
    node: NodeArgs,
    /// Which process of the chain.
    #[arg(long, value_enum)]
    role: Role,
    /// How the samples travel.
    #[arg(long, value_enum)]
    transport: Transport,
    /// Directory of the sockets (unix-socket).
    #[arg(long, value_name = "DIR")]
    socket_dir: Option<PathBuf>,
}

/// The socket of a role's input (the collector's: the benchmark's).
pub fn socket_path(dir: &std::path::Path, who: &str) -> PathBuf {
    dir.join(format!("{who}.sock"))
}

/// The command line of a chain process.
pub fn chain_args(
    role: Role,
    transport: Transport,
    launch: &std::path::Path,
    domain: &str,
    time_scale: f64,
    socket_dir: &std::path::Path,
) -> Vec<String> {
    let mut v: Vec<String> = ["bench", "chain", "--role", role.arg()]
        .into_iter()
        .chain(["--transport", transport.arg()])
        .map(String::from)
        .collect();
    // the same common arguments as a node of a launch
    v.extend_from_slice(crate::session::NodeCommandLine::new(launch, domain, time_scale).args());
    v.extend(["--socket-dir".into(), socket_dir.display().to_string()]);
    v
}

/// A socket `recv` that found nothing yet (non-blocking, timed out or interrupted), as opposed
/// to a failure.
pub fn no_datagram_yet(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}

/// Run one process of the chain.
pub fn main(args: ChainArgs) -> Result<std::process::ExitCode> {
    let role = args.role;
    let r = run(&args);
    Ok(uwbnav_node::exit_code(role.name(), r))
}

/// What every role sets up: the launch file, the counterpart's real-time settings and wake
/// strategy, the node, the health reporter (ready).
struct Setup {
    lf: LaunchFile,
    ipc: Ipc,
    wake: WakeStrategy,
    k: f64,
    health: HealthReporter,
}

fn run(args: &ChainArgs) -> Result<()> {
    uwbnav_node::init_logging();
    let role = args.role;
    let lf = args
        .node
        .load()
        .with_context(|| format!("{}: cannot start", role.name()))?;
    uwbnav_node::rt::apply(
        role.name(),
        &lf.pipeline.rt(role.counterpart()).unwrap_or_default(),
    );
    let wake = uwbnav_node::wake_strategy(&lf, role.counterpart());
    uwbnav_node::bind_to_parent(role.name())?;
    let ipc = Ipc::new(&args.node.domain, role.name())?;
    let health = HealthReporter::new(&ipc, role.name())?;
    let s = Setup {
        lf,
        ipc,
        wake,
        k: args.node.time_scale,
        health,
    };
    let dir = || {
        args.socket_dir
            .clone()
            .ok_or_else(|| anyhow!("--socket-dir is needed with --transport unix-socket"))
    };
    match (role, args.transport) {
        (Role::Source, t) => source(s, t, args.socket_dir.as_deref()),
        (Role::Middle, Transport::Iceoryx2) => middle_iceoryx2(s),
        (Role::Sink, Transport::Iceoryx2) => sink_iceoryx2(s),
        (Role::Middle, Transport::UnixSocket) => relay_socket(s, Role::Middle, &dir()?),
        (Role::Sink, Transport::UnixSocket) => relay_socket(s, Role::Sink, &dir()?),
    }
}

/// Wait for the benchmark's start signal on `control` (subscribed before the process said it
/// is ready, so that the signal cannot pass before it); false when termination was requested.
fn wait_start(
    ipc: &Ipc,
    listener: &uwbnav_node::iceoryx2::port::listener::Listener<ipc::Service>,
    control: &mut uwbnav_node::Input<Control>,
) -> Result<bool> {
    loop {
        if !uwbnav_node::sleep(ipc, Duration::from_millis(2)) {
            return Ok(false);
        }
        let mut started = false;
        control.drain(listener, |c| started |= c.command == control_command::START)?;
        if started {
            return Ok(true);
        }
    }
}

/// The source: a range at every TDMA instant of the launch file, as the uwb-reader ranges.
fn source(mut s: Setup, transport: Transport, dir: Option<&std::path::Path>) -> Result<()> {
    let m = s.lf.anchors.len();
    let (ts, slot) = (s_to_ns(s.lf.rates.ts), s_to_ns(s.lf.rates.uwb_slot));
    let variance = s.lf.noise.range_std.powi(2);
    let mut iox = match transport {
        Transport::Iceoryx2 => Some(s.ipc.publisher::<UwbRange>(TOPIC_UWB_RANGE)?),
        Transport::UnixSocket => None,
    };
    let sock = match transport {
        Transport::Iceoryx2 => None,
        Transport::UnixSocket => {
            let dir = dir.ok_or_else(|| anyhow!("--socket-dir is needed"))?;
            Some((
                UnixDatagram::unbound().context("socket")?,
                socket_path(dir, Role::Middle.arg()),
            ))
        }
    };
    let (listener, mut control) = s.ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    s.health.publish(health_state::READY, 0, &[])?;
    if !wait_start(&s.ipc, &listener, &mut control)? {
        s.health.finish(0, &[]);
        return Ok(());
    }
    // the first instant is anchor 0 of epoch 1, a few ms from now
    let time = |epoch: u64, j: usize| epoch as i64 * ts - (m - 1 - j) as i64 * slot;
    let t0 = time(1, 0);
    let start = mono_ns() + 5_000_000;
    let (mut epoch, mut j, mut seq) = (1u64, 0usize, 0u64);
    let mut stamp = 0;
    loop {
        let t = time(epoch, j);
        let target = start + ((t - t0) as f64 / s.k) as u64;
        if !uwbnav_node::wake::sleep_until(&s.ipc, s.wake, target) {
            break;
        }
        let a = s.lf.anchors[j];
        let acquired = mono_ns();
        let build = |header| UwbRange {
            header,
            anchor_id: a.id,
            quality: 0,
            anchor: [a.x, a.y, a.z],
            range: 5.0,
            variance,
            epoch_ns: epoch as i64 * ts,
            epoch,
            slot: j as u32,
            sweep_len: m as u32,
        };
        match (&mut iox, &sock) {
            (Some(out), _) => {
                out.publish(t, acquired, 0, build)?;
            }
            (None, Some((sock, to))) => {
                let r = build(Header {
                    seq,
                    stamp_ns: t,
                    origin_mono_ns: acquired,
                    publish_mono_ns: mono_ns(),
                    cause_seq: 0,
                });
                send(sock, to, &r)?;
            }
            (None, None) => bail!("no transport"),
        }
        seq += 1;
        stamp = t;
        s.health.cycles += 1;
        j += 1;
        if j == m {
            j = 0;
            epoch += 1;
        }
    }
    s.health.finish(stamp, &[]);
    Ok(())
}

/// The estimate the middle forwards for the last range of a sweep.
fn estimate_for(header: Header, r: &UwbRange) -> PoseEstimate {
    PoseEstimate {
        header,
        x: r.anchor[0],
        y: r.anchor[1],
        theta: 0.0,
        cov: [0.0; 9],
        oldest_origin_mono_ns: r.header.origin_mono_ns,
        flags: 0,
        ranges_used: r.sweep_len,
        ranges_rejected: 0,
        epoch: r.epoch as u32,
        trigger: estimate_trigger::COMPLETE,
        reserved: 0,
        last_range_seq: r.header.seq,
        last_odometry_seq: NO_SEQ,
    }
}

/// The command the sink answers an estimate with.
fn command_for(header: Header, e: &PoseEstimate) -> PlannerCommand {
    PlannerCommand {
        header,
        v: 0.0,
        omega: 0.0,
        alpha: 0.0,
        gamma: 0.0,
        v_goal: e.x,
        v_tilde: e.y,
        grad: [0.0; 2],
        step: e.epoch,
        status: 0,
        hold_reason: hold_reason::NONE,
        trigger: command_trigger::ESTIMATE,
        reserved: 0,
    }
}

/// The middle over iceoryx2: the estimator's subscription, deadline and wake-up, no work.
fn middle_iceoryx2(mut s: Setup) -> Result<()> {
    let (listener, mut input) = s.ipc.subscriber::<UwbRange>(TOPIC_UWB_RANGE)?;
    let mut out = s.ipc.publisher::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
    let (lf, k) = (&s.lf, s.k);
    let m = lf.anchors.len() as f64;
    let gap = lf
        .rates
        .uwb_slot
        .max(lf.rates.ts - (m - 1.0) * lf.rates.uwb_slot);
    // as the estimator: the sweep's ranges repeat every Ts
    let watch = Watch::periodic(
        Duration::from_secs_f64(lf.rates.ts / k),
        deadline(gap, lf.pipeline.deadline_tolerance, k),
    );
    relay_iceoryx2(&mut s, &listener, &mut input, watch, |r: &UwbRange| {
        if r.slot + 1 == r.sweep_len {
            out.publish(r.epoch_ns, r.header.origin_mono_ns, r.header.seq, |h| {
                estimate_for(h, r)
            })?;
        }
        Ok(())
    })
}

/// The sink over iceoryx2: the planner's subscription, deadline and wake-up, no work.
fn sink_iceoryx2(mut s: Setup) -> Result<()> {
    let (listener, mut input) = s.ipc.subscriber::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
    let mut out = s.ipc.publisher::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let (lf, k) = (&s.lf, s.k);
    let watch = Watch::periodic(
        Duration::from_secs_f64(lf.rates.ts / k),
        deadline(lf.rates.ts, lf.pipeline.deadline_tolerance, k),
    );
    relay_iceoryx2(&mut s, &listener, &mut input, watch, |e: &PoseEstimate| {
        out.publish(
            e.header.stamp_ns,
            e.header.origin_mono_ns,
            e.header.seq,
            |h| command_for(h, e),
        )?;
        Ok(())
    })
}

/// Wait on one input with the node shell's [`Waker`] and hand each sample to `forward`.
fn relay_iceoryx2<T: uwbnav_node::Sample>(
    s: &mut Setup,
    listener: &uwbnav_node::iceoryx2::port::listener::Listener<ipc::Service>,
    input: &mut uwbnav_node::Input<T>,
    watch: Watch,
    mut forward: impl FnMut(&T) -> Result<()>,
) -> Result<()> {
    let waitset = uwbnav_node::waitset()?;
    let mut waker = Waker::new(&waitset, s.wake);
    let g = waker.attach(listener, input, watch)?;
    let tick = waker.interval(Duration::from_secs(1))?;
    s.health.publish(health_state::READY, 0, &[input.health])?;
    let mut buf: Vec<T> = Vec::with_capacity(uwbnav_node::BUFFER);
    let mut err = FirstError::default();
    let health = &mut s.health;
    let result = waker.run(|w| {
        let r = (|| -> Result<()> {
            if w.has_event_from(g) {
                buf.clear();
                input.drain(listener, |x| buf.push(x))?;
                for x in &buf {
                    forward(x)?;
                    health.cycles += 1;
                }
            } else if w.has_missed_deadline(g) {
                input.missed_deadline();
            }
            if w.has_fired(tick) {
                health.publish(health_state::RUNNING, 0, &[input.health])?;
            }
            Ok(())
        })();
        err.check(r)
    })?;
    tracing::info!("{}", run_result_text(&result));
    s.health.finish(0, &[input.health]);
    err.into_result()
}

/// Serialise `sample` (serde CDR, little endian) and send it as one datagram.
fn send<T: serde::Serialize>(sock: &UnixDatagram, to: &std::path::Path, sample: &T) -> Result<()> {
    let bytes = cdr::serialize::<_, _, cdr::CdrLe>(sample, cdr::Infinite)
        .map_err(|e| anyhow!("serialise: {e}"))?;
    sock.send_to(&bytes, to)
        .with_context(|| format!("send to {}", to.display()))?;
    Ok(())
}

/// The middle or the sink over Unix datagram sockets.
fn relay_socket(mut s: Setup, role: Role, dir: &std::path::Path) -> Result<()> {
    let me = socket_path(dir, role.arg());
    let _ = std::fs::remove_file(&me);
    let sock = UnixDatagram::bind(&me).with_context(|| format!("bind {}", me.display()))?;
    let out = UnixDatagram::unbound().context("socket")?;
    let to = match role {
        Role::Middle => Role::Sink.arg(),
        _ => "collector",
    };
    let to = socket_path(dir, to);
    // both inputs repeat every Ts (the middle's: a sweep of ranges)
    let mut waiter = SocketWaiter::new(&sock, s.wake, (s.lf.rates.ts / s.k * 1e9) as u64);
    s.health.publish(health_state::READY, 0, &[])?;
    let mut buf = vec![0u8; 4096];
    while let Some(n) = waiter.next(&s.ipc, &mut buf)? {
        let now_header = |stamp_ns, origin_mono_ns, cause_seq, seq| Header {
            seq,
            stamp_ns,
            origin_mono_ns,
            publish_mono_ns: mono_ns(),
            cause_seq,
        };
        match role {
            Role::Middle => {
                let r: UwbRange =
                    cdr::deserialize(&buf[..n]).map_err(|e| anyhow!("deserialise: {e}"))?;
                waiter.pattern.arrived(r.header.publish_mono_ns);
                if r.slot + 1 == r.sweep_len {
                    let h = now_header(
                        r.epoch_ns,
                        r.header.origin_mono_ns,
                        r.header.seq,
                        s.health.cycles,
                    );
                    send(&out, &to, &estimate_for(h, &r))?;
                    s.health.cycles += 1;
                }
            }
            _ => {
                let e: PoseEstimate =
                    cdr::deserialize(&buf[..n]).map_err(|e| anyhow!("deserialise: {e}"))?;
                waiter.pattern.arrived(e.header.publish_mono_ns);
                let h = now_header(
                    e.header.stamp_ns,
                    e.header.origin_mono_ns,
                    e.header.seq,
                    s.health.cycles,
                );
                send(&out, &to, &command_for(h, &e))?;
                s.health.cycles += 1;
            }
        }
    }
    s.health.finish(0, &[]);
    let _ = std::fs::remove_file(&me);
    Ok(())
}

/// The three wake strategies on a socket: what [`Waker`] does on a WaitSet, with `recv`.
struct SocketWaiter<'s> {
    sock: &'s UnixDatagram,
    wake: WakeStrategy,
    /// The arrivals of the last period (the prediction), fed by the caller.
    pattern: Pattern,
    nonblocking: bool,
}

/// The longest blocking `recv`, so that a termination request is seen.
const SOCKET_BLOCK_MAX: Duration = Duration::from_millis(100);
/// How late a socket's receive timeout may end: two kernel ticks at 250 Hz (it is counted in
/// ticks, rounded up).
const SOCKET_TIMEOUT_SLOP_NS: u64 = 8_000_000;

impl<'s> SocketWaiter<'s> {
    fn new(sock: &'s UnixDatagram, wake: WakeStrategy, period_ns: u64) -> Self {
        if wake != WakeStrategy::Event {
            uwbnav_node::wake::precise_timers();
        }
        Self {
            sock,
            wake,
            pattern: Pattern::new(period_ns),
            nonblocking: false,
        }
    }

    fn set_nonblocking(&mut self, yes: bool) -> Result<()> {
        if self.nonblocking != yes {
            self.sock.set_nonblocking(yes).context("socket mode")?;
            self.nonblocking = yes;
        }
        Ok(())
    }

    /// A blocking `recv` of at most `timeout`.
    fn recv_blocking(&mut self, buf: &mut [u8], timeout: Duration) -> Result<Option<usize>> {
        self.set_nonblocking(false)?;
        let t = timeout.clamp(Duration::from_micros(1), SOCKET_BLOCK_MAX);
        self.sock
            .set_read_timeout(Some(t))
            .context("socket timeout")?;
        self.recv(buf)
    }

    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>> {
        match self.sock.recv(buf) {
            Ok(n) => Ok(Some(n)),
            Err(e) if no_datagram_yet(&e) => Ok(None),
            Err(e) => Err(e).context("recv"),
        }
    }

    /// Poll until a datagram or `until` (ns).
    fn spin(&mut self, ipc: &Ipc, buf: &mut [u8], until: u64) -> Result<Option<usize>> {
        self.set_nonblocking(true)?;
        let mut next_check = mono_ns() + POLL_EVERY.as_nanos() as u64;
        loop {
            if let Some(n) = self.recv(buf)? {
                return Ok(Some(n));
            }
            let now = mono_ns();
            if now >= until {
                return Ok(None);
            }
            if now >= next_check {
                if !uwbnav_node::sleep(ipc, Duration::ZERO) {
                    return Ok(None);
                }
                next_check = now + POLL_EVERY.as_nanos() as u64;
            }
            std::thread::yield_now();
        }
    }

    /// The next datagram into `buf` (its length), or None when termination is requested.
    fn next(&mut self, ipc: &Ipc, buf: &mut [u8]) -> Result<Option<usize>> {
        loop {
            if !uwbnav_node::sleep(ipc, Duration::ZERO) {
                return Ok(None);
            }
            let now = mono_ns();
            let got = match self.wake {
                WakeStrategy::Event => self.recv_blocking(buf, SOCKET_BLOCK_MAX)?,
                WakeStrategy::Spin => {
                    self.spin(ipc, buf, now + SOCKET_BLOCK_MAX.as_nanos() as u64)?
                }
                WakeStrategy::Predictive => {
                    let lead = PREDICT_LEAD.as_nanos() as u64;
                    let window = PREDICT_WINDOW.as_nanos() as u64;
                    if let Some(due) = self.pattern.next_due(now, window) {
                        let wake_at = due.saturating_sub(lead);
                        if now >= wake_at {
                            self.spin(ipc, buf, due + window)?
                        } else if wake_at - now > SOCKET_TIMEOUT_SLOP_NS {
                            // a socket timeout is counted in kernel ticks (4 ms here) and
                            // rounded up: block for what cannot overshoot, sleep the rest
                            let t = wake_at - now - SOCKET_TIMEOUT_SLOP_NS;
                            self.recv_blocking(buf, Duration::from_nanos(t))?
                        } else {
                            std::thread::sleep(Duration::from_nanos(wake_at - now));
                            None
                        }
                    } else {
                        self.recv_blocking(buf, SOCKET_BLOCK_MAX)?
                    }
                }
            };
            if got.is_some() {
                return Ok(got);
            }
        }
    }
}
