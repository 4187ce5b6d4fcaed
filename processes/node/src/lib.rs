//! The process shell every uwbnav pipeline process uses.
//!
//! Why a crate of its own: every process of the pipeline (readers, estimator, planner,
//! robot-sim, and the launcher observing them) must build its iceoryx2 node, its services and
//! its ports *the same way*: iceoryx2 checks the settings of a service against the ones it was
//! created with, so one function ([`Ipc::services`]) builds them all. Around that it gives each
//! process the same command line ([`NodeArgs`]), logging ([`init_logging`]), real-time setup
//! ([`rt::apply`]), monotonic clock ([`mono_ns`]), per-stream deadline and health counters
//! ([`Input`], [`HealthReporter`]), one wake-up loop with the launch file's wake strategy
//! (event, spin or predictive) and the deadlines it monitors ([`wake`], [`Waker`]), serial devices that are reopened by path when lost
//! ([`serial`]) and clean shutdown on SIGINT/SIGTERM (iceoryx2 catches both;
//! the WaitSet returns and dropping the ports and the node removes the process's shared memory).
//!
//! Domains: a domain name isolates one pipeline from every other on the machine. Its services
//! are named `uwbnav/<domain>/<topic>` *and* live under the iceoryx2 prefix `uwbnav_<domain>_`,
//! so their files in `/dev/shm` and under iceoryx2's root carry the domain in their names and
//! two pipelines never share a service, a node list or a dead-node cleanup. iceoryx2's root is
//! the user's private runtime directory, and a launcher owns its domain exclusively: see
//! [`domain`].
//!
//! Supervision: a process started by a launcher dies with it ([`bind_to_parent`]: the kernel
//! sends SIGTERM when the launcher exits, however it exits), and a restarted process continues
//! the seqs of its predecessor (`--seq-start TOPIC=N`, given by the launcher that observed
//! them), so that a restart never looks like a publisher starting again from 0.
#![deny(unsafe_code)]

mod args;
mod clock;
pub mod domain;
mod health;
mod ipc;
mod logging;
mod probe;
mod process;
pub mod rt;
pub mod serial;
pub mod truth;
mod waitset;
pub mod wake;

pub use iceoryx2;

pub use args::{
    EstopLatched, Lockstep, MAX_TIME_SCALE, MIN_TIME_SCALE, NoFlags, NodeArgs, ResumeTruth,
    check_time_scale, resolve_devices,
};
pub use clock::{deadline, mono_ns, s_to_ns};
pub use domain::{check_domain, domain_prefix};
pub use health::{HealthReporter, Watermarks};
pub use ipc::{
    BUFFER, Input, Ipc, MAX_NODES, MAX_PUBLISHERS, MAX_SUBSCRIBERS, OBSERVER_PREFIX,
    OBSERVER_RESERVE, Output, RECORDER_BUFFER, Sample,
};
pub use logging::init_logging;
pub use process::{
    EXIT_NOT_REPRODUCED, EXIT_RECORDING_FAILED, PARENT_PID_ENV, bind_to_parent,
    catch_termination_signals, exit_code, run_process, start, termination_requested,
};
pub use waitset::{
    FirstError, attach, attach_interval, run_result_text, sleep, wait_loop, waitset,
};
pub use wake::{InputId, TimerId, Waker, Watch, Woken, wake_strategy};
