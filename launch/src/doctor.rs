//! `uwbnav doctor [FILE]`: can this host run this launch file, and how to fix what stops it.
//!
//! One line per check, each a verdict on what `uwbnav launch FILE` would meet here:
//! - problems (`FAIL`, exit 1): what stops the launch: the process binaries, a serial device
//!   that is missing or that this user may not open, a `/dev/shm` without the room a
//!   pipeline needs ([`domain::SHM_NEED_BYTES`], measured), a runtime directory that is not
//!   safe;
//! - warnings (`warn`, exit 0): what only degrades a run: a real-time setting the system
//!   refuses (the processes go on without it), a wall clock that is not synchronised (the
//!   recordings' timeline is the wall clock's);
//! - information (`info`): the CPU frequency governor.
//!
//! It changes nothing and opens no device: a serial device is checked with access(2), since
//! opening one raises DTR, which resets an Arduino. The real-time settings are tried on a
//! thread of its own that ends at once, the way each process applies them
//! ([`uwbnav_node::rt::apply`]).

use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use uwbnav_node::domain;
use uwbnav_types::{LaunchFile, ProcessRtConfig};

use crate::scenario;

/// Check that this host can run a launch file, and say how to fix each problem.
///
/// Checks the process binaries, each serial device of the file (it exists, this user may open
/// it), the real-time settings it asks for (SCHED_FIFO priority, mlockall, CPU), the room in
/// /dev/shm, the runtime directory, the wall clock's synchronisation and the CPU governor.
/// One line per check: `ok`, `warn` (the run works, degraded), `FAIL` (the run cannot start)
/// or `info`, with the fix under each problem.
///
/// Exit codes: 0 the launch file can run here (warnings allowed), 1 a problem stops it, 2 the
/// launch file cannot be read or a usage error.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Launch file (TOML). Default: launch/hall-40m.toml, or the built-in copy of it.
    pub file: Option<PathBuf>,
}

/// A check's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Fine.
    Ok,
    /// For information.
    Info,
    /// Degrades a run.
    Warn,
    /// Stops the launch.
    Fail,
}

/// One check's line, and the fix for a problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// The verdict.
    pub verdict: Verdict,
    /// What was found.
    pub what: String,
    /// How to fix it (a warning or a problem).
    pub fix: Option<String>,
}

impl Check {
    fn ok(what: impl Into<String>) -> Self {
        Self {
            verdict: Verdict::Ok,
            what: what.into(),
            fix: None,
        }
    }

    fn info(what: impl Into<String>) -> Self {
        Self {
            verdict: Verdict::Info,
            what: what.into(),
            fix: None,
        }
    }

    fn bad(verdict: Verdict, what: impl Into<String>, fix: impl Into<String>) -> Self {
        Self {
            verdict,
            what: what.into(),
            fix: Some(fix.into()),
        }
    }

    /// The check as printed: a word, what was found, and the fix indented below.
    pub fn text(&self) -> String {
        let word = match self.verdict {
            Verdict::Ok => "ok  ",
            Verdict::Info => "info",
            Verdict::Warn => "warn",
            Verdict::Fail => "FAIL",
        };
        match &self.fix {
            Some(fix) => format!("{word} {}\n     fix: {fix}", self.what),
            None => format!("{word} {}", self.what),
        }
    }
}

/// Run the command.
pub fn main(args: Args) -> anyhow::Result<ExitCode> {
    let (lf, source) = scenario::load(args.file.as_deref())?;
    let mut checks = vec![Check::ok(format!(
        "launch file {source} ({}): {}",
        lf.name,
        if lf.serial_devices().is_empty() && lf.ros2.is_none() {
            "simulated sensors"
        } else {
            "real sensors"
        }
    ))];
    checks.push(binaries(&lf));
    checks.extend(devices(&lf));
    checks.extend(realtime(&lf));
    checks.push(shm());
    checks.push(runtime());
    checks.push(clock());
    checks.push(governor());
    for c in &checks {
        println!("{}", c.text());
    }
    let count = |v| checks.iter().filter(|c| c.verdict == v).count();
    let (fails, warns) = (count(Verdict::Fail), count(Verdict::Warn));
    let warnings = match warns {
        0 => String::new(),
        1 => " (1 warning)".to_string(),
        n => format!(" ({n} warnings)"),
    };
    if fails > 0 {
        println!(
            "doctor: {fails} problem{} stop{} {source} from running here{warnings}",
            if fails == 1 { "" } else { "s" },
            if fails == 1 { "s" } else { "" }
        );
        Ok(ExitCode::from(1))
    } else {
        println!("doctor: this host can run {source}{warnings}");
        Ok(ExitCode::SUCCESS)
    }
}

/// The process binaries the launcher starts.
fn binaries(lf: &LaunchFile) -> Check {
    let dir = match crate::session::process_bin_dir() {
        Ok(d) => d,
        Err(e) => {
            return Check::bad(
                Verdict::Fail,
                format!("process binaries: {e:#}"),
                "build them (`cargo build --release --workspace`) or install the package",
            );
        }
    };
    match crate::launch::ros2_bridge_program(lf, &dir) {
        Ok(_) => Check::ok(format!("process binaries in {}", dir.display())),
        Err(e) => Check::bad(
            Verdict::Fail,
            format!("process binaries: {e:#}"),
            "build the bridge with the command above",
        ),
    }
}

/// The name of user or group `id` (its number when it has none).
fn name_of(id: u32, group: bool) -> String {
    let name = if group {
        nix::unistd::Group::from_gid(id.into())
            .ok()
            .flatten()
            .map(|g| g.name)
    } else {
        nix::unistd::User::from_uid(id.into())
            .ok()
            .flatten()
            .map(|u| u.name)
    };
    name.unwrap_or_else(|| id.to_string())
}

/// `crw-rw----` of a mode.
fn mode_text(mode: u32, char_device: bool) -> String {
    let mut s = String::from(if char_device { "c" } else { "-" });
    for shift in [6, 3, 0] {
        let bits = (mode >> shift) & 7;
        s.push(if bits & 4 != 0 { 'r' } else { '-' });
        s.push(if bits & 2 != 0 { 'w' } else { '-' });
        s.push(if bits & 1 != 0 { 'x' } else { '-' });
    }
    s
}

/// Each serial device of the launch file.
fn devices(lf: &LaunchFile) -> Vec<Check> {
    let owners = lf.device_owners();
    if owners.is_empty() {
        return vec![Check::ok("serial devices: none in this launch file")];
    }
    let me = name_of(nix::unistd::getuid().as_raw(), false);
    owners
        .into_iter()
        .map(|(key, path, role)| {
            if lf.hil.is_some() || path.contains(LaunchFile::RUN_DIR) {
                return Check::ok(format!(
                    "{key} = {path} ({role}): a pseudo-terminal the fake robot creates"
                ));
            }
            device(key, Path::new(path), role, &me)
        })
        .collect()
}

/// One serial device: it exists, and this user may read and write it.
fn device(key: &str, path: &Path, role: &str, me: &str) -> Check {
    let shown = path.display();
    let m = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) => {
            return Check::bad(
                Verdict::Fail,
                format!("{key} = {shown} ({role}): {e}"),
                "plug the device in and name it by a path that stays: `ls -l /dev/serial/by-id/` \
                 lists the serial devices by their stable names (a udev rule can give it one: \
                 launch/package/README.md)",
            );
        }
    };
    let char_device = m.file_type().is_char_device();
    let owner = format!(
        "{} {}:{}",
        mode_text(m.permissions().mode(), char_device),
        name_of(m.uid(), false),
        name_of(m.gid(), true)
    );
    use nix::unistd::{AccessFlags, access};
    if let Err(e) = access(path, AccessFlags::R_OK | AccessFlags::W_OK) {
        let group = name_of(m.gid(), true);
        return Check::bad(
            Verdict::Fail,
            format!("{key} = {shown} ({role}): {owner}: user {me} may not open it ({e})"),
            format!(
                "add {me} to the group {group} (`sudo usermod -aG {group} {me}`, then log in \
                 again; the service's user uwbnav is in dialout), or give the device to a group \
                 of {me} with a udev rule"
            ),
        );
    }
    if !char_device {
        return Check::bad(
            Verdict::Warn,
            format!("{key} = {shown} ({role}): {owner}: not a character device"),
            "name the serial device itself (a tty), not a file",
        );
    }
    Check::ok(format!("{key} = {shown} ({role}): {owner}, may be opened"))
}

/// The real-time settings the launch file asks for, tried as the processes apply them.
fn realtime(lf: &LaunchFile) -> Vec<Check> {
    let asked: Vec<(&str, ProcessRtConfig)> = lf
        .pipeline
        .sections()
        .into_iter()
        .filter(|(_, c)| c.priority.is_some() || c.mlockall || c.cpu.is_some())
        .map(|(s, c)| (s, *c))
        .collect();
    if asked.is_empty() {
        return vec![Check::ok(
            "real time: the launch file asks for no SCHED_FIFO priority, mlockall or CPU",
        )];
    }
    let limits = std::fs::read_to_string("/proc/self/limits").unwrap_or_default();
    let limit = |name: &str| {
        limits
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l[name.len()..].split_whitespace().next())
            .unwrap_or("?")
            .to_string()
    };
    let (rtprio, memlock) = (limit("Max realtime priority"), limit("Max locked memory"));
    asked
        .into_iter()
        .map(|(section, cfg)| {
            // on a thread of its own, which ends at once: the priority and the CPU are the
            // thread's; mlockall is the process's, and this one exits soon
            let outcome = std::thread::spawn(move || uwbnav_node::rt::apply("doctor", &cfg))
                .join()
                .unwrap_or_default();
            if outcome.refused.is_empty() {
                Check::ok(format!(
                    "real time [pipeline.{section}]: {} allowed",
                    outcome.applied.join(", ")
                ))
            } else {
                Check::bad(
                    Verdict::Warn,
                    format!(
                        "real time [pipeline.{section}]: refused: {} (RLIMIT_RTPRIO {rtprio}, \
                         RLIMIT_MEMLOCK {memlock}); it runs without them, and its deadlines hold \
                         only while this computer is not loaded",
                        outcome.refused.join(", ")
                    ),
                    "run it as the service uwbnav@.service (it grants LimitRTPRIO, \
                     LimitMEMLOCK and CAP_SYS_NICE), or give the user the limits in \
                     /etc/security/limits.d/uwbnav.conf (`USER - rtprio 99`, `USER - memlock \
                     unlimited`) and log in again",
                )
            }
        })
        .collect()
}

/// `/dev/shm` has the room a pipeline needs.
fn shm() -> Check {
    let dir = Path::new(domain::SHM_DIR);
    match domain::check_shm_room(dir, domain::SHM_NEED_BYTES) {
        Ok(()) => {
            let free = nix::sys::statvfs::statvfs(dir)
                .map(|s| s.blocks_available().saturating_mul(s.fragment_size()))
                .unwrap_or(0);
            Check::ok(format!(
                "{}: {:.1} MB free, a pipeline needs {:.1} MB",
                dir.display(),
                free as f64 / f64::from(1u32 << 20),
                domain::SHM_NEED_BYTES as f64 / f64::from(1u32 << 20)
            ))
        }
        Err(e) => Check::bad(
            Verdict::Fail,
            format!("{e:#}"),
            "free /dev/shm (`ls -la /dev/shm`: what a crashed program left), or make it \
             larger (`mount -o remount,size=64M /dev/shm`; in a container: --shm-size)",
        ),
    }
}

/// The runtime directory is the user's alone.
fn runtime() -> Check {
    match domain::runtime_dir().and_then(|r| domain::iceoryx2_root().map(|_| r)) {
        Ok(r) => Check::ok(format!(
            "runtime directory {}: this user's alone (mode 0700)",
            r.display()
        )),
        Err(e) => Check::bad(
            Verdict::Fail,
            format!("runtime directory: {e:#}"),
            format!(
                "remove it, or set {} to a directory of this user's",
                domain::RUNTIME_DIR_ENV
            ),
        ),
    }
}

/// What the kernel says of the wall clock (adjtimex, read only): synchronised, and its
/// largest error, µs.
fn clock_state() -> Option<(bool, i64)> {
    // SAFETY: adjtimex with modes 0 only reads the kernel's clock state into the zeroed
    // struct it is given, which lives for the whole call.
    #[allow(unsafe_code)]
    let (state, tx) = unsafe {
        let mut tx: nix::libc::timex = std::mem::zeroed();
        let state = nix::libc::adjtimex(&mut tx);
        (state, tx)
    };
    if state < 0 {
        return None;
    }
    let unsync = state == nix::libc::TIME_ERROR || tx.status & nix::libc::STA_UNSYNC != 0;
    Some((!unsync, tx.maxerror))
}

/// The wall clock is synchronised: the recordings' log times are the wall clock's.
fn clock() -> Check {
    match clock_state() {
        Some((true, maxerror)) => Check::ok(format!(
            "wall clock: synchronised (largest error {:.1} ms)",
            maxerror as f64 * 1e-3
        )),
        Some((false, _)) => Check::bad(
            Verdict::Warn,
            "wall clock: not synchronised: the recordings' timeline (their log time) is the \
             wall clock's, and will not line up with other machines' logs",
            "enable NTP: `timedatectl set-ntp true`, or install chrony",
        ),
        None => Check::bad(
            Verdict::Warn,
            "wall clock: its state cannot be read (adjtimex)",
            "check the time service of this host (`timedatectl`, `chronyc tracking`)",
        ),
    }
}

/// The CPU frequency governors, for information.
fn governor() -> Check {
    let mut by: std::collections::BTreeMap<String, usize> = Default::default();
    for e in std::fs::read_dir("/sys/devices/system/cpu")
        .into_iter()
        .flatten()
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        if name
            .strip_prefix("cpu")
            .is_some_and(|n| n.parse::<u32>().is_ok())
            && let Ok(g) = std::fs::read_to_string(e.path().join("cpufreq/scaling_governor"))
        {
            *by.entry(g.trim().to_string()).or_default() += 1;
        }
    }
    if by.is_empty() {
        return Check::info(
            "cpu governor: none (no cpufreq here: a virtual machine, or a fixed clock)",
        );
    }
    let text = by
        .iter()
        .map(|(g, n)| format!("{g} on {n} cpu(s)"))
        .collect::<Vec<_>>()
        .join(", ");
    if by.keys().all(|g| g == "performance") {
        Check::info(format!("cpu governor: {text}"))
    } else {
        Check::info(format!(
            "cpu governor: {text}; `performance` keeps the cycle times steadier \
             (`cpupower frequency-set -g performance`)"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mode_reads_as_ls_prints_it() {
        assert_eq!(mode_text(0o660, true), "crw-rw----");
        assert_eq!(mode_text(0o644, false), "-rw-r--r--");
    }

    #[test]
    fn a_missing_device_is_a_problem_with_its_fix() {
        let c = device(
            "uwb.device",
            Path::new("/dev/uwbnav-nothing"),
            "uwb-reader",
            "me",
        );
        assert_eq!(c.verdict, Verdict::Fail);
        assert!(c.what.contains("/dev/uwbnav-nothing (uwb-reader)"), "{c:?}");
        assert!(c.text().contains("fix: plug the device in"), "{}", c.text());
    }

    #[test]
    fn a_file_is_no_serial_device() {
        let p = std::env::temp_dir().join(format!("uwbnav-doctor-{}", std::process::id()));
        std::fs::write(&p, "").unwrap();
        let c = device("uwb.device", &p, "uwb-reader", "me");
        std::fs::remove_file(&p).unwrap();
        assert_eq!(c.verdict, Verdict::Warn, "{c:?}");
    }

    #[test]
    fn the_clock_state_can_be_read() {
        assert!(clock_state().is_some());
    }
}
