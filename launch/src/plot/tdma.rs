//! The TDMA sweep campaign: the position RMSE with the ranges of a sweep aligned to its epoch
//! against the paper's stacking of them, per speed.

use std::path::PathBuf;

use anyhow::Result;
use montecarlo::campaign::Campaign;
use montecarlo::rows::Row;

use super::draw::rmse_bars;

/// The position RMSE aligned and stacked, per speed.
pub(super) fn tdma_alignment(
    c: &Campaign,
    rows: &[Row],
    out: &mut impl FnMut(&str) -> PathBuf,
) -> Result<()> {
    let pairs = montecarlo::analysis::tdma_pairs(c, rows);
    let groups: Vec<String> = pairs.iter().map(|(s, _, _)| format!("{s} m/s")).collect();
    let on: Vec<f64> = pairs.iter().map(|p| p.1).collect();
    let off: Vec<f64> = pairs.iter().map(|p| p.2).collect();
    let stem = out("tdma-alignment");
    let series = [
        ("aligned to the epoch", on),
        ("stacked (paper's baseline)", off),
    ];
    rmse_bars(
        &stem,
        (800, 480),
        "TDMA sweep: position RMSE",
        &groups,
        series,
    )?;
    Ok(())
}
