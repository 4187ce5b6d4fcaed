//! Helpers for the workspace-level tests in `tests/tests/`: they run the real `uwbnav`
//! binary, as a user does, from the project root.
//!
//! The binary is the one Cargo built next to the test executable (`target/<profile>/uwbnav`);
//! the README's test command builds it first (`cargo build --workspace` before `cargo test`).

pub mod damage;
pub mod fake_serial;
pub mod recordings;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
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

/// A `uwbnav` command running in the project root.
pub fn uwbnav() -> Command {
    let mut c = Command::new(binary("uwbnav"));
    c.current_dir(project_root());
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
