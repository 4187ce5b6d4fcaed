//! Fixtures for tests: a small launch file and samples with every field a test does not look
//! at set to zero, one definition for the tests of this crate and of the crates that feed it
//! samples (the recording, the live view, the replayer).
//!
//! Behind the `testing` feature: those crates enable it in their `[dev-dependencies]` only,
//! so nothing here is in a process binary.

use serde::de::DeserializeOwned;
use uwbnav_types::LaunchFile;
use uwbnav_types::samples::{GroundTruth, Header, PlannerCommand, PoseEstimate, UwbRange};

/// Three anchors (the third 2 m above the others), the start at (1, 1), the goal at (8, 8)
/// within 0.5 m.
pub fn launch_file() -> LaunchFile {
    let text = r#"
        anchors = [
          { id = 1, x = 0.0, y = 0.0, z = 0.0 },
          { id = 2, x = 10.0, y = 0.0, z = 0.0 },
          { id = 3, x = 0.0, y = 10.0, z = 2.0 },
        ]
        start = { x = 1.0, y = 1.0, theta = 0.0 }
        goal = { x = 8.0, y = 8.0, tolerance = 0.5 }
    "#;
    LaunchFile::from_toml_str(text, "test.toml").expect("a valid launch file")
}

/// A sample with every field zero (`false`, empty). A sample is numbers and fixed-size
/// arrays of them, so the CDR of nothing but zero bytes decodes to it: a fixture names only
/// the fields its test looks at and takes the rest from here (`..zeroed()`).
pub fn zeroed<T: DeserializeOwned>() -> T {
    // the encapsulation header (big-endian CDR), then more zero bytes than the sample holds
    let zeros = vec![0u8; 4 + 2 * std::mem::size_of::<T>()];
    cdr::deserialize(&zeros).expect("a sample decodes from zero bytes")
}

/// The range `rho` to anchor `anchor_id` at `anchor`, in slot `slot` of sweep `epoch` (three
/// slots a sweep).
pub fn range(anchor_id: u32, anchor: [f64; 3], rho: f64, epoch: u64, slot: u32) -> UwbRange {
    UwbRange {
        anchor_id,
        anchor,
        range: rho,
        variance: 0.01,
        epoch,
        slot,
        sweep_len: 3,
        ..zeroed()
    }
}

/// An estimate at `(x, y)`, heading 0, of covariance `cov` (Γ row by row), from three ranges.
pub fn estimate(x: f64, y: f64, cov: [f64; 9]) -> PoseEstimate {
    PoseEstimate {
        x,
        y,
        cov,
        ranges_used: 3,
        ..zeroed()
    }
}

/// The truth number `seq` of its publisher, at `(x, y)`, heading 0, standing still.
pub fn truth(seq: u64, x: f64, y: f64) -> GroundTruth {
    GroundTruth {
        header: Header {
            seq,
            ..Header::default()
        },
        x,
        y,
        ..zeroed()
    }
}

/// A zero command (status `moving`, step 0) with `header`, `hold_reason` and `trigger`.
pub fn command(header: Header, hold_reason: u8, trigger: u8) -> PlannerCommand {
    PlannerCommand {
        header,
        hold_reason,
        trigger,
        ..zeroed()
    }
}
