//! Communication-aware motion planning (Sec. III, Eq. 12-13, 19-21): the objectives, the
//! greedy one-step planner, the receding-horizon planner.
//!
//! | module | paper | holds |
//! |---|---|---|
//! | [`objectives`] | Eq. 12, 19, 21, Sec. III-A | J_chnl, J_tgt, J_tot, gamma(t), the unaware and optimal channel-learning objectives, [`PlanContext`] |
//! | [`greedy`] | Eq. 13, 20, 21 | one step: argmax over candidate controls in U, refined ([`plan`], [`greedy`]) |
//! | [`horizon`] | Eq. 12, 19, 21 over H steps; Eq. 16-18 summed over a team | beam search over H-step paths ([`plan_horizon`]; a team robot's over the station's expected tr P, [`plan_horizon_trace_p`]) |
//! | [`value`] | Eq. 16-19 at the leaf | a learned leaf value of the beam search: leaf features, an MLP from exported weights ([`LeafValue`]) |
//! | [`lawnmower`] | - (a coverage baseline) | a boustrophedon sweep sized to the episode ([`Lawnmower`]) |
//!
//! Every planner solves `u* = argmax J(u) s.t. Psi(q, u) = q + u in W_f, ||u|| <= u_max`, from
//! the robot's belief only (never the truth). Dependencies point down the table: the greedy
//! planner scores [`objectives`], the horizon planner reuses the greedy candidate set (and is
//! the greedy planner at H = 1). The lawnmower reads no belief at all.

pub mod greedy;
pub mod horizon;
pub mod lawnmower;
pub mod objectives;
pub mod value;

#[cfg(test)]
mod fixtures;

pub use greedy::{
    MAX_CANDIDATES, Plan, PlannerConfig, REFINE_ROUNDS, candidate_controls, greedy, greedy_batch, greedy_constrained,
    plan, step,
};
pub use horizon::{
    Clairvoyance, HorizonConfig, TeamPath, TeamTrace, plan_horizon, plan_horizon_clairvoyant, plan_horizon_leaves,
    plan_horizon_trace_p,
};
pub use lawnmower::{Lawnmower, LawnmowerConfig, Sweep};
pub use objectives::{
    DEFAULT_THRESHOLD_DB, GammaSchedule, Objective, ObjectiveValue, PlanContext, max_info_trace, objective_values,
};
pub use value::{LEAF_FEATURES, LayerSpec, Leaf, LeafContext, LeafValue, N_LEAF_FEATURES};
