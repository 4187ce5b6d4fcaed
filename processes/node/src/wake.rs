//! How a process waits for its inputs: the three wake strategies of the launch file
//! (`[pipeline.<process>] wake`), and the deadlines and intervals that must fire whichever is
//! in force.
//!
//! Why here, once: a blocking wake-up through an iceoryx2 listener costs tens of microseconds
//! per hop on a virtual machine (the sleeping vCPU is slow to come back), which is most of the
//! pipeline's end-to-end latency; polling the subscriber's queue in shared memory costs a
//! fraction of a microsecond but a core; and since every rate of the pipeline is in the launch
//! file, a process can sleep until shortly before its next sample is due and poll only then.
//! Every process of the pipeline (and the bare chain of `uwbnav bench latency`) waits through
//! [`Waker`], so the strategies and the deadline monitoring are the same code everywhere:
//!
//! - [`WakeStrategy::Event`]: block on the WaitSet until a notification (today's behaviour);
//! - [`WakeStrategy::Spin`]: poll the queues (and, every [`POLL_EVERY`], the WaitSet without
//!   blocking), yielding the CPU to any other runnable task between polls;
//! - [`WakeStrategy::Predictive`]: block until [`PREDICT_LEAD`] before the next sample of a
//!   periodic input is due, then poll until it arrives or [`PREDICT_WINDOW`] after it was
//!   due, then fall back to blocking on the event. An input's arrivals repeat with the period
//!   the caller gives (from the launch file, divided by the time scale): one range per slot
//!   but an empty slot per sweep repeats every Ts, so each arrival of the last period
//!   ([`Pattern`]) predicts one of the next ([`next_due`]).
//!
//! Timing: the WaitSet's timed wait rounds its timeout *up* to whole milliseconds (epoll), and
//! Linux lets a timed sleep end up to the thread's timer slack (50 µs by default) late. So a
//! polling strategy sets the slack to 1 ns ([`precise_timers`]), and the predictive wait
//! blocks on the WaitSet for the whole milliseconds before its wake-up and sleeps the rest.
//!
//! Deadlines are the shell's, not the WaitSet's: an input stream misses its deadline when no
//! sample arrived for its limit ([`Deadline`]); the next miss is one limit later. The WaitSet's
//! own deadlines are reset by its notifications only, and a polling process takes the samples
//! (and the notifications) before the WaitSet sees them, so they cannot serve a process that
//! polls. The arithmetic ([`Deadline`], [`Interval`], [`next_due`]) is pure and tested without
//! IPC; [`Waker::run`] is the imperative loop around it.

use std::time::Duration;

use anyhow::{Result, bail};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
pub use uwbnav_types::WakeStrategy;

use uwbnav_types::LaunchFile;

use crate::clock::mono_ns;
use crate::ipc::{Input, Ipc, Sample};
pub use crate::probe::Probe;

/// Predictive: how long before a sample is due the process starts polling. It covers the
/// lateness of the timed wake-up itself (tens of µs on a VM) and the jitter of the arrivals.
pub const PREDICT_LEAD: Duration = Duration::from_micros(250);
/// Predictive: how long after a sample was due the process keeps polling before it falls back
/// to blocking on the event (a late or absent sample then costs one ordinary wake-up).
pub const PREDICT_WINDOW: Duration = Duration::from_micros(250);
/// While polling, how often the WaitSet is polled too (without blocking): for the
/// notifications of inputs that are not polled in shared memory, and for a termination request.
pub const POLL_EVERY: Duration = Duration::from_micros(50);

/// The wake strategy of `role` in the launch file (`[pipeline.<role>] wake`; event for a role
/// the file has no section for).
pub fn wake_strategy(lf: &LaunchFile, role: &str) -> WakeStrategy {
    lf.pipeline.rt(role).unwrap_or_default().wake
}

/// Make this thread's timed sleeps end on time: timer slack 1 ns instead of 50 µs (once per
/// process; a warning when the system refuses, and the sleeps are then up to 50 µs late).
pub fn precise_timers() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if let Err(e) = nix::sys::prctl::set_timerslack(1) {
            tracing::warn!("timer slack not set to 1 ns ({e}): timed wake-ups may be 50 µs late");
        }
    });
}

/// Split a timeout (ns) into the whole milliseconds the WaitSet can wait without overshooting
/// and the rest, slept precisely.
pub fn split_ms(timeout_ns: u64) -> (Duration, Duration) {
    let ms = timeout_ns / 1_000_000;
    (
        Duration::from_millis(ms),
        Duration::from_nanos(timeout_ns - ms * 1_000_000),
    )
}

/// The next instant (ns) a periodic stream is due: the first `last + n · period`, n ≥ 1, that
/// is not more than `window` in the past at `now`. A sample that did not come (an empty TDMA
/// slot, a stall) moves the prediction on by whole periods, keeping the phase of `last`.
pub fn next_due(last: u64, period: u64, now: u64, window: u64) -> u64 {
    let first = last.saturating_add(period);
    if period == 0 || now <= first.saturating_add(window) {
        return first;
    }
    // the number of further periods whose due instant plus the window is already past
    let behind = (now - first - window).div_ceil(period);
    first.saturating_add(behind.saturating_mul(period))
}

/// The arrivals of an input over its last period: each one predicts the next period's
/// arrival at the same phase. Bounded, no allocation after creation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pattern {
    period_ns: u64,
    /// Publication times of the arrivals within one period of the newest, oldest first.
    arrivals: Vec<u64>,
}

/// Most arrivals a [`Pattern`] keeps per period (the ranges of a sweep of 16 anchors, twice).
pub const PATTERN_LEN: usize = 32;

impl Pattern {
    /// A pattern repeating every `period_ns`.
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            arrivals: Vec::with_capacity(PATTERN_LEN),
        }
    }
    /// A sample published at `t` arrived; arrivals a period or more older than it are
    /// forgotten (its own phase of the previous period among them).
    pub fn arrived(&mut self, t: u64) {
        if self.arrivals.last().is_some_and(|&l| t <= l) {
            return;
        }
        let horizon = t.saturating_sub(self.period_ns);
        self.arrivals.retain(|&a| a > horizon);
        if self.arrivals.len() == PATTERN_LEN {
            self.arrivals.remove(0);
        }
        self.arrivals.push(t);
    }
    /// When the next arrival is due at `now` (none before the first arrival).
    pub fn next_due(&self, now: u64, window: u64) -> Option<u64> {
        self.arrivals
            .iter()
            .map(|&a| next_due(a, self.period_ns, now, window))
            .min()
    }
}

/// The deadline of one input stream: missed when no sample arrived for `limit_ns`; after a
/// miss the next one is counted one limit later (as long as the stream stays silent).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deadline {
    /// The limit, ns.
    pub limit_ns: u64,
    /// The last sample's arrival or the last miss, ns.
    pub since_ns: u64,
}

impl Deadline {
    /// A deadline of `limit_ns` counted from `now`.
    pub fn new(limit_ns: u64, now: u64) -> Self {
        Self {
            limit_ns,
            since_ns: now,
        }
    }
    /// When it is missed if nothing arrives.
    pub fn at(&self) -> u64 {
        self.since_ns.saturating_add(self.limit_ns)
    }
    /// A sample arrived at `now`.
    pub fn arrived(&mut self, now: u64) {
        self.since_ns = self.since_ns.max(now);
    }
    /// Whether it is missed at `now`; a miss restarts it from `now`.
    pub fn check(&mut self, now: u64) -> bool {
        if now >= self.at() {
            self.since_ns = now;
            true
        } else {
            false
        }
    }
}

/// A periodic timer (the health tick): fires every `period_ns`, without bursts after a stall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interval {
    /// The period, ns.
    pub period_ns: u64,
    /// When it fires next, ns.
    pub next_ns: u64,
}

impl Interval {
    /// An interval whose first firing is one period after `now`.
    pub fn new(period_ns: u64, now: u64) -> Self {
        Self {
            period_ns,
            next_ns: now.saturating_add(period_ns),
        }
    }
    /// Whether it fires at `now`; firing moves it on by a period (from `now` after a stall).
    pub fn check(&mut self, now: u64) -> bool {
        if now >= self.next_ns {
            let next = self.next_ns.saturating_add(self.period_ns);
            self.next_ns = if next > now {
                next
            } else {
                now.saturating_add(self.period_ns)
            };
            true
        } else {
            false
        }
    }
}

/// How an input is watched.
#[derive(Debug, Clone, Copy, Default)]
pub struct Watch {
    /// Its deadline (real time); none: not monitored.
    pub deadline: Option<Duration>,
    /// The period its arrivals repeat with (real time: the launch file's period divided by
    /// the time scale; for the TDMA ranges Ts, the sweep, not the slot); none: not predicted
    /// (a control topic).
    pub period: Option<Duration>,
    /// Only a notification counts as an arrival: its publisher also sends samples without
    /// notifying (the ground truth, sent every step and notified every slot), and a process
    /// that needs the notified ones must not be woken by the others.
    pub notified_only: bool,
}

impl Watch {
    /// An input with a deadline and a period (both real time).
    pub fn periodic(period: Duration, deadline: Duration) -> Self {
        Self {
            deadline: Some(deadline),
            period: Some(period),
            notified_only: false,
        }
    }
    /// An input that is neither predicted nor monitored (control).
    pub fn plain() -> Self {
        Self::default()
    }
    /// The same, counting only notified samples as arrivals.
    pub fn notified_only(mut self) -> Self {
        self.notified_only = true;
        self
    }
}

/// An input attached to a [`Waker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputId(usize);

/// An interval attached to a [`Waker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimerId(usize);

/// Why the process was woken: inputs with samples (or notifications), missed deadlines,
/// intervals that fired. Handed to the callback of [`Waker::run`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Woken {
    events: u64,
    missed: u64,
    timers: u64,
}

impl Woken {
    /// The input has samples or a notification to take.
    pub fn has_event_from(&self, id: InputId) -> bool {
        self.events & (1 << id.0) != 0
    }
    /// The input missed its deadline.
    pub fn has_missed_deadline(&self, id: InputId) -> bool {
        self.missed & (1 << id.0) != 0
    }
    /// The interval fired.
    pub fn has_fired(&self, id: TimerId) -> bool {
        self.timers & (1 << id.0) != 0
    }
    fn is_empty(&self) -> bool {
        self.events == 0 && self.missed == 0 && self.timers == 0
    }
}

struct Watched<'ws, 'a> {
    guard: WaitSetGuard<'ws, 'a, ipc::Service>,
    listener: &'a Listener<ipc::Service>,
    probe: Probe,
    watch: Watch,
    deadline: Option<Deadline>,
    pattern: Option<Pattern>,
    /// `probe.received()` when last looked at.
    seen: u64,
}

/// Most inputs plus intervals one [`Waker`] takes (bits of [`Woken`]).
pub const MAX_WATCHED: usize = 64;

/// How a [`Waker`]'s wake-ups went: with a polling strategy, how often the input was found by
/// polling (the prediction hit) and how often the process had to be woken by the event.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WakeStats {
    /// Inputs found by polling the queues.
    pub polled: u64,
    /// Inputs that woke the process through a notification while it blocked.
    pub notified: u64,
    /// Predictive: polling windows that ended without a sample.
    pub windows_missed: u64,
}

/// The wake-up loop of a process: its inputs (each a listener attached to the WaitSet and the
/// input's [`Probe`]), their deadlines and periods, its intervals, and the strategy.
pub struct Waker<'ws, 'a> {
    waitset: &'ws WaitSet<ipc::Service>,
    strategy: WakeStrategy,
    inputs: Vec<Watched<'ws, 'a>>,
    timers: Vec<Interval>,
    ids: Vec<WaitSetAttachmentId<ipc::Service>>,
    /// Inputs whose notifications are to be consumed after the callback (bits).
    consume: u64,
    stats: WakeStats,
}

impl Drop for Waker<'_, '_> {
    fn drop(&mut self) {
        if self.strategy != WakeStrategy::Event {
            let s = self.stats;
            tracing::info!(
                "wake {}: {} inputs found by polling, {} by a notification, {} polling windows \
                 without a sample",
                self.strategy,
                s.polled,
                s.notified,
                s.windows_missed
            );
        }
    }
}

/// What one wait brought.
enum Waited {
    Woken,
    Nothing,
    Ended(WaitSetRunResult),
}

impl<'ws, 'a> Waker<'ws, 'a> {
    /// A loop on `waitset` with `strategy`.
    pub fn new(waitset: &'ws WaitSet<ipc::Service>, strategy: WakeStrategy) -> Self {
        if strategy != WakeStrategy::Event {
            precise_timers();
        }
        Self {
            waitset,
            strategy,
            inputs: Vec::new(),
            timers: Vec::new(),
            ids: Vec::with_capacity(MAX_WATCHED),
            consume: 0,
            stats: WakeStats::default(),
        }
    }

    /// How the wake-ups went so far.
    pub fn stats(&self) -> WakeStats {
        self.stats
    }

    /// The strategy.
    pub fn strategy(&self) -> WakeStrategy {
        self.strategy
    }

    /// Watch `input`, woken by `listener` (its topic's).
    pub fn attach<T: Sample>(
        &mut self,
        listener: &'a Listener<ipc::Service>,
        input: &Input<T>,
        watch: Watch,
    ) -> Result<InputId> {
        if self.inputs.len() + self.timers.len() >= MAX_WATCHED {
            bail!("a waker watches at most {MAX_WATCHED} inputs and intervals");
        }
        let guard = self
            .waitset
            .attach_notification(listener)
            .map_err(|e| anyhow::anyhow!("attach: {e:?}"))?;
        let probe = input.probe();
        // a polling waker takes the notifications of the inputs it polls itself, after the
        // process has handled their samples
        probe
            .shared
            .lazy_notifications
            .set(self.strategy != WakeStrategy::Event && !watch.notified_only);
        let now = mono_ns();
        self.inputs.push(Watched {
            guard,
            listener,
            seen: probe.received(),
            probe,
            watch,
            deadline: watch
                .deadline
                .map(|d| Deadline::new(d.as_nanos() as u64, now)),
            pattern: watch.period.map(|p| Pattern::new(p.as_nanos() as u64)),
        });
        Ok(InputId(self.inputs.len() - 1))
    }

    /// An interval firing every `period` (real time).
    pub fn interval(&mut self, period: Duration) -> Result<TimerId> {
        if self.inputs.len() + self.timers.len() >= MAX_WATCHED {
            bail!("a waker watches at most {MAX_WATCHED} inputs and intervals");
        }
        self.timers
            .push(Interval::new(period.as_nanos() as u64, mono_ns()));
        Ok(TimerId(self.timers.len() - 1))
    }

    /// Wait and call `callback` with what woke the process, until the callback stops
    /// ([`WaitSetRunResult::StopRequest`]) or termination is requested (SIGINT/SIGTERM). A
    /// signal that only interrupts the wait (SIGCONT after SIGSTOP) does not end it.
    pub fn run(
        &mut self,
        mut callback: impl FnMut(&Woken) -> CallbackProgression,
    ) -> Result<WaitSetRunResult> {
        loop {
            let mut woken = Woken::default();
            self.expire(mono_ns(), &mut woken);
            if woken.is_empty() {
                match self.wait(&mut woken)? {
                    Waited::Ended(r) => return Ok(r),
                    Waited::Woken | Waited::Nothing => {}
                }
                let now = mono_ns();
                // a notification just before its deadline counts as in time (as in the WaitSet)
                for (i, w) in self.inputs.iter_mut().enumerate() {
                    if woken.events & (1 << i) != 0
                        && let Some(d) = w.deadline.as_mut()
                    {
                        d.arrived(now);
                    }
                }
                self.expire(now, &mut woken);
            }
            if woken.is_empty() {
                continue;
            }
            if let CallbackProgression::Stop = callback(&woken) {
                return Ok(WaitSetRunResult::StopRequest);
            }
            self.consume_notifications()?;
            let now = mono_ns();
            for w in &mut self.inputs {
                let n = w.probe.received();
                if n != w.seen {
                    w.seen = n;
                    if let Some(d) = w.deadline.as_mut() {
                        d.arrived(now);
                    }
                    if let Some(p) = w.pattern.as_mut() {
                        p.arrived(w.probe.last_publish_ns());
                    }
                }
            }
        }
    }

    /// Consume the notifications of the inputs the process just drained (polling strategies:
    /// [`Input::drain`] leaves them, so that its system call comes after the outputs). A
    /// sample whose notification is consumed here is still seen: the next wait looks at the
    /// queues before it blocks.
    fn consume_notifications(&mut self) -> Result<()> {
        if self.consume == 0 {
            return Ok(());
        }
        for (i, w) in self.inputs.iter().enumerate() {
            if self.consume & (1 << i) != 0 {
                w.listener
                    .try_wait(|_| {})
                    .map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
            }
        }
        self.consume = 0;
        Ok(())
    }

    /// Missed deadlines and fired intervals at `now`.
    fn expire(&mut self, now: u64, woken: &mut Woken) {
        for (i, w) in self.inputs.iter_mut().enumerate() {
            if let Some(d) = w.deadline.as_mut()
                && d.check(now)
            {
                woken.missed |= 1 << i;
            }
        }
        for (i, t) in self.timers.iter_mut().enumerate() {
            if t.check(now) {
                woken.timers |= 1 << i;
            }
        }
    }

    /// When the next deadline or interval is due (`u64::MAX`: never).
    fn next_timer(&self) -> u64 {
        let d = self
            .inputs
            .iter()
            .filter_map(|w| w.deadline.map(|d| d.at()))
            .min();
        let t = self.timers.iter().map(|t| t.next_ns).min();
        d.into_iter().chain(t).min().unwrap_or(u64::MAX)
    }

    /// When the next sample of a periodic input is due (predictive), if one has arrived yet.
    fn next_due(&self, now: u64) -> Option<u64> {
        let window = PREDICT_WINDOW.as_nanos() as u64;
        self.inputs
            .iter()
            .filter_map(|w| w.pattern.as_ref()?.next_due(now, window))
            .min()
    }

    fn wait(&mut self, woken: &mut Woken) -> Result<Waited> {
        let now = mono_ns();
        let until = self.next_timer();
        match self.strategy {
            WakeStrategy::Event => self.block(until.saturating_sub(now), woken, false),
            WakeStrategy::Spin => self.spin(until, woken),
            WakeStrategy::Predictive => {
                let lead = PREDICT_LEAD.as_nanos() as u64;
                match self.next_due(now) {
                    Some(due) if now.saturating_add(lead) >= due => {
                        let end = due.saturating_add(PREDICT_WINDOW.as_nanos() as u64);
                        let r = self.spin(until.min(end), woken)?;
                        if matches!(r, Waited::Nothing) && mono_ns() >= end {
                            self.stats.windows_missed += 1;
                        }
                        Ok(r)
                    }
                    Some(due) => {
                        let wake_at = due - lead;
                        if until < wake_at {
                            // a deadline or interval first: it needs no precision
                            return self.block(until.saturating_sub(now), woken, true);
                        }
                        // block for the whole milliseconds, then sleep the rest precisely
                        let (ms, _) = split_ms(wake_at - now);
                        if !ms.is_zero() {
                            match self.block(ms.as_nanos() as u64, woken, true)? {
                                Waited::Nothing => {}
                                w => return Ok(w),
                            }
                        }
                        let now = mono_ns();
                        if now < wake_at {
                            std::thread::sleep(Duration::from_nanos(wake_at - now));
                        }
                        Ok(Waited::Nothing)
                    }
                    None => self.block(until.saturating_sub(now), woken, true),
                }
            }
        }
    }

    /// Block on the WaitSet for at most `timeout_ns` (`u64::MAX`: no limit). With `polled`
    /// (spin, predictive), samples waiting in the queues count too, and a notification whose
    /// samples were already taken by polling is consumed here instead of waking the process.
    fn block(&mut self, timeout_ns: u64, woken: &mut Woken, polled: bool) -> Result<Waited> {
        if polled && timeout_ns > 0 && self.poll_queues(woken) {
            // samples whose notification was already consumed: do not sleep on them
            return Ok(Waited::Woken);
        }
        let timeout = if timeout_ns == u64::MAX {
            Duration::MAX
        } else {
            Duration::from_nanos(timeout_ns)
        };
        self.ids.clear();
        let ids = &mut self.ids;
        let r = self.waitset.wait_and_process_once_with_timeout(
            |id| {
                ids.push(id);
                CallbackProgression::Continue
            },
            timeout,
        );
        match r {
            Ok(WaitSetRunResult::AllEventsHandled) => {}
            // a signal (SIGCONT) interrupted the wait; SIGINT/SIGTERM give TerminationRequest
            // at the next wait, since iceoryx2 checks its flag first
            Ok(WaitSetRunResult::Interrupt) => return Ok(Waited::Nothing),
            Ok(r) => return Ok(Waited::Ended(r)),
            Err(e) => bail!("waitset: {e:?}"),
        }
        let mut any = false;
        for (i, w) in self.inputs.iter().enumerate() {
            let notified = self.ids.iter().any(|id| id.has_event_from(&w.guard));
            let lazy = polled && !w.watch.notified_only;
            if !lazy {
                if notified {
                    woken.events |= 1 << i;
                    any = true;
                    if timeout_ns > 0 {
                        self.stats.notified += 1;
                    } else {
                        self.stats.polled += 1;
                    }
                }
            } else if w.probe.pending() {
                woken.events |= 1 << i;
                any = true;
                // consumed after the callback, off the way to the outputs
                if notified {
                    self.consume |= 1 << i;
                }
                if timeout_ns > 0 {
                    self.stats.notified += 1;
                } else {
                    self.stats.polled += 1;
                }
            } else if notified {
                // the samples it announced were taken by polling: just consume it
                w.listener
                    .try_wait(|_| {})
                    .map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
            }
        }
        Ok(if any { Waited::Woken } else { Waited::Nothing })
    }

    /// Mark the polled inputs with samples waiting; true when there is one.
    fn poll_queues(&mut self, woken: &mut Woken) -> bool {
        let mut any = false;
        for (i, w) in self.inputs.iter().enumerate() {
            if !w.watch.notified_only && w.probe.pending() {
                woken.events |= 1 << i;
                any = true;
            }
        }
        if any {
            self.stats.polled += 1;
        }
        any
    }

    /// Poll until an input has something or `until` (ns).
    fn spin(&mut self, until: u64, woken: &mut Woken) -> Result<Waited> {
        let every = POLL_EVERY.as_nanos() as u64;
        let notified_only = self.inputs.iter().any(|w| w.watch.notified_only);
        let mut next_poll = 0u64;
        loop {
            if self.poll_queues(woken) {
                return Ok(Waited::Woken);
            }
            let now = mono_ns();
            if notified_only || now >= next_poll {
                match self.block(0, woken, true)? {
                    Waited::Nothing => {}
                    w => return Ok(w),
                }
                next_poll = now.saturating_add(every);
            }
            if now >= until {
                return Ok(Waited::Nothing);
            }
            std::thread::yield_now();
        }
    }
}

/// Sleep until `target_ns` (CLOCK_MONOTONIC) the way `strategy` says: `event` sleeps,
/// `spin` polls the clock, `predictive` sleeps until [`PREDICT_LEAD`] before it and polls
/// the rest. False when termination is requested (SIGINT/SIGTERM). For a process paced by
/// time (robot-sim, the benchmark's source), which waits for no input.
pub fn sleep_until(ipc: &Ipc, strategy: WakeStrategy, target_ns: u64) -> bool {
    let now = mono_ns();
    if now >= target_ns {
        return true;
    }
    let lead = match strategy {
        WakeStrategy::Event => 0,
        WakeStrategy::Spin => u64::MAX,
        WakeStrategy::Predictive => PREDICT_LEAD.as_nanos() as u64,
    };
    if strategy != WakeStrategy::Event {
        precise_timers();
    }
    let sleep_ns = (target_ns - now).saturating_sub(lead);
    if sleep_ns > 0 && !crate::waitset::sleep(ipc, Duration::from_nanos(sleep_ns)) {
        return false;
    }
    let every = POLL_EVERY.as_nanos() as u64;
    let mut next_check = mono_ns().saturating_add(every);
    loop {
        let now = mono_ns();
        if now >= target_ns {
            return true;
        }
        if now >= next_check {
            if !crate::waitset::sleep(ipc, Duration::ZERO) {
                return false;
            }
            next_check = now.saturating_add(every);
        }
        std::thread::yield_now();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_due_keeps_the_phase_of_the_last_sample() {
        let (last, p, w) = (1_000, 100, 10);
        // (last sample, period, now): the next due instant
        for ((last, p, now), due, why) in [
            ((last, p, 900), 1_100, "before the last sample"),
            ((last, p, 1_050), 1_100, ""),
            ((last, p, 1_110), 1_100, "inside the window"),
            ((last, p, 1_111), 1_200, "past it: the next period"),
            ((last, p, 1_210), 1_200, ""),
            ((last, p, 1_211), 1_300, ""),
            ((last, p, 10_050), 10_100, "many periods later"),
            (
                (last, p, 10_000),
                10_000,
                "many periods later, on a due instant: still inside its window",
            ),
            ((last, 0, 5_000), 1_000, "no period: no prediction"),
            ((u64::MAX - 5, p, 0), u64::MAX, "saturates"),
        ] {
            assert_eq!(next_due(last, p, now, w), due, "now {now}: {why}");
        }
    }

    #[test]
    fn timeouts_split_into_whole_milliseconds_and_the_rest() {
        assert_eq!(split_ms(0), (Duration::ZERO, Duration::ZERO));
        assert_eq!(
            split_ms(999_999),
            (Duration::ZERO, Duration::from_nanos(999_999))
        );
        assert_eq!(
            split_ms(2_500_000),
            (Duration::from_millis(2), Duration::from_micros(500))
        );
    }

    #[test]
    fn a_pattern_predicts_each_phase_of_the_next_period() {
        // three ranges 25 apart, then an empty slot: period 100
        let mut p = Pattern::new(100);
        assert_eq!(p.next_due(0, 5), None, "nothing before the first arrival");
        for t in [50, 75, 100] {
            p.arrived(t);
        }
        assert_eq!(p.next_due(101, 5), Some(150));
        p.arrived(151); // a little late
        assert_eq!(p.next_due(152, 5), Some(175), "the next phase");
        p.arrived(175);
        p.arrived(200);
        assert_eq!(
            p.next_due(201, 5),
            Some(251),
            "the empty slot is not predicted"
        );
        assert_eq!(p.arrivals, vec![151, 175, 200], "one period kept");
        p.arrived(200);
        p.arrived(190);
        assert_eq!(
            p.arrivals.len(),
            3,
            "an older or repeated arrival is not added"
        );
        // a stall: the phases carry on
        assert_eq!(p.next_due(1_020, 5), Some(1_051));
        assert_eq!(
            p.next_due(1_000, 5),
            Some(1_000),
            "the phase of 200, due now"
        );
        let mut q = Pattern::new(10);
        for t in 0..100 {
            q.arrived(1_000 + t);
        }
        assert!(q.arrivals.len() <= PATTERN_LEN);
    }

    #[test]
    fn deadline_misses_repeat_one_limit_apart_while_silent() {
        let mut d = Deadline::new(100, 0);
        assert!(!d.check(99));
        assert!(d.check(100));
        assert!(!d.check(150), "restarted at the miss");
        assert!(d.check(200));
        d.arrived(250);
        assert!(!d.check(349));
        assert!(d.check(350));
        d.arrived(10);
        assert_eq!(d.since_ns, 350, "an older arrival does not move it back");
    }

    #[test]
    fn interval_fires_every_period_without_bursts() {
        let mut t = Interval::new(10, 0);
        assert!(!t.check(9));
        assert!(t.check(10));
        assert!(!t.check(19));
        assert!(t.check(20));
        // a stall of 100: one firing, then a period from now
        assert!(t.check(125));
        assert!(!t.check(130));
        assert!(t.check(135));
    }
}
