//! Scratch directories for tests, one definition for every crate's tests.
//!
//! Why: a test that writes recordings, launch files or plots needs a directory of its own,
//! and a test run must not leave dozens of them (up to megabytes each) in the temporary
//! directory. A [`Scratch`] is removed when it is dropped, unless the thread is panicking:
//! a failed test keeps its files for the engineer to look at and prints where they are.
//! Each directory is `<tmp>/<prefix>-<pid>-<name>`: unique per test process and test, so
//! the tests of one binary run in parallel without meeting. Two live scratch directories of
//! one process never share a path: a name already in use gets `-2`, `-3`… (two tests that
//! chose the same name would otherwise remove each other's files).

use std::collections::BTreeSet;
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The paths of this process's live scratch directories.
static IN_USE: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

/// A fresh directory, removed on drop (kept, its path printed, when the test fails).
#[derive(Debug)]
pub struct Scratch {
    path: PathBuf,
}

impl Scratch {
    /// `<tmp>/<prefix>-<pid>-<name>` (with `-2`, `-3`… while that path is in use in this
    /// process), emptied if a run of the same pid left it, and created.
    pub fn new(prefix: &str, name: &str) -> Self {
        let base = std::env::temp_dir().join(format!("{prefix}-{}-{name}", std::process::id()));
        let path = {
            let mut in_use = IN_USE.lock().unwrap_or_else(|e| e.into_inner());
            let path = (1..)
                .map(|k| {
                    if k == 1 {
                        base.clone()
                    } else {
                        PathBuf::from(format!("{}-{k}", base.display()))
                    }
                })
                .find(|p| !in_use.contains(p))
                .unwrap_or(base);
            in_use.insert(path.clone());
            path
        };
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
        IN_USE
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_live_scratch_directories_of_one_name_do_not_meet() {
        let a = Scratch::new("uwbnav-scratch", "twice");
        let b = Scratch::new("uwbnav-scratch", "twice");
        assert_ne!(a.path(), b.path());
        std::fs::write(a.join("f"), "a").expect("write");
        let (pa, pb) = (a.path().to_path_buf(), b.path().to_path_buf());
        drop(b);
        assert!(!pb.exists() && pa.join("f").exists());
        drop(a);
        // the name is free again
        let c = Scratch::new("uwbnav-scratch", "twice");
        assert_eq!(c.path(), pa);
    }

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
