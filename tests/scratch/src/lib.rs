//! Scratch directories for tests, one definition for every crate's tests.
//!
//! Why: a test that writes recordings, launch files or plots needs a directory of its own,
//! and a test run must not leave dozens of them (up to megabytes each) in the temporary
//! directory. A [`Scratch`] is removed when it is dropped, unless the thread is panicking:
//! a failed test keeps its files for the engineer to look at and prints where they are.
//! Each directory is `<tmp>/<prefix>-<pid>-<name>`: unique per test process and test, so
//! the tests of one binary run in parallel without meeting.

use std::ops::Deref;
use std::path::{Path, PathBuf};

/// A fresh directory, removed on drop (kept, its path printed, when the test fails).
#[derive(Debug)]
pub struct Scratch {
    path: PathBuf,
}

impl Scratch {
    /// `<tmp>/<prefix>-<pid>-<name>`, emptied if a run of the same pid left it, and created.
    pub fn new(prefix: &str, name: &str) -> Self {
        let path = std::env::temp_dir().join(format!("{prefix}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", path.display()));
        Self { path }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.path.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!(
                "the test failed: its files are kept in {}",
                self.path.display()
            );
        } else {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_passing_test_leaves_nothing() {
        let p = {
            let s = Scratch::new("uwbnav-scratch", "pass");
            std::fs::write(s.join("f"), "x").expect("write");
            s.path().to_path_buf()
        };
        assert!(!p.exists(), "{} is left", p.display());
    }

    #[test]
    fn a_failing_test_keeps_its_files() {
        let p = std::env::temp_dir().join(format!("uwbnav-scratch-{}-fail", std::process::id()));
        let r = std::panic::catch_unwind(|| {
            let s = Scratch::new("uwbnav-scratch", "fail");
            std::fs::write(s.join("f"), "x").expect("write");
            panic!("the test fails");
        });
        assert!(r.is_err());
        assert!(p.join("f").is_file(), "a failed test's files must be kept");
        let _ = std::fs::remove_dir_all(&p);
    }
}
