//! The uncertainty-aware artificial-potential-field (APF) planner of Section III.
//!
//! Why this crate: the planner is the paper's contribution: it steers the robot down the
//! gradient of `V_tot = α V_goal + Ṽ` (eq. 14), where Ṽ measures how uncertain the ObF's
//! position fix would be at each place, and picks the step length γ that keeps the heading
//! observable. It is pure: an [`Estimate`](obf_estimator::Estimate) in, a [`Command`] out.
//!
//! - [`potential`]: `V_goal`, the TM potential (15)-(18), the GM potential (25) with the
//!   corrected gradient (processes/README.md), and the exact `Tr(Ξ(p))` with its
//!   closed-form gradient.
//! - [`alpha`]: the α schedules: constant, (27) and (28).
//! - [`gamma`]: γ = argmin σθ²(γ) on `[γ_min, v_max Ts]` (eqs. 19-22), golden section.
//! - [`planner`]: one step of the algorithm of Section III (steps 1-4) with goal tolerance,
//!   step limit, heading probing and holding.
//! - [`guard`]: the holds on the estimate itself, which the planner process applies before
//!   planning: outside the operating area (`[fence]`), or flagged implausible.
//! - [`node`]: the planner process's decisions around a step (deadline, degraded streak,
//!   guard, goal reached, emergency stop, shutdown), so that every rule has a unit test and
//!   the process is only its shell.
//! - [`wire`]: the `PlannerCommand` sample of a [`Command`] and back.
#![forbid(unsafe_code)]

pub mod alpha;
pub mod gamma;
pub mod guard;
pub mod node;
pub mod planner;
pub mod potential;
pub mod wire;

pub use guard::Guard;
pub use node::{ControlEffect, Decision, PlannerNode, Publish};
pub use planner::{Command, PlanStatus, Planner, PlannerParams};
