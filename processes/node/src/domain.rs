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
//!   management segment (the node counter), which it creates writable by everyone (with an
//!   explicit `fchmod`, so no `umask` prevents it). Every process replaces it right after
//!   creating its node ([`tighten_domain`], from [`Ipc::new`](crate::Ipc::new)), whichever
//!   process created it (the launcher, one started by hand, a restarted one): a copy created
//!   owner-only under a fresh name is renamed over it, so a descriptor another user opened in
//!   the instant it was writable refers to the replaced file, which no process of the
//!   pipeline opens again.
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
//!   ([`DomainLock::release`]), and so does a launch refused after it took it.
//! - **The scratch directory** (`<runtime>/<domain>/`: a run's launch file, its recorder's
//!   account, a hardware-in-the-loop run's pseudo-terminals) is locked the same way, by
//!   [`SCRATCH_LOCK`] in it, which the launcher takes after the domain's lock and every
//!   process of the pipeline inherits. Whether a pipeline lives is decided by that lock
//!   alone, never by a file's absence: the lock in `/dev/shm` may be gone (removed by hand)
//!   or out of sight (a launch in a private mount namespace, as in a container, has a
//!   `/dev/shm` of its own). A directory is removed only while its lock is held by the one
//!   removing it: its owner at the end of the run, or the next launcher of any domain, which
//!   removes the directories of dead pipelines (a SIGKILLed launcher cannot remove its own;
//!   [`remove_dead_scratch_dirs`]), and the locks in `/dev/shm` that no process holds, with
//!   what their pipelines left in shared memory ([`remove_dead_domains`]: a SIGKILLed
//!   launcher leaves its lock and iceoryx2's node counter). A launcher whose domain's
//!   scratch directory is locked by a live pipeline (one whose `/dev/shm` it cannot see) is
//!   refused, naming it.
//! - Before it starts, the owner refuses a domain of which a file in `/dev/shm` belongs to
//!   another user, naming the file and its owner, and a `/dev/shm` without the room a
//!   pipeline needs ([`check_shm_room`], [`SHM_NEED_BYTES`]), naming the room needed and the
//!   room free: a process writing to a segment tmpfs has no page for dies of SIGBUS.
//! - Scratch files are written through [`write_private`]: created mode 0600 and never
//!   through a symlink. A recording, each of its parts, is created exclusively
//!   ([`create_output`]): never through a symbolic link, never over another user's file,
//!   a later part never over any file; a recording of the user's at the path is replaced.
//! - A domain's name is checked ([`check_domain`]) before it becomes part of file names, and
//!   its files in shared memory start with its prefix ([`domain_prefix`]).

use std::fs::File;
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use nix::fcntl::{FcntlArg, FdFlag, FlockArg, OFlag};

use crate::clock::mono_ns;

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

/// The iceoryx2 file prefix of a domain: its shared-memory files start with it.
pub fn domain_prefix(domain: &str) -> String {
    format!("uwbnav_{domain}_")
}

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

/// What [`create_output`] does with a file already at its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Replace a regular file of the user's (a recording of an earlier run at the same
    /// path): it is removed, and the new one created in its place.
    ReplaceOurs,
    /// Refuse any (a later part of a recording is always a new file).
    Refuse,
}

/// Create `path`, a file the user asked for (a recording, each of its parts), for writing:
/// exclusively (`O_CREAT | O_EXCL`, which never follows a symbolic link), so that nothing
/// planted at the path is ever written through or into. What is there already is refused,
/// naming its owner: a symbolic link (whoever made it), another user's file, anything but a
/// regular file; a regular file of the user's is replaced with [`Existing::ReplaceOurs`]
/// (removed, never truncated: a hard link someone made to another file stays that file's)
/// and refused with [`Existing::Refuse`].
pub fn create_output(path: &Path, existing: Existing) -> Result<File> {
    for _ in 0..3 {
        let created = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .custom_flags(OFlag::O_NOFOLLOW.bits())
            .open(path);
        match created {
            Ok(f) => return Ok(f),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", path.display())),
        }
        check_existing(path, existing)?;
        match std::fs::remove_file(path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(e).with_context(|| format!("cannot replace {}", path.display()));
            }
        }
    }
    bail!(
        "{} keeps being created again by someone else while it is replaced: refusing it",
        path.display()
    )
}

/// What is at `path` may be replaced by [`create_output`] with `existing` (nothing is, or a
/// regular file of the user's with [`Existing::ReplaceOurs`]); anything else is refused,
/// naming its owner. The launchers check a recording's path with it before anything starts.
pub fn check_existing(path: &Path, existing: Existing) -> Result<()> {
    let m = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot inspect {}", path.display())),
    };
    let owner = user_name(m.uid());
    if m.file_type().is_symlink() {
        bail!(
            "{} is a symbolic link (owned by {owner}): refusing to write a recording through \
             it; remove it, or record to another path",
            path.display()
        );
    }
    if m.uid() != euid() {
        bail!(
            "{} belongs to {owner}, not to you ({}): refusing to write over another user's \
             file; record to another path",
            path.display(),
            user_name(euid())
        );
    }
    if !m.file_type().is_file() {
        bail!(
            "{} exists and is not a regular file: refusing it",
            path.display()
        );
    }
    if existing == Existing::Refuse {
        bail!(
            "{} exists (it belongs to you, {owner}; a part of an earlier recording?): a part of \
             a recording is always a new file, never written over one; remove it, or record \
             to another path",
            path.display()
        );
    }
    Ok(())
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

/// The room in `/dev/shm` a domain's pipeline needs, bytes: 16 MiB. The figure is measured:
/// the sum of the sizes of a domain's files in `/dev/shm` at their peak (sampled every 50 ms
/// through a whole run) is 6.6 MB for `uwbnav launch --no-record`, 7.8 MB with the recorder,
/// 8.6 MB with the recorder and `--live`, 8.1 MB for `launch/robot-hil.toml` with the
/// recorder, 6.8 MB for a replay with `--record` (rate or lockstep); 64 to 97 files. A
/// segment's pages are allocated as they are first written (0.4 to 0.7 MB at the peak of
/// those runs), but a ring of samples comes to write all of its slots, so the sizes are the
/// bound, and 16 MiB leaves almost twice the largest. A write to a segment that tmpfs has no
/// page for kills the process with SIGBUS, which is why a `/dev/shm` without the room is
/// refused before anything starts ([`check_shm_room`]).
pub const SHM_NEED_BYTES: u64 = 16 << 20;

/// `bytes` for a message: `40 kB`, `16.0 MB` (powers of 1024, as `df -h` prints them).
fn size_text(bytes: u64) -> String {
    if bytes < 1 << 20 {
        format!("{} kB", bytes.div_ceil(1024))
    } else {
        format!("{:.1} MB", bytes as f64 / f64::from(1u32 << 20))
    }
}

/// Refuse a `dir` (`/dev/shm`) with less than `need` bytes free for an unprivileged process
/// (statvfs `f_bavail`), naming the room needed and the room free.
pub fn check_shm_room(dir: &Path, need: u64) -> Result<()> {
    let st = nix::sys::statvfs::statvfs(dir)
        .with_context(|| format!("cannot read the free space of {}", dir.display()))?;
    let free = (st.blocks_available() as u64).saturating_mul(st.fragment_size() as u64);
    let total = (st.blocks() as u64).saturating_mul(st.fragment_size() as u64);
    if free < need {
        bail!(
            "{} has {} free (of {}), and a pipeline's shared memory needs {}: refusing to \
             start (its processes would die of SIGBUS); free some room there (`df -h {0}`, \
             `ls -la {0}`), or give it more (a container's `--shm-size`)",
            dir.display(),
            size_text(free),
            size_text(total),
            size_text(need)
        );
    }
    Ok(())
}

/// The name of the lock in a domain's scratch directory (`<runtime>/<domain>/`): the proof
/// that the pipeline which owns the directory is alive (see [`remove_dead_scratch_dirs`]).
pub const SCRATCH_LOCK: &str = ".pipeline.lock";

/// The exclusive ownership of a domain (see the module docs): its lock beside its segments in
/// `/dev/shm`, and the lock in its scratch directory. Dropping it releases the launcher's
/// hold (the processes it started hold both locks until they exit) and leaves the files for
/// the next owner; [`DomainLock::release`] removes them.
#[derive(Debug)]
pub struct DomainLock {
    domain: String,
    path: PathBuf,
    /// The locked file. Closing it never unlocks on its own: the lock stays while any process
    /// of the pipeline holds a descriptor of it (an explicit unlock would end it for all).
    file: File,
    /// The scratch directory and its locked [`SCRATCH_LOCK`], once taken.
    scratch: Option<(PathBuf, File)>,
}

impl DomainLock {
    /// Take `domain` for the command `what` (e.g. `uwbnav launch ...`): at once, or refuse
    /// naming the owner. A pipeline whose launcher has died but whose processes are still
    /// exiting is waited for (up to 3 s). Once taken, whatever a dead pipeline of the domain
    /// left is removed; a domain with shared-memory files of another user is refused. Then
    /// the scratch directories of dead pipelines are removed and the domain's own is made
    /// and locked ([`Self::scratch_dir`]). A refusal after the lock was taken removes the
    /// lock again.
    pub fn acquire(domain: &str, what: &str) -> Result<Self> {
        let mut lock = Self::acquire_in(Path::new(SHM_DIR), domain, what)?;
        let scratch = runtime_dir().and_then(|runtime| {
            remove_dead_scratch_dirs(&runtime, Path::new(SHM_DIR));
            take_scratch(&runtime, domain, what)
        });
        match scratch {
            Ok(s) => {
                lock.scratch = Some(s);
                // where the pipeline's iceoryx2 files are, for a command that joins it from
                // another environment ([`LiveDomain::runtime`])
                let note =
                    runtime_dir().and_then(|r| lock.note(&format!("runtime {}", r.display())));
                if let Err(e) = note {
                    lock.release();
                    return Err(e);
                }
                Ok(lock)
            }
            Err(e) => {
                lock.release();
                Err(e)
            }
        }
    }

    /// [`Self::acquire`] with the lock in `dir`, without the scratch directory.
    pub fn acquire_in(dir: &Path, domain: &str, what: &str) -> Result<Self> {
        check_domain(domain)?;
        // not under the domain's prefix: removing the domain's files never removes the lock
        let path = dir.join(format!("uwbnav-{domain}.lock"));
        let file = take_lock(&path, domain, what, |m| {
            anyhow!(
                "domain {domain} is in use by {}: its lock {} belongs to them; choose another \
                 --domain",
                user_name(m.uid()),
                path.display()
            )
        })?;
        let lock = Self {
            domain: domain.to_string(),
            path,
            file,
            scratch: None,
        };
        let foreign = foreign_files(domain);
        if let Some((file, uid)) = foreign.first() {
            let e = anyhow!(
                "domain {domain}: {} belongs to {}, not to you: refusing a domain whose shared \
                 memory another user can control ({} such file(s)); choose another --domain",
                file.display(),
                user_name(*uid),
                foreign.len()
            );
            lock.release();
            return Err(e);
        }
        // no process of the domain is alive (each would hold the lock): what is there is stale
        let stale = remove_domain_files(domain);
        if !stale.is_empty() {
            eprintln!(
                "uwbnav: domain {domain}: removed {} file(s) a dead pipeline left",
                stale.len()
            );
        }
        Ok(lock)
    }

    /// The domain.
    pub fn domain(&self) -> &str {
        &self.domain
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Say in the locks which processes the pipeline runs (a `roles` line, in the lock in
    /// `/dev/shm` and in its scratch directory's), so that a command joining it (`uwbnav
    /// estop`) knows a process that is being restarted, and is absent for a moment, belongs
    /// to it.
    pub fn note_roles(&self, roles: &[&str]) -> Result<()> {
        self.note(&format!("roles {}", roles.join(" ")))
    }

    /// Say in the locks that the launcher restarted `role` (a `restart` line per restart),
    /// for the commands that look into a running pipeline (`uwbnav top`).
    pub fn note_restart(&self, role: &str) -> Result<()> {
        self.note(&format!("restart {role}"))
    }

    /// Say in the locks that the run is ending (an `ending` line, before the launcher stops
    /// its processes): an observer of the domain ([`LiveDomain::ending`]) detaches then, so
    /// that the run's shared memory is the run's alone when the launcher removes it.
    pub fn note_ending(&self) -> Result<()> {
        self.note(LINE_ENDING)
    }

    /// Append `line` to both locks.
    fn note(&self, line: &str) -> Result<()> {
        use std::io::{Seek, SeekFrom};
        let line = format!("{line}\n");
        let files = std::iter::once((&self.file, self.path.as_path()))
            .chain(self.scratch.as_ref().map(|(d, f)| (f, d.as_path())));
        for (file, path) in files {
            let mut f: &File = file;
            f.seek(SeekFrom::End(0))?;
            f.write_all(line.as_bytes())
                .with_context(|| format!("cannot write the lock of {}", path.display()))?;
        }
        Ok(())
    }

    /// The domain's scratch directory (`<runtime>/<domain>`), locked by the pipeline: `None`
    /// for a lock taken with [`Self::acquire_in`].
    pub fn scratch_dir(&self) -> Option<&Path> {
        self.scratch.as_ref().map(|(d, _)| d.as_path())
    }

    /// Make the domain's shared memory owner-only ([`tighten_domain`]). Called by the owner
    /// right after it created its own node (before any other process of the domain starts);
    /// every process does it again after creating its node ([`crate::Ipc::new`]).
    pub fn tighten(&self) -> Result<()> {
        tighten_domain(&self.domain)
    }

    /// Release the domain, and remove its scratch directory and its lock file if no process
    /// of the pipeline holds them any more (they inherited them): each is locked once more,
    /// alone, and removed while locked (a directory still locked is left for the sweep of a
    /// later run, [`remove_dead_scratch_dirs`]). Dropping the lock without this leaves both
    /// for the next owner.
    pub fn release(self) {
        let Self {
            path,
            file,
            scratch,
            ..
        } = self;
        if let Some((dir, own)) = scratch {
            drop(own);
            if let Some(lock) = lock_if_free(&dir.join(SCRATCH_LOCK)) {
                remove_scratch_dir(&dir);
                drop(lock);
            }
        }
        drop(file);
        if let Some(lock) = lock_if_free(&path) {
            let _ = std::fs::remove_file(&path);
            drop(lock);
        }
    }
}

/// Take the lock file at `path` for `domain` and the command `what`: created mode 0600 if
/// missing (never through a symbolic link), locked exclusively at once, checked to still be
/// the file at the path, made inheritable by the processes started from here on, and its
/// pid and command written into it. A lock held by a live process is refused naming it; one
/// whose owner has exited is waited for up to [`ORPHAN_GRACE`] (its processes are exiting, or
/// a sweep holds it for a moment). `foreign` words the refusal of a lock file of another user.
fn take_lock(
    path: &Path,
    domain: &str,
    what: &str,
    foreign: impl Fn(&std::fs::Metadata) -> anyhow::Error,
) -> Result<File> {
    let t0 = Instant::now();
    let lock = loop {
        if let Ok(m) = std::fs::symlink_metadata(path)
            && m.uid() != euid()
        {
            return Err(foreign(&m));
        }
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(OFlag::O_NOFOLLOW.bits())
            .open(path)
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
                // still the file at the path? (its last owner, or a sweep, may have removed it)
                if same_file(&file, path) {
                    break file;
                }
            }
            Err(nix::errno::Errno::EWOULDBLOCK) => {
                let owner = std::fs::read_to_string(path).unwrap_or_default();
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
                        holders(path).join(", ")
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
        f.write_all(text.as_bytes()).with_context(|| {
            format!(
                "cannot write {} (is {} full?)",
                path.display(),
                path.parent().unwrap_or(path).display()
            )
        })?;
    }
    Ok(lock)
}

/// Make and lock the scratch directory of `domain` in `runtime` ([`SCRATCH_LOCK`] in it,
/// [`take_lock`]). A directory whose lock a live process holds is refused naming it: a
/// pipeline of the same domain whose `/dev/shm` this one cannot see (another mount
/// namespace) owns it.
fn take_scratch(runtime: &Path, domain: &str, what: &str) -> Result<(PathBuf, File)> {
    let dir = runtime.join(domain);
    let t0 = Instant::now();
    loop {
        private_dir(&dir)?;
        let path = dir.join(SCRATCH_LOCK);
        match take_lock(&path, domain, what, |m| {
            anyhow!(
                "{} belongs to {}: refusing it",
                path.display(),
                user_name(m.uid())
            )
        }) {
            Ok(f) => return Ok((dir, f)),
            // a sweep removed the directory between our mkdir and our lock: again
            Err(_) if !path.exists() && t0.elapsed() < ORPHAN_GRACE => continue,
            Err(e) => {
                return Err(e.context(format!(
                    "the scratch directory {} of domain {domain} is held by a live pipeline \
                     (one in another mount namespace, with a /dev/shm of its own?)",
                    dir.display()
                )));
            }
        }
    }
}

/// `file` is still the file at `path` (not a symbolic link, not removed or replaced).
fn same_file(file: &File, path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|p| {
        file.metadata()
            .is_ok_and(|f| (f.dev(), f.ino()) == (p.dev(), p.ino()))
    })
}

/// The lock file at `path`, locked exclusively, if it is a file of ours that no process holds
/// (and still the file at the path). `None` when it is missing, another user's or held.
fn lock_if_free(path: &Path) -> Option<File> {
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(OFlag::O_NOFOLLOW.bits())
        .open(path)
        .ok()?;
    let ours = f
        .metadata()
        .is_ok_and(|m| m.uid() == euid() && m.file_type().is_file());
    (ours && lock_exclusive(&f).is_ok() && same_file(&f, path)).then_some(f)
}

/// The prefix of a scratch directory being removed: renamed first (atomically), so that a
/// launcher making the directory anew meanwhile makes a fresh one, never one half removed.
const TOMBSTONE: &str = ".removed-";

/// Remove a scratch directory whose lock the caller holds: renamed to a fresh name beside it
/// (which no process opens), then removed.
fn remove_scratch_dir(dir: &Path) -> bool {
    let (Some(parent), Some(name)) = (dir.parent(), dir.file_name()) else {
        return false;
    };
    let tomb = parent.join(format!(
        "{TOMBSTONE}{}-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        mono_ns()
    ));
    std::fs::rename(dir, &tomb).is_ok() && std::fs::remove_dir_all(&tomb).is_ok()
}

/// Make the shared memory of `domain` owner-only: iceoryx2 creates its global management
/// segment (the node counter) writable by every user, with an explicit `fchmod` (so no
/// `umask` prevents it). Each file of ours with permissions for group or others is replaced
/// by an owner-only copy (created under a fresh name, renamed over it), so that a descriptor
/// another user opened while it was writable refers to a file no process of the pipeline
/// opens again. Every process calls it right after creating its node ([`crate::Ipc::new`]):
/// whichever process created the counter (a launcher, a process started by hand, a restarted
/// one after the counter was removed) leaves it owner-only.
pub fn tighten_domain(domain: &str) -> Result<()> {
    for p in domain_files(domain) {
        let Ok(m) = std::fs::symlink_metadata(&p) else {
            continue;
        };
        if m.file_type().is_file() && m.uid() == euid() && m.mode() & 0o077 != 0 {
            match replace_owner_only(&p) {
                Ok(()) => {}
                // another process of the domain replaced it first
                Err(e) if !p.exists() => drop(e),
                Err(e) => {
                    return Err(e)
                        .with_context(|| format!("cannot make {} owner-only", p.display()));
                }
            }
        }
    }
    Ok(())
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
            mono_ns()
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
    /// How many times the launcher restarted each role ([`DomainLock::note_restart`]).
    pub restarts: std::collections::BTreeMap<String, u32>,
    /// The run is ending ([`DomainLock::note_ending`]): observers detach.
    pub ending: bool,
    /// The lock the domain was found by.
    pub lock: PathBuf,
    /// The runtime directory of the pipeline, as its lock names it (`None` for a lock that
    /// does not: the user's own runtime directory).
    pub runtime: Option<PathBuf>,
}

/// The lock line of [`DomainLock::note_ending`].
const LINE_ENDING: &str = "ending";

impl LiveDomain {
    /// Read the lock again: whether the run is ending, or over (the lock is gone, or the
    /// launcher it names has exited: its processes follow it). Cheap enough to ask every few
    /// milliseconds: one small file and one kill(pid, 0), never a walk of `/proc`.
    pub fn ended(&self) -> bool {
        let text = std::fs::read_to_string(&self.lock).unwrap_or_default();
        if text.lines().any(|l| l == LINE_ENDING) {
            return true;
        }
        let owner = text
            .lines()
            .find_map(|l| l.strip_prefix("pid "))
            .and_then(|p| p.trim().parse::<i32>().ok());
        !owner.is_some_and(pid_alive)
    }

    /// The restarts noted in the lock now.
    pub fn restarts_now(&self) -> std::collections::BTreeMap<String, u32> {
        restarts_of(&std::fs::read_to_string(&self.lock).unwrap_or_default())
    }
}

/// The `restart ROLE` lines of a lock, counted per role.
fn restarts_of(text: &str) -> std::collections::BTreeMap<String, u32> {
    let mut out = std::collections::BTreeMap::new();
    for role in text.lines().filter_map(|l| l.strip_prefix("restart ")) {
        *out.entry(role.trim().to_string()).or_insert(0) += 1;
    }
    out
}

/// Who owns `domain`'s lock in `/dev/shm` when it is not this user: a domain of another
/// user, which this user's commands neither see nor may join.
pub fn foreign_owner(domain: &str) -> Option<String> {
    let path = Path::new(SHM_DIR).join(format!("uwbnav-{domain}.lock"));
    let m = std::fs::symlink_metadata(path).ok()?;
    (m.uid() != euid()).then(|| user_name(m.uid()))
}

/// The domains of this user that a pipeline runs in now: their lock in `/dev/shm`, or the lock
/// of their scratch directory (when the other is gone: removed by hand), is held open by a
/// live process. Read only: nothing is locked, so a launch starting meanwhile is not
/// disturbed.
pub fn live_domains() -> Vec<LiveDomain> {
    let mut locks: Vec<(String, PathBuf)> = Vec::new();
    for e in std::fs::read_dir(SHM_DIR).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(domain) = name
            .strip_prefix("uwbnav-")
            .and_then(|n| n.strip_suffix(".lock"))
        {
            locks.push((domain.to_string(), e.path()));
        }
    }
    if let Ok(runtime) = runtime_dir() {
        for e in std::fs::read_dir(&runtime).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if check_domain(&name).is_ok() && e.file_type().is_ok_and(|t| t.is_dir()) {
                locks.push((name, e.path().join(SCRATCH_LOCK)));
            }
        }
    }
    let mut out: Vec<LiveDomain> = Vec::new();
    for (domain, path) in locks {
        if out.iter().any(|l| l.domain == domain)
            || !std::fs::symlink_metadata(&path).is_ok_and(|m| m.uid() == euid() && m.is_file())
        {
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
            domain,
            owner: format!("pid {} ({})", field("pid "), field("command ")),
            processes,
            roles,
            restarts: restarts_of(&text),
            ending: text.lines().any(|l| l == LINE_ENDING),
            runtime: text
                .lines()
                .find_map(|l| l.strip_prefix("runtime "))
                .map(PathBuf::from),
            lock: path,
        });
    }
    out.sort_by(|a, b| a.domain.cmp(&b.domain));
    out
}

/// Remove the scratch directories (`<runtime>/<domain>`) of the pipelines that are dead: a
/// launcher killed with SIGKILL cannot remove its own, and the next launcher of another
/// domain would otherwise leave them forever. A pipeline is dead when the lock in its
/// directory ([`SCRATCH_LOCK`], which every process of the pipeline holds open) can be taken;
/// the directory is removed while it is held, renamed first, so that a launcher taking the
/// domain at the same time waits for it (it sees a dead owner and retries) and then creates
/// its scratch directory anew. The decision is never made by the absence of a file: a
/// directory without its lock (one a process started by hand made), or whose pipeline's lock
/// in `/dev/shm` is gone (removed by hand, or never visible: a launch in another mount
/// namespace), is left as it is. What a crashed sweep left half removed is removed. Then the
/// dead domains' locks in `lock_dir` ([`remove_dead_domains`]). Returns the directories
/// removed.
pub fn remove_dead_scratch_dirs(runtime: &Path, lock_dir: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(runtime) else {
        return removed;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !e.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        if name.starts_with(TOMBSTONE) {
            // renamed by a sweep that did not finish (nothing opens it): finish it
            let _ = std::fs::remove_dir_all(e.path());
            continue;
        }
        if name == "iceoryx2" || check_domain(&name).is_err() {
            continue;
        }
        if let Some(lock) = lock_if_free(&e.path().join(SCRATCH_LOCK)) {
            if remove_scratch_dir(&e.path()) {
                removed.push(e.path());
            }
            drop(lock);
        }
    }
    remove_dead_domains(lock_dir);
    removed
}

/// Remove the domain locks in `lock_dir` that no process holds, with what their dead
/// pipelines left in shared memory ([`remove_domain_files`]): a launcher killed with SIGKILL
/// leaves its lock and iceoryx2's node counter, and a domain that is never used again would
/// keep them forever. Each is removed while locked, as [`DomainLock::release`] does. Returns
/// the domains cleaned.
pub fn remove_dead_domains(lock_dir: &Path) -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(entries) = std::fs::read_dir(lock_dir) else {
        return cleaned;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(domain) = name
            .strip_prefix("uwbnav-")
            .and_then(|n| n.strip_suffix(".lock"))
            .filter(|d| check_domain(d).is_ok())
        else {
            continue;
        };
        if let Some(lock) = lock_if_free(&e.path()) {
            if lock_dir == Path::new(SHM_DIR) && foreign_files(domain).is_empty() {
                remove_domain_files(domain);
            }
            let _ = std::fs::remove_file(e.path());
            drop(lock);
            cleaned.push(domain.to_string());
        }
    }
    cleaned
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

    #[test]
    fn domains_are_checked() {
        assert!(check_domain("bars123_a-b").is_ok());
        for bad in ["", "a/b", "a b", "..", &"x".repeat(41)] {
            assert!(check_domain(bad).is_err(), "{bad}");
        }
    }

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
    fn a_scratch_dir_is_removed_only_when_its_own_lock_can_be_taken() {
        let runtime = Scratch::private("sweep-runtime");
        let locks = Scratch::private("sweep-locks");
        let pid = std::process::id();
        let (live, dead, unlocked) = (
            format!("sweeplive{pid}"),
            format!("sweepdead{pid}"),
            format!("sweepnolock{pid}"),
        );
        // a live pipeline: its scratch lock held (by the launcher and its processes), its
        // lock in /dev/shm gone (removed by hand, or in another mount namespace)
        let (live_dir, held) = take_scratch(&runtime, &live, "uwbnav launch live").expect("live");
        std::fs::write(live_dir.join("recorder-stats.json"), "{}").expect("stats");
        // a dead one (a SIGKILLed pipeline): its scratch lock is there, no process holds it
        let (dead_dir, dead_lock) =
            take_scratch(&runtime, &dead, "uwbnav launch dead").expect("dead");
        std::fs::create_dir_all(dead_dir.join("sub")).expect("sub");
        drop(dead_lock);
        // a directory without a lock (made by a process started by hand): not provably dead
        std::fs::create_dir_all(runtime.join(&unlocked)).expect("no lock");
        std::fs::create_dir_all(runtime.join("iceoryx2")).expect("iceoryx2");
        // what a sweep that crashed left half removed
        std::fs::create_dir_all(runtime.join(format!("{TOMBSTONE}x-1-2"))).expect("tomb");
        let removed = remove_dead_scratch_dirs(&runtime, &locks);
        assert_eq!(removed, vec![dead_dir.clone()]);
        assert!(
            live_dir.join("recorder-stats.json").is_file(),
            "a live pipeline's scratch is kept"
        );
        assert!(
            runtime.join(&unlocked).is_dir(),
            "a directory without a lock is kept"
        );
        assert!(runtime.join("iceoryx2").is_dir(), "iceoryx2's root is kept");
        let names: Vec<String> = std::fs::read_dir(&*runtime)
            .expect("runtime")
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(TOMBSTONE))
            .collect();
        assert!(names.is_empty(), "tombstones left: {names:?}");
        // the live pipeline's directory is refused to a second owner (naming the holder) and
        // free once its holders are gone
        let e = take_scratch(&runtime, &live, "uwbnav launch second").expect_err("held");
        let text = format!("{e:#}");
        assert!(
            text.contains("uwbnav launch live") && text.contains("mount namespace"),
            "{text}"
        );
        drop(held);
        let (_, again) = take_scratch(&runtime, &live, "uwbnav launch again").expect("free");
        drop(again);
    }

    #[test]
    fn the_dead_domains_locks_are_removed_and_the_live_ones_kept() {
        let locks = Scratch::private("dead-locks");
        let pid = std::process::id();
        let live = format!("locklive{pid}");
        let held = DomainLock::acquire_in(&locks, &live, "uwbnav launch live").expect("live");
        // a SIGKILLed launch's lock: there, held by no one
        let dead = format!("lockdead{pid}");
        std::fs::write(locks.join(format!("uwbnav-{dead}.lock")), "pid 1\n").expect("dead");
        assert_eq!(remove_dead_domains(&locks), vec![dead.clone()]);
        assert!(!locks.join(format!("uwbnav-{dead}.lock")).exists());
        assert!(held.path().exists(), "a live domain's lock is kept");
        held.release();
    }

    #[test]
    fn the_lock_tells_an_observer_the_restarts_and_the_end_of_the_run() {
        let locks = Scratch::private("notes");
        let d = format!("notes{}", std::process::id());
        let lock = DomainLock::acquire_in(&locks, &d, "uwbnav launch").expect("lock");
        lock.note_roles(&["obf-estimator", "apf-planner"])
            .expect("roles");
        let live = LiveDomain {
            domain: d.clone(),
            owner: String::new(),
            processes: Vec::new(),
            roles: Vec::new(),
            restarts: Default::default(),
            ending: false,
            lock: lock.path().to_path_buf(),
            runtime: None,
        };
        assert!(live.restarts_now().is_empty());
        assert!(!live.ended(), "the lock names this process");
        lock.note_restart("apf-planner").expect("restart");
        lock.note_restart("apf-planner").expect("restart");
        lock.note_restart("obf-estimator").expect("restart");
        let r = live.restarts_now();
        assert_eq!((r["apf-planner"], r["obf-estimator"], r.len()), (2, 1, 2));
        lock.note_ending().expect("ending");
        assert!(live.ended(), "the ending line ends it");
        lock.release();
        assert!(live.ended(), "a lock removed ends it");
        // a lock whose launcher has exited
        std::fs::write(&live.lock, "pid 2147483646\n").expect("a dead owner's lock");
        assert!(live.ended(), "a dead launcher ends it");
        std::fs::remove_file(&live.lock).expect("remove");
    }

    #[test]
    fn a_refused_domain_leaves_no_lock_file() {
        let locks = Scratch::private("refused");
        let pid = std::process::id();
        let d = format!("refused{pid}");
        let first = DomainLock::acquire_in(&locks, &d, "uwbnav launch").expect("first");
        assert!(DomainLock::acquire_in(&locks, &d, "uwbnav launch 2").is_err());
        first.release();
        let names: Vec<_> = std::fs::read_dir(&*locks).expect("dir").flatten().collect();
        assert!(names.is_empty(), "{names:?}");
    }

    #[test]
    fn a_dev_shm_without_room_is_refused_naming_the_room_needed_and_free() {
        let d = Scratch::private("room");
        let st = nix::sys::statvfs::statvfs(&*d).expect("statvfs");
        let free = st.blocks_available() as u64 * st.fragment_size() as u64;
        let e = check_shm_room(&d, free + (64 << 20)).expect_err("more than is free");
        let text = format!("{e:#}");
        assert!(text.contains(&d.display().to_string()), "{text}");
        assert!(text.contains(&size_text(free + (64 << 20))), "{text}");
        assert!(text.contains("free (of"), "{text}");
        check_shm_room(&d, 4096).expect("4 kB");
        assert_eq!(size_text(40 * 1024), "40 kB");
        assert_eq!(size_text(SHM_NEED_BYTES), "16.0 MB");
    }

    #[test]
    fn an_output_is_never_written_through_a_link_nor_over_a_part() {
        let d = Scratch::private("output");
        let victim = d.join("victim");
        std::fs::write(&victim, "ORIGINAL").expect("victim");
        let link = d.join("r-part2.mcap");
        std::os::unix::fs::symlink(&victim, &link).expect("symlink");
        for existing in [Existing::ReplaceOurs, Existing::Refuse] {
            let e = create_output(&link, existing).expect_err("a link is refused");
            let text = format!("{e:#}");
            assert!(
                text.contains("symbolic link") && text.contains(&user_name(euid())),
                "{text}"
            );
        }
        assert!(link.is_symlink(), "the link is left as it was");
        assert_eq!(
            std::fs::read_to_string(&victim).expect("victim"),
            "ORIGINAL"
        );
        // a recording of ours: replaced (a new file, not the old one truncated), refused as a
        // later part
        let own = d.join("r.mcap");
        std::fs::write(&own, "OLD RUN").expect("own");
        let hard = d.join("hard");
        std::fs::hard_link(&own, &hard).expect("hard link");
        let e = create_output(&own, Existing::Refuse).expect_err("a part is always new");
        assert!(format!("{e:#}").contains("always a new file"), "{e:#}");
        let mut f = create_output(&own, Existing::ReplaceOurs).expect("replace ours");
        f.write_all(b"NEW").expect("write");
        assert_eq!(std::fs::read_to_string(&own).expect("own"), "NEW");
        assert_eq!(std::fs::read_to_string(&hard).expect("hard"), "OLD RUN");
        // nothing there: created
        create_output(&d.join("fresh.mcap"), Existing::Refuse).expect("fresh");
        // a directory: refused
        std::fs::create_dir(d.join("dir.mcap")).expect("dir");
        assert!(create_output(&d.join("dir.mcap"), Existing::ReplaceOurs).is_err());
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
