//! Optional real-time setup of a process: SCHED_FIFO priority, CPU affinity, mlockall.
//!
//! Each is asked for in the launch file (`[pipeline.<role>]`). Where the system refuses (no
//! CAP_SYS_NICE, an RLIMIT_MEMLOCK too small, a CPU that does not exist) the process goes on
//! without it and says so in ONE warning listing everything refused: a development machine
//! runs the pipeline unprivileged, a robot computer with the rights gets the guarantees.

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::unistd::Pid;
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};
use uwbnav_types::ProcessRtConfig;

/// What was applied and what was refused.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtOutcome {
    /// Settings in force.
    pub applied: Vec<String>,
    /// Settings refused, with the reason.
    pub refused: Vec<String>,
}

/// Apply `cfg` to the calling process (its main thread, before other threads exist) and
/// warn once about whatever was refused.
pub fn apply(role: &str, cfg: &ProcessRtConfig) -> RtOutcome {
    let mut out = RtOutcome::default();
    if let Some(cpu) = cfg.cpu {
        let mut set = CpuSet::new();
        match set
            .set(cpu)
            .and_then(|_| sched_setaffinity(Pid::from_raw(0), &set))
        {
            Ok(()) => out.applied.push(format!("cpu {cpu}")),
            Err(e) => out.refused.push(format!("cpu affinity {cpu} ({e})")),
        }
    }
    if cfg.mlockall {
        match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            Ok(()) => out.applied.push("mlockall".into()),
            Err(e) => out.refused.push(format!("mlockall ({e})")),
        }
    }
    if let Some(p) = cfg.priority {
        let r = ThreadPriorityValue::try_from(p)
            .map_err(|e| format!("{e:?}"))
            .and_then(|v| {
                set_thread_priority_and_policy(
                    thread_native_id(),
                    ThreadPriority::Crossplatform(v),
                    ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
                )
                .map_err(|e| format!("{e:?}"))
            });
        match r {
            Ok(()) => out.applied.push(format!("SCHED_FIFO {p}")),
            Err(e) => out.refused.push(format!("SCHED_FIFO priority {p} ({e})")),
        }
    }
    if !out.refused.is_empty() {
        tracing::warn!(
            "{role}: running without {} (the system refused; grant CAP_SYS_NICE / raise \
             RLIMIT_MEMLOCK for real-time guarantees)",
            out.refused.join(", ")
        );
    }
    if !out.applied.is_empty() {
        tracing::info!("{role}: real-time settings: {}", out.applied.join(", "));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_asked_nothing_done() {
        assert_eq!(
            apply("t", &ProcessRtConfig::default()),
            RtOutcome::default()
        );
    }

    #[test]
    fn an_impossible_cpu_is_refused_not_fatal() {
        let out = apply(
            "t",
            &ProcessRtConfig {
                cpu: Some(100_000),
                ..ProcessRtConfig::default()
            },
        );
        assert_eq!(out.refused.len(), 1, "{out:?}");
    }
}
