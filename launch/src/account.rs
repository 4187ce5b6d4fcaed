//! The recorder's account of a run: what it recorded and lost of each topic (its `--stats`
//! file, [`RecorderStats`]), read at the end of a launch or a replay ([`final_account`]),
//! the writer's own error when the recording stopped early ([`recording_failure`]), what the
//! parts of a restarted recorder's recording hold together ([`parts_account`]), and the exit
//! code of a run whose recording is incomplete ([`EXIT_RECORDING_INCOMPLETE`]).
//!
//! `uwbnav launch` and `uwbnav replay` both run a recorder and both end on its account.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

/// What the recorder recorded of one topic.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize, PartialEq, Eq)]
pub struct TopicRecord {
    /// Samples written to the file.
    pub recorded: u64,
    /// Samples missing (gaps in the seq of a publisher).
    pub lost: u64,
}

/// The recorder's account of a run (its `--stats` file).
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct RecorderStats {
    /// The file written.
    pub path: String,
    /// Per topic.
    pub topics: BTreeMap<String, TopicRecord>,
    /// Times the hand-over channel to the writer thread was full (the receive thread then
    /// waited for the writer).
    pub channel_full: u64,
    /// Messages written, derived ones (sys/latency, the ROS mirrors) included.
    pub messages: u64,
    /// Why the recording stopped early (the writer's own error), when it did.
    #[serde(default)]
    pub error: Option<String>,
    /// Pipeline time of the last sample handed to the writer before it failed, s.
    #[serde(default)]
    pub stopped_at_s: Option<f64>,
    /// The file was never created: what is at its path was refused (a symbolic link,
    /// another user's file, an earlier part) and left as it was.
    #[serde(default)]
    pub not_created: bool,
}

/// Exit code of a launch or a replay that did its job but whose recording is incomplete.
pub const EXIT_RECORDING_INCOMPLETE: u8 = 3;

/// `recording stopped at 3.1 s: <the writer's own error>`, from the recorder's account (which
/// it writes at once when its file fails); at `now_s` when the account has no time (a
/// restarted recorder whose part was refused before it received anything).
pub(crate) fn recording_failure(stats: &Path, now_s: f64) -> String {
    let account = std::fs::read_to_string(stats)
        .ok()
        .and_then(|t| serde_json::from_str::<RecorderStats>(&t).ok());
    match account.and_then(|a| Some((a.error?, a.stopped_at_s))) {
        Some((e, at)) => stopped_at(&e, at.or(Some(now_s))),
        None => "recording stopped: the recorder failed without an account (see its messages \
                 above)"
            .into(),
    }
}

/// `recording stopped at 3.1 s: <error>`.
fn stopped_at(error: &str, at_s: Option<f64>) -> String {
    format!("recording stopped at {:.1} s: {error}", at_s.unwrap_or(0.0))
}

/// The recorder's account at the end of a run (None when it left none), and in
/// `recording_error` why the recording is incomplete, when it is: the writer's error in the
/// account, or the missing account. Says so once, as `uwbnav <who>`, unless the run already
/// knew.
pub(crate) fn final_account(
    stats: &Path,
    recording: &Path,
    who: &str,
    recording_error: &mut Option<String>,
) -> Option<RecorderStats> {
    let (account, error) = match read_recorder_stats(stats, recording) {
        Ok(s) => {
            let e = s.error.as_deref().map(|e| stopped_at(e, s.stopped_at_s));
            (Some(s), e)
        }
        Err(e) => (None, Some(format!("{e:#}"))),
    };
    if let Some(e) = error
        && recording_error.is_none()
    {
        eprintln!("uwbnav {who}: {e}");
        *recording_error = Some(e);
    }
    account
}

/// The recorder's account of the run, written when it exits.
pub(crate) fn read_recorder_stats(stats: &Path, recording: &Path) -> Result<RecorderStats> {
    let text = std::fs::read_to_string(stats).with_context(|| {
        format!(
            "the recorder left no account of {} (did it fail? see its messages above)",
            recording.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("cannot parse {}", stats.display()))
}

/// What the parts of a recording hold together, per topic: recorded, and lost (seq gaps,
/// those between the parts included).
pub(crate) fn parts_account(parts: &[PathBuf]) -> Result<BTreeMap<String, TopicRecord>> {
    let mut gaps = uwbnav_recording::gaps::SeqGaps::new(true);
    let mut out: BTreeMap<String, TopicRecord> = BTreeMap::new();
    for part in parts {
        let rec = uwbnav_recording::read_file(part)?;
        for s in uwbnav_recording::channels::samples(&rec)
            .with_context(|| format!("cannot decode {}", part.display()))?
        {
            gaps.observe(&s);
            out.entry(s.topic().to_string()).or_default().recorded += 1;
        }
    }
    for (topic, t) in out.iter_mut() {
        t.lost = gaps.lost(topic);
    }
    Ok(out)
}
