//! Owning a domain on a shared computer: one private directory per user, an exclusive lock
//! per domain, and no file any other local user may write.
//!
//! Why: a robot computer is shared (a second engineer's shell, a replay started by mistake, a
//! service account). A pipeline that another process can join, a scratch file another user
//! can swap for a symlink, or a shared-memory segment anyone may write would let them drive
//! the robot or stop it. So:
//!
//! - **The runtime directory** ([`runtime_dir`]) holds everything of the user's pipelines
//!   that is not shared memory: `$UWBNAV_RUNTIME_DIR` when set (the launchers set it for
//!   their children, so that every process of a pipeline agrees), else
//!   `$XDG_RUNTIME_DIR/uwbnav`, else `/run/uwbnav` for root, else `<tmp>/uwbnav-<uid>`. It is
//!   created mode 0700 and checked after creation ([`private_dir`]): a real directory, not a
//!   symlink, owned by the user, no access for group or others. One that fails the check is
//!   refused, naming its owner and mode.
//! - **iceoryx2's root** (its node registry, service descriptions, event sockets) is
//!   `<runtime>/iceoryx2/`, not the world-shared `/tmp/iceoryx2/` ([`Ipc`](crate::Ipc) sets it).
//!   Its shared-memory segments are in `/dev/shm` (POSIX shared memory has no other place)
//!   under the domain's prefix, and iceoryx2 creates them owner-only, except its global
//!   management segment (the node counter), which it creates writable by everyone. The domain
//!   owner replaces it at once ([`DomainLock::tighten`]): a copy created owner-only under a
//!   fresh name is renamed over it, so a descriptor another user opened in the instant it was
//!   writable refers to the replaced file, which no process of the pipeline opens again.
//! - **A domain is owned** ([`DomainLock::acquire`]): a launcher takes an exclusive `flock`
//!   on `/dev/shm/uwbnav-<domain>.lock` (mode 0600) before any iceoryx2 port of the domain
//!   exists and writes its pid and command line into it. The lock lives beside the domain's
//!   segments, not in the runtime directory, because the segments' names depend on the
//!   domain alone: two launchers with different runtime directories (root in a login shell
//!   and root in a service) must still exclude each other. Its file descriptor is inherited by
//!   every process the launcher starts, so the lock is released only when the last process of
//!   the pipeline has exited, however the launcher ended. A second launcher is refused at
//!   once, naming the owner (another user's lock is refused naming that user). A lock whose
//!   holders are all gone is simply free (the kernel releases it); the new owner then removes
//!   whatever the dead pipeline left of the domain in shared memory. A lock taken is checked to
//!   still be the file at its path (a lock on a file its owner had just removed would let two
//!   owners in), so an owner whose processes have all exited may remove it
//!   ([`DomainLock::release`]).
//! - Before it starts, the owner refuses a domain of which a file in `/dev/shm` belongs to
//!   another user, naming the file and its owner.
//! - Scratch files are written through [`write_private`]: created mode 0600 and never
//!   through a symlink.

use std::fs::File;
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nix::fcntl::{FcntlArg, FdFlag, FlockArg, OFlag};

use crate::{check_domain, domain_prefix};

/// The environment variable that names the runtime directory (set by the launchers for
/// every process they start).
pub const RUNTIME_DIR_ENV: &str = "UWBNAV_RUNTIME_DIR";

/// Where POSIX shared memory lives on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// How long [`DomainLock::acquire`] waits for the processes of a pipeline whose launcher has
/// died (they are told to stop when it dies, and take a moment to exit).
const ORPHAN_GRACE: Duration = Duration::from_secs(3);

/// The effective user id.
fn euid() -> u32 {
    nix::unistd::geteuid().as_raw()
}

/// A user's name for messages (`uid 1234` when it has none).
pub fn user_name(uid: u32) -> String {
    match nix::unistd::User::from_uid(nix::unistd::Uid::from_raw(uid)) {
        Ok(Some(u)) => format!("{} (uid {uid})", u.name),
        _ => format!("uid {uid}"),
    }
}

/// The user's runtime directory for uwbnav (see the module docs), created and checked.
pub fn runtime_dir() -> Result<PathBuf> {
    let dir = if let Some(d) = std::env::var_os(RUNTIME_DIR_ENV).filter(|d| !d.is_empty()) {
        PathBuf::from(d)
    } else if let Some(x) = std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .filter(|x| x.is_absolute() && is_private_dir_of_ours(x))
    {
        x.join("uwbnav")
    } else if euid() == 0 {
        PathBuf::from("/run/uwbnav")
    } else {
        std::env::temp_dir().join(format!("uwbnav-{}", euid()))
    };
    private_dir(&dir)?;
    Ok(dir)
}

/// `dir` is a real directory of ours that no one else may write into.
fn is_private_dir_of_ours(dir: &Path) -> bool {
    std::fs::symlink_metadata(dir)
        .is_ok_and(|m| m.file_type().is_dir() && m.uid() == euid() && m.mode() & 0o022 == 0)
}

/// Create `dir` (mode 0700) if it is missing, and check it: a directory, not a symlink, owned
/// by the user, no permissions for group or others (a directory of ours with looser ones is
/// tightened). Anything else is refused with its owner and mode.
pub fn private_dir(dir: &Path) -> Result<()> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => {
            return Err(e).with_context(|| format!("cannot create {}", dir.display()));
        }
    }
    let m = std::fs::symlink_metadata(dir)
        .with_context(|| format!("cannot inspect {}", dir.display()))?;
    if m.file_type().is_symlink() {
        bail!(
            "{} is a symbolic link (owned by {}): refusing to use it as uwbnav's private \
             directory; remove it, or set {RUNTIME_DIR_ENV} to a directory of your own",
            dir.display(),
            user_name(m.uid())
        );
    }
    if !m.file_type().is_dir() {
        bail!("{} exists and is not a directory", dir.display());
    }
    if m.uid() != euid() {
        bail!(
            "{} belongs to {}, not to you ({}): refusing to use another user's directory \
             (mode {:o}); remove it, or set {RUNTIME_DIR_ENV} to a directory of your own",
            dir.display(),
            user_name(m.uid()),
            user_name(euid()),
            m.mode() & 0o7777
        );
    }
    if m.mode() & 0o077 != 0 {
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
            .with_context(|| format!("cannot make {} private (chmod 700)", dir.display()))?;
    }
    Ok(())
}

/// Write `bytes` to `path`, a file of a private directory: created mode 0600 (truncated if it
/// exists), never through a symbolic link.
pub fn write_private(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .custom_flags(OFlag::O_NOFOLLOW.bits())
        .open(path)
        .with_context(|| {
            format!(
                "cannot write {} (it may be a symbolic link)",
                path.display()
            )
        })?;
    f.write_all(bytes)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The private scratch directory of `domain` (`<runtime>/<domain>`), created and checked.
pub fn scratch_dir(domain: &str) -> Result<PathBuf> {
    check_domain(domain)?;
    let d = runtime_dir()?.join(domain);
    private_dir(&d)?;
    Ok(d)
}

/// iceoryx2's root directory (`<runtime>/iceoryx2/`), created and checked.
pub fn iceoryx2_root() -> Result<PathBuf> {
    let d = runtime_dir()?.join("iceoryx2");
    private_dir(&d)?;
    Ok(d)
}

/// The files a domain has in shared memory and under iceoryx2's root (they carry the
/// domain's prefix in their names).
pub fn domain_files(domain: &str) -> Vec<PathBuf> {
    let prefix = domain_prefix(domain);
    let mut out = Vec::new();
    // /dev/shm: the segments themselves, no subdirectories; iceoryx2's root: all of it
    let mut dirs = vec![(PathBuf::from(SHM_DIR), false)];
    if let Ok(root) = iceoryx2_root() {
        dirs.push((root, true));
    }
    while let Some((d, recurse)) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                if recurse {
                    dirs.push((p, true));
                }
            } else if e.file_name().to_string_lossy().starts_with(&prefix) {
                out.push(p);
            }
        }
    }
    out
}

/// The shared-memory files of `domain` that belong to another user: (file, owner).
pub fn foreign_files(domain: &str) -> Vec<(PathBuf, u32)> {
    domain_files(domain)
        .into_iter()
        .filter_map(|p| {
            let m = std::fs::symlink_metadata(&p).ok()?;
            (m.uid() != euid()).then_some((p, m.uid()))
        })
        .collect()
}

/// Remove every file of `domain` in shared memory and under iceoryx2's root: only when no
/// process of the domain is alive (the lock holder's job). Returns the files removed, other
/// than iceoryx2's persistent node counter (`global_mgmt`, which outlives a clean run).
pub fn remove_domain_files(domain: &str) -> Vec<String> {
    let mut removed = Vec::new();
    for p in domain_files(domain) {
        let name = p.display().to_string();
        if std::fs::remove_file(&p).is_ok() && !name.ends_with("global_mgmt") {
            removed.push(name);
        }
    }
    removed
}

/// The exclusive ownership of a domain (see the module docs). Dropping it releases the
/// launcher's hold; the processes it started hold the lock until they exit.
#[derive(Debug)]
pub struct DomainLock {
    domain: String,
    path: PathBuf,
    /// The locked file. Closing it never unlocks on its own: the lock stays while any process
    /// of the pipeline holds a descriptor of it (an explicit unlock would end it for all).
    file: File,
}

impl DomainLock {
    /// Take `domain` for the command `what` (e.g. `uwbnav launch ...`): at once, or refuse
    /// naming the owner. A pipeline whose launcher has died but whose processes are still
    /// exiting is waited for (up to 3 s). Once taken, whatever a dead pipeline of the domain
    /// left is removed; a domain with shared-memory files of another user is refused.
    pub fn acquire(domain: &str, what: &str) -> Result<Self> {
        let lock = Self::acquire_in(Path::new(SHM_DIR), domain, what)?;
        if let Ok(runtime) = runtime_dir() {
            remove_dead_scratch_dirs(&runtime, Path::new(SHM_DIR));
        }
        Ok(lock)
    }

    /// [`Self::acquire`] with the lock in `dir`.
    pub fn acquire_in(dir: &Path, domain: &str, what: &str) -> Result<Self> {
        check_domain(domain)?;
        // not under the domain's prefix: removing the domain's files never removes the lock
        let path = dir.join(format!("uwbnav-{domain}.lock"));
        let t0 = Instant::now();
        let lock = loop {
            if let Ok(m) = std::fs::symlink_metadata(&path)
                && m.uid() != euid()
            {
                bail!(
                    "domain {domain} is in use by {}: its lock {} belongs to them; choose \
                     another --domain",
                    user_name(m.uid()),
                    path.display()
                );
            }
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .custom_flags(OFlag::O_NOFOLLOW.bits())
                .open(&path)
                .with_context(|| {
                    format!(
                        "cannot open the lock of domain {domain}, {} (it may be a symbolic link)",
                        path.display()
                    )
                })?;
            let m = file.metadata()?;
            if m.uid() != euid() || !m.file_type().is_file() {
                bail!(
                    "the lock of domain {domain}, {}, belongs to {}: refusing it",
                    path.display(),
                    user_name(m.uid())
                );
            }
            match lock_exclusive(&file) {
                Ok(()) => {
                    // still the file at the path? (its last owner may have removed it)
                    let same = std::fs::symlink_metadata(&path).is_ok_and(|p| {
                        file.metadata()
                            .is_ok_and(|f| (f.dev(), f.ino()) == (p.dev(), p.ino()))
                    });
                    if same {
                        break file;
                    }
                }
                Err(nix::errno::Errno::EWOULDBLOCK) => {
                    let owner = std::fs::read_to_string(&path).unwrap_or_default();
                    let owner_pid = owner
                        .lines()
                        .find_map(|l| l.strip_prefix("pid "))
                        .and_then(|p| p.trim().parse::<i32>().ok());
                    let owner_alive = owner_pid.is_some_and(pid_alive);
                    if !owner_alive && t0.elapsed() < ORPHAN_GRACE {
                        // its processes are exiting: they were told when their launcher died
                        std::thread::sleep(Duration::from_millis(20));
                        continue;
                    }
                    let command = owner
                        .lines()
                        .find_map(|l| l.strip_prefix("command "))
                        .unwrap_or("?")
                        .trim()
                        .to_string();
                    let who = match owner_pid {
                        Some(pid) if owner_alive => format!("pid {pid} ({command})"),
                        Some(pid) => format!(
                            "the processes of pid {pid} ({command}), which has exited: {}",
                            holders(&path).join(", ")
                        ),
                        None => "another process".to_string(),
                    };
                    bail!(
                        "domain {domain} is in use by {who}: refusing to join a live pipeline; \
                         choose another --domain, or stop that run first"
                    );
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("cannot lock {}", path.display()));
                }
            }
        };
        // every process started from here on holds the lock too (the launcher may die first)
        nix::fcntl::fcntl(&lock, FcntlArg::F_SETFD(FdFlag::empty()))
            .context("cannot let the pipeline's processes inherit the domain lock")?;
        let mut text = format!("pid {}\ncommand {what}\n", std::process::id());
        text.truncate(4096);
        {
            let mut f: &File = &lock;
            f.set_len(0)?;
            f.write_all(text.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        let foreign = foreign_files(domain);
        if let Some((file, uid)) = foreign.first() {
            bail!(
                "domain {domain}: {} belongs to {}, not to you: refusing a domain whose shared \
                 memory another user can control ({} such file(s)); choose another --domain",
                file.display(),
                user_name(*uid),
                foreign.len()
            );
        }
        // no process of the domain is alive (each would hold the lock): what is there is stale
        let stale = remove_domain_files(domain);
        if !stale.is_empty() {
            eprintln!(
                "uwbnav: domain {domain}: removed {} file(s) a dead pipeline left",
                stale.len()
            );
        }
        Ok(Self {
            domain: domain.to_string(),
            path,
            file: lock,
        })
    }

    /// The domain.
    pub fn domain(&self) -> &str {
        &self.domain
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Say in the lock which processes the pipeline runs (a `roles` line), so that a command
    /// joining it (`uwbnav estop`) knows a process that is being restarted, and is absent for
    /// a moment, belongs to it.
    pub fn note_roles(&self, roles: &[&str]) -> Result<()> {
        use std::io::{Seek, SeekFrom};
        let mut f: &File = &self.file;
        f.seek(SeekFrom::End(0))?;
        f.write_all(format!("roles {}\n", roles.join(" ")).as_bytes())
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Make the domain's shared memory owner-only: iceoryx2 creates its global management
    /// segment writable by every user. Each such file is replaced by an owner-only copy
    /// (created under a fresh name, renamed over it), so that a descriptor another user opened
    /// while it was writable refers to a file no process of the pipeline opens again. Called
    /// by the owner right after it created its own node (before any other process of the
    /// domain starts).
    pub fn tighten(&self) -> Result<()> {
        for p in domain_files(&self.domain) {
            let Ok(m) = std::fs::symlink_metadata(&p) else {
                continue;
            };
            if m.file_type().is_file() && m.mode() & 0o077 != 0 {
                replace_owner_only(&p)
                    .with_context(|| format!("cannot make {} owner-only", p.display()))?;
            }
        }
        Ok(())
    }

    /// Release the domain and remove the lock file, if no process of the pipeline holds the
    /// lock any more (they inherited it): the file is locked once more, alone, and removed
    /// while locked. Dropping the lock without this leaves the file for the next owner.
    pub fn release(self) {
        let Self { path, file, .. } = self;
        drop(file);
        let Ok(file) = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(OFlag::O_NOFOLLOW.bits())
            .open(&path)
        else {
            return;
        };
        if lock_exclusive(&file).is_ok() {
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// Replace `path` by an owner-only copy of it: written to a fresh name beside it (created
/// exclusively, mode 0600), then renamed over it.
fn replace_owner_only(path: &Path) -> Result<()> {
    let bytes = std::fs::read(path)?;
    let dir = path.parent().unwrap_or(Path::new(SHM_DIR));
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    for attempt in 0..16u32 {
        let tmp = dir.join(format!(
            ".{name}.{}.{attempt}.{}",
            std::process::id(),
            crate::mono_ns()
        ));
        let f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(OFlag::O_NOFOLLOW.bits())
            .open(&tmp);
        let mut f = match f {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e.into()),
        };
        let written = f.write_all(&bytes).and_then(|()| f.sync_all());
        if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path)) {
            let _ = std::fs::remove_file(&tmp);
            return Err(e.into());
        }
        return Ok(());
    }
    bail!("no fresh name for a copy of {} in {}", name, dir.display())
}

/// Lock `file` exclusively, without waiting. The lock belongs to the open file: it lasts
/// while any descriptor of it is open (the pipeline's processes inherit one) and is never
/// undone by closing just one of them. (`nix`'s `Flock` unlocks when dropped, which would
/// end the lock for the whole pipeline, hence the plain call.)
/// A domain a pipeline runs in now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveDomain {
    /// The domain.
    pub domain: String,
    /// The owner's pid and command, as its lock says.
    pub owner: String,
    /// The processes that hold the lock (the pipeline's), as `pid N (name)`.
    pub processes: Vec<String>,
    /// The roles the pipeline runs, as its launcher noted them ([`DomainLock::note_roles`]):
    /// a process being restarted is among them though it holds nothing for a moment.
    pub roles: Vec<String>,
}

/// The domains of this user that a pipeline runs in now: their lock is held open by a live
/// process. Read only: nothing is locked, so a launch starting meanwhile is not disturbed.
pub fn live_domains() -> Vec<LiveDomain> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return out;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(domain) = name
            .strip_prefix("uwbnav-")
            .and_then(|n| n.strip_suffix(".lock"))
        else {
            continue;
        };
        let path = e.path();
        if !std::fs::symlink_metadata(&path).is_ok_and(|m| m.uid() == euid() && m.is_file()) {
            continue;
        }
        let processes = holders(&path);
        if processes.is_empty() {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        let field = |k: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(k))
                .unwrap_or("?")
                .trim()
                .to_string()
        };
        let roles = text
            .lines()
            .find_map(|l| l.strip_prefix("roles "))
            .map(|r| r.split_whitespace().map(str::to_string).collect())
            .unwrap_or_default();
        out.push(LiveDomain {
            domain: domain.to_string(),
            owner: format!("pid {} ({})", field("pid "), field("command ")),
            processes,
            roles,
        });
    }
    out.sort_by(|a, b| a.domain.cmp(&b.domain));
    out
}

/// Remove the scratch directories (`<runtime>/<domain>`) of the domains no process holds any
/// more: a launcher killed with SIGKILL cannot remove its own, and the next launcher of
/// another domain would otherwise leave them forever. A domain is dead when its lock file in
/// `lock_dir` is gone or can be locked; the directory is removed while that lock is held, so a
/// launcher taking the domain at the same time waits for it (it sees a dead owner and retries)
/// and then creates its scratch directory anew. Returns the directories removed.
pub fn remove_dead_scratch_dirs(runtime: &Path, lock_dir: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(runtime) else {
        return removed;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name == "iceoryx2"
            || check_domain(&name).is_err()
            || !e.file_type().is_ok_and(|t| t.is_dir())
        {
            continue;
        }
        let lock_path = lock_dir.join(format!("uwbnav-{name}.lock"));
        let lock = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(OFlag::O_NOFOLLOW.bits())
            .open(&lock_path);
        let dead = match &lock {
            Ok(f) => {
                f.metadata()
                    .is_ok_and(|m| m.uid() == euid() && m.file_type().is_file())
                    && lock_exclusive(f).is_ok()
            }
            Err(err) => err.kind() == std::io::ErrorKind::NotFound,
        };
        if dead && std::fs::remove_dir_all(e.path()).is_ok() {
            removed.push(e.path());
        }
        // dropping `lock` releases it (this process never passed it on)
    }
    removed
}

fn lock_exclusive(file: &File) -> nix::Result<()> {
    use std::os::fd::AsRawFd;
    #[allow(deprecated)]
    nix::fcntl::flock(file.as_raw_fd(), FlockArg::LockExclusiveNonblock)
}

/// A process with this pid exists.
fn pid_alive(pid: i32) -> bool {
    pid > 0 && nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok()
}

/// The processes that have `path` open (from /proc), as `pid (name)`.
fn holders(path: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return out;
    };
    for p in procs.flatten() {
        let Ok(pid) = p.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(fds) = std::fs::read_dir(p.path().join("fd")) else {
            continue;
        };
        if fds
            .flatten()
            .any(|fd| std::fs::read_link(fd.path()).is_ok_and(|l| l == path))
        {
            let name = std::fs::read_to_string(p.path().join("comm")).unwrap_or_default();
            out.push(format!("pid {pid} ({})", name.trim()));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("uwbnav-domain-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// A test's scratch directory, made with [`private_dir`] and removed when dropped.
    struct Scratch(PathBuf);

    impl Scratch {
        fn private(name: &str) -> Self {
            let d = temp(name);
            private_dir(&d).expect("private scratch dir");
            Self(d)
        }
    }

    impl std::ops::Deref for Scratch {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.0
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn a_private_dir_is_made_owner_only_and_a_loose_one_of_ours_is_tightened() {
        let d = temp("private");
        private_dir(&d).expect("create");
        let mode = |d: &Path| std::fs::symlink_metadata(d).map(|m| m.mode() & 0o777).ok();
        assert_eq!(mode(&d), Some(0o700));
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).expect("chmod");
        private_dir(&d).expect("tighten");
        assert_eq!(mode(&d), Some(0o700));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_symlink_is_never_taken_for_a_private_dir() {
        let d = temp("link");
        let target = temp("link-target");
        std::fs::create_dir_all(&target).expect("target");
        std::os::unix::fs::symlink(&target, &d).expect("symlink");
        let e = private_dir(&d).expect_err("a symlink must be refused");
        assert!(format!("{e:#}").contains("symbolic link"), "{e:#}");
        let _ = std::fs::remove_file(&d);
        let _ = std::fs::remove_dir_all(&target);
    }

    #[test]
    fn a_private_file_is_never_written_through_a_symlink() {
        let d = Scratch::private("nofollow");
        let victim = d.join("victim");
        std::fs::write(&victim, "ORIGINAL").expect("victim");
        let link = d.join("stats.json");
        std::os::unix::fs::symlink(&victim, &link).expect("symlink");
        assert!(write_private(&link, b"stats").is_err());
        assert_eq!(
            std::fs::read_to_string(&victim).ok().as_deref(),
            Some("ORIGINAL")
        );
        let f = d.join("fresh");
        write_private(&f, b"x").expect("write");
        let m = std::fs::metadata(&f).expect("meta");
        assert_eq!(m.mode() & 0o777, 0o600);
    }

    #[test]
    fn only_the_scratch_dirs_of_dead_domains_are_removed() {
        let runtime = Scratch::private("sweep-runtime");
        let locks = Scratch::private("sweep-locks");
        let live = format!("sweeplive{}", std::process::id());
        let held = DomainLock::acquire_in(&locks, &live, "uwbnav launch live").expect("live");
        // a dead domain: its lock file is there, no process holds it (a SIGKILLed pipeline)
        std::fs::write(locks.join("uwbnav-sweepdead.lock"), "pid 1\n").expect("dead lock");
        for d in [live.as_str(), "sweepdead", "sweepgone", "iceoryx2"] {
            std::fs::create_dir_all(runtime.join(d).join("sub")).expect("scratch");
        }
        let mut removed = remove_dead_scratch_dirs(&runtime, &locks);
        removed.sort();
        assert_eq!(
            removed,
            vec![runtime.join("sweepdead"), runtime.join("sweepgone")]
        );
        assert!(
            runtime.join(&live).is_dir(),
            "a live domain's scratch is kept"
        );
        assert!(runtime.join("iceoryx2").is_dir(), "iceoryx2's root is kept");
        // the sweep released the dead domain's lock: it can be taken
        let again = DomainLock::acquire_in(&locks, "sweepdead", "uwbnav launch").expect("free");
        again.release();
        held.release();
    }

    #[test]
    fn a_held_domain_is_refused_naming_its_owner_and_free_once_released() {
        let d = Scratch::private("lock");
        let domain = format!("locktest{}", std::process::id());
        let first = DomainLock::acquire_in(&d, &domain, "uwbnav launch first").expect("first");
        let e = DomainLock::acquire_in(&d, &domain, "uwbnav launch second")
            .expect_err("a held domain must be refused");
        let text = format!("{e:#}");
        assert!(
            text.contains(&format!("pid {}", std::process::id()))
                && text.contains("uwbnav launch first"),
            "{text}"
        );
        drop(first);
        let again = DomainLock::acquire_in(&d, &domain, "uwbnav launch again").expect("again");
        let owner = std::fs::read_to_string(again.path()).expect("lock file");
        assert!(owner.contains("uwbnav launch again"), "{owner}");
        drop(again);
    }

    #[test]
    fn a_released_domain_leaves_no_lock_file_unless_a_process_still_holds_it() {
        let d = Scratch::private("release");
        let domain = format!("reltest{}", std::process::id());
        let lock = DomainLock::acquire_in(&d, &domain, "uwbnav launch").expect("lock");
        let path = lock.path().to_path_buf();
        let other = std::fs::File::open(&path).expect("open");
        assert!(lock_exclusive(&other).is_err(), "the lock is exclusive");
        drop(other);
        lock.release();
        assert!(!path.exists(), "released alone: the lock file is removed");

        // a child of the launcher holds the lock through its inherited descriptor (a dup)
        let lock = DomainLock::acquire_in(&d, &domain, "uwbnav launch").expect("lock");
        let path = lock.path().to_path_buf();
        let child = lock.file.try_clone().expect("dup");
        lock.release();
        assert!(
            path.exists(),
            "a process still holds the lock: the file stays"
        );
        assert!(
            DomainLock::acquire_in(&d, &domain, "uwbnav launch 2").is_err(),
            "the domain stays owned while a process of its pipeline lives"
        );
        drop(child);
        let again = DomainLock::acquire_in(&d, &domain, "uwbnav launch 3").expect("free");
        again.release();
    }

    #[test]
    fn a_world_writable_segment_is_replaced_by_an_owner_only_copy() {
        let d = Scratch::private("tighten");
        let p = d.join("segment");
        std::fs::write(&p, [1u8, 2, 3, 4]).expect("write");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o666)).expect("chmod");
        // another user's descriptor, opened while it was writable
        let mut early = std::fs::OpenOptions::new()
            .write(true)
            .open(&p)
            .expect("open");
        replace_owner_only(&p).expect("replace");
        let m = std::fs::metadata(&p).expect("meta");
        assert_eq!(m.mode() & 0o777, 0o600);
        early
            .write_all(&[9, 9, 9, 9])
            .expect("write through the early descriptor");
        assert_eq!(std::fs::read(&p).expect("read"), vec![1, 2, 3, 4]);
    }
}
