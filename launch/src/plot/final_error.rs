//! The plot of a campaign without an analysis of its own: the final distance to the goal per
//! condition, as boxes.

use std::path::PathBuf;

use anyhow::Result;
use montecarlo::rows::Row;

use super::draw::{boxes, render};

/// The final distance to the goal per condition.
pub(super) fn final_error(rows: &[Row], out: &mut impl FnMut(&str) -> PathBuf) -> Result<()> {
    let items: Vec<(String, [f64; 7], f64)> = rows
        .iter()
        .map(|r| {
            (
                r.index.to_string(),
                r.stats.final_error_box,
                r.stats.final_error_mean,
            )
        })
        .collect();
    let stem = out("final-error");
    render!(&stem, (1000, 480), |root| {
        boxes(
            &root,
            "final distance to the goal per condition",
            "condition",
            "m",
            &items,
        )
    })?;
    Ok(())
}
