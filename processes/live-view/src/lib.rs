//! The live view's pure parts: what it sends, decided from samples without a socket.
//!
//! The process (`processes/live-view-process`) is an imperative shell around these: it polls
//! the pipeline's topics, feeds a [`uwbnav_scene::SceneModel`], a [`HealthBoard`] and the
//! [`field`] of the planner, and hands what they return to [`fox`], the thin shell that turns
//! it into Foxglove's protobuf messages and logs them on the SDK's channels.
//!
//! - [`field`]: the planner's uncertainty potential Ṽ on a grid around the robot, from the
//!   planner's own pure function ([`apf_planner::PlannerParams::v_tilde`]), so that the
//!   picture is the potential the planner descends, not a copy of it.
//! - [`HealthBoard`]: the pipeline's health as one JSON document: every process's last
//!   [`Health`] sample (deadline misses, rejections, losses, cycle overruns), the holds of
//!   the planner's commands, the latency percentiles of the last commands (the one
//!   [`LatencyTracker`] the recorder's `sys/latency` and `uwbnav latency` use), and the live
//!   view's own account of what it dropped.
//! - [`estimate_json`]: an estimate with its standard deviations (from Γ), for plots.

use std::collections::{BTreeMap, VecDeque};

use serde::Serialize;
use serde_json::{Value, json};
use uwbnav_recording::channels::AnySample;
use uwbnav_recording::latency::{LatencyRecord, LatencyReport, LatencyTracker};
use uwbnav_types::samples::{Health, PlannerCommand, PoseEstimate, hold_reason, name_str};

pub mod fox;

/// The planner's uncertainty potential on a grid.
pub mod field {
    use apf_planner::PlannerParams;
    use nalgebra::Vector2;

    /// Side of the square shown around the robot, m.
    pub const SIDE: f64 = 12.0;
    /// Cells per side.
    pub const CELLS: u32 = 48;

    /// Ṽ sampled on a square grid: row 0 is the lowest y, column 0 the lowest x (the layout
    /// of `foxglove.Grid`).
    #[derive(Debug, Clone, PartialEq)]
    pub struct FieldGrid {
        /// The lower-left corner of cell (0, 0), m.
        pub origin: [f64; 2],
        /// Side of a cell, m.
        pub cell: f64,
        /// Cells per row.
        pub columns: u32,
        /// Rows.
        pub rows: u32,
        /// Ṽ at each cell's centre, row by row.
        pub values: Vec<f32>,
        /// log10 of Ṽ (GM and the exact trace span decades), row by row.
        pub log10: Vec<f32>,
    }

    /// Ṽ of `params` on a `side` m square of `cells` × `cells` around `(cx, cy)`.
    pub fn uncertainty_grid(
        params: &PlannerParams,
        cx: f64,
        cy: f64,
        side: f64,
        cells: u32,
    ) -> FieldGrid {
        let cell = side / f64::from(cells.max(1));
        let origin = [cx - 0.5 * side, cy - 0.5 * side];
        let n = (cells * cells) as usize;
        let (mut values, mut log10) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for row in 0..cells {
            for col in 0..cells {
                let p = Vector2::new(
                    origin[0] + (f64::from(col) + 0.5) * cell,
                    origin[1] + (f64::from(row) + 0.5) * cell,
                );
                let v = params.v_tilde(p).0;
                values.push(v as f32);
                log10.push(if v > 0.0 { v.log10() as f32 } else { f32::NAN });
            }
        }
        FieldGrid {
            origin,
            cell,
            columns: cells,
            rows: cells,
            values,
            log10,
        }
    }
}

/// How many latency records the percentiles of the health are over (the latest ones).
pub const LATENCY_WINDOW: usize = 1000;

/// What the live view itself lost, per cause: the pipeline never waits for it, so what it
/// cannot keep up with is dropped here, counted, and reported.
#[derive(Debug, Clone, Default, Serialize, PartialEq, Eq)]
pub struct Drops {
    /// Samples lost between the pipeline and the live view (gaps in `seq`: its iceoryx2
    /// queue overflowed while it was descheduled), per topic.
    pub inputs_lost: BTreeMap<String, u64>,
    /// Messages dropped because the server's side (encoding, the SDK's queues) had not taken
    /// the previous ones yet.
    pub handover_dropped: u64,
    /// Messages handed to the server.
    pub handed_over: u64,
}

impl Drops {
    /// Everything dropped.
    pub fn total(&self) -> u64 {
        self.inputs_lost.values().sum::<u64>() + self.handover_dropped
    }
}

/// The pipeline's health as the live view publishes it (see the module documentation).
#[derive(Debug, Default)]
pub struct HealthBoard {
    processes: BTreeMap<String, Health>,
    tracker: LatencyTracker,
    latency: VecDeque<LatencyRecord>,
    commands: u64,
    holds: u64,
    last_command: Option<PlannerCommand>,
    pipeline_ns: i64,
}

impl HealthBoard {
    /// Feed one sample (any topic).
    pub fn observe(&mut self, s: &AnySample) {
        self.pipeline_ns = self.pipeline_ns.max(s.header().stamp_ns);
        if let Some(r) = self.tracker.observe(s) {
            if self.latency.len() == LATENCY_WINDOW {
                self.latency.pop_front();
            }
            self.latency.push_back(r);
        }
        match s {
            AnySample::Health(h) => {
                self.processes.insert(name_str(&h.process), *h);
            }
            AnySample::Command(c) => {
                self.commands += 1;
                if c.hold_reason != hold_reason::NONE {
                    self.holds += 1;
                }
                self.last_command = Some(*c);
            }
            _ => {}
        }
    }

    /// The latest latency record, if any.
    pub fn last_latency(&self) -> Option<&LatencyRecord> {
        self.latency.back()
    }

    /// The health document.
    pub fn json(&self, drops: &Drops, clients: usize) -> Value {
        let mut misses = 0u64;
        let mut overruns = 0u64;
        let mut processes = serde_json::Map::new();
        for (name, h) in &self.processes {
            let mut streams = serde_json::Map::new();
            for s in &h.streams[..(h.n_streams as usize).min(h.streams.len())] {
                misses += s.missed_deadlines;
                streams.insert(
                    name_str(&s.name),
                    json!({
                        "received": s.received,
                        "missed_deadlines": s.missed_deadlines,
                        "rejected": s.rejected,
                        "lost": s.lost,
                    }),
                );
            }
            overruns += h.cycle_overruns;
            processes.insert(
                name.clone(),
                json!({
                    "pid": h.pid,
                    "state": state_name(h.state),
                    "cycles": h.cycles,
                    "cycle_overruns": h.cycle_overruns,
                    "streams": streams,
                }),
            );
        }
        let records: Vec<LatencyRecord> = self.latency.iter().copied().collect();
        let latency = LatencyReport::from_records(&records);
        json!({
            "pipeline_time_s": self.pipeline_ns as f64 * 1e-9,
            "deadline_misses": misses,
            "cycle_overruns": overruns,
            "commands": self.commands,
            "holds": self.holds,
            "last_command": self.last_command.map(|c| json!({
                "status": status_name(c.status),
                "hold_reason": hold_name(c.hold_reason),
                "v": c.v,
                "omega": c.omega,
                "step": c.step,
            })),
            "latency_us": latency,
            "latency_window": records.len(),
            "processes": processes,
            "live_view": {
                "inputs_lost": drops.inputs_lost,
                "handover_dropped": drops.handover_dropped,
                "handed_over": drops.handed_over,
                "dropped": drops.total(),
                "clients": clients,
            },
        })
    }
}

/// An estimate as JSON, with the standard deviations of Γ: `std_x`, `std_y`, the position's
/// `std_position = sqrt(Γxx + Γyy)` (m) and `std_theta` (rad).
pub fn estimate_json(e: &PoseEstimate) -> Value {
    let sd = |v: f64| if v > 0.0 { v.sqrt() } else { 0.0 };
    json!({
        "stamp_s": e.header.stamp_ns as f64 * 1e-9,
        "seq": e.header.seq,
        "x": e.x,
        "y": e.y,
        "theta": e.theta,
        "std_x": sd(e.cov[0]),
        "std_y": sd(e.cov[4]),
        "std_position": sd(e.cov[0] + e.cov[4]),
        "std_theta": sd(e.cov[8]),
        "flags": e.flags,
        "ranges_used": e.ranges_used,
        "ranges_rejected": e.ranges_rejected,
    })
}

/// A latency record as JSON, µs.
pub fn latency_json(r: &LatencyRecord) -> Value {
    let us = |ns: u64| ns as f64 * 1e-3;
    json!({
        "command_seq": r.command_seq,
        "e2e_us": us(r.e2e_ns),
        "acquisition_to_range_us": us(r.acquisition_to_range_ns),
        "range_to_estimate_us": us(r.range_to_estimate_ns),
        "estimate_to_command_us": us(r.estimate_to_command_ns),
    })
}

fn state_name(s: u32) -> &'static str {
    use uwbnav_types::samples::health_state::*;
    match s {
        READY => "ready",
        RUNNING => "running",
        EXITING => "exiting",
        DEGRADED => "degraded",
        _ => "starting",
    }
}

fn status_name(s: u8) -> &'static str {
    match s {
        0 => "moving",
        1 => "probing",
        2 => "holding",
        3 => "reached",
        4 => "step-limit",
        _ => "unknown",
    }
}

/// The one naming of the reasons (`fence`, `implausible`, ...), as the summaries print them.
fn hold_name(h: u8) -> &'static str {
    hold_reason::name(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_scene::testing::{command, estimate, launch_file};
    use uwbnav_types::samples::{Header, MAX_STREAMS, StreamHealth, fixed_name};

    #[test]
    fn the_field_is_the_planners_potential_on_a_centred_grid() {
        let prm = apf_planner::PlannerParams::from_config(&launch_file());
        let g = field::uncertainty_grid(&prm, 5.0, 5.0, 4.0, 8);
        assert_eq!((g.columns, g.rows, g.values.len()), (8, 8, 64));
        assert_eq!(g.origin, [3.0, 3.0]);
        assert_eq!(g.cell, 0.5);
        // cell (row 2, column 5) is centred at (3 + 5.75 - ..): x = 3 + 5.5 * 0.5, y = 3 + 2.5 * 0.5
        let v = prm.v_tilde(nalgebra::Vector2::new(5.75, 4.25)).0;
        assert_eq!(g.values[2 * 8 + 5], v as f32);
        assert!((g.log10[2 * 8 + 5] - v.log10() as f32).abs() < 1e-6);
    }

    #[test]
    fn health_counts_misses_holds_and_drops() {
        let mut b = HealthBoard::default();
        let mut streams = [StreamHealth::default(); MAX_STREAMS];
        streams[0] = StreamHealth {
            name: fixed_name("uwb/range"),
            received: 10,
            missed_deadlines: 2,
            rejected: 1,
            lost: 0,
        };
        b.observe(&AnySample::Health(Health {
            header: Header::default(),
            process: fixed_name("obf-estimator"),
            pid: 7,
            n_streams: 1,
            streams,
            cycle_overruns: 3,
            cycles: 100,
            state: 2,
            reserved: 0,
        }));
        let cmd = |hold: u8| command(Header::default(), hold, 0);
        b.observe(&AnySample::Command(cmd(hold_reason::NONE)));
        b.observe(&AnySample::Command(cmd(hold_reason::DEGRADED)));
        let mut drops = Drops::default();
        drops.inputs_lost.insert("sim/truth".into(), 4);
        drops.handover_dropped = 5;
        let j = b.json(&drops, 1);
        assert_eq!(j["deadline_misses"], 2);
        assert_eq!(j["cycle_overruns"], 3);
        assert_eq!(j["holds"], 1);
        assert_eq!(j["commands"], 2);
        assert_eq!(j["last_command"]["hold_reason"], "degraded");
        b.observe(&AnySample::Command(cmd(hold_reason::FENCE)));
        assert_eq!(b.json(&drops, 1)["last_command"]["hold_reason"], "fence");
        b.observe(&AnySample::Command(cmd(hold_reason::IMPLAUSIBLE)));
        assert_eq!(
            b.json(&drops, 1)["last_command"]["hold_reason"],
            "implausible"
        );
        assert_eq!(j["processes"]["obf-estimator"]["state"], "running");
        assert_eq!(j["live_view"]["dropped"], 9);
        assert_eq!(j["live_view"]["clients"], 1);
    }

    #[test]
    fn the_estimate_carries_its_standard_deviations() {
        let mut cov = [0.0; 9];
        cov[0] = 0.09;
        cov[4] = 0.16;
        cov[8] = 0.01;
        let e = estimate(1.0, 2.0, cov);
        let j = estimate_json(&e);
        let f = |k: &str| j[k].as_f64().expect(k);
        assert!((f("std_x") - 0.3).abs() < 1e-12);
        assert!((f("std_y") - 0.4).abs() < 1e-12);
        assert!((f("std_position") - 0.5).abs() < 1e-12);
        assert!((f("std_theta") - 0.1).abs() < 1e-12);
    }
}
