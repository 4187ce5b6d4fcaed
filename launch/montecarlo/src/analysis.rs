//! What a campaign's rows say about the paper's claims: `summary.json` states each claim,
//! our figure and whether it holds, and the tables (`table.csv`) have the paper's columns.
//!
//! Every function here reads only the rows of `conditions.csv` (and the campaign), so a
//! merged sharded campaign reports exactly what the unsharded one does.

use serde::Serialize;

use crate::campaign::{Analysis, Campaign};
use crate::rows::Row;
use crate::stats::ConditionStats as Stats;

/// One claim of the paper and what we found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    /// Where in the paper.
    pub source: String,
    /// The paper's statement.
    pub paper: String,
    /// Our figure, in words and numbers.
    pub ours: String,
    /// Whether our reproduction agrees.
    pub holds: bool,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Campaign name.
    pub campaign: String,
    /// What it reproduces.
    pub description: String,
    /// The paper's claim as the campaign file states it.
    pub paper_claim: String,
    /// Analysis.
    pub analysis: String,
    /// Seed.
    pub seed: u64,
    /// Runs per condition.
    pub runs_per_condition: u32,
    /// Conditions.
    pub conditions: usize,
    /// Trajectories simulated.
    pub trajectories: u64,
    /// Each claim checked.
    pub claims: Vec<Claim>,
    /// Every claim holds.
    pub all_hold: bool,
}

/// Rows whose labels match every `(axis name, label)` given.
pub fn select<'a>(c: &Campaign, rows: &'a [Row], want: &[(&str, &str)]) -> Vec<&'a Row> {
    let idx: Vec<(usize, &str)> = want
        .iter()
        .filter_map(|(a, l)| c.axis(a).map(|i| (i, *l)))
        .collect();
    rows.iter()
        .filter(|r| idx.iter().all(|(i, l)| r.labels[*i] == *l))
        .collect()
}

fn labels(c: &Campaign, axis: &str) -> Vec<String> {
    c.axis(axis)
        .map(|i| c.axes[i].levels.iter().map(|l| l.label.clone()).collect())
        .unwrap_or_default()
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or(f64::NAN)
}

/// The summary of a campaign's rows.
pub fn summarize(c: &Campaign, rows: &[Row], runs: u32, seed: u64) -> Summary {
    let claims = match c.spec.analysis {
        Analysis::TmVsGm => tm_vs_gm(c, rows),
        Analysis::AlphaExp => alpha_exp(c, rows),
        Analysis::AlphaInfo => alpha_info(c, rows),
        Analysis::Optimality => optimality(c, rows),
        Analysis::Experiment => experiment(c, rows),
        Analysis::TdmaAlignment => tdma_alignment(c, rows),
        Analysis::None => Vec::new(),
    };
    Summary {
        campaign: c.spec.name.clone(),
        description: c.spec.description.clone(),
        paper_claim: c.spec.claim.clone(),
        analysis: c.spec.analysis.name().to_string(),
        seed,
        runs_per_condition: runs,
        conditions: rows.len(),
        trajectories: rows.iter().map(|r| r.stats.runs as u64).sum(),
        all_hold: !claims.is_empty() && claims.iter().all(|c| c.holds),
        claims,
    }
}

fn tm_vs_gm(c: &Campaign, rows: &[Row]) -> Vec<Claim> {
    let noise = labels(c, "noise");
    let pair = |n: &str| {
        let tm = select(c, rows, &[("noise", n), ("potential", "tm")]);
        let gm = select(c, rows, &[("noise", n), ("potential", "gm")]);
        match (tm.first(), gm.first()) {
            (Some(t), Some(g)) => Some((t.stats, g.stats)),
            _ => None,
        }
    };
    let mut out = Vec::new();
    let (Some(lo), Some(hi)) = (noise.first(), noise.last()) else {
        return out;
    };
    let (Some((t0, g0)), Some((t1, g1))) = (pair(lo), pair(hi)) else {
        return out;
    };
    // "TM (or GM) has the lower `rmse`": at the lowest noise, and in how many noise conditions
    let lower = |source: &str, paper: &str, tm_lower: bool, unit: &str, rmse: fn(&Stats) -> f64| {
        let winner = if tm_lower { "TM" } else { "GM" };
        let lower_is = |t: &Stats, g: &Stats| {
            if tm_lower {
                rmse(t) < rmse(g)
            } else {
                rmse(g) < rmse(t)
            }
        };
        let wins = noise
            .iter()
            .filter_map(|n| pair(n))
            .filter(|(t, g)| lower_is(t, g))
            .count();
        Claim {
            source: source.into(),
            paper: paper.into(),
            ours: format!(
                "lowest noise `{lo}`: TM {:.4} {unit}, GM {:.4} {unit}; {winner} lower in {wins} \
                 of {} noise conditions",
                rmse(&t0),
                rmse(&g0),
                noise.len()
            ),
            holds: lower_is(&t0, &g0),
        }
    };
    out.push(lower(
        "Section IV-A, Fig. 5-a",
        "TM has the lower position RMSE (GM a larger positioning RMS error)",
        true,
        "m",
        |s| s.rmse_xy,
    ));
    out.push(lower(
        "Section IV-A, Fig. 5-b",
        "GM yields the lower orientation RMSE",
        false,
        "rad",
        |s| s.rmse_theta,
    ));
    let rel = |a: f64, b: f64| (a - b).abs() / (0.5 * (a + b));
    let (d0, d1) = (rel(t0.rmse_xy, g0.rmse_xy), rel(t1.rmse_xy, g1.rmse_xy));
    out.push(Claim {
        source: "Section IV-A".into(),
        paper: "as the uncertainties grow, the difference between TM and GM becomes minor".into(),
        ours: format!(
            "relative difference of position RMSE: {:.1} % at `{lo}`, {:.1} % at `{hi}`",
            100.0 * d0,
            100.0 * d1
        ),
        holds: d1 < d0,
    });
    out
}

fn alpha_exp(c: &Campaign, rows: &[Row]) -> Vec<Claim> {
    let mut out = Vec::new();
    let pi = c.axis("phi").unwrap_or(0);
    let ti = c.axis("tau").unwrap_or(0);
    for layout in labels(c, "layout") {
        for target in labels(c, "target") {
            let cells = select(c, rows, &[("layout", &layout), ("target", &target)]);
            if cells.is_empty() {
                continue;
            }
            let region: Vec<&&Row> = cells
                .iter()
                .filter(|r| num(&r.labels[pi]) >= 0.1 - 1e-9 && num(&r.labels[ti]) >= 0.15 - 1e-9)
                .collect();
            let rms = |r: &Row| (r.stats.final_error_mean.powi(2) + r.stats.final_error_var).sqrt();
            let ok = region.iter().filter(|r| rms(r) <= 1.0).count();
            let worst = region.iter().map(|r| rms(r)).fold(0.0f64, f64::max);
            let outside: Vec<&&Row> = cells
                .iter()
                .filter(|r| num(&r.labels[ti]) < 0.1 - 1e-9 && num(&r.labels[pi]) < 0.1 - 1e-9)
                .collect();
            let out_mean = outside
                .iter()
                .map(|r| r.stats.final_error_mean)
                .sum::<f64>()
                / outside.len().max(1) as f64;
            let frac = ok as f64 / region.len().max(1) as f64;
            out.push(Claim {
                source: "Section IV-B, Figs. 7-8".into(),
                paper: format!(
                    "layout {layout}, target {target}: with φ ≥ 0.1 and τ ≥ 0.15 the destination \
                     is reached with a standard uncertainty of about 1 m"
                ),
                ours: format!(
                    "{ok} of {} grid points with φ ≥ 0.1, τ ≥ 0.15 end within 1 m RMS of the \
                     target (worst {worst:.2} m); with φ, τ < 0.1 the mean final distance is \
                     {out_mean:.2} m",
                    region.len()
                ),
                holds: !region.is_empty() && frac >= 0.95,
            });
        }
    }
    out
}

fn alpha_info(c: &Campaign, rows: &[Row]) -> Vec<Claim> {
    let mut out = Vec::new();
    let zi = c.axis("zeta").unwrap_or(0);
    let zetas = labels(c, "zeta");
    // Fig. 10 is read at one noise level, the medium one of Figs. 7-9: the text turns to "the
    // medium and high sensor uncertainty conditions" only for Fig. 11. So the claim is judged
    // at medium noise (every condition when the campaign has no noise axis); the high-noise
    // figures are reported beside it.
    let ni = c.axis("noise");
    let at = |noise: Option<&str>| -> (usize, usize, f64) {
        let big: Vec<&Row> = rows
            .iter()
            .filter(|r| num(&r.labels[zi]) >= 0.05 - 1e-12)
            .filter(|r| match (ni, noise) {
                (Some(i), Some(n)) => r.labels[i] == n,
                _ => true,
            })
            .collect();
        let worst = big
            .iter()
            .map(|r| r.stats.final_error_mean)
            .fold(0.0f64, f64::max);
        let below = big
            .iter()
            .filter(|r| r.stats.final_error_mean < 1.0)
            .count();
        (below, big.len(), worst)
    };
    let judged = ni.map(|_| "medium");
    let (below, n, worst) = at(judged);
    let high = match ni {
        Some(_) if labels(c, "noise").iter().any(|l| l == "high") => {
            let (b, n, w) = at(Some("high"));
            format!(" (high noise, not judged: {b} of {n} below 1 m, the worst {w:.2} m)")
        }
        _ => String::new(),
    };
    out.push(Claim {
        source: "Section IV-B, Fig. 10".into(),
        paper: "with eq. (28), ζ ≥ 0.05 gives an average target error below 1 m (read at the \
                medium noise of Figs. 7-9)"
            .into(),
        ours: format!(
            "{below} of {n} conditions with ζ ≥ 0.05 ({}) have a mean target error below 1 m; \
             the worst is {worst:.2} m{high}",
            if judged.is_some() {
                "layouts × targets, medium noise"
            } else {
                "layouts × targets"
            }
        ),
        holds: n > 0 && below == n,
    });
    let (Some(z0), Some(z1)) = (zetas.first(), zetas.last()) else {
        return out;
    };
    let mut gains = Vec::new();
    for layout in labels(c, "layout") {
        for target in labels(c, "target") {
            let g = |noise: &str| {
                let a = select(
                    c,
                    rows,
                    &[
                        ("layout", &layout),
                        ("target", &target),
                        ("noise", noise),
                        ("zeta", z0),
                    ],
                );
                let b = select(
                    c,
                    rows,
                    &[
                        ("layout", &layout),
                        ("target", &target),
                        ("noise", noise),
                        ("zeta", z1),
                    ],
                );
                match (a.first(), b.first()) {
                    (Some(a), Some(b)) => a.stats.max_std_xy - b.stats.max_std_xy,
                    _ => f64::NAN,
                }
            };
            gains.push((layout.clone(), target.clone(), g("medium"), g("high")));
        }
    }
    let more = gains.iter().filter(|(_, _, m, h)| h > m).count();
    out.push(Claim {
        source: "Section IV-B, Fig. 11".into(),
        paper: "the benefit of increasing ζ is more evident with high uncertainties".into(),
        ours: format!(
            "reduction of the worst position std along the path from ζ = {z0} to ζ = {z1}: {}; \
             larger at high noise in {more} of {}",
            gains
                .iter()
                .map(|(l, t, m, h)| format!("{l}/{t}: medium {m:.3} m, high {h:.3} m"))
                .collect::<Vec<_>>()
                .join("; "),
            gains.len()
        ),
        holds: !gains.is_empty() && more == gains.len(),
    });
    out
}

fn optimality(_c: &Campaign, rows: &[Row]) -> Vec<Claim> {
    let mut out = Vec::new();
    let with_ref: Vec<&Row> = rows.iter().filter(|r| r.reference.is_some()).collect();
    let never_worse = with_ref.iter().all(|r| {
        r.reference
            .is_some_and(|x| x.cost <= r.stats.path_cost_min || r.stats.path_cost_min.is_nan())
    });
    let agree = with_ref.iter().all(|r| {
        r.reference
            .is_some_and(|x| (x.cost - x.cost_bellman_ford).abs() <= 1e-9 * x.cost.abs())
    });
    let detail = |f: &dyn Fn(&Row) -> String| {
        with_ref
            .iter()
            .map(|r| format!("{}: {}", r.labels.join("/"), f(r)))
            .collect::<Vec<_>>()
            .join("; ")
    };
    out.push(Claim {
        source: "Section IV-C, Table I".into(),
        paper: "the graph-based solution is optimal: no APF run does better on the graph's cost"
            .into(),
        ours: format!(
            "optimal cost ∫TrΞ ds vs the best and the mean APF run: {}",
            detail(&|r| {
                let x = r.reference.map_or(f64::NAN, |x| x.cost);
                format!(
                    "{x:.4} vs {:.4} / {:.4} m³",
                    r.stats.path_cost_min, r.stats.path_cost
                )
            })
        ),
        holds: !with_ref.is_empty() && never_worse,
    });
    out.push(Claim {
        source: "Section IV-C (non-negative edge weights)".into(),
        paper: "Bellman-Ford and Dijkstra give the same optimum (non-negative weights)".into(),
        ours: detail(&|r| {
            let x = r
                .reference
                .map_or((f64::NAN, f64::NAN), |x| (x.cost, x.cost_bellman_ford));
            format!("{:.6} vs {:.6}", x.0, x.1)
        }),
        holds: !with_ref.is_empty() && agree,
    });
    let ratio = |r: &Row| {
        r.reference.map_or(f64::NAN, |x| {
            r.stats.max_std_x.max(r.stats.max_std_y) / x.px.max(x.py)
        })
    };
    let ratios: Vec<f64> = with_ref.iter().map(|r| ratio(r)).collect();
    let ok = ratios.iter().all(|q| *q >= 1.0 && *q <= 2.0);
    out.push(Claim {
        source: "Section IV-C, Table I".into(),
        paper: "the APF's worst-case position std (0.017-0.020 m) compares well with the \
                optimum's (0.011-0.015 m): about 1.3-1.6 times it"
            .into(),
        ours: format!(
            "APF worst-case position std over the optimum's: {}",
            detail(&|r| format!("{:.2}", ratio(r)))
        ),
        holds: !ratios.is_empty() && ok,
    });
    out
}

fn experiment(c: &Campaign, rows: &[Row]) -> Vec<Claim> {
    let mut out = Vec::new();
    let mut better = Vec::new();
    let mut slower_better = Vec::new();
    for speed in labels(c, "speed") {
        for target in labels(c, "target") {
            let get = |path: &str| {
                select(
                    c,
                    rows,
                    &[("speed", &speed), ("path", path), ("target", &target)],
                )
                .first()
                .map_or(f64::NAN, |r| r.stats.rmse_xy)
            };
            better.push((
                speed.clone(),
                target.clone(),
                get("optimal"),
                get("non-optimal"),
            ));
        }
    }
    let speeds = labels(c, "speed");
    if let (Some(s0), Some(s1)) = (speeds.first(), speeds.last()) {
        for path in labels(c, "path") {
            for target in labels(c, "target") {
                let get = |s: &str| {
                    select(
                        c,
                        rows,
                        &[("speed", s), ("path", &path), ("target", &target)],
                    )
                    .first()
                    .map_or(f64::NAN, |r| r.stats.rmse_xy)
                };
                slower_better.push((path.clone(), target.clone(), get(s0), get(s1)));
            }
        }
    }
    out.push(every_lower(
        "Section V, Table II",
        "the TM (\"optimal\") path has a lower position RMSE than the shortest-time path, at \
         both speeds and every target",
        &better,
        |(s, t, o, n)| format!("v {s}, target {t}: {o:.4} vs {n:.4} m"),
    ));
    out.push(every_lower(
        "Section V, Table II, Fig. 15",
        "the RMSE is larger at 0.8 m/s than at 0.4 m/s (TDMA latency)",
        &slower_better,
        |(p, t, a, b)| format!("{p}, target {t}: {a:.4} → {b:.4} m"),
    ));
    out
}

/// The claim that `a < b` in every comparison `(_, _, a, b)`, of which there is at least one;
/// our figure lists them, each as `show` writes it.
fn every_lower(
    source: &str,
    paper: &str,
    comparisons: &[(String, String, f64, f64)],
    show: fn(&(String, String, f64, f64)) -> String,
) -> Claim {
    let lower = comparisons.iter().filter(|(_, _, a, b)| a < b).count();
    Claim {
        source: source.into(),
        paper: paper.into(),
        ours: comparisons.iter().map(show).collect::<Vec<_>>().join("; "),
        holds: !comparisons.is_empty() && lower == comparisons.len(),
    }
}

/// Position RMSE with the sweep aligned (`align` = `true`) and stacked (`false`) at each
/// speed, in the order of the `speed` axis.
pub fn tdma_pairs(c: &Campaign, rows: &[Row]) -> Vec<(String, f64, f64)> {
    labels(c, "speed")
        .into_iter()
        .map(|speed| {
            let get = |a: &str| {
                select(c, rows, &[("speed", &speed), ("align", a)])
                    .first()
                    .map_or(f64::NAN, |r| r.stats.rmse_xy)
            };
            let (on, off) = (get("true"), get("false"));
            (speed, on, off)
        })
        .collect()
}

fn tdma_alignment(c: &Campaign, rows: &[Row]) -> Vec<Claim> {
    let pairs = tdma_pairs(c, rows);
    let mut out = Vec::new();
    let (Some(lo), Some(hi)) = (pairs.first(), pairs.last()) else {
        return out;
    };
    let figures = pairs
        .iter()
        .map(|(s, on, off)| format!("{s} m/s: aligned {on:.4} m, stacked {off:.4} m"))
        .collect::<Vec<_>>()
        .join("; ");
    out.push(Claim {
        source: "Section V, Table II (the TDMA latency); issue: time alignment".into(),
        paper: "ranges of successive slots stacked as if simultaneous degrade the position \
                estimate; aligning them to the sweep's epoch removes that"
            .into(),
        ours: figures,
        holds: pairs.iter().all(|(_, on, off)| on < off),
    });
    out.push(Claim {
        source: "Section V, Table II".into(),
        paper: "the degradation grows with the speed".into(),
        ours: format!(
            "stacked - aligned: {:+.4} m at {} m/s, {:+.4} m at {} m/s",
            lo.2 - lo.1,
            lo.0,
            hi.2 - hi.1,
            hi.0
        ),
        holds: hi.2 - hi.1 > lo.2 - lo.1,
    });
    out
}

/// The smallest and largest `sqrt(Tr Ξ)` (eq. 9, the ObF's memoryless fix from one sweep of
/// every anchor, with the launch file's `noise.range_std`) over the grid of spacing `step`
/// that covers `area = [x0, y0, x1, y1]`, m. A position RMSE along any path inside the area
/// from such fixes cannot fall below the smallest, and two paths' RMSEs can differ at most by
/// the ratio of the two (Table II's bound). `None` where a grid point has no Ξ.
pub fn fix_std_range(
    lf: &uwbnav_types::LaunchFile,
    area: [f64; 4],
    step: f64,
) -> Option<(f64, f64)> {
    use obf_estimator::ranges::PlanarRange;
    let var = lf.noise.range_std * lf.noise.range_std;
    let ranges: Vec<PlanarRange> = lf
        .anchors
        .iter()
        .map(|a| PlanarRange::new(nalgebra::Vector2::new(a.x, a.y), 0.0, var))
        .collect();
    let n = |lo: f64, hi: f64| ((hi - lo) / step).round() as usize;
    let (nx, ny) = (n(area[0], area[2]), n(area[1], area[3]));
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..=nx {
        for j in 0..=ny {
            let p = nalgebra::Vector2::new(
                area[0] + (area[2] - area[0]) * i as f64 / nx as f64,
                area[1] + (area[3] - area[1]) * j as f64 / ny as f64,
            );
            let s = obf_estimator::wls::covariance_at(p, &ranges)
                .ok()?
                .trace()
                .sqrt();
            lo = lo.min(s);
            hi = hi.max(s);
        }
    }
    Some((lo, hi))
}

/// The paper-style table of an analysis (`table.csv`), as a header and lines.
pub fn table(c: &Campaign, rows: &[Row]) -> Option<(String, Vec<String>)> {
    match c.spec.analysis {
        Analysis::TmVsGm => {
            let mut lines = Vec::new();
            for n in labels(c, "noise") {
                let g = |p: &str| {
                    select(c, rows, &[("noise", &n), ("potential", p)])
                        .first()
                        .map(|r| r.stats)
                };
                if let (Some(t), Some(m)) = (g("tm"), g("gm")) {
                    lines.push(format!(
                        "{n},{},{},{},{}",
                        t.rmse_xy, m.rmse_xy, t.rmse_theta, m.rmse_theta
                    ));
                }
            }
            Some((
                "noise,tm_rmse_xy_m,gm_rmse_xy_m,tm_rmse_theta_rad,gm_rmse_theta_rad".into(),
                lines,
            ))
        }
        Analysis::Optimality => {
            let mut lines = Vec::new();
            for method in ["Graph", "APF"] {
                for target in labels(c, "target") {
                    for layout in labels(c, "layout") {
                        if let Some(r) =
                            select(c, rows, &[("target", &target), ("layout", &layout)]).first()
                        {
                            let (px, py, pt, cost) = match (method, r.reference) {
                                ("Graph", Some(x)) => (x.px, x.py, x.ptheta, x.cost),
                                _ => (
                                    r.stats.max_std_x,
                                    r.stats.max_std_y,
                                    r.stats.max_std_theta,
                                    r.stats.path_cost,
                                ),
                            };
                            lines.push(format!("{method},{target},{layout},{px},{py},{pt},{cost}"));
                        }
                    }
                }
            }
            Some((
                "method,target,anchors,p_x_m,p_y_m,p_theta_rad,cost".into(),
                lines,
            ))
        }
        Analysis::Experiment => {
            let mut lines = Vec::new();
            for path in labels(c, "path") {
                for speed in labels(c, "speed") {
                    for target in labels(c, "target") {
                        if let Some(r) = select(
                            c,
                            rows,
                            &[("path", &path), ("speed", &speed), ("target", &target)],
                        )
                        .first()
                        {
                            lines.push(format!(
                                "{path},{speed},{target},{},{}",
                                r.stats.rmse_xy, r.stats.reached
                            ));
                        }
                    }
                }
            }
            Some(("path,v_mps,target,rmse_xy_m,reached".into(), lines))
        }
        Analysis::TdmaAlignment => Some((
            "v_mps,aligned_rmse_xy_m,stacked_rmse_xy_m".into(),
            tdma_pairs(c, rows)
                .into_iter()
                .map(|(s, on, off)| format!("{s},{on},{off}"))
                .collect(),
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::stats::ConditionStats;

    fn campaign(name: &str) -> Campaign {
        Campaign::from_path(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../campaigns/{name}.toml")),
        )
        .unwrap()
    }

    /// Rows of every condition with the mean final error `err(noise, zeta)`.
    fn rows(c: &Campaign, err: impl Fn(&str, f64) -> f64) -> Vec<Row> {
        let ni = c.axis("noise").unwrap();
        let zi = c.axis("zeta").unwrap();
        c.conditions
            .iter()
            .map(|cond| Row {
                index: cond.index,
                labels: cond.labels.clone(),
                stats: ConditionStats {
                    runs: 1,
                    final_error_mean: err(&cond.labels[ni], num(&cond.labels[zi])),
                    ..ConditionStats::default()
                },
                reference: None,
            })
            .collect()
    }

    /// Fig. 10 is judged at medium noise only, in both alpha-info campaigns; the high-noise
    /// figures are reported, not judged.
    #[test]
    fn fig_10_is_judged_at_medium_noise_and_reports_high() {
        for name in ["alpha-info", "alpha-info-eq16"] {
            let c = campaign(name);
            let fig10 = |rows: &[Row]| {
                alpha_info(&c, rows)
                    .into_iter()
                    .find(|cl| cl.source.contains("Fig. 10"))
                    .unwrap()
            };
            // high noise far off, medium below 1 m from ζ = 0.05: holds
            let cl = fig10(&rows(&c, |n, z| match (n, z >= 0.05) {
                ("medium", true) => 0.6,
                ("medium", false) => 3.0,
                _ => 2.5,
            }));
            assert!(cl.holds, "{name}: {}", cl.ours);
            assert!(
                cl.ours.contains("16 of 16") && cl.ours.contains("medium noise"),
                "{}",
                cl.ours
            );
            assert!(
                cl.ours.contains("high noise, not judged: 0 of 16"),
                "{}",
                cl.ours
            );
            assert!(cl.ours.contains("2.50 m"), "{}", cl.ours);
            // one medium condition with ζ ≥ 0.05 at 1 m or more: it does not
            let cl = fig10(&rows(&c, |n, z| match n {
                "medium" if z == 0.05 => 1.2,
                _ => 0.5,
            }));
            assert!(!cl.holds, "{name}: {}", cl.ours);
            assert!(
                cl.ours.contains("12 of 16") && cl.ours.contains("1.20 m"),
                "{}",
                cl.ours
            );
        }
    }

    /// Table II's bound from Ξ over the Section V arena: with σ = 0.067 m and the
    /// ObF fix, `sqrt(Tr Ξ)` over the 6 m arena stays above the paper's 0.039-0.048 m at
    /// 0.4 m/s for both layouts of experiment-sim.toml, and is what launch/README.md states.
    #[test]
    fn table_ii_is_bounded_by_xi_over_the_arena() {
        let c = campaign("experiment-sim");
        let ti = c.axis("target").unwrap();
        let readme =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
                .unwrap();
        let mut seen = Vec::new();
        let mut stated = Vec::new();
        for cond in &c.conditions {
            let label = &cond.labels[ti];
            let layout = if label.contains("asymmetric") {
                "asymmetric"
            } else {
                "symmetric"
            };
            if seen.contains(&layout) {
                continue;
            }
            seen.push(layout);
            assert_eq!(cond.launch.noise.range_std, 0.067);
            let (lo, hi) = fix_std_range(&cond.launch, [-3.0, -3.0, 3.0, 3.0], 0.05).unwrap();
            assert!(
                lo > 0.048,
                "{layout}: the arena's best fix has sqrt(Tr Ξ) = {lo} m"
            );
            stated.push(format!("{lo:.3}-{hi:.3} m ({layout})"));
        }
        assert_eq!(seen.len(), 2);
        let missing: Vec<&String> = stated.iter().filter(|s| !readme.contains(*s)).collect();
        assert!(
            missing.is_empty(),
            "launch/README.md does not state the bounds computed here: {missing:?}"
        );
    }
}
