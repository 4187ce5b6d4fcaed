//! The process shell every uwbnav pipeline process uses.
//!
//! Why a crate of its own: every process of the pipeline (readers, estimator, planner,
//! robot-sim, and the launcher observing them) must build its iceoryx2 node, its services and
//! its ports *the same way*: iceoryx2 checks the settings of a service against the ones it was
//! created with, so one function ([`Ipc::services`]) builds them all. Around that it gives each
//! process the same command line ([`NodeArgs`]), logging ([`init_logging`]), real-time setup
//! ([`rt::apply`]), monotonic clock ([`mono_ns`]), per-stream deadline and health counters
//! ([`Input`], [`HealthReporter`]), one wake-up loop with the launch file's wake strategy
//! (event, spin or predictive) and the deadlines it monitors ([`wake`], [`Waker`]), serial devices that are reopened by path when lost
//! ([`serial`]) and clean shutdown on SIGINT/SIGTERM (iceoryx2 catches both;
//! the WaitSet returns and dropping the ports and the node removes the process's shared memory).
//!
//! Domains: a domain name isolates one pipeline from every other on the machine. Its services
//! are named `uwbnav/<domain>/<topic>` *and* live under the iceoryx2 prefix `uwbnav_<domain>_`,
//! so their files in `/dev/shm` and under iceoryx2's root carry the domain in their names and
//! two pipelines never share a service, a node list or a dead-node cleanup. iceoryx2's root is
//! the user's private runtime directory, and a launcher owns its domain exclusively: see
//! [`domain`].
//!
//! Supervision: a process started by a launcher dies with it ([`bind_to_parent`]: the kernel
//! sends SIGTERM when the launcher exits, however it exits), and a restarted process continues
//! the seqs of its predecessor (`--seq-start TOPIC=N`, given by the launcher that observed
//! them), so that a restart never looks like a publisher starting again from 0.
#![deny(unsafe_code)]

pub mod domain;
pub mod rt;
pub mod serial;
pub mod truth;
pub mod wake;

use std::fmt::Debug;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use iceoryx2::node::NodeView;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetRunResult};
use uwbnav_types::samples::*;
use uwbnav_types::{LaunchFile, WakeStrategy};

pub use iceoryx2;
pub use wake::{InputId, TimerId, Waker, Watch, Woken};

/// Queue depth of every subscriber, and the most samples a service keeps per subscriber.
///
/// The fastest stream is the ground truth at 200 Hz of simulated time, 2 kHz at
/// `--time-scale 10`: 64 samples cover a 32 ms stall of a consumer without loss.
pub const BUFFER: usize = 64;
/// Queue depth of the recorder's subscribers (the most a service allows): 128 ms of the
/// 2 kHz ground truth at `--time-scale 10`, so a recorder the host stalls loses nothing.
pub const RECORDER_BUFFER: usize = 256;
/// Most publishers of one service (the health topic has one per process).
pub const MAX_PUBLISHERS: usize = 8;
/// Most subscribers of one service (the consumers and the launcher).
pub const MAX_SUBSCRIBERS: usize = 8;
/// Subscriber slots of a service an observer ([`Ipc::observer`]) leaves free for the
/// pipeline: a process being restarted takes its slot again.
pub const OBSERVER_RESERVE: usize = 2;
/// The first part of an observer's node name ([`Ipc::observer`]).
pub const OBSERVER_PREFIX: &str = "observer-";
/// Most nodes that may open one service.
pub const MAX_NODES: usize = 16;

/// CLOCK_MONOTONIC now, ns. System-wide, so stamps compare across processes.
pub fn mono_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => (ts.tv_sec() as u64).saturating_mul(1_000_000_000) + ts.tv_nsec() as u64,
        // CLOCK_MONOTONIC cannot fail on Linux; 0 marks "unknown" if it ever did
        Err(_) => 0,
    }
}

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

/// Exit code of a recorder whose recording failed (disk full, an I/O error): it ran to the
/// end without its file, and said why in its account. A launcher does not restart it.
pub const EXIT_RECORDING_FAILED: u8 = 3;

/// Exit code of a lockstep replayer that could not reproduce the recorded run (a process
/// restart it cannot repeat, or recorded events the replay never reached): it said why.
pub const EXIT_NOT_REPRODUCED: u8 = 4;

/// The environment variable by which a launcher tells its processes its pid, so that they die
/// with it ([`bind_to_parent`]).
pub const PARENT_PID_ENV: &str = "UWBNAV_LAUNCHER_PID";

/// Die with the launcher: when the process was started by one (it names itself in
/// [`PARENT_PID_ENV`]), ask the kernel for SIGTERM when the launcher exits (PR_SET_PDEATHSIG;
/// iceoryx2's handler turns it into a clean shutdown: the planner's last command, the
/// recorder's closed file), and exit at once if the launcher is already gone. Without a
/// launcher (a process started by hand) it does nothing.
pub fn bind_to_parent(role: &str) -> Result<()> {
    let Some(parent) = std::env::var(PARENT_PID_ENV)
        .ok()
        .and_then(|p| p.parse::<i32>().ok())
    else {
        return Ok(());
    };
    nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM)
        .map_err(|e| anyhow!("{role}: cannot ask to die with the launcher: {e}"))?;
    // the launcher may have died before the request: then we were re-parented already
    if nix::unistd::getppid().as_raw() != parent {
        bail!("{role}: the launcher (pid {parent}) has exited");
    }
    Ok(())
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

/// The wake strategy of `role` in the launch file (`[pipeline.<role>] wake`; event for a role
/// the file has no section for).
pub fn wake_strategy(lf: &LaunchFile, role: &str) -> WakeStrategy {
    lf.pipeline.rt(role).unwrap_or_default().wake
}

/// Set up a pipeline process: logging, the launch file, the real-time settings of `role`
/// from it, and the iceoryx2 node in the domain.
pub fn start(role: &str, args: &NodeArgs) -> Result<(LaunchFile, Ipc)> {
    init_logging();
    bind_to_parent(role)?;
    let lf = args
        .load()
        .with_context(|| format!("{role}: cannot start"))?;
    rt::apply(role, &lf.pipeline.rt(role).unwrap_or_default());
    let mut ipc = Ipc::new(&args.domain, role)?;
    ipc.seq_start = args.seq_start.iter().cloned().collect();
    tracing::info!(
        "{role} pid {} in domain {} (time scale {}, wake {})",
        std::process::id(),
        args.domain,
        args.time_scale,
        wake_strategy(&lf, role)
    );
    Ok((lf, ipc))
}

/// No command-line flags beyond [`NodeArgs`] (see [`run_process`]).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct NoFlags {}

/// `--lockstep`, the flag of the processes that act on deadlines (see [`run_process`]).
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

/// The `main` of a pipeline process: parse its command line, [`NodeArgs`] then the process's
/// own flags `F` (`--help` names the program `role` and describes it as `about`), run `run`
/// on them, and exit with [`exit_code`] of its result.
pub fn run_process<F: clap::Args>(
    role: &'static str,
    about: &'static str,
    run: impl FnOnce(NodeArgs, F) -> Result<()>,
) -> std::process::ExitCode {
    use clap::{Args, FromArgMatches};
    let command = clap::Command::new(role)
        .version(env!("CARGO_PKG_VERSION"))
        .about(about);
    let mut matches = F::augment_args(NodeArgs::augment_args(command)).get_matches();
    let parsed = NodeArgs::from_arg_matches_mut(&mut matches)
        .and_then(|node| Ok((node, F::from_arg_matches_mut(&mut matches)?)));
    let (node, flags) = parsed.unwrap_or_else(|e| e.exit());
    exit_code(role, run(node, flags))
}

/// Run a process's main function and turn its result into an exit code: 0 on a clean
/// shutdown, 2 with the error's chain on standard error (dropped, not a panic, when standard
/// error is closed: the exit code still says it).
pub fn exit_code(role: &str, r: Result<()>) -> std::process::ExitCode {
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "{role}: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

/// A domain name must be short and made of `[A-Za-z0-9_-]` (it becomes part of file names).
pub fn check_domain(domain: &str) -> Result<()> {
    if domain.is_empty()
        || domain.len() > 40
        || !domain
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
    {
        bail!(
            "bad --domain `{domain}`: use 1 to 40 letters, digits, `-` or `_` (it names \
             shared-memory files)"
        );
    }
    Ok(())
}

/// Install the handlers of SIGINT and SIGTERM now. iceoryx2 installs them lazily, at the
/// first wait on a node or WaitSet, so a signal that came before (a `systemctl stop` or a
/// `timeout` while a launch was still parsing its file or starting its processes) took the
/// default action: the launcher died with exit 143, wrote no summary, and left its lock. Once
/// installed, the signal is only recorded, and the next wait reports the termination request.
pub fn catch_termination_signals() {
    let _ = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
}

/// SIGINT or SIGTERM has reached this process (see [`catch_termination_signals`]). The
/// signal is taken: the caller acts on it (a WaitSet or [`sleep`] no longer sees it).
pub fn termination_requested() -> bool {
    iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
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

/// The iceoryx2 file prefix of a domain: its shared-memory files start with it.
pub fn domain_prefix(domain: &str) -> String {
    format!("uwbnav_{domain}_")
}

/// Logs through `tracing`, to standard error, level from `RUST_LOG` (default `info` for our
/// crates, `warn` otherwise); iceoryx2's own log from `IOX2_LOG_LEVEL` (default warn).
///
/// A line that cannot be written (standard error is a pipe whose reader went away) is
/// dropped: the subscriber's own report of the failure would be an `eprintln!`, which
/// panics on the same closed pipe and would take a pipeline process down with it.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .log_internal_errors(false)
        .try_init();
    set_log_level_from_env_or(LogLevel::Warn);
}

/// How long an input stream may stay silent, in real time: its period (pipeline time) times
/// the tolerance, divided by the time scale.
pub fn deadline(period_s: f64, tolerance: f64, time_scale: f64) -> Duration {
    Duration::from_secs_f64((period_s * tolerance / time_scale).max(1e-4))
}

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

/// Seconds to pipeline nanoseconds, rounded.
pub fn s_to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// A sample with the common header.
pub trait Sample: Debug + Copy + ZeroCopySend + 'static {
    /// The header.
    fn header(&self) -> &Header;
    /// The header, to change.
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! sample {
    ($($t:ty),*) => {$(
        impl Sample for $t {
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
    )*};
}
sample!(
    UwbRange,
    WheelOdometry,
    PoseEstimate,
    PlannerCommand,
    GroundTruth,
    Health,
    Progress,
    Control
);

/// One process's iceoryx2 node in its domain.
pub struct Ipc {
    node: Node<ipc::Service>,
    domain: String,
    /// The first seq of the publisher of each topic named (a restarted process's).
    seq_start: std::collections::HashMap<String, u64>,
}

impl Ipc {
    /// The node of `role` in `domain`, and the domain's shared memory left owner-only
    /// ([`domain::tighten_domain`]: the node counter iceoryx2 creates writable by everyone).
    pub fn new(domain: &str, role: &str) -> Result<Self> {
        check_domain(domain)?;
        // the user's private directory, not the world-shared /tmp/iceoryx2/
        Self::with_root(domain, role, domain::iceoryx2_root()?)
    }

    /// The node of `role` in the running pipeline `live` (a command joining it: `uwbnav
    /// estop`, `uwbnav top`): in the runtime directory the pipeline's lock names, which is
    /// another than this command's own when the two were started with different
    /// environments (a systemd service's `UWBNAV_RUNTIME_DIR`, a login shell's).
    pub fn join(live: &domain::LiveDomain, role: &str) -> Result<Self> {
        check_domain(&live.domain)?;
        let root = match &live.runtime {
            Some(runtime) => {
                let root = runtime.join("iceoryx2");
                domain::private_dir(&root)?;
                root
            }
            None => domain::iceoryx2_root()?,
        };
        Self::with_root(&live.domain, role, root)
    }

    /// The node of `role` in `domain` with iceoryx2's files under `root`.
    fn with_root(domain: &str, role: &str, root: PathBuf) -> Result<Self> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(domain_prefix(domain).as_bytes())
            .map_err(|e| anyhow!("domain prefix for `{domain}`: {e:?}"))?;
        let root_text = format!("{}/", root.display());
        let root_path = iceoryx2::prelude::Path::new(root_text.as_bytes())
            .map_err(|e| anyhow!("iceoryx2 root {root_text}: {e:?}"))?;
        config.global.set_root_path(&root_path);
        let node = NodeBuilder::new()
            .name(&NodeName::new(role).map_err(|e| anyhow!("node name `{role}`: {e:?}"))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(|e| anyhow!("cannot create the iceoryx2 node of {role}: {e:?}"))?;
        // iceoryx2 made its node counter writable by everyone if this node created it
        domain::tighten_domain(domain)?;
        Ok(Self {
            node,
            domain: domain.to_string(),
            seq_start: Default::default(),
        })
    }

    /// The node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The domain.
    pub fn domain(&self) -> &str {
        &self.domain
    }

    /// Remove what the dead nodes of the domain left (a SIGKILLed process cannot clean up its
    /// shared memory); returns how many were cleaned. The supervisor calls it before it
    /// restarts a process, so the new one finds its services' publisher and subscriber slots
    /// free.
    pub fn clean_dead_nodes(&self) -> Result<usize> {
        let mut dead = Vec::new();
        Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = state {
                dead.push(view);
            }
            CallbackProgression::Continue
        })
        .map_err(|e| anyhow!("cannot list the nodes of domain {}: {e:?}", self.domain))?;
        let mut cleaned = 0;
        for view in dead {
            match view.try_remove_stale_resources() {
                Ok(()) => cleaned += 1,
                Err(e) => tracing::warn!("cannot clean a dead node of {}: {e:?}", self.domain),
            }
        }
        Ok(cleaned)
    }

    /// The publish-subscribe and event services of `topic`, with the settings every process
    /// uses (the one place they are set).
    #[allow(clippy::type_complexity)]
    pub fn services<T: Sample>(
        &self,
        topic: &str,
    ) -> Result<(
        PubSubFactory<ipc::Service, T, ()>,
        EventFactory<ipc::Service>,
    )> {
        self.open_services(topic, true)?
            .ok_or_else(|| anyhow!("the service of {topic} was not created"))
    }

    /// [`Self::services`], created if missing (`create`), else opened only: `None` when the
    /// domain has no such service.
    #[allow(clippy::type_complexity)]
    fn open_services<T: Sample>(
        &self,
        topic: &str,
        create: bool,
    ) -> Result<
        Option<(
            PubSubFactory<ipc::Service, T, ()>,
            EventFactory<ipc::Service>,
        )>,
    > {
        use iceoryx2::service::builder::event::EventOpenError;
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
        let name = format!("uwbnav/{}/{topic}", self.domain);
        let service_name: ServiceName = name
            .as_str()
            .try_into()
            .map_err(|e| anyhow!("service name `{name}`: {e:?}"))?;
        let pubsub = self
            .node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(RECORDER_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .enable_safe_overflow(true);
        let pubsub = if create {
            pubsub.open_or_create().map_err(|e| format!("{e:?}"))
        } else {
            match pubsub.open() {
                Err(PublishSubscribeOpenError::DoesNotExist) => return Ok(None),
                r => r.map_err(|e| format!("{e:?}")),
            }
        }
        .map_err(|e| anyhow!("cannot open the service {name}: {e}"))?;
        let event = self
            .node
            .service_builder(&service_name)
            .event()
            .max_notifiers(MAX_PUBLISHERS)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES);
        let event = if create {
            event.open_or_create().map_err(|e| format!("{e:?}"))
        } else {
            match event.open() {
                Err(EventOpenError::DoesNotExist) => return Ok(None),
                r => r.map_err(|e| format!("{e:?}")),
            }
        }
        .map_err(|e| anyhow!("cannot open the event service {name}: {e}"))?;
        Ok(Some((pubsub, event)))
    }

    /// A publisher of `topic`.
    pub fn publisher<T: Sample>(&self, topic: &str) -> Result<Output<T>> {
        let (ps, ev) = self.services::<T>(topic)?;
        let publisher = ps
            .publisher_builder()
            .create()
            .map_err(|e| anyhow!("cannot create a publisher of {topic}: {e:?}"))?;
        let notifier = ev
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("cannot create a notifier of {topic}: {e:?}"))?;
        Ok(Output {
            publisher,
            notifier,
            seq: self.seq_start.get(topic).copied().unwrap_or(0),
            _ps: ps,
            _ev: ev,
        })
    }

    /// A subscriber of `topic` without a listener: it is read with [`Input::poll`] (an
    /// observer that does not want to be woken, so that publishers do not notify it).
    pub fn poller<T: Sample>(&self, topic: &str) -> Result<Input<T>> {
        let (ps, ev) = self.services::<T>(topic)?;
        Self::input(topic, ps, ev, BUFFER)
    }

    /// A poller with the recorder's deeper queue ([`RECORDER_BUFFER`]).
    pub fn deep_poller<T: Sample>(&self, topic: &str) -> Result<Input<T>> {
        let (ps, ev) = self.services::<T>(topic)?;
        Self::input(topic, ps, ev, RECORDER_BUFFER)
    }

    /// A subscriber of `topic` for a command that looks into a running pipeline (`uwbnav
    /// topic`, `uwbnav top`), a pure observer: the service is opened, never created (`None`
    /// when the pipeline has no such topic); it has no listener, so no publisher notifies it;
    /// the service's safe overflow means a publisher never waits for it; and it is refused
    /// when it would leave fewer than [`OBSERVER_RESERVE`] subscriber slots free, the slots a
    /// process of the pipeline being restarted takes again. The node of an observer is named
    /// with [`OBSERVER_PREFIX`], so that the launcher knows it is none of its processes.
    pub fn observer<T: Sample>(&self, topic: &str) -> Result<Option<Input<T>>> {
        let Some((ps, ev)) = self.open_services::<T>(topic, false)? else {
            return Ok(None);
        };
        let taken = ps.dynamic_config().number_of_subscribers();
        if taken + 1 + OBSERVER_RESERVE > MAX_SUBSCRIBERS {
            bail!(
                "{topic} has {taken} of its {MAX_SUBSCRIBERS} subscribers: an observer would \
                 leave fewer than the {OBSERVER_RESERVE} a restarted process of the pipeline \
                 needs; close another `uwbnav topic` or `uwbnav top` of this domain"
            );
        }
        Self::input(topic, ps, ev, BUFFER).map(Some)
    }

    /// The domain has `topic` (its service exists); opened, never created.
    pub fn has_topic(&self, topic: &str) -> bool {
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
        let Ok(service_name) = ServiceName::new(&format!("uwbnav/{}/{topic}", self.domain)) else {
            return false;
        };
        // the type is not checked: any open error but "does not exist" means the service is there
        !matches!(
            self.node
                .service_builder(&service_name)
                .publish_subscribe::<[u8; 1]>()
                .open(),
            Err(PublishSubscribeOpenError::DoesNotExist)
        )
    }

    /// The live observers of the domain ([`Self::observer`]): nodes named with
    /// [`OBSERVER_PREFIX`] whose process is alive.
    pub fn live_observers(&self) -> Result<usize> {
        let mut n = 0;
        Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = &state
                && view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str().starts_with(OBSERVER_PREFIX))
            {
                n += 1;
            }
            CallbackProgression::Continue
        })
        .map_err(|e| anyhow!("cannot list the nodes of domain {}: {e:?}", self.domain))?;
        Ok(n)
    }

    /// A subscriber of `topic`, and the listener that wakes its WaitSet.
    pub fn subscriber<T: Sample>(&self, topic: &str) -> Result<(Listener<ipc::Service>, Input<T>)> {
        let (ps, ev) = self.services::<T>(topic)?;
        let listener = ev
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("cannot create a listener of {topic}: {e:?}"))?;
        Ok((listener, Self::input(topic, ps, ev, BUFFER)?))
    }

    /// The subscriber side of `topic` on its opened services.
    fn input<T: Sample>(
        topic: &str,
        ps: PubSubFactory<ipc::Service, T, ()>,
        ev: EventFactory<ipc::Service>,
        buffer: usize,
    ) -> Result<Input<T>> {
        let subscriber = ps
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| anyhow!("cannot create a subscriber of {topic}: {e:?}"))?;
        Ok(Input {
            subscriber: Rc::new(subscriber),
            shared: Rc::default(),
            health: StreamHealth {
                name: fixed_name(topic),
                ..StreamHealth::default()
            },
            next_seq: None,
            _ps: ps,
            _ev: ev,
        })
    }
}

/// A publisher with its notifier and its sequence counter.
pub struct Output<T: Sample> {
    publisher: IoxPublisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    seq: u64,
    _ps: PubSubFactory<ipc::Service, T, ()>,
    _ev: EventFactory<ipc::Service>,
}

impl<T: Sample> Output<T> {
    /// Publish zero-copy (loan, write, send) and notify the listeners. `build` receives the
    /// header (seq and publish time filled in) and returns the sample. Returns its seq.
    pub fn publish(
        &mut self,
        stamp_ns: i64,
        origin_mono_ns: u64,
        cause_seq: u64,
        build: impl FnOnce(Header) -> T,
    ) -> Result<u64> {
        let seq = self.send(stamp_ns, origin_mono_ns, cause_seq, build)?;
        self.notify()?;
        Ok(seq)
    }

    /// Publish zero-copy without waking the listeners: they receive the sample at their next
    /// wake-up (for a fast stream whose consumers need it less often; see [`Self::notify`]).
    pub fn send(
        &mut self,
        stamp_ns: i64,
        origin_mono_ns: u64,
        cause_seq: u64,
        build: impl FnOnce(Header) -> T,
    ) -> Result<u64> {
        let seq = self.seq;
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| anyhow!("loan failed: {e:?}"))?;
        let header = Header {
            seq,
            stamp_ns,
            origin_mono_ns,
            publish_mono_ns: mono_ns(),
            cause_seq,
        };
        let sample = sample.write_payload(build(header));
        sample.send().map_err(|e| anyhow!("send failed: {e:?}"))?;
        self.seq += 1;
        Ok(seq)
    }

    /// Publish a recorded sample again (replay), zero-copy, and notify: its header keeps the
    /// recorded `seq`, `stamp_ns` and `cause_seq`; `origin_mono_ns` and `publish_mono_ns`
    /// become now (replay is the acquisition). The next [`Self::publish`] continues after its seq.
    pub fn republish(&mut self, mut sample: T, notify: bool) -> Result<u64> {
        let now = mono_ns();
        let h = sample.header_mut();
        h.origin_mono_ns = now;
        h.publish_mono_ns = now;
        let seq = h.seq;
        let loan = self
            .publisher
            .loan_uninit()
            .map_err(|e| anyhow!("loan failed: {e:?}"))?;
        loan.write_payload(sample)
            .send()
            .map_err(|e| anyhow!("send failed: {e:?}"))?;
        self.seq = seq.wrapping_add(1);
        if notify {
            self.notify()?;
        }
        Ok(seq)
    }

    /// Wake the listeners of the topic.
    pub fn notify(&self) -> Result<()> {
        self.notifier
            .notify()
            .map_err(|e| anyhow!("notify failed: {e:?}"))?;
        Ok(())
    }

    /// The seq the next sample gets.
    pub fn next_seq(&self) -> u64 {
        self.seq
    }
}

/// An input stream: its subscriber and its counters.
pub struct Input<T: Sample> {
    /// Shared with the [`wake::Probe`] a [`Waker`] polls (a process is one thread).
    subscriber: Rc<IoxSubscriber<ipc::Service, T, ()>>,
    shared: Rc<wake::Shared>,
    /// Counters published on the health topic.
    pub health: StreamHealth,
    next_seq: Option<u64>,
    _ps: PubSubFactory<ipc::Service, T, ()>,
    _ev: EventFactory<ipc::Service>,
}

impl<T: Sample> Input<T> {
    /// Consume the listener's notifications, then hand every queued sample (copied out of
    /// shared memory) to `f`. Counts received samples and seq gaps.
    ///
    /// When a polling [`Waker`] watches the input, the notifications are left to it: it
    /// consumes them after the process has handled the samples, so that the system call
    /// (about 1.5 µs here) is not on the way from a sample to the process's output.
    pub fn drain(&mut self, listener: &Listener<ipc::Service>, mut f: impl FnMut(T)) -> Result<()> {
        if !self.shared.lazy_notifications.get() {
            listener
                .try_wait(|_| {})
                .map_err(|e| anyhow!("listener: {e:?}"))?;
        }
        self.poll(&mut f)
    }

    /// Hand every queued sample to `f` without touching the listener.
    pub fn poll(&mut self, mut f: impl FnMut(T)) -> Result<()> {
        while let Some(s) = self
            .subscriber
            .receive()
            .map_err(|e| anyhow!("receive: {e:?}"))?
        {
            let v: T = *s;
            drop(s);
            let seq = v.header().seq;
            if let Some(n) = self.next_seq
                && seq > n
            {
                self.health.lost += seq - n;
            }
            self.next_seq = Some(seq + 1);
            self.health.received += 1;
            self.shared.received.set(self.health.received);
            self.shared.last_publish_ns.set(v.header().publish_mono_ns);
            f(v);
        }
        Ok(())
    }

    /// Record a missed deadline; misses before the first sample are not counted (the stream
    /// has not started). Returns whether it counted.
    pub fn missed_deadline(&mut self) -> bool {
        if self.health.received > 0 {
            self.health.missed_deadlines += 1;
            true
        } else {
            false
        }
    }

    /// Count a rejected sample.
    pub fn reject(&mut self) {
        self.health.rejected += 1;
    }

    /// At least one sample arrived.
    pub fn started(&self) -> bool {
        self.health.received > 0
    }

    /// Samples are waiting in the queue (a look into shared memory, no system call).
    pub fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(false)
    }

    /// The service's publishers and subscribers now (this one among them).
    pub fn ports(&self) -> (usize, usize) {
        let d = self._ps.dynamic_config();
        (d.number_of_publishers(), d.number_of_subscribers())
    }

    /// What a [`Waker`] polls and reads of this input.
    pub fn probe(&self) -> wake::Probe {
        wake::Probe {
            queue: self.subscriber.clone(),
            shared: self.shared.clone(),
        }
    }
}

impl<T: Sample> wake::Pending for IoxSubscriber<ipc::Service, T, ()> {
    fn pending(&self) -> bool {
        self.has_samples().unwrap_or(false)
    }
}

/// Publishes a process's [`Progress`] watermarks: after it has finished with an input, the
/// highest seq it received on that input and how many outputs it has published so far. A
/// lockstep replayer waits on them; a recording shows how far each process got.
pub struct Watermarks {
    out: Output<Progress>,
    role: [u8; NAME_LEN],
}

impl Watermarks {
    /// The watermarks of `role`.
    pub fn new(ipc: &Ipc, role: &str) -> Result<Self> {
        Ok(Self {
            out: ipc.publisher(TOPIC_PROGRESS)?,
            role: fixed_name(role),
        })
    }

    /// Publish that every sample of `input` up to seq `watermark` is processed, and that
    /// `outputs` samples have been published; `stamp_ns` is the process's pipeline time.
    pub fn publish(
        &mut self,
        input: &str,
        watermark: u64,
        outputs: u64,
        stamp_ns: i64,
    ) -> Result<()> {
        let role = self.role;
        self.out
            .publish(stamp_ns, mono_ns(), watermark, |header| Progress {
                header,
                process: role,
                input: fixed_name(input),
                watermark,
                outputs,
            })
            .context("publishing progress")?;
        Ok(())
    }
}

/// How long a process stays after its last health sample, so that the observers polling the
/// topic (the launcher, the recorder: every few ms) read it before its shared memory goes.
const LAST_WORDS: Duration = Duration::from_millis(30);

/// Publishes a process's [`Health`] and prints it at exit.
pub struct HealthReporter {
    out: Output<Health>,
    role: String,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles past their deadline.
    pub overruns: u64,
}

impl HealthReporter {
    /// The reporter of `role`.
    pub fn new(ipc: &Ipc, role: &str) -> Result<Self> {
        Ok(Self {
            out: ipc.publisher(TOPIC_HEALTH)?,
            role: role.to_string(),
            cycles: 0,
            overruns: 0,
        })
    }

    /// Publish the counters of `streams` with `state` ([`health_state`]); more than
    /// [`MAX_STREAMS`] is a programming error.
    pub fn publish(&mut self, state: u32, stamp_ns: i64, streams: &[StreamHealth]) -> Result<()> {
        anyhow::ensure!(
            streams.len() <= MAX_STREAMS,
            "{}: {} streams, a health sample holds {MAX_STREAMS}",
            self.role,
            streams.len()
        );
        let mut arr = [StreamHealth::default(); MAX_STREAMS];
        let n = streams.len().min(MAX_STREAMS);
        arr[..n].copy_from_slice(&streams[..n]);
        let (role, cycles, overruns) = (fixed_name(&self.role), self.cycles, self.overruns);
        self.out
            .publish(stamp_ns, mono_ns(), 0, |header| Health {
                header,
                process: role,
                pid: std::process::id(),
                n_streams: n as u32,
                streams: arr,
                cycle_overruns: overruns,
                cycles,
                state,
                reserved: 0,
            })
            .context("publishing health")?;
        Ok(())
    }

    /// Publish the last health sample and log the counters (at exit).
    pub fn finish(&mut self, stamp_ns: i64, streams: &[StreamHealth]) {
        if let Err(e) = self.publish(health_state::EXITING, stamp_ns, streams) {
            tracing::warn!("{}: last health sample not sent: {e:#}", self.role);
        }
        std::thread::sleep(LAST_WORDS);
        let mut line = format!(
            "{} exiting: {} cycles, {} overruns",
            self.role, self.cycles, self.overruns
        );
        for s in streams {
            line.push_str(&format!(
                "; {}: received {}, missed deadlines {}, rejected {}, lost {}",
                name_str(&s.name),
                s.received,
                s.missed_deadlines,
                s.rejected,
                s.lost
            ));
        }
        tracing::info!("{line}");
    }
}

/// Keeps the first error raised inside a WaitSet callback (which cannot return one).
#[derive(Debug, Default)]
pub struct FirstError(Option<anyhow::Error>);

impl FirstError {
    /// Record `r`'s error if it is the first; returns whether the callback should go on.
    pub fn check(&mut self, r: Result<()>) -> CallbackProgression {
        match r {
            Ok(()) => CallbackProgression::Continue,
            Err(e) => {
                if self.0.is_none() {
                    self.0 = Some(e);
                }
                CallbackProgression::Stop
            }
        }
    }

    /// The recorded error, if any.
    pub fn into_result(self) -> Result<()> {
        match self.0 {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// A new WaitSet of the pipeline's service type.
pub fn waitset() -> Result<WaitSet<ipc::Service>> {
    WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("waitset: {e:?}"))
}

/// Wake `waitset` on the notifications of `listener`.
pub fn attach<'w, 'l>(
    waitset: &'w WaitSet<ipc::Service>,
    listener: &'l Listener<ipc::Service>,
) -> Result<WaitSetGuard<'w, 'l, ipc::Service>> {
    waitset.attach_notification(listener).map_err(attach_error)
}

/// Wake `waitset` every `period`.
pub fn attach_interval(
    waitset: &WaitSet<ipc::Service>,
    period: Duration,
) -> Result<WaitSetGuard<'_, 'static, ipc::Service>> {
    waitset.attach_interval(period).map_err(attach_error)
}

fn attach_error(e: WaitSetAttachmentError) -> anyhow::Error {
    anyhow!("attach: {e:?}")
}

/// Run a WaitSet until the callback stops it or termination is requested (SIGINT/SIGTERM).
///
/// An `Interrupt` result only means that a signal interrupted the wait: SIGCONT after a
/// SIGSTOP does that, and a stopped-and-continued process must go on. Waiting again returns
/// `TerminationRequest` at once when SIGINT/SIGTERM was the signal (iceoryx2 checks its
/// termination flag first), so this loops on `Interrupt`.
pub fn wait_loop(
    waitset: &WaitSet<ipc::Service>,
    mut callback: impl FnMut(WaitSetAttachmentId<ipc::Service>) -> CallbackProgression,
) -> Result<WaitSetRunResult> {
    loop {
        match waitset.wait_and_process(&mut callback) {
            Ok(WaitSetRunResult::Interrupt) => continue,
            Ok(r) => return Ok(r),
            Err(e) => bail!("waitset: {e:?}"),
        }
    }
}

/// Sleep on the node for `d`; false when termination is requested (SIGINT/SIGTERM). A
/// signal that only interrupts the sleep (SIGCONT) shortens it and returns true.
pub fn sleep(ipc: &Ipc, d: Duration) -> bool {
    match ipc.node().wait(d) {
        Ok(()) => true,
        Err(NodeWaitFailure::Interrupt) => ipc.node().wait(Duration::ZERO).is_ok(),
        Err(_) => false,
    }
}

/// Why a WaitSet loop ended, as text for the logs.
pub fn run_result_text(r: &WaitSetRunResult) -> &'static str {
    match r {
        WaitSetRunResult::Interrupt => "interrupted (SIGINT/SIGTERM)",
        WaitSetRunResult::TerminationRequest => "termination requested (SIGINT/SIGTERM)",
        WaitSetRunResult::StopRequest => "stopped",
        WaitSetRunResult::AllEventsHandled => "all events handled",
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

    #[test]
    fn domains_are_checked() {
        assert!(check_domain("bars123_a-b").is_ok());
        for bad in ["", "a/b", "a b", "..", &"x".repeat(41)] {
            assert!(check_domain(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn deadlines_scale_with_time() {
        assert_eq!(deadline(0.1, 1.5, 1.0), Duration::from_millis(150));
        assert_eq!(deadline(0.1, 1.5, 10.0), Duration::from_millis(15));
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = mono_ns();
        std::thread::sleep(Duration::from_millis(2));
        assert!(mono_ns() >= a + 2_000_000);
    }

    /// Publish and receive through real iceoryx2 services of a private domain, with the
    /// deadline counter and seq-gap accounting.
    #[test]
    fn publish_receive_round_trip() -> Result<()> {
        let domain = format!("unit{}", std::process::id());
        let ipc = Ipc::new(&domain, "test")?;
        let (listener, mut input) = ipc.subscriber::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
        let mut out = ipc.publisher::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
        assert!(
            !input.missed_deadline(),
            "not counted before the first sample"
        );
        for i in 0..3 {
            out.publish(i * 100, mono_ns(), 0, |header| WheelOdometry {
                header,
                v: i as f64,
                omega: 0.0,
                dt: 0.1,
            })?;
        }
        let mut got = Vec::new();
        input.drain(&listener, |s| {
            got.push((s.header.seq, s.header.stamp_ns, s.v))
        })?;
        assert_eq!(got, vec![(0, 0, 0.0), (1, 100, 1.0), (2, 200, 2.0)]);
        assert_eq!(input.health.received, 3);
        assert!(input.missed_deadline());
        assert_eq!(input.health.missed_deadlines, 1);
        drop((listener, input, out, ipc));
        // the domain's only file left is iceoryx2's persistent node counter: remove it too
        let prefix = domain_prefix(&domain);
        for e in std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) {
                assert!(name.ends_with("global_mgmt"), "left behind: {name}");
                std::fs::remove_file(e.path())?;
            }
        }
        Ok(())
    }
}
