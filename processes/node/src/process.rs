//! The life of a pipeline process: its `main` ([`run_process`]), its start ([`start`]:
//! logging, the launch file, real-time settings, the node), its binding to the launcher that
//! started it ([`bind_to_parent`]), the termination signals, and its exit codes.

use anyhow::{Context, Result, anyhow, bail};
use uwbnav_types::LaunchFile;

use crate::args::NodeArgs;
use crate::ipc::Ipc;
use crate::logging::init_logging;
use crate::rt;
use crate::wake::wake_strategy;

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

/// Install the handlers of SIGINT and SIGTERM now. iceoryx2 installs them lazily, at the
/// first wait on a node or WaitSet, so a signal that came before (a `systemctl stop` or a
/// `timeout` while a launch was still parsing its file or starting its processes) took the
/// default action: the launcher died with exit 143, wrote no summary, and left its lock. Once
/// installed, the signal is only recorded, and the next wait reports the termination request.
pub fn catch_termination_signals() {
    let _ = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
}

/// SIGINT or SIGTERM has reached this process (see [`catch_termination_signals`]). The
/// signal is taken: the caller acts on it (a WaitSet or [`sleep`](crate::sleep) no longer sees it).
pub fn termination_requested() -> bool {
    iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
}
