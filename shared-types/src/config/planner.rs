//! The `[planner]` section: the APF planner's uncertainty potential, its α schedule, its
//! limits, and the readings of the paper's equations it follows.

use std::fmt;

use serde::{Deserialize, Serialize};

/// The uncertainty potential Ṽ of eq. (14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Potential {
    /// Trace minimisation, eqs. (15)-(18): the proxy Tr(N) (a paraboloid).
    #[default]
    Tm,
    /// GDOP minimisation, eqs. (23)-(26), with the corrected gradient (processes/README.md).
    Gm,
    /// The exact trace Tr(Ξ(p)) of eq. (9), differentiated in closed form.
    Trace,
    /// No uncertainty term: straight to the goal (the paper's "shortest-time" paths).
    None,
}

impl Potential {
    /// Parse the names used on command lines and in files.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "tm" => Some(Self::Tm),
            "gm" => Some(Self::Gm),
            "trace" => Some(Self::Trace),
            "none" => Some(Self::None),
            _ => None,
        }
    }
    /// The name used on command lines and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tm => "tm",
            Self::Gm => "gm",
            Self::Trace => "trace",
            Self::None => "none",
        }
    }
}

impl fmt::Display for Potential {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How α of eq. (14) evolves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "schedule", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AlphaSchedule {
    /// A constant α (Section IV-A uses 30).
    Constant {
        /// α.
        value: f64,
    },
    /// Eq. (27): α = φ (1 + τ)^k, k the step index (processes/README.md's corrections).
    Exponential {
        /// φ, the initial value.
        phi: f64,
        /// τ, the growth rate per step.
        tau: f64,
    },
    /// Eq. (28): α = ζ Tr(Γ⁻¹), which grows as the uncertainty falls. Tr mixes m⁻² and rad⁻²,
    /// as in the paper.
    Information {
        /// ζ.
        zeta: f64,
    },
}

impl Default for AlphaSchedule {
    fn default() -> Self {
        AlphaSchedule::Constant { value: 30.0 }
    }
}

/// The APF planner of Section III.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// The uncertainty potential.
    pub potential: Potential,
    /// The α schedule.
    pub alpha: AlphaSchedule,
    /// Smallest step length γ, m; γ is chosen in `[gamma_min, v_max · ts]` (eqs. 19-22).
    pub gamma_min: f64,
    /// Largest forward speed, m/s.
    pub v_max: f64,
    /// Largest turn rate, rad/s.
    pub omega_max: f64,
    /// The run stops, unreached, after this many planner steps.
    pub max_steps: u32,
    /// Whether σρ² stays in the TM potential (eq. 16) or is dropped (eqs. 17-18, the
    /// default). Only with `potential = "tm"`.
    pub tm_range_variance: TmRangeVariance,
    /// Stop with zero velocity once the estimate is within `goal.tolerance` of the goal (the
    /// default). `false`: run `max_steps` steps whatever the distance (a fixed-length run, as
    /// the final headings of the paper's Fig. 4 need).
    pub stop_at_goal: bool,
    /// Which Γ eq. (28) reads: the estimate's Γ_k (the default) or the Γ_{k+1} the step is
    /// predicted to reach, as the paper's text writes it. Only with the `information` α
    /// schedule.
    pub alpha_info_covariance: AlphaInfoCovariance,
}

/// Whether the TM potential keeps the range variance σρ² of eq. (16).
///
/// Eq. (16) writes `Tr(N) = σρ² ((m-1) z₁² + Σᵢ≥₂ zᵢ²)`; eqs. (17)-(18) drop σρ². α
/// multiplies `V_goal` only, so the reading decides what the paper's α, φ, τ, ζ mean: under
/// `kept` the same α weighs the goal 1/σρ² times more against Ṽ_TM (which is then in m²).
/// The paper's values are those of its text under either reading; it does not say which it
/// ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TmRangeVariance {
    /// `Ṽ_TM = Tr(N)/σρ²`, eqs. (17)-(18) as printed (the default).
    #[default]
    Dropped,
    /// `Ṽ_TM = Tr(N)`, in m⁴ (σρ², m², times squared distances), with the scenario's
    /// `noise.range_std`², as eq. (16) prints it.
    Kept,
}

impl TmRangeVariance {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dropped => "dropped",
            Self::Kept => "kept",
        }
    }
}

/// The Γ that eq. (28), `α = ζ Tr(Γ⁻¹)`, reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AlphaInfoCovariance {
    /// Γ_k, the covariance of the estimate the step starts from.
    #[default]
    Current,
    /// Γ_{k+1}: the covariance the ObF would give after the step that Γ_k's α chooses
    /// (Ξ at the predicted position, the heading of the launch file's `estimator.heading`
    /// over that step, eqs. 13 and 19).
    Predicted,
}

impl AlphaInfoCovariance {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Current => "current",
            Self::Predicted => "predicted",
        }
    }
}

/// A string naming one of `names` (`T::from_name`), with the same message listing them for
/// every wrong value (an unknown name, a number, a table), as [`WakeStrategy`]'s.
///
/// [`WakeStrategy`]: super::WakeStrategy
fn deserialize_named<'de, D: serde::Deserializer<'de>, T>(
    d: D,
    expected: &'static str,
    from_name: fn(&str) -> Option<T>,
) -> Result<T, D::Error> {
    struct V<T> {
        expected: &'static str,
        from_name: fn(&str) -> Option<T>,
    }
    impl<T> serde::de::Visitor<'_> for V<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str(self.expected)
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<T, E> {
            (self.from_name)(v)
                .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
    }
    d.deserialize_str(V {
        expected,
        from_name,
    })
}

impl<'de> Deserialize<'de> for TmRangeVariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        deserialize_named(d, "one of `dropped`, `kept`", |s| match s {
            "dropped" => Some(Self::Dropped),
            "kept" => Some(Self::Kept),
            _ => None,
        })
    }
}

impl<'de> Deserialize<'de> for AlphaInfoCovariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        deserialize_named(d, "one of `current`, `predicted`", |s| match s {
            "current" => Some(Self::Current),
            "predicted" => Some(Self::Predicted),
            _ => None,
        })
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            potential: Potential::default(),
            alpha: AlphaSchedule::default(),
            gamma_min: 0.01,
            v_max: 1.0,
            omega_max: 3.0,
            max_steps: 1000,
            tm_range_variance: TmRangeVariance::default(),
            stop_at_goal: true,
            alpha_info_covariance: AlphaInfoCovariance::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

    #[test]
    fn unknown_potential_is_rejected() {
        let e = err(&GOOD.replace("\"gm\"", "\"gdop\""));
        assert_eq!(e.key(), Some("planner.potential"));
        assert!(e.to_string().contains("tm"), "lists the known ones: {e}");
    }

    #[test]
    fn the_paper_readings_default_to_the_projects_and_parse() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert_eq!(lf.planner.tm_range_variance, TmRangeVariance::Dropped);
        assert!(lf.planner.stop_at_goal);
        assert_eq!(
            lf.planner.alpha_info_covariance,
            AlphaInfoCovariance::Current
        );
        let text = GOOD.replace("\"gm\"", "\"tm\"").replace(
            "alpha = { schedule = \"exponential\", phi = 0.1, tau = 0.15 }",
            "alpha = { schedule = \"information\", zeta = 0.05 }\n\
             tm_range_variance = \"kept\"\nstop_at_goal = false\n\
             alpha_info_covariance = \"predicted\"",
        );
        let lf = LaunchFile::from_toml_str(&text, "x.toml").unwrap();
        assert_eq!(lf.planner.tm_range_variance, TmRangeVariance::Kept);
        assert!(!lf.planner.stop_at_goal);
        assert_eq!(
            lf.planner.alpha_info_covariance,
            AlphaInfoCovariance::Predicted
        );
        assert_eq!(
            (
                TmRangeVariance::Kept.name(),
                AlphaInfoCovariance::Predicted.name()
            ),
            ("kept", "predicted")
        );
    }

    #[test]
    fn bad_paper_readings_name_the_key_and_what_is_expected() {
        let tm = GOOD.replace("\"gm\"", "\"tm\"");
        for (extra, key, want) in [
            (
                "tm_range_variance = \"keep\"",
                "planner.tm_range_variance",
                "kept",
            ),
            (
                "tm_range_variance = 1",
                "planner.tm_range_variance",
                "dropped",
            ),
            ("stop_at_goal = \"no\"", "planner.stop_at_goal", "bool"),
            (
                "alpha_info_covariance = \"next\"",
                "planner.alpha_info_covariance",
                "predicted",
            ),
        ] {
            let e = err(&format!("{tm}{extra}\n"));
            assert_eq!(e.key(), Some(key), "{extra}: {e}");
            assert!(e.to_string().contains(want), "{extra}: {e}");
        }
        // kept applies to TM only (GOOD's potential is gm)
        let e = err(&format!("{GOOD}tm_range_variance = \"kept\"\n"));
        assert_eq!(e.key(), Some("planner.tm_range_variance"), "{e}");
        assert!(e.to_string().contains("potential = \"tm\""), "{e}");
        assert!(e.to_string().contains("\"gm\""), "{e}");
        // predicted applies to eq. (28) only (GOOD's schedule is eq. 27)
        let e = err(&format!("{tm}alpha_info_covariance = \"predicted\"\n"));
        assert_eq!(e.key(), Some("planner.alpha_info_covariance"), "{e}");
        assert!(e.to_string().contains("information"), "{e}");
        // the defaults written out are accepted with any potential and schedule
        LaunchFile::from_toml_str(
            &format!(
                "{GOOD}tm_range_variance = \"dropped\"\nalpha_info_covariance = \"current\"\n\
                 stop_at_goal = true\n"
            ),
            "x.toml",
        )
        .unwrap();
    }

    #[test]
    fn unknown_alpha_schedule() {
        let e = err(&GOOD.replace("exponential", "linear"));
        assert!(e.to_string().contains("planner.alpha"), "{e}");
        assert!(e.to_string().contains("information"), "{e}");
    }
}
