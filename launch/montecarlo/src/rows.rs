//! The rows of `conditions.csv` and `runs.csv`: what a shard writes and what `merge` reads
//! back. Everything the summary and the plots show is computed from these rows, so a merged
//! campaign and an unsharded one report the same.

use crate::campaign::Axis;
use crate::engine::ConditionResult;
use crate::graph::ReferenceFigures;
use crate::stats::{self, CONDITION_COLUMNS, ConditionStats};

/// One row of `conditions.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Condition index.
    pub index: usize,
    /// One label per axis.
    pub labels: Vec<String>,
    /// Statistics.
    pub stats: ConditionStats,
    /// The optimal reference, if any.
    pub reference: Option<ReferenceFigures>,
}

impl Row {
    /// The row of a condition's result.
    pub fn from_result(r: &ConditionResult, labels: &[String]) -> Self {
        Self {
            index: r.index,
            labels: labels.to_vec(),
            stats: r.stats,
            reference: r.reference.as_ref().map(|x| x.figures),
        }
    }
}

const REF_COLUMNS: &str =
    "ref_cost,ref_cost_bellman_ford,ref_px_m,ref_py_m,ref_ptheta_rad,ref_length_m,ref_via_apf";

/// Header of `conditions.csv`.
pub fn conditions_header(axes: &[Axis]) -> String {
    let mut h = vec!["condition".to_string()];
    h.extend(axes.iter().map(|a| a.name.clone()));
    h.extend(CONDITION_COLUMNS.iter().map(|c| c.to_string()));
    h.push(REF_COLUMNS.to_string());
    h.join(",")
}

/// One line of `conditions.csv`.
pub fn condition_line(r: &Row) -> String {
    let mut f = vec![r.index.to_string()];
    f.extend(r.labels.iter().cloned());
    f.extend(r.stats.values().iter().map(|v| v.to_string()));
    match &r.reference {
        Some(x) => f.push(format!(
            "{},{},{},{},{},{},{}",
            x.cost, x.cost_bellman_ford, x.px, x.py, x.ptheta, x.length, x.via_apf as u8
        )),
        None => f.push(",,,,,,".to_string()),
    }
    f.join(",")
}

/// Parse a line of `conditions.csv` with `n_axes` label columns.
pub fn parse_condition_line(line: &str, n_axes: usize) -> Result<Row, String> {
    let f: Vec<&str> = line.split(',').collect();
    let want = 1 + n_axes + CONDITION_COLUMNS.len() + 7;
    if f.len() != want {
        return Err(format!("expected {want} fields, found {}", f.len()));
    }
    let index = f[0]
        .parse()
        .map_err(|_| format!("bad condition index `{}`", f[0]))?;
    let labels = f[1..=n_axes].iter().map(|s| s.to_string()).collect();
    let num = |s: &str| -> Result<f64, String> {
        s.parse::<f64>().map_err(|_| format!("bad number `{s}`"))
    };
    let vals: Vec<f64> = f[1 + n_axes..1 + n_axes + CONDITION_COLUMNS.len()]
        .iter()
        .map(|s| num(s))
        .collect::<Result<_, _>>()?;
    let stats = ConditionStats::from_values(&vals).ok_or("bad statistics")?;
    let rf = &f[1 + n_axes + CONDITION_COLUMNS.len()..];
    let reference = if rf.iter().all(|s| s.is_empty()) {
        None
    } else {
        Some(ReferenceFigures {
            cost: num(rf[0])?,
            cost_bellman_ford: num(rf[1])?,
            px: num(rf[2])?,
            py: num(rf[3])?,
            ptheta: num(rf[4])?,
            length: num(rf[5])?,
            via_apf: rf[6] == "1",
        })
    };
    Ok(Row {
        index,
        labels,
        stats,
        reference,
    })
}

/// Header of `runs.csv`.
pub fn runs_header() -> String {
    format!("condition,run,{}", stats::RUN_COLUMNS)
}

/// The `runs.csv` lines of a condition.
pub fn run_lines(r: &ConditionResult) -> impl Iterator<Item = String> + '_ {
    r.runs
        .iter()
        .enumerate()
        .map(move |(i, x)| format!("{},{},{}", r.index, i, stats::run_row(x)))
}
