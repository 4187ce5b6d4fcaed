//! "Safe on a shared robot computer", as its harshest user tries it: a second
//! launch or a replay aimed at a live domain, another local user planting files and links,
//! a full disk under `--record`, a SIGKILLed launcher, a SIGKILLed child, a restart in the
//! middle of a recording that is then replayed. Every test runs the real `uwbnav` binary.
//!
//! Needs root, as CI has: the tests that need a second local user make a throw-away one
//! (`useradd`, removed by a guard even when the test fails) and the full-disk tests mount a
//! small tmpfs (unmounted by a guard). Each test has its own domain, user and mount, so they
//! run in parallel.
//!
//! Timing: this machine's host may pause it for up to ~150 ms. Nothing here depends on
//! timing except the 1 s within which a dead launcher's processes must be gone (the issue's
//! bound), polled and allowed 1.5 s for a pause.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::collections::{BTreeMap, BTreeSet};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_system_tests::{
    PipelineArgs, Running, TempUser, goal_summary, launch, lockstep_replay, need_root,
    project_root, read_json, run, scratch, show, stderr, stdout, summary_process, uwbnav,
};
use uwbnav_types::samples::name_str;

/// The exit code of a launch or replay that did its job but whose recording is incomplete.
const RECORDING_INCOMPLETE: i32 = 3;

fn domain(tag: &str) -> String {
    format!("hd{}{tag}", std::process::id())
}

/// `cmd` with the runtime directory left to its default (root: `/run/uwbnav`), whatever the
/// environment of the test says.
fn default_runtime(mut cmd: Command) -> Command {
    cmd.env_remove("UWBNAV_RUNTIME_DIR")
        .env_remove("XDG_RUNTIME_DIR");
    cmd
}

/// A lockstep replay of the committed Fig. 4 recording into `domain`.
fn fig4_replay(domain: &str) -> Command {
    lockstep_replay(&project_root().join("recordings/fig4-tm.mcap"), domain)
}

/// Root's default runtime directory (see `default_runtime`).
const ROOT_RUNTIME: &str = "/run/uwbnav";

// ---------------------------------------------------------------------------------------
// Guards: a throw-away user, a small tmpfs, files another user planted.

/// Paths removed on drop (what a test's other user planted outside the test's scratch).
struct Planted(Vec<PathBuf>);

impl Drop for Planted {
    fn drop(&mut self) {
        for p in &self.0 {
            match std::fs::symlink_metadata(p) {
                Ok(m) if m.is_dir() => {
                    let _ = std::fs::remove_dir_all(p);
                }
                Ok(_) => {
                    let _ = std::fs::remove_file(p);
                }
                Err(_) => {}
            }
        }
    }
}

/// A tmpfs of `size` mounted at `dir` while the value lives.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Self {
        need_root();
        std::fs::create_dir_all(dir).unwrap();
        let o = run(Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir));
        assert!(o.status.success(), "mount a tmpfs: {}", show(&o));
        Tmpfs(dir.to_path_buf())
    }

    /// Free space, kB.
    fn free_kb(&self) -> u64 {
        let st = nix::sys::statvfs::statvfs(&self.0).unwrap();
        st.blocks_available() as u64 * st.fragment_size() as u64 / 1024
    }

    /// Fill it so that `leave_kb` kB remain free (0: full, for which dd writes more than
    /// fits and stops with an error, as it should).
    fn fill_leaving(&self, leave_kb: u64) {
        let free = self.free_kb();
        let count = if leave_kb == 0 {
            free + 64
        } else {
            free.saturating_sub(leave_kb)
        };
        let _ = Command::new("dd")
            .arg("if=/dev/zero")
            .arg(format!("of={}", self.0.join("fill").display()))
            .args(["bs=1k", &format!("count={count}")])
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(self.free_kb() <= leave_kb, "{} kB free", self.free_kb());
    }

    /// The files in it (names), without the filler.
    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != "fill")
            .collect();
        v.sort();
        v
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = Command::new("umount")
            .arg(&self.0)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            let _ = Command::new("umount").arg("-l").arg(&self.0).status();
        }
    }
}

/// Start `cmd` (a launch), SIGKILL its `role` `after` its time started, and wait for the end:
/// the killed pid, and the status and both outputs of `cmd`.
fn killing(cmd: &mut Command, role: &str, after: Duration) -> (u32, (ExitStatus, String, String)) {
    let mut run_ = Running::spawn(cmd);
    let pid = run_.pid_of(role);
    run_.wait_for("time started");
    std::thread::sleep(after);
    kill9(pid);
    (pid, run_.finish())
}

fn kill9(pid: u32) {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap_or_else(|e| panic!("kill -9 {pid}: {e}"));
}

/// The processes whose command line has `--domain <d>` (from /proc): pid -> command line.
fn processes_of_domain(d: &str) -> BTreeMap<u32, String> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = raw
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let ours = args.windows(2).any(|w| w[0] == "--domain" && w[1] == d)
            || args.iter().any(|a| *a == format!("--domain={d}"));
        if ours {
            out.insert(pid, args.join(" "));
        }
    }
    out
}

/// The launch file hall-40m with `extra` appended (supervision sections).
fn launch_file_with(dir: &Path, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(project_root().join("launch/hall-40m.toml")).unwrap();
    let p = dir.join("hall.toml");
    std::fs::write(&p, format!("{text}\n{extra}\n")).unwrap();
    p
}

/// Every sample of the recording's parts.
fn recorded_samples(parts: &[Value]) -> Vec<AnySample> {
    let mut all = Vec::new();
    for p in parts {
        let r = uwbnav_recording::read_file(Path::new(p.as_str().unwrap())).unwrap();
        all.extend(samples(&r).unwrap());
    }
    all.sort_by_key(|s| s.header().publish_mono_ns);
    all
}

/// The seqs of each publisher of a recording, in publication order: the topic, and for
/// `sys/health` and `sys/progress` (every process publishes there) the process.
fn seqs_by_publisher(all: &[AnySample]) -> BTreeMap<String, Vec<u64>> {
    let mut out: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for s in all {
        let key = match s {
            AnySample::Health(h) => format!("sys/health:{}", name_str(&h.process)),
            AnySample::Progress(p) => format!("sys/progress:{}", name_str(&p.process)),
            _ => s.topic().to_string(),
        };
        out.entry(key).or_default().push(s.header().seq);
    }
    out
}

/// A launcher's standard error says it started something (`uwbnav launch: ...`).
fn started(err: &str) -> bool {
    err.lines()
        .any(|l| l.starts_with("uwbnav launch: ") || l.starts_with("uwbnav replay: "))
}

/// Lines of `text` containing `what`.
fn count_lines(text: &str, what: &str) -> usize {
    text.lines().filter(|l| l.contains(what)).count()
}

// ---------------------------------------------------------------------------------------
// 1. A domain is owned.

#[test]
fn a_second_launch_and_a_replay_into_a_live_domain_are_refused_and_the_live_run_is_untouched() {
    let dir = scratch("hd-live");
    let d = domain("live");
    let rec = dir.join("live.mcap");
    let json = dir.join("live.json");
    // time scale 3: about 10 s, time enough for the intruders
    let mut live = Running::recorded_launch(
        &["--time-scale", "3", "--seed", "5", "--domain", &d],
        &rec,
        &json,
    );
    live.wait_for("time started");
    let live_pid = live.child.id();
    let before = processes_of_domain(&d);
    assert_eq!(
        before.len(),
        7,
        "the launcher and its 6 processes: {before:?}"
    );

    let refused = |o: &Output, what: &str| {
        let err = stderr(o);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{what} into the live {d}: {}",
            show(o)
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains(&format!("domain {d} is in use by pid {live_pid} ("))
                && err.contains(&rec.display().to_string())
                && err.contains("refusing to join a live pipeline"),
            "{what}: the refusal names the owner's pid and command: {err}"
        );
        // nothing of the intruder started, nothing of the live run stopped
        assert!(!started(&err), "{what} started processes: {err}");
        let now = processes_of_domain(&d);
        assert_eq!(
            now.keys().collect::<Vec<_>>(),
            before.keys().collect::<Vec<_>>(),
            "{what}: the domain's processes changed"
        );
    };

    let second_json = dir.join("second.json");
    let t0 = Instant::now();
    let o = run(
        launch(&["--time-scale", "10", "--domain", &d, "--no-record"]).summary_json(&second_json),
    );
    refused(&o, "a second launch");
    // at once: no waiting for the live run (which lasts several seconds more)
    assert!(
        t0.elapsed() < Duration::from_secs(2),
        "the refusal took {:?}",
        t0.elapsed()
    );
    assert!(!second_json.exists(), "the refused launch wrote a summary");

    let o = run(&mut fig4_replay(&d));
    refused(&o, "a replay");

    let (status, out, err) = live.finish();
    assert!(status.success(), "the live run: {status:?}\n{out}{err}");
    let s = goal_summary(&json, 0, &err);
    // the health the launcher heard came from the live processes only
    let pids: BTreeSet<u64> = s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pid"].as_u64().unwrap())
        .collect();
    let heard: BTreeSet<u64> = s["health_pids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_u64().unwrap())
        .collect();
    assert!(
        heard.is_subset(&pids),
        "foreign health: {heard:?} vs {pids:?}"
    );
    // the recording holds no foreign sample: every publisher's seqs are 0..n-1, and the
    // estimates and commands are those of the live processes (as many as the summary's)
    let all = recorded_samples(s["recording_parts"].as_array().unwrap());
    for (publisher, seqs) in seqs_by_publisher(&all) {
        let expect: Vec<u64> = (0..seqs.len() as u64).collect();
        assert!(seqs == expect, "{publisher}: seqs {seqs:?}");
    }
    let n = |f: fn(&AnySample) -> bool| all.iter().filter(|x| f(x)).count() as u64;
    assert_eq!(
        n(|x| matches!(x, AnySample::Estimate(_))),
        s["estimates"].as_u64().unwrap(),
        "{s}"
    );
    for (topic, t) in s["recorded"].as_object().unwrap() {
        assert_eq!(t["lost"], 0, "{topic}: {s}");
    }
}

#[test]
fn two_launches_started_together_into_one_domain_one_runs_and_the_other_is_refused() {
    let dir = scratch("hd-together");
    let d = domain("two");
    let start = |i: usize| {
        launch(&["--time-scale", "10", "--domain", &d, "--no-record"])
            .summary_json(dir.join(format!("{i}.json")))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (start(0), start(1));
    let outs = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
    let codes: Vec<Option<i32>> = outs.iter().map(|o| o.status.code()).collect();
    let both = format!("{}\n----\n{}", show(&outs[0]), show(&outs[1]));
    let winner = codes
        .iter()
        .position(|c| *c == Some(0))
        .unwrap_or_else(|| panic!("neither launch ran: {codes:?}\n{both}"));
    let loser = 1 - winner;
    assert_eq!(codes[loser], Some(2), "{both}");
    let err = stderr(&outs[loser]);
    assert!(
        err.contains(&format!("domain {d} is in use by pid "))
            && err.contains("refusing to join a live pipeline"),
        "{both}"
    );
    assert!(!dir.join(format!("{loser}.json")).exists(), "{both}");
    let s = read_json(&dir.join(format!("{winner}.json")));
    assert_eq!(s["goal_reached"], true, "{s}");
}

// ---------------------------------------------------------------------------------------
// 2. Files no one else can touch.

#[test]
fn another_users_symlink_in_the_old_scratch_directory_is_never_written_through() {
    // the acceptance script's attack: another user prepares the scratch directory a launch
    // of domain D used (/tmp/uwbnav-D) with links to a file of root's
    let user = TempUser::new("a");
    let dir = scratch("hd-symlink");
    let d = domain("sym");
    let victim = dir.join("victim");
    std::fs::write(&victim, "ORIGINAL\n").unwrap();
    let trap = PathBuf::from(format!("/tmp/uwbnav-{d}"));
    let _planted = Planted(vec![trap.clone()]);
    let _ = std::fs::remove_dir_all(&trap);
    user.sh(&format!(
        "mkdir -m 777 {t} && ln -s {v} {t}/recorder-stats.json && ln -s {v} {t}/launch.toml",
        t = trap.display(),
        v = victim.display()
    ));
    let json = dir.join("s.json");
    let o = run(
        default_runtime(launch(&["--time-scale", "10", "--domain", &d]))
            .record(dir.join("r.mcap"))
            .summary_json(&json),
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "ORIGINAL\n");
    assert!(!stderr(&o).contains("panicked"), "{}", show(&o));
    // the other user's directory is not the launch's: it runs, in its own private one
    assert!(o.status.success(), "{}", show(&o));
    assert_eq!(read_json(&json)["goal_reached"], true);
    let names: Vec<String> = std::fs::read_dir(&trap)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names.len(),
        2,
        "root wrote into the other user's directory: {names:?}"
    );
}

#[test]
fn a_domain_with_another_users_file_in_dev_shm_is_refused_naming_the_file_and_its_owner() {
    let user = TempUser::new("b");
    let dir = scratch("hd-foreign-shm");
    let d = domain("shm");
    let planted = PathBuf::from(format!("/dev/shm/uwbnav_{d}_x"));
    let _planted = Planted(vec![planted.clone()]);
    user.sh(&format!("printf 0123456789abcdef > {}", planted.display()));
    let json = dir.join("s.json");
    let check = |o: &Output, what: &str| {
        let err = stderr(o);
        assert_eq!(o.status.code(), Some(2), "{what}: {}", show(o));
        assert!(
            err.contains(&format!("{} {}", planted.display(), user.described())),
            "{what}: the refusal names the file and its owner: {err}"
        );
        assert!(!started(&err), "{what} started processes: {err}");
        assert!(!err.contains("panicked"), "{err}");
        // the other user's file is left as it was (refused, not deleted)
        assert_eq!(std::fs::read(&planted).unwrap(), b"0123456789abcdef");
        assert!(processes_of_domain(&d).is_empty());
    };
    let o = run(launch(&["--time-scale", "10", "--domain", &d])
        .record(dir.join("r.mcap"))
        .summary_json(&json));
    check(&o, "launch");
    assert!(!json.exists(), "a summary of a run that did not start");
    assert!(
        !dir.join("r.mcap").exists(),
        "a recording of a run that did not start"
    );
    let o = run(&mut fig4_replay(&d));
    check(&o, "replay");
}

#[test]
fn a_runtime_directory_of_another_user_or_a_symlink_is_refused_naming_its_owner() {
    let user = TempUser::new("c");
    let base = format!("/tmp/uwbhd{}", std::process::id());
    let (open_dir, private_dir, link) = (
        PathBuf::from(format!("{base}-rt777")),
        PathBuf::from(format!("{base}-rt700")),
        PathBuf::from(format!("{base}-rtlink")),
    );
    let _planted = Planted(vec![open_dir.clone(), private_dir.clone(), link.clone()]);
    // the link points at root's own runtime directory: following it would look fine
    user.sh(&format!(
        "mkdir -m 777 {} && mkdir -m 700 {} && ln -s {ROOT_RUNTIME} {}",
        open_dir.display(),
        private_dir.display(),
        link.display()
    ));
    let d = domain("rt");
    for (rt, expect) in [
        (
            &open_dir,
            format!("{} {}", open_dir.display(), user.described()),
        ),
        (
            &private_dir,
            format!("{} {}", private_dir.display(), user.described()),
        ),
        (
            &link,
            format!(
                "{} is a symbolic link (owned by {} (uid {}))",
                link.display(),
                user.name,
                user.uid
            ),
        ),
    ] {
        let o = run(
            launch(&["--time-scale", "10", "--domain", &d, "--no-record"])
                .env("UWBNAV_RUNTIME_DIR", rt),
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{}: {}", rt.display(), show(&o));
        assert!(err.contains(&expect), "expected `{expect}` in: {err}");
        assert!(!started(&err), "started processes: {err}");
        let o = run(fig4_replay(&d).env("UWBNAV_RUNTIME_DIR", rt));
        assert_eq!(
            o.status.code(),
            Some(2),
            "replay, {}: {}",
            rt.display(),
            show(&o)
        );
        assert!(stderr(&o).contains(&expect), "replay: {}", show(&o));
    }
    // root wrote nothing into the directory anyone may write into
    assert_eq!(std::fs::read_dir(&open_dir).unwrap().count(), 0);
    assert!(processes_of_domain(&d).is_empty());
}

#[test]
fn nothing_a_live_launch_creates_is_writable_by_group_or_others() {
    need_root();
    let dir = scratch("hd-modes");
    let d = domain("modes");
    let mut live = Running::spawn(
        default_runtime(launch(&["--time-scale", "5", "--domain", &d])).record(dir.join("r.mcap")),
    );
    live.wait_for("time started");
    std::thread::sleep(Duration::from_millis(500));

    // the runtime directory: root's, private
    let rt = Path::new(ROOT_RUNTIME);
    let m = std::fs::symlink_metadata(rt).unwrap();
    assert!(m.is_dir() && m.uid() == 0, "{rt:?}: {m:?}");
    assert_eq!(m.mode() & 0o077, 0, "{rt:?} mode {:o}", m.mode() & 0o7777);
    // the domain's scratch directory and iceoryx2's root are in it; its lock is beside the
    // domain's segments (their names depend on the domain alone), owner-only
    for p in [
        rt.join(&d),
        PathBuf::from(format!("/dev/shm/uwbnav-{d}.lock")),
        rt.join("iceoryx2"),
    ] {
        let m = std::fs::symlink_metadata(&p).unwrap_or_else(|e| panic!("{p:?}: {e}"));
        assert_eq!(m.uid(), 0, "{p:?}");
        assert_eq!(m.mode() & 0o077, 0, "{p:?} mode {:o}", m.mode() & 0o7777);
    }
    // nothing under it writable by group or others (links carry no mode of their own)
    let mut bad = Vec::new();
    let mut dirs = vec![rt.to_path_buf()];
    let mut seen = 0;
    while let Some(dd) = dirs.pop() {
        for e in std::fs::read_dir(&dd).into_iter().flatten().flatten() {
            let Ok(m) = std::fs::symlink_metadata(e.path()) else {
                continue; // gone meanwhile
            };
            seen += 1;
            if m.file_type().is_symlink() {
                continue;
            }
            bad.extend(open_to_others(&e.path(), &m));
            if m.is_dir() {
                dirs.push(e.path());
            }
        }
    }
    assert!(seen > 10, "iceoryx2's files are not under {rt:?}");
    // the domain's shared memory: root's, writable by no one else; the node counter that
    // iceoryx2 makes writable by everyone among them
    let prefix = format!("uwbnav_{d}_");
    let mut shm = 0;
    let mut mgmt = 0;
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with(&prefix) {
            continue;
        }
        let Ok(m) = std::fs::symlink_metadata(e.path()) else {
            continue;
        };
        shm += 1;
        mgmt += usize::from(name.ends_with("global_mgmt"));
        bad.extend(open_to_others(&e.path(), &m));
    }
    assert!(
        shm > 10 && mgmt == 1,
        "{shm} shared-memory files, {mgmt} global_mgmt"
    );
    // and nothing of the domain in the world-shared /tmp/iceoryx2 of old
    for e in walk(Path::new("/tmp/iceoryx2")) {
        if e.file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
        {
            bad.push(format!("{} in the world-shared /tmp/iceoryx2", e.display()));
        }
    }
    assert!(bad.is_empty(), "other users may write: {bad:#?}");

    let (status, out, err) = live.finish();
    assert!(status.success(), "{out}{err}");
}

/// `path` with its mode and owner, if it is writable by group or others or not root's.
fn open_to_others(path: &Path, m: &std::fs::Metadata) -> Option<String> {
    (m.mode() & 0o022 != 0 || m.uid() != 0)
        .then(|| format!("{} {:o} uid {}", path.display(), m.mode() & 0o7777, m.uid()))
}

fn walk(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut dirs = vec![root.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push(e.path());
            } else {
                out.push(e.path());
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// 3. A recording never stops the robot.

/// The summary's `recording_error`.
fn recording_error(s: &Value) -> &str {
    s["recording_error"]
        .as_str()
        .unwrap_or_else(|| panic!("no recording_error: {s}"))
}

/// `who` ("launch", "replay") ended with its recording stopped because `rec`'s disk is full,
/// and went on without it: the exit code says the recording is incomplete, standard error
/// says once why, with the writer's own error (`before` it in the line) and that it `goes_on`,
/// and the summary at `json` names the error. Returns standard error and the summary.
fn stopped_by_a_full_disk(
    o: &Output,
    (who, goes_on): (&str, &str),
    before: &str,
    rec: &Path,
    json: &Path,
) -> (String, Value) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(RECORDING_INCOMPLETE), "{}", show(o));
    let expect = format!(
        "{before}cannot write {}: No space left on device (os error 28)",
        rec.display()
    );
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with(&format!("uwbnav {who}: recording stopped at ")))
        .collect();
    assert_eq!(lines.len(), 1, "said {} times: {err}", lines.len());
    assert!(
        lines[0].contains(&expect) && lines[0].ends_with(goes_on),
        "expected `{expect}` ... `{goes_on}`: {}",
        lines[0]
    );
    assert_eq!(count_lines(&err, goes_on), 1, "{err}");
    let s = read_json(json);
    assert!(
        recording_error(&s).contains("No space left on device"),
        "{s}"
    );
    (err, s)
}

/// What a launch says when its recording stopped and the mission went on.
const LAUNCH_GOES_ON: (&str, &str) = ("launch", "the mission goes on without recording");

#[test]
fn a_full_disk_stops_the_recording_never_the_mission() {
    let dir = scratch("hd-full");
    let fs = Tmpfs::mount(&dir.join("full"), "200k");
    let rec = fs.0.join("r.mcap");
    let json = dir.join("s.json");
    let d = domain("full");
    let o = run(
        launch(&["--time-scale", "5", "--seed", "6", "--domain", &d])
            .record(&rec)
            .summary_json(&json),
    );
    let (err, s) = stopped_by_a_full_disk(&o, LAUNCH_GOES_ON, "s: ", &rec, &json);
    let out = stdout(&o);
    assert!(
        err.contains("the goal was reached; the recording is incomplete"),
        "{err}"
    );
    // never restarted: another file on the same disk would fail too
    assert!(!err.contains("recorder (pid"), "{err}");
    assert_eq!(s["goal_reached"], true, "{s}");
    for p in s["processes"].as_array().unwrap() {
        assert_eq!(p["restarts"], 0, "{p}");
        let code = if p["name"] == "recorder" {
            RECORDING_INCOMPLETE
        } else {
            0
        };
        assert_eq!(p["exit_code"], code, "{p}");
    }
    // the printed summary says it too
    assert!(out.contains("INCOMPLETE: recording stopped at"), "{out}");
    // no empty part: what is left holds complete chunks, which `uwbnav info` reads
    let files = fs.files();
    assert!(files.len() <= 1, "{files:?}");
    for f in &files {
        let p = fs.0.join(f);
        assert!(!uwbnav_recording::holds_nothing(&p), "{f} holds nothing");
        let info = run(uwbnav().arg("info").arg(&p).arg("--json"));
        let info: Value = serde_json::from_slice(&info.stdout).unwrap();
        assert!(info["messages"].as_u64().unwrap() > 0, "{info}");
    }
    for p in s["recording_parts"].as_array().unwrap() {
        assert!(Path::new(p.as_str().unwrap()).exists(), "{s}");
    }
}

#[test]
fn a_recording_that_cannot_even_start_leaves_no_file_and_the_mission_reaches_its_goal() {
    let dir = scratch("hd-nospace");
    let fs = Tmpfs::mount(&dir.join("full"), "4k");
    fs.fill_leaving(0);
    let rec = fs.0.join("r.mcap");
    let json = dir.join("s.json");
    let o = run(
        launch(&["--time-scale", "10", "--domain", &domain("nospace")])
            .record(&rec)
            .summary_json(&json),
    );
    let (_, s) = stopped_by_a_full_disk(&o, LAUNCH_GOES_ON, "", &rec, &json);
    assert_eq!(s["goal_reached"], true, "{s}");
    assert!(fs.files().is_empty(), "left: {:?}", fs.files());
    assert!(s["recording_parts"].as_array().unwrap().is_empty(), "{s}");
}

#[test]
fn a_replay_onto_a_full_disk_runs_to_its_end_and_says_the_recording_is_incomplete() {
    let dir = scratch("hd-replayfull");
    let file = project_root().join("recordings/fig4-tm.mcap");
    // the reference: the same replay without a recording
    let json = dir.join("ref.json");
    let o = run(lockstep_replay(&file, &domain("rref")).summary_json(&json));
    assert!(o.status.success(), "{}", show(&o));
    let reference = read_json(&json);

    let fs = Tmpfs::mount(&dir.join("full"), "200k");
    fs.fill_leaving(20);
    let rec = fs.0.join("r.mcap");
    let json = dir.join("s.json");
    let o = run(lockstep_replay(&file, &domain("rfull"))
        .record(&rec)
        .summary_json(&json));
    let goes_on = ("replay", "the replay goes on without recording");
    let (_, s) = stopped_by_a_full_disk(&o, goes_on, "", &rec, &json);
    // the whole file was replayed, with the same outputs
    for k in ["inputs", "estimates", "commands"] {
        assert_eq!(s[k], reference[k], "{k}: {s} vs {reference}");
    }
    for f in fs.files() {
        assert!(
            !uwbnav_recording::holds_nothing(&fs.0.join(&f)),
            "{f} holds nothing"
        );
    }
}

// ---------------------------------------------------------------------------------------
// 4. A dead launcher takes its processes with it; a killed child is named as such.

#[test]
fn a_sigkilled_launcher_takes_every_process_with_it_within_1_s_and_the_domain_is_free() {
    let d = domain("orphan");
    let mut launcher = Running::spawn(&mut launch(&[
        "--time-scale",
        "1",
        "--domain",
        &d,
        "--no-record",
    ]));
    launcher.wait_for("time started");
    std::thread::sleep(Duration::from_millis(300));
    let procs = processes_of_domain(&d);
    assert_eq!(
        procs.len(),
        6,
        "the launcher and its 5 processes: {procs:?}"
    );
    let t0 = Instant::now();
    kill9(launcher.child.id());
    let _ = launcher.child.wait();
    let mut left = processes_of_domain(&d);
    while !left.is_empty() && t0.elapsed() < Duration::from_millis(1500) {
        std::thread::sleep(Duration::from_millis(10));
        left = processes_of_domain(&d);
    }
    let took = t0.elapsed();
    for pid in left.keys() {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(*pid as i32),
            nix::sys::signal::Signal::SIGKILL,
        );
    }
    assert!(
        left.is_empty(),
        "still running {took:?} after the launcher died: {left:#?}"
    );
    eprintln!("the dead launcher's processes were gone after {took:?}");
    let (_, _, _) = launcher.finish();

    // the domain is usable again at once
    let o = run(&mut launch(&[
        "--time-scale",
        "10",
        "--domain",
        &d,
        "--no-record",
    ]));
    assert!(o.status.success(), "relaunch into {d}: {}", show(&o));
    assert!(stdout(&o).contains("goal reached yes"), "{}", show(&o));
}

#[test]
fn a_recorder_killed_with_restarts_disabled_is_reported_killed_by_sigkill_and_the_run_goes_on() {
    let dir = scratch("hd-killrec");
    let file = launch_file_with(&dir, "[pipeline.recorder]\nrestart = \"never\"\n");
    let json = dir.join("s.json");
    let (_, (status, out, err)) = killing(
        launch(&["--time-scale", "5", "--domain", &domain("krec")])
            .arg(&file)
            .record(dir.join("r.mcap"))
            .summary_json(&json),
        "recorder",
        Duration::from_millis(1000),
    );
    let all = format!("{out}{err}");
    assert_eq!(status.code(), Some(RECORDING_INCOMPLETE), "{all}");
    assert!(
        err.contains("recording stopped at ") && err.contains("the recorder killed by SIGKILL"),
        "{all}"
    );
    assert!(!all.contains("code -1"), "{all}");
    assert!(
        out.lines()
            .any(|l| l.trim_start().starts_with("recorder") && l.ends_with("killed by SIGKILL")),
        "{out}"
    );
    let s = read_json(&json);
    assert_eq!(s["goal_reached"], true, "{s}");
    let rec = summary_process(&s, "recorder");
    assert_eq!(rec["signal"], "SIGKILL", "{rec}");
    assert_eq!(rec["restarts"], 0, "{rec}");
    assert!(recording_error(&s).contains("killed by SIGKILL"), "{s}");
}

#[test]
fn a_process_killed_with_restarts_disabled_ends_the_run_reported_killed_by_sigkill() {
    let dir = scratch("hd-killuwb");
    let file = launch_file_with(&dir, "[pipeline.uwb_reader]\nrestart = \"never\"\n");
    let d = domain("kuwb");
    let json = dir.join("s.json");
    let (_, (status, out, err)) = killing(
        launch(&["--time-scale", "5", "--domain", &d, "--no-record"])
            .arg("--summary-json")
            .arg(&json)
            .arg(&file),
        "uwb-reader",
        Duration::from_millis(500),
    );
    let all = format!("{out}{err}");
    assert_eq!(status.code(), Some(2), "{all}");
    assert!(
        err.contains("the run was cut short: uwb-reader killed by SIGKILL during the run"),
        "{all}"
    );
    // the run that was cut short still has its summary, printed and written
    assert!(out.contains("process-exited"), "{all}");
    let s = read_json(&json);
    assert_eq!(s["ended"], "process-exited", "{s}");
    assert_eq!(
        s["cut_short"], "uwb-reader killed by SIGKILL during the run",
        "{s}"
    );
    assert!(!all.contains("code -1"), "{all}");
    assert!(processes_of_domain(&d).is_empty());
}

/// The fake robot's pseudo-terminal links do not outlive it. Its devices outside the run's
/// directory here (where nothing else would remove them), SIGKILLed with restarts disabled:
/// the run is cut short, and neither link is left pointing at a `/dev/pts` that another
/// terminal may take next.
#[test]
fn a_sigkilled_fake_robot_leaves_no_pseudo_terminal_link_behind() {
    let dir = scratch("hd-ptylinks");
    let (base, tag) = (dir.join("base"), dir.join("tag"));
    let text = std::fs::read_to_string(project_root().join("launch/robot-hil.toml"))
        .unwrap()
        .replace("{run_dir}/base", &base.display().to_string())
        .replace("{run_dir}/tag", &tag.display().to_string());
    assert!(
        text.contains(&format!("device = \"{}\"", base.display())),
        "{text}"
    );
    let file = dir.join("hil.toml");
    std::fs::write(
        &file,
        format!("{text}\n[pipeline.fake_robot]\nrestart = \"never\"\n"),
    )
    .unwrap();
    let d = domain("kpty");
    let (_, (status, out, err)) = killing(
        launch(&["--domain", &d, "--no-record"]).arg(&file),
        "fake-robot",
        Duration::from_millis(1500),
    );
    let all = format!("{out}{err}");
    assert_eq!(status.code(), Some(2), "{all}");
    assert!(err.contains("fake-robot killed by SIGKILL"), "{all}");
    for link in [&base, &tag] {
        assert!(
            std::fs::symlink_metadata(link).is_err(),
            "{} left behind: {:?}\n{all}",
            link.display(),
            std::fs::read_link(link)
        );
    }
    assert!(processes_of_domain(&d).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------
// 6. Restarts are visible in the data.

/// A recorded launch in which robot-sim is SIGKILLed `kill_after` after the start and
/// restarted by supervision: (the recording's samples, the summary, the killed pid).
fn launch_with_a_restarted_sim(
    dir: &Path,
    tag: &str,
    kill_after: Duration,
) -> (Vec<AnySample>, Value, u32) {
    let rec = dir.join("run.mcap");
    let json = dir.join("s.json");
    let d = domain(tag);
    let (sim, (status, out, err)) = killing(
        launch(&["--time-scale", "5", "--seed", "4", "--domain", &d])
            .record(&rec)
            .summary_json(&json),
        "robot-sim",
        kill_after,
    );
    assert!(status.success(), "{out}{err}");
    assert!(
        err.contains(&format!(
            "robot-sim (pid {sim}) killed by SIGKILL: restart 1"
        )),
        "{err}"
    );
    let s = read_json(&json);
    assert_eq!(s["goal_reached"], true, "{s}");
    let restarts: BTreeMap<String, u64> = s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_string(),
                p["restarts"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(restarts["robot-sim"], 1, "{s}");
    let all = recorded_samples(s["recording_parts"].as_array().unwrap());
    // both robot-sims published into the recording
    let sims: BTreeSet<u32> = all
        .iter()
        .filter_map(|x| match x {
            AnySample::Health(h) if name_str(&h.process) == "robot-sim" => Some(h.pid),
            _ => None,
        })
        .collect();
    assert!(
        sims.len() == 2 && sims.contains(&sim),
        "robot-sim's health came from {sims:?}"
    );
    (all, s, sim)
}

/// Every publisher's seqs strictly increase through a restart, from 0: no seq twice, a gap
/// only where the recorder says lost.
fn assert_seqs_continue(all: &[AnySample], s: &Value) {
    let lost = |topic: &str| s["recorded"][topic]["lost"].as_u64().unwrap_or(0);
    for (publisher, seqs) in seqs_by_publisher(all) {
        let topic = publisher.split(':').next().unwrap();
        let backwards: Vec<(u64, u64)> = seqs
            .windows(2)
            .filter(|w| w[1] <= w[0])
            .map(|w| (w[0], w[1]))
            .collect();
        assert!(
            backwards.is_empty(),
            "{publisher}: seq went from a to b (a, b): {backwards:?}"
        );
        let gaps = seqs.last().unwrap() + 1 - seqs.len() as u64;
        assert!(
            seqs[0] == 0 && gaps <= lost(topic),
            "{publisher}: {gaps} seqs missing, the recorder says {} lost: first {}",
            lost(topic),
            seqs[0]
        );
    }
}

#[test]
fn a_restarted_process_continues_its_seqs_and_a_replay_of_the_recording_loses_nothing() {
    let dir = scratch("hd-restart");
    // 1.5 s after the start: robot-sim has published its first periodic health (at 1 s) and
    // not yet its second (see the ignored test below for a kill before the first)
    let (all, s, _) = launch_with_a_restarted_sim(&dir, "rs", Duration::from_millis(1500));
    assert_seqs_continue(&all, &s);
    let fed = |t: &str| all.iter().filter(|x| x.topic() == t).count() as u64;

    // the replay's own recorder records every input fed in
    let out_rec = dir.join("replayed.mcap");
    let rjson = dir.join("replay.json");
    let o = run(uwbnav()
        .arg("replay")
        .arg(dir.join("run.mcap"))
        .args(["--lockstep", "--domain", &domain("rsr"), "--record"])
        .arg(&out_rec)
        .summary_json(&rjson));
    assert!(o.status.success(), "{}", show(&o));
    let r = read_json(&rjson);
    for topic in ["sim/truth", "uwb/range", "odom/wheel"] {
        assert_eq!(
            r["recorded"][topic]["recorded"].as_u64(),
            Some(fed(topic)),
            "{topic}: the replay fed {} in: {r}",
            fed(topic)
        );
        assert_eq!(r["recorded"][topic]["lost"], 0, "{topic}: {r}");
    }
}

// ---------------------------------------------------------------------------------------
// Found while writing these tests, and fixed: each failed on the code before its fix.

#[test]
fn a_process_killed_before_its_first_periodic_health_continues_its_health_seqs() {
    // the launcher waits for each process's first health (READY) before it starts time, but
    // notes the seqs a restart continues only from the run's main loop: robot-sim killed
    // before its first periodic health (1 s) is restarted without `--seq-start sys/health=1`
    // and publishes health seq 0 a second time
    let dir = scratch("hd-restart-early");
    let (all, s, _) = launch_with_a_restarted_sim(&dir, "re", Duration::from_millis(300));
    assert_seqs_continue(&all, &s);
}

#[test]
fn a_launch_with_another_runtime_directory_is_refused_from_a_live_domain() {
    // root in a login session (XDG_RUNTIME_DIR=/run/user/0) and root in a service (none)
    // share /dev/shm but not the lock: the second takes its own lock, finds the live
    // domain's shared memory "left by a dead pipeline", removes it, and runs; the live run's
    // next restart then fails (no ground truth for 10 s, exit 2)
    let dir = scratch("hd-otherrt");
    let d = domain("ort");
    let mut live = Running::spawn(&mut default_runtime(launch(&[
        "--time-scale",
        "2",
        "--domain",
        &d,
        "--no-record",
    ])));
    live.wait_for("time started");
    let xdg = dir.join("xdg");
    std::fs::create_dir(&xdg).unwrap();
    std::fs::set_permissions(&xdg, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
    let shm_before = shm_files(&d);
    let o = run(
        launch(&["--time-scale", "10", "--domain", &d, "--no-record"])
            .env_remove("UWBNAV_RUNTIME_DIR")
            .env("XDG_RUNTIME_DIR", &xdg),
    );
    let shm_after = shm_files(&d);
    // end the live run (its processes follow their launcher) and remove what it left
    drop(live);
    let t0 = Instant::now();
    while !processes_of_domain(&d).is_empty() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    uwbnav_system_tests::remove_domain_files(&d);
    assert_eq!(o.status.code(), Some(2), "not refused: {}", show(&o));
    assert!(
        stderr(&o).contains(&format!("domain {d} is in use by pid ")),
        "{}",
        show(&o)
    );
    let gone: Vec<&String> = shm_before.difference(&shm_after).collect();
    assert!(
        gone.is_empty(),
        "the live domain's shared memory was removed: {gone:?}"
    );
}

fn shm_files(d: &str) -> BTreeSet<String> {
    let prefix = format!("uwbnav_{d}_");
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&prefix))
        .collect()
}

#[test]
fn a_descriptor_another_user_opened_of_the_node_counter_cannot_harm_the_pipeline() {
    // the acceptance script's row 3 as a race: another user polls /dev/shm for the domain's
    // predictable `..._node.0_10_0.global_mgmt` and opens it for writing in the moment
    // between iceoryx2 creating it (mode 0666) and the launcher replacing it; then writes 16
    // bytes through that descriptor. The launcher's owner-only copy was renamed over the
    // name, so the write lands in a file no process opens again: the counter at the path is
    // untouched and a killed process is restarted (before, every restart failed with
    // UnableToGenerateUniqueNodeId)
    let user = TempUser::new("r");
    let dir = scratch("hd-race");
    std::fs::set_permissions(&dir, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let d = domain("race");
    let script = dir.join("race.py");
    // the attacker tries while this file exists (the launch's life)
    let flag = dir.join("launch-running");
    std::fs::write(&flag, "").unwrap();
    std::fs::write(
        &script,
        format!(
            "import os, time\n\
             fd = None\n\
             while fd is None and os.path.exists('{flag}'):\n\
             \x20   for n in os.listdir('/dev/shm'):\n\
             \x20       if n.startswith('uwbnav_{d}_') and n.endswith('global_mgmt'):\n\
             \x20           try:\n\
             \x20               fd = os.open('/dev/shm/' + n, os.O_RDWR)\n\
             \x20               break\n\
             \x20           except OSError:\n\
             \x20               pass\n\
             if fd is None:\n\
             \x20   print('never opened', flush=True)\n\
             else:\n\
             \x20   time.sleep(0.5)\n\
             \x20   os.pwrite(fd, b'\\xff' * 16, 0)\n\
             \x20   print('wrote through an early descriptor', flush=True)\n",
            flag = flag.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::os::unix::fs::PermissionsExt::from_mode(0o644)).unwrap();
    let attacker = Command::new("su")
        .args(["-s", "/bin/sh", &user.name, "-c"])
        .arg(format!("exec python3 {}", script.display()))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let mut live = Running::spawn(&mut launch(&[
        "--time-scale",
        "2",
        "--domain",
        &d,
        "--no-record",
    ]));
    let est = live.pid_of("obf-estimator");
    live.wait_for("time started");
    // after the attacker's write (0.5 s after it got a descriptor, if it got one)
    std::thread::sleep(Duration::from_millis(1500));
    let counters: Vec<PathBuf> = uwbnav_system_tests::domain_files(&d)
        .into_iter()
        .map(PathBuf::from)
        .filter(|p| p.to_string_lossy().ends_with("global_mgmt"))
        .collect();
    assert_eq!(counters.len(), 1, "{counters:?}");
    let m = std::fs::metadata(&counters[0]).unwrap();
    assert_eq!(
        m.mode() & 0o077,
        0,
        "{:?} mode {:o}",
        counters[0],
        m.mode() & 0o777
    );
    let bytes = std::fs::read(&counters[0]).unwrap();
    assert!(
        !bytes.starts_with(&[0xff; 16]),
        "the attacker's bytes are in the domain's node counter: {bytes:?}"
    );
    // a killed process is restarted: it creates a node, which takes a unique id from the
    // counter
    kill9(est);
    let (status, out, err) = live.finish();
    std::fs::remove_file(&flag).unwrap();
    let said = attacker.wait_with_output().unwrap();
    assert!(
        status.success(),
        "the run failed after the attack ({}): {err}\n{out}",
        stdout(&said)
    );
    assert!(err.contains("obf-estimator (pid"), "no restart: {err}");
    assert!(!err.contains("UnableToGenerateUniqueNodeId"), "{err}");
}

// ---------------------------------------------------------------------------------------
// 5. Files no fault and no other user can turn against the run.

/// A sticky directory anyone may write into (as `/tmp`), in a directory others may enter.
fn sticky_dir(dir: &Path) -> PathBuf {
    std::fs::set_permissions(dir, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let public = dir.join("pub");
    std::fs::create_dir(&public).unwrap();
    std::fs::set_permissions(
        &public,
        std::os::unix::fs::PermissionsExt::from_mode(0o1777),
    )
    .unwrap();
    public
}

#[test]
fn a_recording_part_is_never_written_through_another_users_symlink() {
    // the acceptance script's row 4, with `fs.protected_symlinks` out of the way: another
    // user plants `r-part2.mcap` in a world-writable sticky directory as a link to a file of
    // root's; the recorder is killed and restarted, and its part 2 was written through the link
    let user = TempUser::new("p");
    let dir = scratch("hd-part2");
    let public = sticky_dir(&dir);
    let victim = dir.join("victim");
    std::fs::write(&victim, "victim\n").unwrap();
    let part2 = public.join("r-part2.mcap");
    user.sh(&format!("ln -s {} {}", victim.display(), part2.display()));
    let json = dir.join("s.json");
    let rec = public.join("r.mcap");
    let (_, (status, out, err)) = killing(
        launch(&["--time-scale", "4", "--domain", &domain("part2")])
            .record(&rec)
            .summary_json(&json),
        "recorder",
        Duration::from_millis(1500),
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "victim\n");
    assert!(part2.is_symlink(), "the planted link is left as it was");
    let s = read_json(&json);
    let said = format!(
        "{} is a symbolic link (owned by {} (uid {}))",
        part2.display(),
        user.name,
        user.uid
    );
    // the mission goes on; the recording is incomplete, and the summary says why
    assert_eq!(status.code(), Some(RECORDING_INCOMPLETE), "{out}{err}");
    assert_eq!(s["goal_reached"], true, "{s}");
    assert!(recording_error(&s).contains(&said), "{s}");
    assert_eq!(
        s["recording_parts"],
        serde_json::json!([rec.display().to_string()]),
        "{s}"
    );
    assert!(
        !uwbnav_recording::holds_nothing(&rec),
        "part 1 is the recording"
    );

    // the first part planted: refused before anything starts, naming the link's owner
    let first = public.join("first.mcap");
    user.sh(&format!("ln -s {} {}", victim.display(), first.display()));
    let o = run(launch(&["--time-scale", "10", "--domain", &domain("part1")]).record(&first));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let said = format!(
        "{} is a symbolic link (owned by {}",
        first.display(),
        user.name
    );
    assert!(stderr(&o).contains(&said), "{}", show(&o));
    assert!(!started(&stderr(&o)), "{}", show(&o));
    // ... and so is another user's file
    let theirs = public.join("theirs.mcap");
    user.sh(&format!("echo theirs > {}", theirs.display()));
    let o = run(launch(&["--time-scale", "10", "--domain", &domain("part1b")]).record(&theirs));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        stderr(&o).contains(&format!("{} {}", theirs.display(), user.described())),
        "{}",
        show(&o)
    );
    assert_eq!(std::fs::read_to_string(&theirs).unwrap(), "theirs\n");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "victim\n");
}

#[test]
fn a_recording_of_ones_own_at_the_path_is_replaced_by_a_new_file() {
    // what a user expects of `--record run.mcap` run twice: the second run's recording, in a
    // new file (a hard link to the old one keeps the old contents)
    let dir = scratch("hd-replace");
    let rec = dir.join("run.mcap");
    std::fs::write(&rec, "an old run\n").unwrap();
    std::fs::hard_link(&rec, dir.join("old")).unwrap();
    let o = run(launch(&["--time-scale", "10", "--domain", &domain("replace")]).record(&rec));
    assert!(o.status.success(), "{}", show(&o));
    assert!(!uwbnav_recording::holds_nothing(&rec));
    assert_eq!(
        std::fs::read_to_string(dir.join("old")).unwrap(),
        "an old run\n"
    );
}

/// The domain's lock in `/dev/shm`.
fn shm_lock(d: &str) -> PathBuf {
    PathBuf::from(format!("/dev/shm/uwbnav-{d}.lock"))
}

#[test]
fn a_live_run_survives_a_launch_that_cannot_see_its_lock() {
    // the acceptance script's row 5: the live run's lock in /dev/shm removed by hand, then a
    // launch of another domain; and a launch with a /dev/shm of its own (a private mount
    // namespace, as in a container). Each removed the live run's scratch directory, which
    // holds its recorder's account: the run ended "recording incomplete" (exit 3)
    need_root();
    let dir = scratch("hd-unseen");
    let d = domain("unseen");
    let json = dir.join("s.json");
    let mut live = Running::spawn(
        default_runtime(launch(&["--time-scale", "2", "--domain", &d]))
            .record(dir.join("r.mcap"))
            .summary_json(&json),
    );
    live.wait_for("time started");
    std::fs::remove_file(shm_lock(&d)).unwrap();
    let o = run(&mut default_runtime(launch(&[
        "--time-scale",
        "10",
        "--domain",
        &domain("unseen2"),
        "--no-record",
    ])));
    assert!(o.status.success(), "{}", show(&o));
    let own_shm = format!(
        "mount -t tmpfs -o size=64m tmpfs /dev/shm && exec {} launch --time-scale 10 --domain {} \
         --no-record",
        uwbnav_system_tests::binary("uwbnav").display(),
        domain("unseen3")
    );
    let mut unshare = Command::new("unshare");
    unshare
        .args(["-m", "sh", "-c", &own_shm])
        .current_dir(project_root());
    let o = run(&mut default_runtime(unshare));
    assert!(o.status.success(), "{}", show(&o));
    assert!(
        Path::new(ROOT_RUNTIME).join(&d).is_dir(),
        "the live run's scratch directory was removed"
    );
    let (status, out, err) = live.finish();
    assert!(status.success(), "the live run: {out}{err}");
    let s = read_json(&json);
    assert_eq!(s["goal_reached"], true, "{s}");
    assert!(s["recording_error"].is_null(), "{s}");
}

#[test]
fn a_refused_launch_leaves_no_lock_and_a_killed_ones_is_removed_by_the_next_launch() {
    // refused after the lock was taken (another user's file among the domain's): the lock
    // stayed in /dev/shm
    let user = TempUser::new("l");
    let d = domain("refl");
    let planted = PathBuf::from(format!("/dev/shm/uwbnav_{d}_x"));
    let _planted = Planted(vec![planted.clone()]);
    user.sh(&format!("printf x > {}", planted.display()));
    let o = run(&mut launch(&[
        "--time-scale",
        "10",
        "--domain",
        &d,
        "--no-record",
    ]));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(!shm_lock(&d).exists(), "a refused launch left its lock");
    // refused by a bad argument after the lock was taken (real sensors at a time scale)
    let d = domain("refa");
    let o = run(&mut launch(&[
        "launch/robot-dwm1001.toml",
        "--time-scale",
        "10",
        "--domain",
        &d,
        "--no-record",
    ]));
    assert!(!o.status.success(), "{}", show(&o));
    assert!(!shm_lock(&d).exists(), "a refused launch left its lock");
    assert!(uwbnav_system_tests::domain_files(&d).is_empty());

    // a SIGKILLed launcher leaves its lock and iceoryx2's node counter; the next launch, of
    // any domain, removes them
    let d = domain("killl");
    let mut launcher = Running::spawn(&mut launch(&[
        "--time-scale",
        "1",
        "--domain",
        &d,
        "--no-record",
    ]));
    launcher.wait_for("time started");
    kill9(launcher.child.id());
    let _ = launcher.child.wait();
    let t0 = Instant::now();
    while !processes_of_domain(&d).is_empty() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = launcher.finish();
    // (the lock is there now, unless a launch of another test has already removed it)
    let o = run(&mut launch(&[
        "--time-scale",
        "10",
        "--domain",
        &domain("killl2"),
        "--no-record",
    ]));
    assert!(o.status.success(), "{}", show(&o));
    assert!(!shm_lock(&d).exists(), "the dead domain's lock is left");
    let left = uwbnav_system_tests::domain_files(&d);
    assert!(left.is_empty(), "the dead domain left {left:?}");
}

#[test]
fn no_process_leaves_a_file_in_dev_shm_writable_by_others() {
    // a process started without a launcher (as these tests and a developer do) creates the
    // domain's node counter, mode 0666, and nothing replaced it
    need_root();
    let dir = scratch("hd-0666");
    let d = domain("m666");
    let lf = project_root().join("launch/paper-fig4.toml");
    let log = std::fs::File::create(dir.join("sim.log")).unwrap();
    let mut sim = Command::new(uwbnav_system_tests::binary("robot-sim"))
        .arg("--launch")
        .arg(&lf)
        .args(["--domain", &d, "--time-scale", "10"])
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let counter = || {
        uwbnav_system_tests::domain_files(&d)
            .into_iter()
            .any(|f| f.ends_with("global_mgmt"))
    };
    while !counter() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let saw = counter();
    std::thread::sleep(Duration::from_millis(300));
    let mut open = Vec::new();
    for f in uwbnav_system_tests::domain_files(&d) {
        if let Ok(m) = std::fs::symlink_metadata(&f)
            && m.mode() & 0o022 != 0
        {
            open.push(format!("{f} {:o}", m.mode() & 0o7777));
        }
    }
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(sim.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    );
    let _ = sim.wait();
    // and after it: still none (its node counter outlives it)
    for f in uwbnav_system_tests::domain_files(&d) {
        if let Ok(m) = std::fs::symlink_metadata(&f)
            && m.mode() & 0o022 != 0
        {
            open.push(format!("{f} {:o} (after)", m.mode() & 0o7777));
        }
    }
    uwbnav_system_tests::remove_domain_files(&d);
    let log = std::fs::read_to_string(dir.join("sim.log")).unwrap();
    assert!(saw, "robot-sim made no node counter: {log}");
    assert!(open.is_empty(), "writable by others: {open:#?}");
}

/// `uwbnav ARGS` in a private mount namespace whose `/dev/shm` is a tmpfs of `size`.
fn with_own_dev_shm(size: &str, args: &str) -> Output {
    need_root();
    let script = format!(
        "mount -t tmpfs -o size={size} tmpfs /dev/shm && exec {} {args}",
        uwbnav_system_tests::binary("uwbnav").display()
    );
    run(Command::new("unshare")
        .args(["-m", "sh", "-c", &script])
        .current_dir(project_root()))
}

#[test]
fn a_dev_shm_without_room_is_refused_before_anything_starts() {
    // with 40 kB free the launcher died of SIGBUS (exit 135, no output), with 200 kB
    // robot-sim did
    let need = "16.0 MB";
    for size in ["40k", "200k", "8m"] {
        let o = with_own_dev_shm(
            size,
            &format!(
                "launch --time-scale 10 --domain {} --no-record",
                domain("room")
            ),
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{size}: {}", show(&o));
        assert!(
            err.contains("/dev/shm has ") && err.contains(need) && err.contains(" free (of "),
            "{size}: {err}"
        );
        assert!(!started(&err), "{size}: {err}");
    }
    let fig4 = project_root().join("recordings/fig4-tm.mcap");
    let o = with_own_dev_shm(
        "200k",
        &format!(
            "replay --lockstep --domain {} {}",
            domain("roomr"),
            fig4.display()
        ),
    );
    assert_eq!(o.status.code(), Some(2), "replay: {}", show(&o));
    assert!(stderr(&o).contains("/dev/shm has "), "{}", show(&o));
    // with the room: the run
    let o = with_own_dev_shm(
        "20m",
        &format!(
            "launch --time-scale 10 --domain {} --no-record",
            domain("roomok")
        ),
    );
    assert!(o.status.success(), "{}", show(&o));
}
