//! Waiting on iceoryx2: a WaitSet of the pipeline's service type and its attachments, the
//! loop that runs it until a stop or a termination request, a sleep on the node that a
//! termination request ends, and the first error of a WaitSet callback ([`FirstError`]).

use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetRunResult};

use crate::ipc::Ipc;

/// Keeps the first error raised inside a WaitSet callback (which cannot return one).
#[derive(Debug, Default)]
pub struct FirstError(Option<anyhow::Error>);

impl FirstError {
    /// Record `r`'s error if it is the first; returns whether the callback should go on.
    pub fn check(&mut self, r: Result<()>) -> CallbackProgression {
        match r {
            Ok(()) => CallbackProgression::Continue,
            Err(e) => {
                if self.0.is_none() {
                    self.0 = Some(e);
                }
                CallbackProgression::Stop
            }
        }
    }

    /// The recorded error, if any.
    pub fn into_result(self) -> Result<()> {
        match self.0 {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// A new WaitSet of the pipeline's service type.
pub fn waitset() -> Result<WaitSet<ipc::Service>> {
    WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("waitset: {e:?}"))
}

/// Wake `waitset` on the notifications of `listener`.
pub fn attach<'w, 'l>(
    waitset: &'w WaitSet<ipc::Service>,
    listener: &'l Listener<ipc::Service>,
) -> Result<WaitSetGuard<'w, 'l, ipc::Service>> {
    waitset.attach_notification(listener).map_err(attach_error)
}

/// Wake `waitset` every `period`.
pub fn attach_interval(
    waitset: &WaitSet<ipc::Service>,
    period: Duration,
) -> Result<WaitSetGuard<'_, 'static, ipc::Service>> {
    waitset.attach_interval(period).map_err(attach_error)
}

fn attach_error(e: WaitSetAttachmentError) -> anyhow::Error {
    anyhow!("attach: {e:?}")
}

/// Run a WaitSet until the callback stops it or termination is requested (SIGINT/SIGTERM).
///
/// An `Interrupt` result only means that a signal interrupted the wait: SIGCONT after a
/// SIGSTOP does that, and a stopped-and-continued process must go on. Waiting again returns
/// `TerminationRequest` at once when SIGINT/SIGTERM was the signal (iceoryx2 checks its
/// termination flag first), so this loops on `Interrupt`.
pub fn wait_loop(
    waitset: &WaitSet<ipc::Service>,
    mut callback: impl FnMut(WaitSetAttachmentId<ipc::Service>) -> CallbackProgression,
) -> Result<WaitSetRunResult> {
    loop {
        match waitset.wait_and_process(&mut callback) {
            Ok(WaitSetRunResult::Interrupt) => continue,
            Ok(r) => return Ok(r),
            Err(e) => bail!("waitset: {e:?}"),
        }
    }
}

/// Sleep on the node for `d`; false when termination is requested (SIGINT/SIGTERM). A
/// signal that only interrupts the sleep (SIGCONT) shortens it and returns true.
pub fn sleep(ipc: &Ipc, d: Duration) -> bool {
    match ipc.node().wait(d) {
        Ok(()) => true,
        Err(NodeWaitFailure::Interrupt) => ipc.node().wait(Duration::ZERO).is_ok(),
        Err(_) => false,
    }
}

/// Why a WaitSet loop ended, as text for the logs.
pub fn run_result_text(r: &WaitSetRunResult) -> &'static str {
    match r {
        WaitSetRunResult::Interrupt => "interrupted (SIGINT/SIGTERM)",
        WaitSetRunResult::TerminationRequest => "termination requested (SIGINT/SIGTERM)",
        WaitSetRunResult::StopRequest => "stopped",
        WaitSetRunResult::AllEventsHandled => "all events handled",
    }
}
