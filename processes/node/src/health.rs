//! What a process tells the others about itself: its [`Health`] (state, cycles, overruns and
//! the counters of each input stream), published and printed at exit by [`HealthReporter`],
//! and its [`Progress`] watermarks ([`Watermarks`]), which a lockstep replayer waits on.

use std::time::Duration;

use anyhow::{Context, Result};
use uwbnav_types::samples::*;

use crate::clock::mono_ns;
use crate::ipc::{Ipc, Output};

/// Publishes a process's [`Progress`] watermarks: after it has finished with an input, the
/// highest seq it received on that input and how many outputs it has published so far. A
/// lockstep replayer waits on them; a recording shows how far each process got.
pub struct Watermarks {
    out: Output<Progress>,
    role: [u8; NAME_LEN],
}

impl Watermarks {
    /// The watermarks of `role`.
    pub fn new(ipc: &Ipc, role: &str) -> Result<Self> {
        Ok(Self {
            out: ipc.publisher(TOPIC_PROGRESS)?,
            role: fixed_name(role),
        })
    }

    /// Publish that every sample of `input` up to seq `watermark` is processed, and that
    /// `outputs` samples have been published; `stamp_ns` is the process's pipeline time.
    pub fn publish(
        &mut self,
        input: &str,
        watermark: u64,
        outputs: u64,
        stamp_ns: i64,
    ) -> Result<()> {
        let role = self.role;
        self.out
            .publish(stamp_ns, mono_ns(), watermark, |header| Progress {
                header,
                process: role,
                input: fixed_name(input),
                watermark,
                outputs,
            })
            .context("publishing progress")?;
        Ok(())
    }
}

/// How long a process stays after its last health sample, so that the observers polling the
/// topic (the launcher, the recorder: every few ms) read it before its shared memory goes.
const LAST_WORDS: Duration = Duration::from_millis(30);

/// Publishes a process's [`Health`] and prints it at exit.
pub struct HealthReporter {
    out: Output<Health>,
    role: String,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles past their deadline.
    pub overruns: u64,
}

impl HealthReporter {
    /// The reporter of `role`.
    pub fn new(ipc: &Ipc, role: &str) -> Result<Self> {
        Ok(Self {
            out: ipc.publisher(TOPIC_HEALTH)?,
            role: role.to_string(),
            cycles: 0,
            overruns: 0,
        })
    }

    /// Publish the counters of `streams` with `state` ([`health_state`]); more than
    /// [`MAX_STREAMS`] is a programming error.
    pub fn publish(&mut self, state: u32, stamp_ns: i64, streams: &[StreamHealth]) -> Result<()> {
        anyhow::ensure!(
            streams.len() <= MAX_STREAMS,
            "{}: {} streams, a health sample holds {MAX_STREAMS}",
            self.role,
            streams.len()
        );
        let mut arr = [StreamHealth::default(); MAX_STREAMS];
        let n = streams.len().min(MAX_STREAMS);
        arr[..n].copy_from_slice(&streams[..n]);
        let (role, cycles, overruns) = (fixed_name(&self.role), self.cycles, self.overruns);
        self.out
            .publish(stamp_ns, mono_ns(), 0, |header| Health {
                header,
                process: role,
                pid: std::process::id(),
                n_streams: n as u32,
                streams: arr,
                cycle_overruns: overruns,
                cycles,
                state,
                reserved: 0,
            })
            .context("publishing health")?;
        Ok(())
    }

    /// Publish the last health sample and log the counters (at exit).
    pub fn finish(&mut self, stamp_ns: i64, streams: &[StreamHealth]) {
        if let Err(e) = self.publish(health_state::EXITING, stamp_ns, streams) {
            tracing::warn!("{}: last health sample not sent: {e:#}", self.role);
        }
        std::thread::sleep(LAST_WORDS);
        let mut line = format!(
            "{} exiting: {} cycles, {} overruns",
            self.role, self.cycles, self.overruns
        );
        for s in streams {
            line.push_str(&format!(
                "; {}: received {}, missed deadlines {}, rejected {}, lost {}",
                name_str(&s.name),
                s.received,
                s.missed_deadlines,
                s.rejected,
                s.lost
            ));
        }
        tracing::info!("{line}");
    }
}
