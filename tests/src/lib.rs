//! Helpers for the workspace-level tests in `tests/tests/`: they run the real `uwbnav`
//! binary, as a user does, from the project root.
//!
//! The binary is the one Cargo built next to the test executable (`target/<profile>/uwbnav`);
//! the README's test command builds it first (`cargo build --workspace` before `cargo test`).

pub mod damage;
pub mod fake_serial;
pub mod recordings;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::Mutex;
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use uwbnav_scratch::Scratch;

/// The project root (the workspace directory).
pub fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Path of a binary of the workspace built with the same profile as this test.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let bin = dir.join(name);
    assert!(
        bin.is_file(),
        "{} is not built: run `cargo build --workspace` with the same profile before `cargo test`",
        bin.display()
    );
    bin
}

/// The five processes of a simulated launch (the recorder aside).
pub const SIMULATED_PIPELINE: [&str; 5] = [
    "robot-sim",
    "uwb-reader",
    "encoder-reader",
    "obf-estimator",
    "apf-planner",
];

/// A `uwbnav` command running in the project root.
pub fn uwbnav() -> Command {
    let mut c = Command::new(binary("uwbnav"));
    c.current_dir(project_root());
    c
}

/// `uwbnav launch ARGS` (more arguments may follow: a launch file, `--record`, ...).
pub fn launch(args: &[&str]) -> Command {
    let mut c = uwbnav();
    c.arg("launch").args(args);
    c
}

/// Run and capture; panics with the command's output if it could not start.
pub fn run(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The options the pipeline commands share, as the tests give them.
pub trait PipelineArgs {
    /// `--record PATH`.
    fn record(&mut self, path: impl AsRef<std::ffi::OsStr>) -> &mut Self;
    /// `--summary-json PATH`.
    fn summary_json(&mut self, path: impl AsRef<std::ffi::OsStr>) -> &mut Self;
}

impl PipelineArgs for Command {
    fn record(&mut self, path: impl AsRef<std::ffi::OsStr>) -> &mut Self {
        self.arg("--record").arg(path)
    }
    fn summary_json(&mut self, path: impl AsRef<std::ffi::OsStr>) -> &mut Self {
        self.arg("--summary-json").arg(path)
    }
}

/// `uwbnav replay FILE --lockstep --domain DOMAIN`.
pub fn lockstep_replay(file: &Path, domain: &str) -> Command {
    let mut c = uwbnav();
    c.arg("replay")
        .arg(file)
        .args(["--lockstep", "--domain", domain]);
    c
}

/// Both outputs of a finished command, for an assertion's message.
pub fn show(o: &Output) -> String {
    format!("{}{}", stdout(o), stderr(o))
}

/// Follow a child's standard error line by line: each line is sent on the receiver as it
/// comes (to wait for a launcher's progress), and the thread returns all of it at the end.
pub fn stderr_lines(
    child: &mut Child,
) -> (
    std::sync::mpsc::Receiver<String>,
    std::thread::JoinHandle<String>,
) {
    use std::io::BufRead;
    let err = std::io::BufReader::new(child.stderr.take().expect("a piped standard error"));
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let all = std::thread::spawn(move || {
        let mut all = String::new();
        for line in err.lines().map_while(Result::ok) {
            all.push_str(&line);
            all.push('\n');
            let _ = tx.send(line);
        }
        all
    });
    (rx, all)
}

/// The element of the JSON array `list` whose `key` is `value` (a summary's process by its
/// name, a report's topic, ...); panics naming what it did not find.
pub fn element<'a>(list: &'a serde_json::Value, key: &str, value: &str) -> &'a serde_json::Value {
    list.as_array()
        .unwrap_or_else(|| panic!("not an array: {list}"))
        .iter()
        .find(|e| e[key] == value)
        .unwrap_or_else(|| panic!("no element with {key} {value:?} in {list}"))
}

/// The process of a launch or replay summary named `name`.
pub fn summary_process<'a>(summary: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    element(&summary["processes"], "name", name)
}

/// The names of the processes a launch or replay summary lists, in its order.
pub fn process_names(summary: &serde_json::Value) -> Vec<&str> {
    summary["processes"]
        .as_array()
        .expect("the summary lists its processes")
        .iter()
        .map(|p| p["name"].as_str().expect("a process name"))
        .collect()
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh scratch directory `<tmp>/uwbnav-test-<pid>-<name>`: removed when the test passes,
/// kept (its path printed) when it fails.
pub fn scratch(name: &str) -> Scratch {
    Scratch::new("uwbnav-test", name)
}

/// The pid of the process `role` running in `domain` (its program's name ends with `/role`
/// and it has `--domain domain`), the newest after a restart; read from `/proc`.
pub fn pid_in_domain(role: &str, domain: &str) -> Option<i32> {
    std::fs::read_dir("/proc")
        .ok()?
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| {
                let args: Vec<String> = c
                    .split(|&b| b == 0)
                    .map(|a| String::from_utf8_lossy(a).into_owned())
                    .collect();
                args.first()
                    .is_some_and(|a| a.ends_with(&format!("/{role}")))
                    && args
                        .windows(2)
                        .any(|w| w[0] == "--domain" && w[1] == domain)
            })
        })
        .max()
}

/// The files of a domain in shared memory and under iceoryx2's root (the user's private
/// runtime directory), as the launchers see them: their names carry the domain's prefix.
pub fn domain_files(domain: &str) -> Vec<String> {
    uwbnav_node::domain::domain_files(domain)
        .iter()
        .map(|p| p.display().to_string())
        .collect()
}

/// Remove what a domain left (after its processes were killed, which cannot clean up).
pub fn remove_domain_files(domain: &str) {
    uwbnav_node::domain::remove_domain_files(domain);
}

/// Parse a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The summary at `json` of a launch that reached its goal, every process of which restarted
/// `restarts` times and exited with 0; `context` (a log) is shown with a failure.
pub fn goal_summary(json: &Path, restarts: u64, context: &str) -> serde_json::Value {
    let s = read_json(json);
    assert_eq!(s["goal_reached"], true, "{s}\n{context}");
    for p in s["processes"]
        .as_array()
        .expect("the summary lists its processes")
    {
        assert_eq!(p["restarts"], restarts, "{p}: {s}\n{context}");
        assert_eq!(p["exit_code"], 0, "{p}: {s}\n{context}");
    }
    s
}

/// Two busy loops that keep both cores of this machine busy while the value lives (a lockstep
/// replay must give the same result however slow its processes are).
pub struct BusyCores(Vec<Child>);

impl BusyCores {
    /// Start the loops.
    pub fn start() -> Self {
        BusyCores(
            (0..2)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .stdout(Stdio::null())
                        .spawn()
                        .expect("sh")
                })
                .collect(),
        )
    }
}

impl Drop for BusyCores {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A running command (a launch, a replay) whose standard error is read line by line as it
/// comes and whose standard output is collected; killed on drop unless it was finished.
pub struct Running {
    /// The command's process.
    pub child: Child,
    lines: Receiver<String>,
    err: Option<JoinHandle<String>>,
    out: Option<JoinHandle<String>>,
}

impl Running {
    /// Start `cmd` with both outputs piped.
    pub fn spawn(cmd: &mut Command) -> Self {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
        let mut out = child.stdout.take().expect("a piped standard output");
        let (lines, err) = stderr_lines(&mut child);
        let out = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        Running {
            child,
            lines,
            err: Some(err),
            out: Some(out),
        }
    }

    /// `uwbnav launch ARGS --record REC --summary-json JSON`, started.
    pub fn recorded_launch(args: &[&str], rec: &Path, json: &Path) -> Self {
        Self::spawn(launch(args).record(rec).summary_json(json))
    }

    /// Wait (30 s at most) for a line of standard error containing `what`; returns it.
    pub fn wait_for(&mut self, what: &str) -> String {
        let t0 = Instant::now();
        let mut seen = String::new();
        while t0.elapsed() < Duration::from_secs(30) {
            match self.lines.recv_timeout(Duration::from_secs(1)) {
                Ok(l) if l.contains(what) => return l,
                Ok(l) => {
                    seen.push_str(&l);
                    seen.push('\n');
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                Err(_) => break,
            }
        }
        let _ = self.child.kill();
        panic!("no `{what}` on the launch's standard error: {seen}");
    }

    /// The pid the launcher printed for `role` (`uwbnav launch: <role> pid N`), the newest.
    pub fn pid_of(&mut self, role: &str) -> u32 {
        let l = self.wait_for(&format!(": {role} pid "));
        let pid = l.rsplit(' ').next().unwrap_or_default();
        pid.parse()
            .unwrap_or_else(|e| panic!("not a pid in `{l}`: {e}"))
    }

    /// Wait (120 s at most) for the end: (status, standard output, standard error).
    pub fn finish(mut self) -> (ExitStatus, String, String) {
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("waiting for the child") {
                break s;
            }
            if t0.elapsed() > Duration::from_secs(120) {
                let _ = self.child.kill();
                panic!(
                    "the command (pid {}) did not end within 120 s",
                    self.child.id()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let joined = |h: Option<JoinHandle<String>>| {
            h.map(|h| h.join().expect("an output reader"))
                .unwrap_or_default()
        };
        let err = joined(self.err.take());
        let out = joined(self.out.take());
        (status, out, err)
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        // a failed test leaves no launch behind (its processes follow their launcher)
        if self.err.is_some() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Stop a test that needs root with a message that says so.
pub fn need_root() {
    assert!(
        nix::unistd::geteuid().is_root(),
        "this test needs root (a throw-away user, a tmpfs): run the tests as root, as CI does"
    );
}

/// `useradd`/`userdel` lock /etc/passwd: one at a time across the tests.
static USERS: Mutex<()> = Mutex::new(());

/// A local user that exists while the value lives (`userdel` on drop, even after a failure).
pub struct TempUser {
    /// The user's name.
    pub name: String,
    /// Its uid.
    pub uid: u32,
}

impl TempUser {
    /// Make the user `uwbhd<pid><tag>` (no home, no login shell).
    pub fn new(tag: &str) -> Self {
        need_root();
        let name = format!("uwbhd{}{tag}", std::process::id());
        let _g = USERS.lock().unwrap_or_else(|e| e.into_inner());
        let mut last = String::new();
        for _ in 0..20 {
            let o = Command::new("useradd")
                .args(["-M", "-s", "/usr/sbin/nologin", &name])
                .output()
                .expect("useradd runs");
            if o.status.success() {
                let uid = nix::unistd::User::from_name(&name)
                    .expect("the user database reads")
                    .unwrap_or_else(|| panic!("useradd made no {name}"))
                    .uid
                    .as_raw();
                return TempUser { name, uid };
            }
            last = show(&o);
            // another program may hold /etc/passwd's lock for a moment
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("cannot make the user {name}: {last}");
    }

    /// Run `script` as this user (`su -s /bin/sh`); asserts it succeeded.
    pub fn sh(&self, script: &str) {
        let o = run(Command::new("su").args(["-s", "/bin/sh", &self.name, "-c", script]));
        assert!(
            o.status.success(),
            "as {}: {script}: {}",
            self.name,
            show(&o)
        );
    }

    /// How `uwbnav` names this user in its messages.
    pub fn described(&self) -> String {
        format!("belongs to {} (uid {})", self.name, self.uid)
    }
}

impl Drop for TempUser {
    fn drop(&mut self) {
        let _g = USERS.lock().unwrap_or_else(|e| e.into_inner());
        for _ in 0..20 {
            let ok = Command::new("userdel")
                .arg(&self.name)
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        eprintln!("warning: could not remove the user {}", self.name);
    }
}
