//! Campaign files: a base launch file, overrides applied to every condition, and axes whose
//! cartesian product is the list of conditions.
//!
//! A campaign is data, not code: any launch-file key can be varied per condition. An override
//! key is a dotted path into the launch file (`"noise.range_std" = 0.3`); written with a
//! quoted dotted key the value *replaces* what is at that path (tables too, so
//! `"planner.alpha" = { schedule = "information", zeta = 0.05 }` swaps the schedule), while
//! an unquoted nested table (`noise = { range_std = 0.3 }`) is merged key by key.
//!
//! ```toml
//! name = "tm-vs-gm"
//! analysis = "tm-vs-gm"          # which claims summary.json checks and which plots are drawn
//! base = "../paper-fig4.toml"    # relative to the campaign file
//! seed = 1
//! runs = 1000                    # per condition; --runs overrides
//! set = { "planner.max_steps" = 600 }
//! [[axes]]                       # first axis varies slowest
//! name = "potential"
//! key = "planner.potential"
//! values = ["tm", "gm"]
//! [[axes]]
//! name = "phi"
//! key = "planner.alpha.phi"
//! linspace = [0.01, 0.5, 50]     # from, to, count
//! [[axes]]
//! name = "layout"
//! levels = [ { label = "symmetric", base = "../symmetric-10m.toml" }, { label = "x", set = { ... } } ]
//! ```
//!
//! Parsing is strict (unknown keys are errors) and every error names the campaign file and
//! the key. Every condition is a launch file, validated as one: what the overrides set has
//! the physical bounds of its launch-file key ([`uwbnav_types::config::BOUNDS`]), and the
//! error names the condition. The reference area's corners are coordinates: within
//! ±[`MAX_COORDINATE`] m, as in a launch file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::{Table, Value};
use uwbnav_types::LaunchFile;
use uwbnav_types::config::MAX_COORDINATE;

/// A campaign problem: which file, which key, what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {}{message}", key_prefix(.key))]
pub struct CampaignError {
    /// The campaign file.
    pub file: String,
    /// Dotted key, when known.
    pub key: Option<String>,
    /// What is wrong and what is expected.
    pub message: String,
}

fn key_prefix(key: &Option<String>) -> String {
    match key {
        Some(k) if !k.is_empty() && k != "." => format!("key `{k}`: "),
        _ => String::new(),
    }
}

/// Which result of the paper a campaign reproduces: selects the claims its `summary.json`
/// checks, the tables and the plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Analysis {
    /// Fig. 5: position and heading RMSE of TM and GM over noise conditions.
    /// Axes `noise` and `potential` (levels `tm`, `gm`).
    TmVsGm,
    /// Figs. 7-9: eq. (27) over φ and τ. Axes `layout`, `target`, `phi`, `tau`.
    AlphaExp,
    /// Figs. 10-11: eq. (28) over ζ. Axes `layout`, `target`, `noise`, `zeta`.
    AlphaInfo,
    /// Table I: graph-search optimum against the APF. Axes `layout`, `target`.
    Optimality,
    /// Table II in simulation: TM path against straight to goal. Axes `speed`, `path`
    /// (levels `optimal`, `non-optimal`), `target`.
    Experiment,
    /// TDMA alignment (`estimator.align_tdma`) on and off. Axes `speed`, `align` (levels
    /// `true`, `false`).
    TdmaAlignment,
    /// Statistics only, no claim.
    None,
}

impl Analysis {
    /// Axis names the analysis needs.
    pub fn required_axes(self) -> &'static [&'static str] {
        match self {
            Analysis::TmVsGm => &["noise", "potential"],
            Analysis::AlphaExp => &["layout", "target", "phi", "tau"],
            Analysis::AlphaInfo => &["layout", "target", "noise", "zeta"],
            Analysis::Optimality => &["layout", "target"],
            Analysis::Experiment => &["speed", "path", "target"],
            Analysis::TdmaAlignment => &["speed", "align"],
            Analysis::None => &[],
        }
    }
    /// The name used in campaign files.
    pub fn name(self) -> &'static str {
        match self {
            Analysis::TmVsGm => "tm-vs-gm",
            Analysis::AlphaExp => "alpha-exp",
            Analysis::AlphaInfo => "alpha-info",
            Analysis::Optimality => "optimality",
            Analysis::Experiment => "experiment",
            Analysis::TdmaAlignment => "tdma-alignment",
            Analysis::None => "none",
        }
    }
}

/// The optimal reference of Table I: a state lattice over (x, y, θ) searched by Dijkstra
/// (Bellman-Ford as cross-check).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Area covered by the lattice, `[xmin, ymin, xmax, ymax]`, m.
    pub area: [f64; 4],
    /// Grid spacing of the lattice, m.
    pub resolution: f64,
    /// How many of the condition's APF runs (the first ones) are added to the graph as
    /// chains of nodes, as the paper builds its graph from Monte Carlo trajectories.
    #[serde(default = "default_apf_paths")]
    pub apf_paths: u32,
}

fn default_apf_paths() -> u32 {
    50
}

/// One level of an axis: a label, optionally another base launch file, and overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LevelSpec {
    /// Label of the level in tables and plots.
    pub label: String,
    /// A different base launch file for conditions at this level (relative to the campaign).
    #[serde(default)]
    pub base: Option<String>,
    /// Overrides.
    #[serde(default)]
    pub set: Table,
}

/// One axis as written in the file: exactly one of `levels`, `values` or `linspace`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Axis name (a column of the CSVs).
    pub name: String,
    /// Launch-file key varied by `values` or `linspace`.
    #[serde(default)]
    pub key: Option<String>,
    /// Explicit levels.
    #[serde(default)]
    pub levels: Option<Vec<LevelSpec>>,
    /// Values of `key`.
    #[serde(default)]
    pub values: Option<Vec<Value>>,
    /// `[from, to, count]`: `count` evenly spaced values of `key`.
    #[serde(default)]
    pub linspace: Option<[f64; 3]>,
}

/// The campaign file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// Name (default: the file's stem).
    #[serde(default)]
    pub name: String,
    /// What the campaign reproduces and where its numbers come from.
    #[serde(default)]
    pub description: String,
    /// The paper's claim, in words, that the campaign checks.
    #[serde(default)]
    pub claim: String,
    /// Which analysis.
    pub analysis: Analysis,
    /// Base launch file, relative to the campaign file.
    pub base: String,
    /// Campaign seed: run `r` of every condition uses stream `r` of it.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Runs per condition.
    pub runs: u32,
    /// Write one row per run to `runs.csv` (off for very large campaigns).
    #[serde(default = "default_true")]
    pub runs_csv: bool,
    /// Overrides applied to every condition.
    #[serde(default)]
    pub set: Table,
    /// The axes.
    #[serde(default)]
    pub axes: Vec<AxisSpec>,
    /// The optimal reference (Table I).
    #[serde(default)]
    pub reference: Option<ReferenceConfig>,
}

fn default_seed() -> u64 {
    1
}
fn default_true() -> bool {
    true
}

/// A resolved level.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Label.
    pub label: String,
    /// Base launch file (resolved path), if the level replaces it.
    pub base: Option<PathBuf>,
    /// Overrides (dotted paths to values).
    pub set: Table,
}

/// A resolved axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Name.
    pub name: String,
    /// Levels, in order.
    pub levels: Vec<Level>,
}

/// A loaded campaign: its spec, its resolved axes and its conditions.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The file it came from, as given.
    pub file: String,
    /// The spec as parsed.
    pub spec: CampaignSpec,
    /// Resolved axes.
    pub axes: Vec<Axis>,
    /// Every condition, in order (first axis slowest).
    pub conditions: Vec<Condition>,
}

/// One condition: labels per axis and the launch file it runs.
#[derive(Debug, Clone)]
pub struct Condition {
    /// Index in the campaign.
    pub index: usize,
    /// One label per axis.
    pub labels: Vec<String>,
    /// The launch file of this condition.
    pub launch: LaunchFile,
}

impl Condition {
    /// `axis=label, ...`.
    pub fn describe(&self, axes: &[Axis]) -> String {
        axes.iter()
            .zip(&self.labels)
            .map(|(a, l)| format!("{}={l}", a.name))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Most conditions a campaign may have (a typo in `linspace` should not eat the memory).
pub const MAX_CONDITIONS: usize = 1_000_000;

/// Most runs per condition (a condition's results are held in memory until it completes).
pub const MAX_RUNS: u32 = 10_000_000;

impl Campaign {
    /// Read, parse and validate a campaign and every condition's launch file.
    pub fn from_path(path: &Path) -> Result<Self, CampaignError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CampaignError {
            file: file.clone(),
            key: None,
            message: format!("cannot read the campaign file: {e}"),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut c = Self::from_toml_str(&text, &file, dir)?;
        if c.spec.name.is_empty() {
            c.spec.name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
        }
        Ok(c)
    }

    /// Parse a campaign's text; `file` names it in errors, `dir` resolves relative paths.
    pub fn from_toml_str(text: &str, file: &str, dir: &Path) -> Result<Self, CampaignError> {
        let err = |key: Option<String>, message: String| CampaignError {
            file: file.to_string(),
            key,
            message,
        };
        let de = toml::Deserializer::parse(text)
            .map_err(|e| err(None, e.to_string().trim_end().to_string()))?;
        let spec: CampaignSpec = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            err(Some(key), e.into_inner().to_string().trim_end().to_string())
        })?;
        if spec.runs == 0 || spec.runs > MAX_RUNS {
            return Err(err(
                Some("runs".into()),
                format!("must be in 1..={MAX_RUNS}, got {}", spec.runs),
            ));
        }
        let mut axes = Vec::new();
        for (i, a) in spec.axes.iter().enumerate() {
            axes.push(resolve_axis(a, i, dir).map_err(|(k, m)| err(Some(k), m))?);
        }
        for (i, a) in axes.iter().enumerate() {
            if axes[..i].iter().any(|b| b.name == a.name) {
                return Err(err(
                    Some(format!("axes[{i}].name")),
                    format!("axis `{}` is defined twice", a.name),
                ));
            }
        }
        for need in spec.analysis.required_axes() {
            if !axes.iter().any(|a| a.name == *need) {
                return Err(err(
                    Some("axes".into()),
                    format!(
                        "analysis `{}` needs the axes {:?}; `{need}` is missing",
                        spec.analysis.name(),
                        spec.analysis.required_axes()
                    ),
                ));
            }
        }
        if spec.analysis == Analysis::Optimality && spec.reference.is_none() {
            return Err(err(
                Some("reference".into()),
                "analysis `optimality` needs a [reference] table (area, resolution)".into(),
            ));
        }
        if let Some(r) = &spec.reference {
            let [x0, y0, x1, y1] = r.area;
            if !(r.resolution.is_finite() && r.resolution > 0.0) {
                return Err(err(
                    Some("reference.resolution".into()),
                    format!("must be a finite number > 0, got {}", r.resolution),
                ));
            }
            let coordinate = |v: f64| (-MAX_COORDINATE..=MAX_COORDINATE).contains(&v);
            if !(r.area.iter().all(|v| coordinate(*v)) && x1 > x0 && y1 > y0) {
                return Err(err(
                    Some("reference.area".into()),
                    format!(
                        "must be [xmin, ymin, xmax, ymax] with xmax > xmin, ymax > ymin and \
                         every corner coordinate within ±{MAX_COORDINATE} m, got {:?}",
                        r.area
                    ),
                ));
            }
            let cells = ((x1 - x0) / r.resolution + 1.0) * ((y1 - y0) / r.resolution + 1.0);
            if cells > 250_000.0 {
                return Err(err(
                    Some("reference.resolution".into()),
                    format!("the lattice would have {cells:.0} cells; at most 250 000"),
                ));
            }
        }
        let count = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.levels.len()))
            .filter(|n| *n <= MAX_CONDITIONS)
            .ok_or_else(|| {
                err(
                    Some("axes".into()),
                    format!("more than {MAX_CONDITIONS} conditions"),
                )
            })?;
        let base_path = dir.join(&spec.base);
        let base_table = read_table(&base_path).map_err(|m| err(Some("base".into()), m))?;
        let mut cache: Vec<(PathBuf, Table)> = vec![(base_path.clone(), base_table)];
        let mut conditions = Vec::with_capacity(count);
        let mut idx = vec![0usize; axes.len()];
        for index in 0..count {
            // decode index into per-axis level indices, first axis slowest
            let mut rest = index;
            for (d, a) in axes.iter().enumerate().rev() {
                idx[d] = rest % a.levels.len();
                rest /= a.levels.len();
            }
            let levels: Vec<&Level> = axes.iter().zip(&idx).map(|(a, &i)| &a.levels[i]).collect();
            let labels: Vec<String> = levels.iter().map(|l| l.label.clone()).collect();
            let where_ = axes
                .iter()
                .zip(&labels)
                .map(|(a, l)| format!("{}={l}", a.name))
                .collect::<Vec<_>>()
                .join(", ");
            let base = levels
                .iter()
                .rev()
                .find_map(|l| l.base.clone())
                .unwrap_or_else(|| base_path.clone());
            let table = match cache.iter().find(|(p, _)| *p == base) {
                Some((_, t)) => t.clone(),
                None => {
                    let t = read_table(&base).map_err(|m| err(None, m))?;
                    cache.push((base.clone(), t.clone()));
                    t
                }
            };
            let mut doc = table;
            apply(&mut doc, &spec.set, "").map_err(|(k, m)| err(Some(format!("set.{k}")), m))?;
            for (d, l) in levels.iter().enumerate() {
                apply(&mut doc, &l.set, "").map_err(|(k, m)| {
                    err(
                        Some(format!(
                            "axes[{d}] `{}` level `{}`: {k}",
                            axes[d].name, l.label
                        )),
                        m,
                    )
                })?;
            }
            let name = format!("{} (condition {where_}, base {})", file, base.display());
            let launch = to_launch(doc, &name).map_err(|m| err(None, m))?;
            conditions.push(Condition {
                index,
                labels,
                launch,
            });
        }
        Ok(Self {
            file: file.to_string(),
            spec,
            axes,
            conditions,
        })
    }

    /// Index of the axis with this name.
    pub fn axis(&self, name: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.name == name)
    }
}

fn resolve_axis(a: &AxisSpec, i: usize, dir: &Path) -> Result<Axis, (String, String)> {
    let k = |s: &str| format!("axes[{i}].{s}");
    let given = [a.levels.is_some(), a.values.is_some(), a.linspace.is_some()]
        .iter()
        .filter(|b| **b)
        .count();
    if given != 1 {
        return Err((
            format!("axes[{i}]"),
            format!(
                "axis `{}` needs exactly one of `levels`, `values` (with `key`) or `linspace` \
                 (with `key`)",
                a.name
            ),
        ));
    }
    if a.name.is_empty() || a.name.contains(',') {
        return Err((k("name"), "must be non-empty and contain no comma".into()));
    }
    let levels = if let Some(levels) = &a.levels {
        if a.key.is_some() {
            return Err((
                k("key"),
                "`key` goes with `values` or `linspace`, not `levels`".into(),
            ));
        }
        levels
            .iter()
            .map(|l| Level {
                label: l.label.clone(),
                base: l.base.as_ref().map(|b| dir.join(b)),
                set: l.set.clone(),
            })
            .collect()
    } else {
        let key = a
            .key
            .clone()
            .ok_or_else(|| (k("key"), "`values` and `linspace` need a `key`".into()))?;
        let values: Vec<Value> = if let Some(v) = &a.values {
            v.clone()
        } else {
            let [from, to, count] = a.linspace.unwrap_or([0.0; 3]);
            if !(from.is_finite() && to.is_finite()) || count < 1.0 || count.fract() != 0.0 {
                return Err((
                    k("linspace"),
                    format!(
                        "must be [from, to, count] with finite ends and a whole count ≥ 1, \
                         got [{from}, {to}, {count}]"
                    ),
                ));
            }
            let n = count as usize;
            (0..n)
                .map(|j| {
                    let t = if n == 1 {
                        0.0
                    } else {
                        j as f64 / (n - 1) as f64
                    };
                    // round to 12 significant digits so labels and values read cleanly
                    let v = from + t * (to - from);
                    Value::Float(format!("{v:.12e}").parse().unwrap_or(v))
                })
                .collect()
        };
        values
            .into_iter()
            .map(|v| {
                let label = match &v {
                    Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                let mut set = Table::new();
                set.insert(key.clone(), v);
                Level {
                    label,
                    base: None,
                    set,
                }
            })
            .collect()
    };
    let levels: Vec<Level> = levels;
    if levels.is_empty() {
        return Err((
            format!("axes[{i}]"),
            format!("axis `{}` has no levels", a.name),
        ));
    }
    for (j, l) in levels.iter().enumerate() {
        if l.label.contains(',') || l.label.contains('"') || l.label.contains('\n') {
            return Err((
                format!("axes[{i}].levels[{j}].label"),
                "must not contain a comma, a quote or a newline (it is a CSV field)".into(),
            ));
        }
        if levels[..j].iter().any(|o| o.label == l.label) {
            return Err((
                format!("axes[{i}].levels[{j}].label"),
                format!("label `{}` is used twice in axis `{}`", l.label, a.name),
            ));
        }
    }
    Ok(Axis {
        name: a.name.clone(),
        levels,
    })
}

fn read_table(path: &Path) -> Result<Table, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read the base launch file {}: {e}", path.display()))?;
    text.parse::<Table>()
        .map_err(|e| format!("{}: {}", path.display(), e.to_string().trim_end()))
}

/// Apply overrides to a launch-file document. Quoted dotted keys replace the value at their
/// path; a plain key whose value is a table, over a table, is merged recursively.
fn apply(doc: &mut Table, set: &Table, prefix: &str) -> Result<(), (String, String)> {
    for (key, value) in set {
        let full = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err((full, "empty component in a dotted key".into()));
        }
        let mut t: &mut Table = doc;
        for p in &parts[..parts.len() - 1] {
            let entry = t
                .entry(p.to_string())
                .or_insert_with(|| Value::Table(Table::new()));
            t = match entry {
                Value::Table(inner) => inner,
                _ => return Err((full, format!("`{p}` is not a table in the launch file"))),
            };
        }
        let last = parts[parts.len() - 1];
        match (t.get_mut(last), value) {
            (Some(Value::Table(inner)), Value::Table(sub)) if parts.len() == 1 => {
                apply(inner, sub, &full)?;
            }
            _ => {
                t.insert(last.to_string(), value.clone());
            }
        }
    }
    Ok(())
}

fn to_launch(doc: Table, name: &str) -> Result<LaunchFile, String> {
    // fast path: deserialize the value directly; on any problem, go through the text parser
    // so the error names the key exactly as for a launch file
    if let Ok(lf) = Value::Table(doc.clone()).try_into::<LaunchFile>()
        && lf.validate(name).is_ok()
    {
        return Ok(lf);
    }
    let text = toml::to_string(&doc).map_err(|e| format!("{name}: {e}"))?;
    match LaunchFile::from_toml_str(&text, name) {
        Ok(lf) => Ok(lf),
        Err(e) => Err(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../campaigns")
            .to_path_buf()
    }

    fn parse(text: &str) -> Result<Campaign, CampaignError> {
        Campaign::from_toml_str(text, "c.toml", &root())
    }

    const GOOD: &str = r#"
        analysis = "none"
        base = "../paper-fig4.toml"
        runs = 3
        set = { "planner.max_steps" = 50, noise = { v_std = 0.02 } }
        [[axes]]
        name = "potential"
        key = "planner.potential"
        values = ["tm", "gm"]
        [[axes]]
        name = "sr"
        key = "noise.range_std"
        linspace = [0.01, 0.1, 3]
    "#;

    #[test]
    fn conditions_are_the_product_first_axis_slowest() {
        let c = parse(GOOD).unwrap();
        assert_eq!(c.conditions.len(), 6);
        assert_eq!(c.conditions[0].labels, vec!["tm", "0.01"]);
        assert_eq!(c.conditions[2].labels, vec!["tm", "0.1"]);
        assert_eq!(c.conditions[3].labels, vec!["gm", "0.01"]);
        let l = &c.conditions[4].launch;
        assert_eq!(l.noise.range_std, 0.055);
        assert_eq!(l.noise.v_std, 0.02);
        assert_eq!(l.noise.omega_std, 0.01, "merged, not replaced");
        assert_eq!(l.planner.max_steps, 50);
        assert_eq!(l.planner.potential, uwbnav_types::Potential::Gm);
    }

    #[test]
    fn quoted_dotted_key_replaces_a_table() {
        let text = GOOD.replace(
            "set = {",
            "set = { \"planner.alpha\" = { schedule = \"information\", zeta = 0.1 },",
        );
        let c = parse(&text).unwrap();
        assert_eq!(
            c.conditions[0].launch.planner.alpha,
            uwbnav_types::AlphaSchedule::Information { zeta: 0.1 }
        );
    }

    /// `GOOD` with `from` replaced by `to` is refused: at `key` when given, with a message
    /// that says each of `says`.
    fn refused(from: &str, to: &str, key: Option<&str>, says: &[&str]) {
        let e = parse(&GOOD.replace(from, to)).unwrap_err();
        if key.is_some() {
            assert_eq!(e.key.as_deref(), key, "{e}");
        }
        let s = e.to_string();
        for w in says {
            assert!(s.contains(w), "{s}");
        }
    }

    #[test]
    fn unknown_key_names_the_key() {
        refused("runs = 3", "runs = 3\nrunz = 4", None, &["c.toml", "runz"]);
    }

    #[test]
    fn bad_override_value_names_the_launch_key() {
        refused(
            "[0.01, 0.1, 3]",
            "[-0.01, 0.1, 3]",
            None,
            &["c.toml", "noise.range_std"],
        );
    }

    #[test]
    fn missing_required_axis() {
        refused("\"none\"", "\"tm-vs-gm\"", Some("axes"), &["noise"]);
    }

    #[test]
    fn axis_needs_exactly_one_kind() {
        refused("values = [\"tm\", \"gm\"]", "", Some("axes[0]"), &[]);
    }

    #[test]
    fn bad_base_is_reported() {
        refused("paper-fig4", "nope", Some("base"), &["nope"]);
    }

    #[test]
    fn unknown_launch_key_in_override_is_an_error() {
        refused("v_std = 0.02", "v_sdt = 0.02", None, &["v_sdt"]);
    }

    /// alpha-info-eq16 is alpha-info with σρ² kept in TM, and nothing else.
    #[test]
    fn alpha_info_eq16_differs_from_alpha_info_only_in_the_tm_reading() {
        let a = Campaign::from_path(&root().join("alpha-info.toml")).unwrap();
        let b = Campaign::from_path(&root().join("alpha-info-eq16.toml")).unwrap();
        assert_eq!(a.conditions.len(), b.conditions.len());
        for (x, y) in a.conditions.iter().zip(&b.conditions) {
            assert_eq!(x.labels, y.labels);
            assert_eq!(
                x.launch.planner.tm_range_variance,
                uwbnav_types::TmRangeVariance::Dropped
            );
            assert_eq!(
                y.launch.planner.tm_range_variance,
                uwbnav_types::TmRangeVariance::Kept
            );
            let mut y = y.launch.clone();
            y.planner.tm_range_variance = uwbnav_types::TmRangeVariance::Dropped;
            assert_eq!(x.launch, y, "{:?}", x.labels);
        }
        assert_eq!((a.spec.runs, a.spec.seed), (b.spec.runs, b.spec.seed));
        assert_eq!(a.spec.claim, b.spec.claim);
    }

    #[test]
    fn every_shipped_campaign_loads_within_the_launch_file_bounds() {
        let mut n = 0;
        for e in std::fs::read_dir(root()).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                Campaign::from_path(&p).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 6, "{n} campaigns");
    }

    #[test]
    fn an_override_out_of_its_bound_names_the_key_the_bound_and_the_condition() {
        let e = parse(&GOOD.replace("v_std = 0.02", "v_std = 1e300")).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("c.toml (condition potential=tm, sr=0.01"), "{s}");
        assert!(
            s.contains("key `noise.v_std`: 1e300 is out of bounds: expected 0 ≤ v_std ≤ 10 m/s"),
            "{s}"
        );
        let e = parse(&GOOD.replace("[0.01, 0.1, 3]", "[0.01, 1e9, 3]")).unwrap_err();
        assert!(e.to_string().contains("noise.range_std"), "{e}");
        let text =
            format!("{GOOD}\n[reference]\narea = [0.0, 0.0, 1e300, 10.0]\nresolution = 1.0\n");
        let e = parse(&text).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("reference.area"), "{e}");
        assert!(e.to_string().contains("10000 m"), "{e}");
    }

    proptest::proptest! {
        /// Random text never panics the campaign parser.
        #[test]
        fn parser_never_panics(s in ".{0,300}") {
            let _ = parse(&s);
        }
    }
}
