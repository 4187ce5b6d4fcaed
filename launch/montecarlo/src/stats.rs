//! Statistics of a condition's runs, reduced in run order (so they do not depend on which
//! thread ran what), and the CSV form of runs and conditions.
//!
//! Numbers are written with Rust's shortest round-trip formatting, so reading a CSV back
//! gives the very same `f64` values: `merge` recomputes `summary.json` from the rows and gets
//! what the unsharded run computed.

use crate::run::RunResult;

/// Statistics over the runs of one condition.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConditionStats {
    /// Runs.
    pub runs: u32,
    /// Fraction of runs that reached the goal.
    pub reached: f64,
    /// Mean planner steps.
    pub steps_mean: f64,
    /// Mean final distance from the goal, m.
    pub final_error_mean: f64,
    /// Sample variance of the final distance, m².
    pub final_error_var: f64,
    /// Box-plot figures of the final distance: min, lower whisker, q1, median, q3, upper
    /// whisker, max (whiskers: the most extreme runs within 1.5 IQR of the box).
    pub final_error_box: [f64; 7],
    /// Position RMSE over all steps of all runs, `sqrt(mean(rmse²))`, m.
    pub rmse_xy: f64,
    /// Heading RMSE likewise, over the runs with a known heading, rad.
    pub rmse_theta: f64,
    /// Mean final `sqrt(Tr Ξ)`, m.
    pub final_std_xy: f64,
    /// Mean final `σθ`, rad (runs with a known heading).
    pub final_std_theta: f64,
    /// Mean over runs of the largest `sqrt(Tr Ξ)`, m.
    pub max_std_xy: f64,
    /// Mean over runs of the largest `σx`, m.
    pub max_std_x: f64,
    /// Mean over runs of the largest `σy`, m.
    pub max_std_y: f64,
    /// Mean over runs of the largest `σθ`, rad.
    pub max_std_theta: f64,
    /// Mean path length, m.
    pub path_length: f64,
    /// Mean reference cost of the path (NaN without a reference).
    pub path_cost: f64,
    /// Smallest reference cost of a run's path.
    pub path_cost_min: f64,
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0u64);
    for x in xs {
        if x.is_finite() {
            s += x;
            n += 1;
        }
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Linear-interpolation quantile (the "type 7" of R and NumPy's default) of sorted data.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Box-plot figures of `xs` (finite values only).
pub fn box_figures(xs: &[f64]) -> [f64; 7] {
    let mut v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return [f64::NAN; 7];
    }
    v.sort_by(f64::total_cmp);
    let (q1, med, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
    let iqr = q3 - q1;
    let lo = v
        .iter()
        .copied()
        .find(|x| *x >= q1 - 1.5 * iqr)
        .unwrap_or(v[0]);
    let hi = v
        .iter()
        .rev()
        .copied()
        .find(|x| *x <= q3 + 1.5 * iqr)
        .unwrap_or(v[v.len() - 1]);
    [v[0], lo, q1, med, q3, hi, v[v.len() - 1]]
}

/// Reduce a condition's runs, in order.
pub fn reduce(runs: &[RunResult]) -> ConditionStats {
    let n = runs.len();
    let fe_mean = mean(runs.iter().map(|r| r.final_error));
    let fe_var = if n > 1 {
        let (mut s, mut k) = (0.0, 0u64);
        for r in runs.iter().filter(|r| r.final_error.is_finite()) {
            s += (r.final_error - fe_mean).powi(2);
            k += 1;
        }
        if k > 1 { s / (k - 1) as f64 } else { 0.0 }
    } else {
        0.0
    };
    let fe: Vec<f64> = runs.iter().map(|r| r.final_error).collect();
    ConditionStats {
        runs: n as u32,
        reached: if n == 0 {
            f64::NAN
        } else {
            runs.iter().filter(|r| r.reached).count() as f64 / n as f64
        },
        steps_mean: mean(runs.iter().map(|r| r.steps as f64)),
        final_error_mean: fe_mean,
        final_error_var: fe_var,
        final_error_box: box_figures(&fe),
        rmse_xy: mean(runs.iter().map(|r| r.rmse_xy * r.rmse_xy)).sqrt(),
        rmse_theta: mean(runs.iter().map(|r| r.rmse_theta * r.rmse_theta)).sqrt(),
        final_std_xy: mean(runs.iter().map(|r| r.final_std_xy)),
        final_std_theta: mean(runs.iter().map(|r| r.final_std_theta)),
        max_std_xy: mean(runs.iter().map(|r| r.max_std_xy)),
        max_std_x: mean(runs.iter().map(|r| r.max_std_x)),
        max_std_y: mean(runs.iter().map(|r| r.max_std_y)),
        max_std_theta: mean(runs.iter().map(|r| r.max_std_theta)),
        path_length: mean(runs.iter().map(|r| r.path_length)),
        path_cost: mean(runs.iter().map(|r| r.path_cost)),
        path_cost_min: runs
            .iter()
            .map(|r| r.path_cost)
            .filter(|c| c.is_finite())
            .fold(f64::NAN, f64::min),
    }
}

/// Columns of `runs.csv` after `condition,run`.
pub const RUN_COLUMNS: &str = "reached,steps,final_error_m,rmse_xy_m,rmse_theta_rad,\
max_std_xy_m,max_std_x_m,max_std_y_m,max_std_theta_rad,final_std_xy_m,final_std_theta_rad,\
path_length_m,path_cost";

/// One `runs.csv` row (without the condition and run columns).
pub fn run_row(r: &RunResult) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{},{}",
        r.reached as u8,
        r.steps,
        r.final_error,
        r.rmse_xy,
        r.rmse_theta,
        r.max_std_xy,
        r.max_std_x,
        r.max_std_y,
        r.max_std_theta,
        r.final_std_xy,
        r.final_std_theta,
        r.path_length,
        r.path_cost
    )
}

/// Columns of `conditions.csv` after `condition` and the axis labels.
pub const CONDITION_COLUMNS: &[&str] = &[
    "runs",
    "reached",
    "steps_mean",
    "final_error_mean_m",
    "final_error_var_m2",
    "final_error_min_m",
    "final_error_whisker_lo_m",
    "final_error_q1_m",
    "final_error_median_m",
    "final_error_q3_m",
    "final_error_whisker_hi_m",
    "final_error_max_m",
    "rmse_xy_m",
    "rmse_theta_rad",
    "final_std_xy_m",
    "final_std_theta_rad",
    "max_std_xy_m",
    "max_std_x_m",
    "max_std_y_m",
    "max_std_theta_rad",
    "path_length_m",
    "path_cost",
    "path_cost_min",
];

impl ConditionStats {
    /// The values in [`CONDITION_COLUMNS`] order.
    pub fn values(&self) -> Vec<f64> {
        let b = &self.final_error_box;
        vec![
            self.runs as f64,
            self.reached,
            self.steps_mean,
            self.final_error_mean,
            self.final_error_var,
            b[0],
            b[1],
            b[2],
            b[3],
            b[4],
            b[5],
            b[6],
            self.rmse_xy,
            self.rmse_theta,
            self.final_std_xy,
            self.final_std_theta,
            self.max_std_xy,
            self.max_std_x,
            self.max_std_y,
            self.max_std_theta,
            self.path_length,
            self.path_cost,
            self.path_cost_min,
        ]
    }

    /// The inverse of [`ConditionStats::values`].
    pub fn from_values(v: &[f64]) -> Option<Self> {
        if v.len() != CONDITION_COLUMNS.len() {
            return None;
        }
        Some(Self {
            runs: v[0] as u32,
            reached: v[1],
            steps_mean: v[2],
            final_error_mean: v[3],
            final_error_var: v[4],
            final_error_box: [v[5], v[6], v[7], v[8], v[9], v[10], v[11]],
            rmse_xy: v[12],
            rmse_theta: v[13],
            final_std_xy: v[14],
            final_std_theta: v[15],
            max_std_xy: v[16],
            max_std_x: v[17],
            max_std_y: v[18],
            max_std_theta: v[19],
            path_length: v[20],
            path_cost: v[21],
            path_cost_min: v[22],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_box() {
        let v = [1.0, 2.0, 3.0, 4.0, 100.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.25), 2.0);
        let b = box_figures(&v);
        assert_eq!(b[0], 1.0);
        assert_eq!(b[5], 4.0, "100 is an outlier beyond 1.5 IQR");
        assert_eq!(b[6], 100.0);
    }

    #[test]
    fn values_round_trip_through_text() {
        let runs: Vec<RunResult> = (0..7)
            .map(|i| RunResult {
                final_error: 0.1 * i as f64 + 1e-17,
                rmse_xy: 0.3 / (i + 1) as f64,
                rmse_theta: f64::NAN,
                path_cost: f64::NAN,
                ..Default::default()
            })
            .collect();
        let s = reduce(&runs);
        let text: Vec<String> = s.values().iter().map(|v| v.to_string()).collect();
        let back: Vec<f64> = text.iter().map(|t| t.parse().unwrap()).collect();
        let s2 = ConditionStats::from_values(&back).unwrap();
        assert_eq!(
            format!("{:?}", s.values()),
            format!("{:?}", s2.values()),
            "exact round trip"
        );
        assert!((s.final_error_var - 0.04666666666666667).abs() < 1e-12);
    }
}
