//! The paper's tables as bar charts: the APF planner against the graph optimum (Table I) and
//! the optimal against the straight path in simulation (Table II).

use std::path::PathBuf;

use anyhow::Result;
use montecarlo::analysis::select;
use montecarlo::campaign::Campaign;
use montecarlo::rows::Row;

use super::draw::{GM_COLOUR, TM_COLOUR, bar_figure, labels, rmse_bars};

/// Table I: the worst-case position std and the path cost of the graph optimum and of the
/// APF planner, per condition.
pub(super) fn optimality(rows: &[Row], out: &mut impl FnMut(&str) -> PathBuf) -> Result<()> {
    let mut groups = Vec::new();
    let (mut gx, mut ax, mut gc, mut ac) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for r in rows {
        groups.push(r.labels.join(" / "));
        let x = r.reference;
        gx.push(x.map_or(f64::NAN, |x| x.px.max(x.py)));
        ax.push(r.stats.max_std_x.max(r.stats.max_std_y));
        gc.push(x.map_or(f64::NAN, |x| x.cost));
        ac.push(r.stats.path_cost);
    }
    let series = |graph: Vec<f64>, apf: Vec<f64>| {
        vec![
            ("graph optimum".to_string(), graph, GM_COLOUR),
            ("APF (mean of runs)".to_string(), apf, TM_COLOUR),
        ]
    };
    bar_figure(
        &out("table1-optimality"),
        (1200, 480),
        &groups,
        &[
            (
                "Table I: worst-case position std",
                "max(σx, σy) [m]",
                series(gx, ax),
            ),
            ("path cost ∫ Tr Ξ ds", "cost [m³]", series(gc, ac)),
        ],
    )?;
    Ok(())
}

/// Table II in simulation: the position RMSE of the optimal and the non-optimal path, per
/// speed and target.
pub(super) fn experiment(
    c: &Campaign,
    rows: &[Row],
    out: &mut impl FnMut(&str) -> PathBuf,
) -> Result<()> {
    let mut groups = Vec::new();
    let (mut o, mut n) = (Vec::new(), Vec::new());
    for speed in labels(c, "speed") {
        for target in labels(c, "target") {
            groups.push(format!("{speed} m/s, {target}"));
            let g = |p: &str| {
                select(
                    c,
                    rows,
                    &[("speed", &speed), ("path", p), ("target", &target)],
                )
                .first()
                .map_or(f64::NAN, |r| r.stats.rmse_xy)
            };
            o.push(g("optimal"));
            n.push(g("non-optimal"));
        }
    }
    let stem = out("table2-experiment");
    let title = "Table II in simulation: position RMSE";
    let series = [("optimal (TM)", o), ("non-optimal (straight)", n)];
    rmse_bars(&stem, (1000, 480), title, &groups, series)?;
    Ok(())
}
