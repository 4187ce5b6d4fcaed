//! The loop of a simulated sensor reader: one definition for the uwb-reader and the
//! encoder-reader.
//!
//! Why: in simulation both readers sample robot-sim's ground truth, and everything around
//! their sensor models is the same: the truth subscription, health (ready, once a second, at
//! exit), the deadline of one UWB slot (robot-sim publishes the truth every step but notifies
//! once per slot, when a reader needs it, so only notified samples count as arrivals and the
//! wake strategy predicts one per slot), the rejection of bad samples, the first error ending
//! the run. A reader gives [`run_on_truth`] what it does with one truth sample.
//!
//! Each sample of a wake-up is handed over in publication order, so a reader catching up
//! after a stall samples each instant at the truth of that instant. Nothing here allocates.

use std::time::Duration;

use anyhow::Result;
use uwbnav_types::LaunchFile;
use uwbnav_types::samples::{GroundTruth, TOPIC_GROUND_TRUTH, health_state};

use crate::clock::deadline;
use crate::health::HealthReporter;
use crate::ipc::Ipc;
use crate::waitset::{FirstError, run_result_text};
use crate::wake::{Waker, Watch, wake_strategy};

/// What a reader made of one truth sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Taken {
    /// Used; it published this many samples (counted as the reader's cycles).
    Published(u64),
    /// Refused as invalid (counted as rejected on the truth stream).
    Rejected,
}

/// Run `role`'s loop on the ground truth until a stop request or the first error, handing
/// every truth sample to `on_truth`; then log how it ended and publish the final health.
pub fn run_on_truth(
    role: &str,
    lf: &LaunchFile,
    ipc: &Ipc,
    time_scale: f64,
    mut on_truth: impl FnMut(&GroundTruth) -> Result<Taken>,
) -> Result<()> {
    let (truth_listener, mut truth) = ipc.subscriber::<GroundTruth>(TOPIC_GROUND_TRUTH)?;
    let mut health = HealthReporter::new(ipc, role)?;
    health.publish(health_state::READY, 0, &[truth.health])?;

    let waitset = crate::waitset::waitset()?;
    let truth_deadline = deadline(
        lf.rates.uwb_slot,
        lf.pipeline.deadline_tolerance,
        time_scale,
    );
    let mut waker = Waker::new(&waitset, wake_strategy(lf, role));
    let slot_real = Duration::from_secs_f64(lf.rates.uwb_slot / time_scale);
    let g_truth = waker.attach(
        &truth_listener,
        &truth,
        Watch::periodic(slot_real, truth_deadline).notified_only(),
    )?;
    let g_tick = waker.interval(Duration::from_secs(1))?;
    let mut stamp = 0i64;
    let mut err = FirstError::default();
    let result = waker.run(|id| {
        let r = (|| -> Result<()> {
            if id.has_event_from(g_truth) {
                let (mut rejected, mut failed) = (0u32, None);
                truth.drain(&truth_listener, |s| {
                    if failed.is_some() {
                        return;
                    }
                    match on_truth(&s) {
                        Ok(Taken::Published(n)) => {
                            health.cycles += n;
                            stamp = s.header.stamp_ns;
                        }
                        Ok(Taken::Rejected) => rejected += 1,
                        Err(e) => failed = Some(e),
                    }
                })?;
                for _ in 0..rejected {
                    truth.reject();
                }
                if let Some(e) = failed {
                    return Err(e);
                }
            } else if id.has_missed_deadline(g_truth) {
                truth.missed_deadline();
            }
            if id.has_fired(g_tick) {
                health.publish(health_state::RUNNING, stamp, &[truth.health])?;
            }
            Ok(())
        })();
        err.check(r)
    })?;
    tracing::info!("{role}: {}", run_result_text(&result));
    health.finish(stamp, &[truth.health]);
    err.into_result()
}
