//! The start-up and tear-down the pipeline commands share: `uwbnav launch`, `uwbnav replay`
//! and the bare chains of `uwbnav bench latency`.
//!
//! A run takes its domain before any iceoryx2 port of it exists
//! ([`uwbnav_node::domain::DomainLock`]: its lock in `/dev/shm`, and its private scratch
//! directory, locked by every process of the run), refuses a `/dev/shm` without the room a
//! pipeline needs ([`uwbnav_node::domain::check_shm_room`]: the message names the room needed
//! and the room free), works in the scratch directory, starts the binaries that sit next to
//! the running `uwbnav`, and at its end, however it ends, removes what the domain left in
//! shared memory, its scratch directory and its lock (those two unless a process of the run
//! still holds them: then the next run's sweep does, once they are free).
//! [`Session`] is that life cycle: opened before anything else, closed after the last process
//! has exited, and dropped on an early error with the same clean-up, so that no error path
//! leaves a lock or a scratch directory behind. [`NodeCommandLine`] builds the command lines of the
//! processes every run starts the same way (a node, the recorder, the live view), so that a
//! launch and a replay cannot start them differently.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use uwbnav_node::domain::{self, DomainLock};
use uwbnav_node::{Ipc, check_domain};

use crate::procs::{ProcessReport, Spec};

/// A run's hold on its domain, from before its first port until its last process has exited.
#[derive(Debug)]
pub struct Session {
    domain: String,
    scratch: PathBuf,
    bin_dir: PathBuf,
    /// `None` once torn down.
    lock: Option<DomainLock>,
}

impl Session {
    /// Take `domain` (by default `<prefix><pid>`, unique per run) for this command, make its
    /// scratch directory and find the process binaries. Refuses a domain another run owns,
    /// naming the owner, and a `/dev/shm` without the room for the run (removing the lock it
    /// took).
    pub fn open(domain: Option<&str>, prefix: &str) -> Result<Self> {
        let domain =
            domain.map_or_else(|| format!("{prefix}{}", std::process::id()), str::to_owned);
        check_domain(&domain)?;
        // where they are; without them, next to uwbnav, where starting one names its path
        let bin_dir = match process_bin_dir() {
            Ok(d) => d,
            Err(_) => std::env::current_exe()
                .ok()
                .and_then(|e| e.parent().map(Path::to_path_buf))
                .ok_or_else(|| anyhow!("cannot find the uwbnav executable's directory"))?,
        };
        let lock = DomainLock::acquire(&domain, &command_line())?;
        // before the first segment: a write to one that tmpfs has no room for is a SIGBUS
        if let Err(e) = domain::check_shm_room(Path::new(domain::SHM_DIR), domain::SHM_NEED_BYTES) {
            lock.release();
            return Err(e);
        }
        let scratch = lock
            .scratch_dir()
            .map(Path::to_path_buf)
            .ok_or_else(|| anyhow!("domain {domain}: no scratch directory"))?;
        let session = Session {
            domain,
            scratch,
            bin_dir,
            lock: Some(lock),
        };
        uwbnav_node::init_logging();
        Ok(session)
    }

    /// The domain of the run's iceoryx2 services.
    pub fn domain(&self) -> &str {
        &self.domain
    }

    /// The run's private scratch directory (removed at the end).
    pub fn scratch(&self) -> &Path {
        &self.scratch
    }

    /// Where the process binaries are ([`process_bin_dir`]).
    pub fn bin_dir(&self) -> &Path {
        &self.bin_dir
    }

    /// Note the roles of the run's processes in its lock (see
    /// [`DomainLock::note_roles`]).
    pub fn note_roles(&self, roles: &[&str]) -> Result<()> {
        match &self.lock {
            Some(lock) => lock.note_roles(roles),
            None => Ok(()),
        }
    }

    /// Note in its lock that the launcher restarted `role` ([`DomainLock::note_restart`]).
    pub fn note_restart(&self, role: &str) -> Result<()> {
        match &self.lock {
            Some(lock) => lock.note_restart(role),
            None => Ok(()),
        }
    }

    /// Note in its lock that the run is ending ([`DomainLock::note_ending`]): its observers
    /// detach.
    pub fn note_ending(&self) -> Result<()> {
        match &self.lock {
            Some(lock) => lock.note_ending(),
            None => Ok(()),
        }
    }

    /// The run's own iceoryx2 node, the first of the domain, and the domain's shared memory
    /// made owner-only (iceoryx2 makes its node counter writable by everyone) before any
    /// other process joins.
    pub fn ipc(&self, name: &str) -> Result<Ipc> {
        let ipc = Ipc::new(&self.domain, name)?;
        if let Some(lock) = &self.lock {
            lock.tighten()?;
        }
        Ok(ipc)
    }

    /// End the run's hold on the domain: the domain's shared-memory files are removed (their
    /// names are returned: what the processes left behind), then the scratch directory, then
    /// the lock.
    pub fn close(mut self) -> Vec<String> {
        self.tear_down()
    }

    fn tear_down(&mut self) -> Vec<String> {
        let Some(lock) = self.lock.take() else {
            return Vec::new();
        };
        let leftover = domain::remove_domain_files(&self.domain);
        // the scratch directory and the lock, unless a process of the run still holds them
        lock.release();
        leftover
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        self.tear_down();
    }
}

/// The binary every pipeline has, by which [`bin_dir_of`] knows a directory of process
/// binaries.
const MARKER_BINARY: &str = "obf-estimator";

/// Where the process binaries of the running `uwbnav` are ([`bin_dir_of`]).
pub fn process_bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the uwbnav executable")?;
    bin_dir_of(&exe)
}

/// Where the process binaries of the `uwbnav` at `exe` are: next to it, as cargo builds
/// them (`target/release/`), or in `../lib/uwbnav/` from its directory, as the Debian
/// package installs them (`/usr/bin/uwbnav`, `/usr/lib/uwbnav/`). Neither holding the
/// estimator is refused, naming both.
pub fn bin_dir_of(exe: &Path) -> Result<PathBuf> {
    let next_to = exe
        .parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| anyhow!("the uwbnav executable has no directory"))?;
    let packaged = next_to.parent().map_or_else(
        || PathBuf::from("/usr/lib/uwbnav"),
        |d| d.join("lib/uwbnav"),
    );
    for dir in [&next_to, &packaged] {
        if dir.join(MARKER_BINARY).is_file() {
            return Ok(dir.clone());
        }
    }
    bail!(
        "the process binaries of {} are not installed: {MARKER_BINARY} is neither in {} nor in \
         {} (build them with `cargo build --release --workspace`)",
        exe.display(),
        next_to.display(),
        packaged.display()
    )
}

/// This command's line, for the domain lock (who owns a domain).
pub fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// The arguments every node of a run starts with (its launch file, domain, time scale and,
/// in a simulated run, the seed: what [`uwbnav_node::NodeArgs`] parses on the other side),
/// and the specs of the processes built from them.
#[derive(Debug, Clone)]
pub struct NodeCommandLine(Vec<String>);

impl NodeCommandLine {
    /// `--launch FILE --domain NAME --time-scale K`.
    pub fn new(launch_file: &Path, domain: &str, time_scale: f64) -> Self {
        NodeCommandLine(vec![
            "--launch".into(),
            launch_file.display().to_string(),
            "--domain".into(),
            domain.into(),
            "--time-scale".into(),
            time_scale.to_string(),
        ])
    }

    /// And `--seed SEED`.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.0.extend(["--seed".into(), seed.to_string()]);
        self
    }

    /// The arguments themselves.
    pub fn args(&self) -> &[String] {
        &self.0
    }

    /// The node `role` with these arguments and `extra` after them.
    pub fn spec<I>(&self, role: &'static str, extra: I) -> Spec
    where
        I: IntoIterator,
        I::Item: Into<String>,
    {
        let mut args = self.0.clone();
        args.extend(extra.into_iter().map(Into::into));
        Spec {
            program: None,
            role,
            args,
        }
    }

    /// The recorder, writing `output` and its account to `stats`, the recording's source
    /// named `source` in its metadata. It starts first, so that it is subscribed to every
    /// topic before anything is published.
    pub fn recorder(&self, output: &Path, stats: &Path, source: &str) -> Spec {
        self.spec(
            "recorder",
            [
                "--output".into(),
                output.display().to_string(),
                "--stats".into(),
                stats.display().to_string(),
                "--source".into(),
                source.to_string(),
            ],
        )
    }

    /// The live view on `addr`. It starts last: it is no part of the pipeline.
    pub fn live_view(&self, addr: SocketAddr) -> Spec {
        self.spec(LIVE_VIEW, ["--listen".into(), addr.to_string()])
    }
}

/// The live view's process: a viewer of the run, never a part of it.
pub const LIVE_VIEW: &str = "live-view";

/// The warning for a live view that listens beyond this computer (any address but a loopback
/// one): the Foxglove WebSocket protocol has no authentication, so whoever reaches the port
/// sees the run. `None` for a loopback address.
pub fn live_view_exposure(addr: SocketAddr) -> Option<String> {
    if addr.ip().is_loopback() {
        return None;
    }
    let reach = if addr.ip().is_unspecified() {
        "every network this computer is on"
    } else {
        "the network of that address"
    };
    Some(format!(
        "warning: the live view listens on {addr}: anyone on {reach} can connect and watch the \
         run (the protocol has no authentication); listen on 127.0.0.1 and reach it through \
         `ssh -L {port}:127.0.0.1:{port} ROBOT` instead",
        port = addr.port()
    ))
}

/// The live view ended during a run: say so once, as `uwbnav <who>`; the run goes on without
/// it.
pub fn live_view_ended(who: &str, how: &str) -> String {
    let e = format!("the live view {how}");
    eprintln!("uwbnav {who}: {e}; the pipeline goes on without it");
    e
}

/// The recording stopped during a run (`why` says why): say so once, as `uwbnav <who>`, and
/// keep it in `recording_error`; the `run` (the mission, the replay) goes on without it.
pub fn recording_stopped(
    who: &str,
    run: &str,
    why: impl FnOnce() -> String,
    recording_error: &mut Option<String>,
) {
    if recording_error.is_none() {
        let e = why();
        eprintln!("uwbnav {who}: {e}; the {run} goes on without recording");
        *recording_error = Some(e);
    }
}

/// Every process of the run exited cleanly: a recorder whose failure the summary reports
/// (exit 3, not a failed process) and the live view (a viewer) left out.
pub fn exited_cleanly(processes: &[ProcessReport], recording_failed: bool) -> bool {
    processes
        .iter()
        .filter(|p| !(recording_failed && p.name == "recorder"))
        .filter(|p| p.name != LIVE_VIEW)
        .all(|p| p.exit_code == 0 && !p.killed)
}

/// Create the directory a recording is to be written in, if it has one, and check what is at
/// its path before anything starts: nothing, or a recording of the user's that it replaces. A
/// symbolic link, another user's file or anything but a regular file is refused naming its
/// owner ([`domain::check_existing`]; the recorder creates the file exclusively all the same).
pub fn prepare_recording_path(file: &Path) -> Result<()> {
    if let Some(dir) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the directory of {}", file.display()))?;
    }
    domain::check_existing(file, domain::Existing::ReplaceOurs)
}

/// After the run: whether `part` is a part of its recording, a file the recorder wrote. One
/// that holds no complete chunk is removed (an empty part helps no one); what is not a
/// regular file of the user's (what was planted at the path, which the recorder refused) is
/// no part, and is left as it is.
pub fn keep_part(part: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    let ours = std::fs::symlink_metadata(part)
        .is_ok_and(|m| m.is_file() && m.uid() == nix::unistd::geteuid().as_raw());
    if ours && uwbnav_recording::holds_nothing(part) {
        let _ = std::fs::remove_file(part);
        return false;
    }
    ours
}

/// Write a summary as pretty JSON (`--summary-json`).
pub fn write_json<T: Serialize>(path: &Path, summary: &T) -> Result<()> {
    let json = serde_json::to_string_pretty(summary)?;
    std::fs::write(path, format!("{json}\n"))
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_args_put_the_common_arguments_first() {
        let n = NodeCommandLine::new(Path::new("/x/l.toml"), "d1", 2.5).with_seed(7);
        let s = n.spec("uwb-reader", ["--lockstep"]);
        assert_eq!(s.role, "uwb-reader");
        assert_eq!(
            s.args,
            [
                "--launch",
                "/x/l.toml",
                "--domain",
                "d1",
                "--time-scale",
                "2.5",
                "--seed",
                "7",
                "--lockstep"
            ]
        );
        let r = n.recorder(Path::new("o.mcap"), Path::new("s.json"), "uwbnav launch x");
        assert_eq!(r.role, "recorder");
        assert_eq!(
            &r.args[8..],
            [
                "--output",
                "o.mcap",
                "--stats",
                "s.json",
                "--source",
                "uwbnav launch x"
            ]
        );
        let l = n.live_view("127.0.0.1:8765".parse().unwrap());
        assert_eq!(
            (l.role, &l.args[8..]),
            (
                LIVE_VIEW,
                &["--listen".to_string(), "127.0.0.1:8765".into()][..]
            )
        );
    }

    #[test]
    fn the_process_binaries_are_found_next_to_uwbnav_or_where_the_package_puts_them() {
        let root = std::env::temp_dir().join(format!("uwbnav-bindir-{}", std::process::id()));
        let (bin, lib) = (root.join("usr/bin"), root.join("usr/lib/uwbnav"));
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::create_dir_all(&lib).unwrap();
        let exe = bin.join("uwbnav");
        let e = bin_dir_of(&exe).expect_err("no estimator anywhere");
        assert!(format!("{e:#}").contains("usr/lib/uwbnav"), "{e:#}");
        std::fs::write(lib.join(MARKER_BINARY), "").unwrap();
        assert_eq!(bin_dir_of(&exe).unwrap(), lib);
        std::fs::write(bin.join(MARKER_BINARY), "").unwrap();
        assert_eq!(bin_dir_of(&exe).unwrap(), bin);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_dropped_session_releases_its_domain() {
        let domain = format!("sessiontest{}", std::process::id());
        let s = Session::open(Some(&domain), "x").unwrap();
        let scratch = s.scratch().to_path_buf();
        assert!(scratch.is_dir());
        // a second run is refused while the first holds the domain
        assert!(Session::open(Some(&domain), "x").is_err());
        drop(s);
        assert!(
            !scratch.exists(),
            "the scratch directory outlived the session"
        );
        let again = Session::open(Some(&domain), "x").unwrap();
        assert_eq!(again.domain(), domain);
        assert!(again.close().is_empty());
    }
}
