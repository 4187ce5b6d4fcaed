//! What a [`Waker`](crate::Waker) and the [`Input`](crate::Input) it watches share: a look
//! into the input's queue in shared memory and the input's counters, both read without a
//! system call. The input updates them as it receives; the waker polls them.

use std::cell::Cell;
use std::rc::Rc;

/// What an [`Input`](crate::Input) shares with its [`Waker`](crate::Waker): its counters,
/// updated as it receives.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    /// Samples received.
    pub received: Cell<u64>,
    /// `publish_mono_ns` of the last sample received.
    pub last_publish_ns: Cell<u64>,
    /// The [`Waker`](crate::Waker) consumes the notifications
    /// ([`Input::drain`](crate::Input::drain) leaves them).
    pub lazy_notifications: Cell<bool>,
}

/// A cheap look into an input's queue in shared memory (no system call).
pub(crate) trait Pending {
    fn pending(&self) -> bool;
}

/// What the [`Waker`](crate::Waker) keeps of an input: a look into its queue and its counters.
#[derive(Clone)]
pub struct Probe {
    pub(crate) queue: Rc<dyn Pending>,
    pub(crate) shared: Rc<Shared>,
}

impl Probe {
    /// Samples are waiting in the queue.
    pub fn pending(&self) -> bool {
        self.queue.pending()
    }
    /// Samples received so far by the input.
    pub fn received(&self) -> u64 {
        self.shared.received.get()
    }
    /// `publish_mono_ns` of the input's last sample (0 before the first).
    pub fn last_publish_ns(&self) -> u64 {
        self.shared.last_publish_ns.get()
    }
}

impl std::fmt::Debug for Probe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Probe")
            .field("received", &self.received())
            .finish()
    }
}
