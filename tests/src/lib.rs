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

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh scratch directory under the target directory, removed and recreated.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("uwbnav-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("cannot create {}: {e}", d.display()));
    d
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
