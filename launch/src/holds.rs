//! The holds of a run: how many of the planner's commands held the robot for each reason,
//! in how many holds, and when the first was ([`holds_of`]), and their line in a summary
//! ([`print_holds`]). `uwbnav launch` and `uwbnav replay` count them the same way.

use std::collections::BTreeMap;

use serde::Serialize;
use uwbnav_types::samples::{PlannerCommand, hold_reason};

/// The commands the pipeline held for one reason.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct HoldCount {
    /// Commands held with this reason.
    pub commands: u64,
    /// Runs of consecutive commands held with it (each a hold that began).
    pub episodes: u64,
    /// Pipeline time of the first such command, s, as every time of the summary (simulated
    /// time; CLOCK_MONOTONIC on real sensors); none when it never held.
    pub first_at_s: Option<f64>,
}

/// The holds of a run per reason (every reason named by `hold_reason::name`, `fence` and
/// `implausible` included, zero when it never held), from its commands in order.
pub fn holds_of<'a>(
    commands: impl IntoIterator<Item = &'a PlannerCommand>,
) -> BTreeMap<String, HoldCount> {
    let mut out: BTreeMap<String, HoldCount> = hold_reason::ALL
        .iter()
        .map(|&r| (hold_reason::name(r).to_string(), HoldCount::default()))
        .collect();
    let mut previous = hold_reason::NONE;
    for c in commands {
        if c.hold_reason != hold_reason::NONE {
            let h = out
                .entry(hold_reason::name(c.hold_reason).to_string())
                .or_default();
            h.commands += 1;
            if c.hold_reason != previous {
                h.episodes += 1;
            }
            h.first_at_s.get_or_insert(c.header.stamp_ns as f64 * 1e-9);
        }
        previous = c.hold_reason;
    }
    out
}

/// `holds           fence 40 commands in 1 hold (first at 8.2 s)   ...`, or `none`.
pub(crate) fn print_holds(holds: &BTreeMap<String, HoldCount>) {
    let held: Vec<String> = holds
        .iter()
        .filter(|(_, h)| h.commands > 0)
        .map(|(reason, h)| {
            format!(
                "{reason} {} commands in {} hold{} (first at {:.1} s)",
                h.commands,
                h.episodes,
                if h.episodes == 1 { "" } else { "s" },
                h.first_at_s.unwrap_or(f64::NAN)
            )
        })
        .collect();
    if held.is_empty() {
        println!("holds           none");
    } else {
        println!("holds           {}", held.join("   "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_types::samples::{Header, command_trigger};

    fn command(stamp_ns: i64, hold: u8) -> PlannerCommand {
        PlannerCommand {
            header: Header {
                stamp_ns,
                ..Header::default()
            },
            status: 2,
            hold_reason: hold,
            trigger: command_trigger::ESTIMATE,
            ..PlannerCommand::default()
        }
    }

    #[test]
    fn holds_are_counted_per_reason_with_their_runs_and_the_first_time() {
        let s = 1_000_000_000;
        let cmds = [
            command(s, hold_reason::NONE),
            command(2 * s, hold_reason::FENCE),
            command(3 * s, hold_reason::FENCE),
            command(4 * s, hold_reason::IMPLAUSIBLE),
            command(5 * s, hold_reason::FENCE),
            command(6 * s, hold_reason::NONE),
        ];
        let h = holds_of(&cmds);
        assert_eq!(
            h["fence"],
            HoldCount {
                commands: 3,
                episodes: 2,
                first_at_s: Some(2.0)
            }
        );
        assert_eq!(
            h["implausible"],
            HoldCount {
                commands: 1,
                episodes: 1,
                first_at_s: Some(4.0)
            }
        );
        // every reason is listed, zero when it never held
        assert_eq!(h.len(), hold_reason::ALL.len());
        assert_eq!(h["estop"], HoldCount::default());
    }
}
