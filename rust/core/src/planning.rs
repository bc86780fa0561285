//! Communication-aware motion planning (Sec. III, Eq. 12-13, 19-21): objectives and the
//! greedy one-step planner.
//!
//! | paper | code | unit |
//! |---|---|---|
//! | q(t), u(t), Psi(q, u) = q + u | `robot`, [`Plan::u`], [`step`] | m |
//! | U = {u : \|\|u\|\| <= u_max} | [`PlannerConfig::u_max_m`] | m |
//! | W_f (bounds minus obstacles) | `Workspace::is_free` | |
//! | J_chnl (Eq. 12), J_tgt (Eq. 19), J_tot (Eq. 21) | [`Objective`] | dB^2, m^-2 |
//! | gamma(t) | [`GammaSchedule`] | - |
//! | Upsilon_dB,T | [`PlanContext::threshold_db`] | dB |
//! | x^(t+1\|t) | [`PlanContext::target_pred`] | m |
//! | sigma^2_{k+1,ave} (Sec. III-A) | [`Objective::ChnlOptimal`] | dB^2 |
//!
//! Each planner solves `u* = argmax J(u) s.t. Psi(q, u) in W_f, u in U` (Eq. 13, 20, 21);
//! [`plan`] is the entry point, [`greedy`] the objective-agnostic solver.
//!
//! # The greedy planner
//! [`greedy`] evaluates a fixed candidate set ([`candidate_controls`]): staying put (u = 0),
//! then `n_radii` rings of radius `u_max (i + 1) / n_radii`, each with `n_headings` headings
//! `2 pi j / n_headings` counter-clockwise from +x. The best feasible candidate is then refined
//! continuously ([`REFINE_ROUNDS`] rounds of compass search in (heading, radius), radius clamped
//! to [0, u_max], moving only on a strict improvement at a feasible point), so the refined
//! value is never worse than the best candidate's.
//!
//! - Feasibility is the paper's endpoint rule: Psi(q, u) in W_f (`Workspace::is_free`). The
//!   straight segment from q to q + u is *not* checked, as in the environment's step rule
//!   (ARCHITECTURE.md sec. 3): an obstacle thinner than u_max can be jumped over. [`plan`]
//!   also excludes positions within `MIN_BS_DISTANCE_M` of the base station (log10(0)).
//! - Ties are broken deterministically: the first candidate in the order above wins (staying,
//!   then shorter steps, then smaller headings); refinement probes in the order heading +,
//!   heading -, radius +, radius -, and moves only on a strict improvement.
//! - Candidate values are computed and compared in the fixed order on the calling thread (no
//!   thread pool, so planners also work in a forked child: README, design notes).
//!
//! # Cost of one decision
//! `n_candidates + 4 REFINE_ROUNDS` objective evaluations at most (65 + 64 by default):
//! O(k^2) each for `Chnl`, `Tgt`, `Tot` (one triangular solve per position), O(kM) for
//! `ChnlOptimal` (M belief cells), O(1) for `Unaware`.

use crate::channel::{MIN_BS_DISTANCE_M, checked_regressor};
use crate::error::{CoreError, Result, check_all_finite, check_finite, check_non_negative, check_positive};
use crate::geometry::{Point, Workspace, dist};
use crate::prediction::PointBelief;
use crate::prediction::{ChannelPredictor, probability_above};
use crate::tracking::{Mat2, SensingModel};

/// Rounds of compass search in (heading, radius) after the candidate scan (at most 4
/// objective evaluations each). Steps start at half the candidate spacing and halve after
/// every round without an improvement, so the final resolution is about
/// `spacing / 2^(REFINE_ROUNDS / 2)` or finer.
pub const REFINE_ROUNDS: usize = 16;

/// Largest candidate set accepted (`1 + n_headings * n_radii`).
pub const MAX_CANDIDATES: usize = 1 << 20;

/// Configuration of the greedy planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerConfig {
    /// u_max [m]: the largest step, the radius of the admissible disk U.
    pub u_max_m: f64,
    /// Number of headings per ring of candidates (>= 1).
    pub n_headings: usize,
    /// Number of rings of candidates in (0, u_max] (>= 1).
    pub n_radii: usize,
    /// Whether to refine the best candidate continuously (compass search).
    pub refine: bool,
}

impl PlannerConfig {
    /// 16 headings x 4 radii + stay (65 candidates), refined; u_max = 1 m (scenarios set their own).
    pub const DEFAULT: Self = Self { u_max_m: 1.0, n_headings: 16, n_radii: 4, refine: true };

    /// The default configuration with step `u_max_m` [m], validated.
    pub fn with_u_max(u_max_m: f64) -> Result<Self> {
        Self { u_max_m, ..Self::DEFAULT }.validated()
    }

    /// Checks every field: u_max finite and > 0, at least one heading and one radius.
    pub fn validated(self) -> Result<Self> {
        check_positive("u_max", self.u_max_m)?;
        if self.n_headings == 0 {
            return Err(CoreError::invalid("n_headings", "must be >= 1, got 0"));
        }
        if self.n_radii == 0 {
            return Err(CoreError::invalid("n_radii", "must be >= 1, got 0"));
        }
        if self.n_headings.saturating_mul(self.n_radii) >= MAX_CANDIDATES {
            return Err(CoreError::invalid(
                "n_headings",
                format!("n_headings * n_radii = {} * {} exceeds {MAX_CANDIDATES}", self.n_headings, self.n_radii),
            ));
        }
        Ok(self)
    }

    /// Size of the candidate set, `1 + n_headings * n_radii`.
    pub fn n_candidates(&self) -> usize {
        1 + self.n_headings * self.n_radii
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One planner decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The control u* [m], ||u*|| <= u_max.
    pub u: [f64; 2],
    /// The next position Psi(q, u*) = q + u* [m], in W_f.
    pub next: Point,
    /// The objective's value at `next` (the maximum found).
    pub value: f64,
    /// Index of the best candidate of [`candidate_controls`] (before refinement).
    pub candidate: usize,
    /// Number of objective evaluations (candidates that were feasible, plus refinement probes).
    pub evaluations: usize,
}

/// The candidate controls, in tie-breaking order: `[0, 0]` first, then for ring
/// `i = 0..n_radii` (radius `u_max (i + 1) / n_radii`) and heading `j = 0..n_headings`
/// (angle `2 pi j / n_headings`) the control at index `1 + i n_headings + j`.
/// `||u|| <= u_max` up to one rounding of `r cos`, `r sin`.
pub fn candidate_controls(cfg: &PlannerConfig) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(cfg.n_candidates());
    out.push([0.0, 0.0]);
    for i in 0..cfg.n_radii {
        let r = cfg.u_max_m * (i + 1) as f64 / cfg.n_radii as f64;
        for j in 0..cfg.n_headings {
            out.push(polar(r, heading(j, cfg.n_headings)));
        }
    }
    out
}

/// Greedy one-step planner (Eq. 13, 20, 21) in the workspace: maximises `objective(q + u)`
/// over the candidates with `q + u` in W_f, then refines (if `cfg.refine`).
/// `robot` must be in W_f (so staying put is always feasible). The objective is evaluated
/// point by point on the calling thread; see [`greedy_batch`] for objectives that are
/// cheaper in batches.
pub fn greedy<F>(ws: &Workspace, robot: Point, cfg: &PlannerConfig, objective: F) -> Result<Plan>
where
    F: Fn(Point) -> Result<f64>,
{
    ws.check_free("robot", robot)?;
    greedy_constrained(robot, cfg, |p| ws.is_free(p), objective)
}

/// [`greedy`] with an arbitrary admissibility test of the next position (e.g. W_f minus a
/// neighbourhood of the base station), for a pointwise objective.
pub fn greedy_constrained<A, F>(robot: Point, cfg: &PlannerConfig, admissible: A, objective: F) -> Result<Plan>
where
    A: Fn(Point) -> bool,
    F: Fn(Point) -> Result<f64>,
{
    greedy_batch(robot, cfg, admissible, |pts: &[Point]| {
        pts.iter().map(|q| objective(*q)).collect() // the first error in candidate order
    })
}

/// The greedy planner for an objective evaluated on a batch of next positions at once
/// (`objective(points)` returns one value per point, in order): all admissible candidates in
/// one call, then one call per refinement round with its (at most 4) probes. Errors
/// (`InvalidState`) if no candidate is admissible, or if the objective returns a non-finite
/// value or the wrong number of values; the objective's own errors are passed on.
pub fn greedy_batch<A, F>(robot: Point, cfg: &PlannerConfig, admissible: A, objective: F) -> Result<Plan>
where
    A: Fn(Point) -> bool,
    F: Fn(&[Point]) -> Result<Vec<f64>>,
{
    let cfg = cfg.validated()?;
    if !(robot[0].is_finite() && robot[1].is_finite()) {
        return Err(CoreError::invalid("robot", format!("must be finite, got {robot:?}")));
    }
    let controls = candidate_controls(&cfg);
    let feasible: Vec<usize> = (0..controls.len()).filter(|&i| admissible(step(robot, controls[i]))).collect();
    let points: Vec<Point> = feasible.iter().map(|&i| step(robot, controls[i])).collect();
    let mut scores: Vec<Option<f64>> = vec![None; controls.len()];
    for (&i, v) in feasible.iter().zip(evaluate(&objective, &points)?) {
        scores[i] = Some(v);
    }
    let mut evaluations = points.len();
    let Some((candidate, mut value)) = argmax(scores.iter().copied()) else {
        return Err(CoreError::InvalidState(format!(
            "no admissible control: every candidate step from {robot:?} leaves the free space"
        )));
    };
    let mut u = controls[candidate];

    if cfg.refine {
        let (mut r, mut phi) = if candidate == 0 {
            // Staying is best: probe outwards along the best heading of the innermost ring.
            let inner = argmax(scores[1..=cfg.n_headings].iter().copied());
            (0.0, inner.map_or(0.0, |(j, _)| heading(j, cfg.n_headings)))
        } else {
            let c = candidate - 1;
            (
                cfg.u_max_m * (c / cfg.n_headings + 1) as f64 / cfg.n_radii as f64,
                heading(c % cfg.n_headings, cfg.n_headings),
            )
        };
        let mut dr = 0.5 * cfg.u_max_m / cfg.n_radii as f64;
        let mut dphi = std::f64::consts::PI / cfg.n_headings as f64;
        for _ in 0..REFINE_ROUNDS {
            let probes = [(r, phi + dphi), (r, phi - dphi), ((r + dr).min(cfg.u_max_m), phi), ((r - dr).max(0.0), phi)];
            // Skip the current point itself and inadmissible probes.
            let probes: Vec<(f64, f64, [f64; 2])> = probes
                .into_iter()
                .filter(|&(pr, pphi)| !(pr == r && (pphi == phi || r == 0.0)))
                .map(|(pr, pphi)| (pr, pphi, polar(pr, pphi)))
                .filter(|&(_, _, pu)| admissible(step(robot, pu)))
                .collect();
            let points: Vec<Point> = probes.iter().map(|&(_, _, pu)| step(robot, pu)).collect();
            let probe_values = evaluate(&objective, &points)?;
            evaluations += probes.len();
            let mut moved: Option<(f64, f64, [f64; 2], f64)> = None;
            for (&(pr, pphi, pu), pv) in probes.iter().zip(probe_values) {
                if pv > moved.map_or(value, |m| m.3) {
                    moved = Some((pr, pphi, pu, pv));
                }
            }
            if let Some((pr, pphi, pu, pv)) = moved {
                (r, phi, u, value) = (pr, pphi, pu, pv);
            } else {
                dr *= 0.5;
                dphi *= 0.5;
            }
        }
    }
    Ok(Plan { u, next: step(robot, u), value, candidate, evaluations })
}

/// The objective at `points`, checked: one finite value per point.
fn evaluate<F: Fn(&[Point]) -> Result<Vec<f64>>>(objective: &F, points: &[Point]) -> Result<Vec<f64>> {
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let values = objective(points)?;
    if values.len() != points.len() {
        return Err(CoreError::InvalidState(format!(
            "the objective returned {} values for {} points",
            values.len(),
            points.len()
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::InvalidState(format!("the objective is not finite at {:?}: {}", points[i], values[i])));
    }
    Ok(values)
}

/// Index and value of the first maximum of the present scores (`None` if all are absent).
fn argmax(scores: impl Iterator<Item = Option<f64>>) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, v) in scores.enumerate() {
        if let Some(v) = v
            && best.is_none_or(|(_, b)| v > b)
        {
            best = Some((i, v));
        }
    }
    best
}

#[inline]
fn heading(j: usize, n: usize) -> f64 {
    std::f64::consts::TAU * j as f64 / n as f64
}

#[inline]
fn polar(r: f64, phi: f64) -> [f64; 2] {
    let (s, c) = phi.sin_cos();
    [r * c, r * s]
}

/// Psi(q, u) = q + u (Sec. III-A's holonomic dynamics).
#[inline]
pub fn step(q: Point, u: [f64; 2]) -> Point {
    [q[0] + u[0], q[1] + u[1]]
}

// ---------------------------------------------------------------------------------------
// Objectives (Eq. 12, 19, 21), the communication-unaware baseline, optimal channel learning
// ---------------------------------------------------------------------------------------

/// The paper's packet-dropping threshold Upsilon_dB,T = -55 dB (Sec. III-A, III-B).
pub const DEFAULT_THRESHOLD_DB: f64 = -55.0;

/// gamma(t) >= 0, the weight of J_chnl in J_tot (Eq. 21), as a function of the step t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GammaSchedule {
    /// gamma(t) = g.
    Constant(f64),
    /// gamma(t) = g0 decay^t, 0 < decay <= 1: learn the channel first, then track.
    Exponential {
        /// gamma(0).
        g0: f64,
        /// Factor per step, in (0, 1].
        decay: f64,
    },
    /// gamma(t) = g0 for t < t_switch, g1 afterwards.
    Step {
        /// gamma before the switch.
        g0: f64,
        /// gamma from step `t_switch` on.
        g1: f64,
        /// First step with gamma = g1.
        t_switch: usize,
    },
}

impl GammaSchedule {
    /// Builds a schedule from its kind (`"constant"`, `"exponential"`, `"step"`) and fields:
    /// `g0` is gamma(0); `decay` is needed by `"exponential"`, `g1` and `t_switch` by `"step"`.
    pub fn from_spec(
        kind: &str,
        g0: f64,
        decay: Option<f64>,
        g1: Option<f64>,
        t_switch: Option<usize>,
    ) -> Result<Self> {
        let need = |name: &str| CoreError::invalid(name, format!("is required by the {kind:?} gamma schedule"));
        match kind {
            "constant" => Self::Constant(g0),
            "exponential" => Self::Exponential { g0, decay: decay.ok_or_else(|| need("decay"))? },
            "step" => Self::Step {
                g0,
                g1: g1.ok_or_else(|| need("g1"))?,
                t_switch: t_switch.ok_or_else(|| need("t_switch"))?,
            },
            _ => {
                return Err(CoreError::invalid(
                    "kind",
                    format!("must be one of \"constant\", \"exponential\", \"step\", got {kind:?}"),
                ));
            }
        }
        .validated()
    }

    /// Checks every field: gammas finite and >= 0, decay in (0, 1].
    pub fn validated(self) -> Result<Self> {
        match self {
            Self::Constant(g) => {
                check_non_negative("gamma", g)?;
            }
            Self::Exponential { g0, decay } => {
                check_non_negative("g0", g0)?;
                if !(decay > 0.0 && decay <= 1.0) {
                    return Err(CoreError::invalid("decay", format!("must be in (0, 1], got {decay}")));
                }
            }
            Self::Step { g0, g1, .. } => {
                check_non_negative("g0", g0)?;
                check_non_negative("g1", g1)?;
            }
        }
        Ok(self)
    }

    /// gamma(t).
    pub fn gamma(&self, t: usize) -> f64 {
        match *self {
            Self::Constant(g) => g,
            Self::Exponential { g0, decay } => g0 * decay.powf(t as f64),
            Self::Step { g0, g1, t_switch } => {
                if t < t_switch {
                    g0
                } else {
                    g1
                }
            }
        }
    }

    /// The kind's name, as accepted by [`Self::from_spec`].
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Constant(_) => "constant",
            Self::Exponential { .. } => "exponential",
            Self::Step { .. } => "step",
        }
    }
}

/// What the greedy planner maximises over the next position q = Psi(q(t), u).
///
/// Values are *normalised* so that gamma in J_tot has a fixed meaning (the raw values are in
/// [`ObjectiveValue::raw`]):
///
/// | objective | raw | normalised |
/// |---|---|---|
/// | `Chnl` (Eq. 12) | sigma^2_dB,k(q) [dB^2] | raw / alpha^ (share of the prior variance unexplained, in [0, ~1]) |
/// | `Tgt` (Eq. 19) | Q((T - mean) / sd) tr(Lambda^-1(q, x^(t+1\|t))) [m^-2] | raw / tr_max, in [0, 1] |
/// | `Tot` (Eq. 21) | J_tgt,raw + gamma J_chnl,raw | J_tgt + gamma J_chnl |
/// | `Unaware` | tr(Lambda^-1(q, x^(t+1\|t))) [m^-2] | raw / tr_max, in [0, 1] |
/// | `ChnlOptimal` | sigma^2_k,ave - sigma^2_k+1,ave(q) [dB^2] | raw / alpha^ |
///
/// with alpha^ the predictor's alpha and tr_max = (1 + 1/rho) / eps the information of an
/// observation from the sweet spot r = r_s (the largest possible). So gamma is the exchange
/// rate "one unit of the normalised channel variance is worth gamma of the best possible
/// sensing information". The planner maximises the normalised value; for `Chnl`, `Tgt`,
/// `Unaware` and `ChnlOptimal` that is the argmax of the raw one. For `Tot`, the paper's
/// J_tgt,raw + gamma_paper J_chnl,raw has the same argmax as ours with
/// `gamma = gamma_paper alpha^ / tr_max`.
///
/// `ChnlOptimal` is the optimal channel-learning step of Sec. III-A (the paper calls it
/// "computationally prohibitive" and uses Eq. 12 instead): the position whose measurement
/// minimises the variance averaged over W_f (belief cells in W_f) after adding it, O(kM) per
/// candidate instead of O(k^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Objective {
    /// J_chnl (Eq. 12): the predicted variance; greedy channel learning (Eq. 13).
    Chnl,
    /// J_tgt (Eq. 19): expected information innovation, connection probability x tr(Lambda^-1) (Eq. 20).
    Tgt,
    /// J_tot = J_tgt + gamma J_chnl (Eq. 21), gamma >= 0 (normalised terms).
    Tot {
        /// gamma(t) at this step (see [`GammaSchedule`]).
        gamma: f64,
    },
    /// Communication-unaware tracking: tr(Lambda^-1) alone (the sweet-spot baseline of Fig. 8).
    Unaware,
    /// The next position that minimises sigma^2_{k+1,ave} (Sec. III-A's optimal step).
    ChnlOptimal,
}

impl Objective {
    /// The names [`Self::from_name`] accepts (the environments' `planner_action` contract).
    pub const NAMES: [&'static str; 5] = ["chnl", "tgt", "tot", "unaware", "chnl_optimal"];

    /// Parses `"chnl"`, `"tgt"`, `"tot"` (needs `gamma`), `"unaware"`, `"chnl_optimal"`;
    /// `gamma` is ignored by the others.
    pub fn from_name(name: &str, gamma: Option<f64>) -> Result<Self> {
        match name {
            "chnl" => Ok(Self::Chnl),
            "tgt" => Ok(Self::Tgt),
            "tot" => {
                let gamma = gamma.ok_or_else(|| CoreError::invalid("gamma", "is required by the \"tot\" objective"))?;
                Self::Tot { gamma }.validated()
            }
            "unaware" => Ok(Self::Unaware),
            "chnl_optimal" => Ok(Self::ChnlOptimal),
            _ => Err(CoreError::invalid("objective", format!("must be one of {:?}, got {name:?}", Self::NAMES))),
        }
    }

    /// The name [`Self::from_name`] parses.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Chnl => "chnl",
            Self::Tgt => "tgt",
            Self::Tot { .. } => "tot",
            Self::Unaware => "unaware",
            Self::ChnlOptimal => "chnl_optimal",
        }
    }

    /// Checks gamma (finite, >= 0).
    pub fn validated(self) -> Result<Self> {
        if let Self::Tot { gamma } = self {
            check_non_negative("gamma", gamma)?;
        }
        Ok(self)
    }

    /// Whether the objective needs the predicted target position x^(t+1|t).
    pub fn needs_target(&self) -> bool {
        matches!(self, Self::Tgt | Self::Tot { .. } | Self::Unaware)
    }
}

/// Everything a planner decision reads: the robot's belief only, never the truth.
#[derive(Debug, Clone, Copy)]
pub struct PlanContext<'a> {
    /// The workspace (W_f for feasibility and for the average of `ChnlOptimal`).
    pub workspace: &'a Workspace,
    /// The robot's channel predictor (mean, variance, averaged variance after a measurement).
    pub predictor: &'a ChannelPredictor,
    /// The robot's position q(t) [m], in W_f.
    pub robot: Point,
    /// The predicted target position x^(t+1|t) [m] (e.g. `PacketDropKalman::predict().0`);
    /// required by `Tgt`, `Tot`, `Unaware`.
    pub target_pred: Option<Point>,
    /// The sensing model Lambda(q, x).
    pub sensing: &'a SensingModel,
    /// Upsilon_dB,T [dB]: packets below it are dropped.
    pub threshold_db: f64,
    /// The grid of the ground truth, if the truth is one value per cell (as in the
    /// environments): every belief quantity of a position (mean, variance, P(connected), the
    /// averaged variance after measuring it) is then read at the centre of its cell, where
    /// reception is decided and where a measurement is stored (ARCHITECTURE.md sec. 9), so a
    /// measured cell is known exactly. `None`: at the position itself. The sensing term
    /// tr(Lambda^-1(q, x)) always uses the position q.
    pub cells: Option<&'a Workspace>,
    /// The target's dynamics A of x(t+1) = A x(t) + zeta, for the receding-horizon planner's
    /// predictions x^(t+h|t) = A^(h-1) x^(t+1|t) ([`plan_horizon`]); `None`: A = I.
    pub target_a: Option<Mat2>,
}

/// An objective's value at one position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectiveValue {
    /// In the paper's units (see [`Objective`]).
    pub raw: f64,
    /// What the planner maximises (see [`Objective`]).
    pub normalized: f64,
}

/// tr_max = (1 + 1/rho) / eps [m^-2]: tr(Lambda^-1) at the sweet spot r = r_s, its maximum.
pub fn max_info_trace(sensing: &SensingModel) -> f64 {
    (1.0 + 1.0 / sensing.rho) / sensing.eps
}

/// An objective bound to a context, validated once per decision.
struct Evaluator<'a> {
    ctx: &'a PlanContext<'a>,
    objective: Objective,
    target: Point,
    alpha_db2: f64,
    tr_max: f64,
    /// Belief cells in W_f and sigma^2_k,ave over them (ChnlOptimal only).
    mask: Vec<bool>,
    avg_now_db2: f64,
}

impl<'a> Evaluator<'a> {
    fn new(ctx: &'a PlanContext<'a>, objective: Objective) -> Result<Self> {
        let objective = objective.validated()?;
        let sensing = ctx.sensing.validated()?;
        check_finite("threshold_db", ctx.threshold_db)?;
        let target = match (objective.needs_target(), ctx.target_pred) {
            (true, None) => {
                return Err(CoreError::invalid(
                    "target",
                    format!("the {:?} objective needs the predicted target position", objective.name()),
                ));
            }
            (_, Some(t)) => {
                check_all_finite("target", &t)?;
                t
            }
            (false, None) => [f64::NAN; 2],
        };
        let alpha_db2 = ctx.predictor.alpha_db2();
        if ctx.predictor.n_measurements() == 0 || !(alpha_db2 > 0.0) {
            return Err(CoreError::InvalidState("the channel predictor has no measurements: call fit first".into()));
        }
        let (mask, avg_now_db2) = if objective == Objective::ChnlOptimal {
            let mask: Vec<bool> = ctx.predictor.belief_grid().iter().map(|p| ctx.workspace.is_free(*p)).collect();
            if mask.is_empty() {
                return Err(CoreError::InvalidState(
                    "the chnl_optimal objective needs the predictor's belief grid: call set_belief_grid".into(),
                ));
            }
            if !mask.iter().any(|f| *f) {
                return Err(CoreError::InvalidState("no belief-grid cell lies in the free space".into()));
            }
            let avg = ctx.predictor.try_averaged_variance(Some(&mask))?;
            (mask, avg)
        } else {
            (Vec::new(), f64::NAN)
        };
        Ok(Self { ctx, objective, target, alpha_db2, tr_max: max_info_trace(&sensing), mask, avg_now_db2 })
    }

    /// Where the belief of position `q` is read: the centre of its truth cell
    /// ([`PlanContext::cells`]), or `q` itself.
    fn belief_point(&self, q: Point) -> Point {
        self.ctx.cells.and_then(|ws| ws.cell_of(q).map(|c| ws.cell_center(c))).unwrap_or(q)
    }

    /// The objective at each of `qs` (one batch: `predict_many` and
    /// `averaged_variance_after_many` are much cheaper per point than single calls).
    fn values(&self, qs: &[Point]) -> Result<Vec<ObjectiveValue>> {
        let ctx = self.ctx;
        let bq: Vec<Point> = qs.iter().map(|q| self.belief_point(*q)).collect();
        Ok(match self.objective {
            Objective::Unaware => {
                qs.iter().map(|&q| self.pointwise(q, self.target, f64::NAN, f64::NAN, f64::NAN)).collect()
            }
            Objective::ChnlOptimal => {
                let after = ctx.predictor.averaged_variance_after_many(&bq, Some(&self.mask))?;
                let out = |raw: f64| ObjectiveValue { raw, normalized: raw / self.alpha_db2 };
                after.iter().map(|a| out(self.avg_now_db2 - a)).collect()
            }
            Objective::Chnl | Objective::Tgt | Objective::Tot { .. } => {
                let (mean, var) = ctx.predictor.predict_many(&bq)?;
                qs.iter()
                    .zip(mean.iter().zip(&var))
                    .map(|(&q, (&m, &s2))| self.pointwise(q, self.target, m, s2, s2))
                    .collect()
            }
        })
    }

    /// The objective at position `q` with the target at `target`, from the belief at q's belief
    /// point (every objective but `ChnlOptimal`, which is NaN here): `var_db2` enters
    /// P(connected), `chnl_var_db2` is the variance J_chnl scores (the same for one step; the
    /// variance after the path's earlier measurements in [`plan_horizon`]).
    fn pointwise(&self, q: Point, target: Point, mean_db: f64, var_db2: f64, chnl_var_db2: f64) -> ObjectiveValue {
        let out = |raw: f64, normalized: f64| ObjectiveValue { raw, normalized };
        let info = || self.ctx.sensing.info_trace(q, target);
        match self.objective {
            Objective::Unaware => out(info(), info() / self.tr_max),
            Objective::Chnl => out(chnl_var_db2, chnl_var_db2 / self.alpha_db2),
            Objective::Tgt | Objective::Tot { .. } => {
                let gamma = if let Objective::Tot { gamma } = self.objective { gamma } else { 0.0 };
                let j = probability_above(mean_db, var_db2, self.ctx.threshold_db) * info();
                out(j + gamma * chnl_var_db2, j / self.tr_max + gamma * chnl_var_db2 / self.alpha_db2)
            }
            Objective::ChnlOptimal => out(f64::NAN, f64::NAN),
        }
    }

    /// Next positions the planner may choose: W_f, away from the base station (log10(0)).
    fn admissible(&self, q: Point) -> bool {
        self.ctx.workspace.is_free(q) && dist(q, self.ctx.predictor.config().base_station) >= MIN_BS_DISTANCE_M
    }
}

/// One greedy decision (Eq. 13, 20, 21, the unaware baseline or the optimal channel-learning
/// step): the control maximising the objective's normalised value at Psi(q(t), u) over the
/// admissible set (W_f, ||u|| <= u_max, not at the base station). `Plan::value` is the
/// normalised value; [`objective_values`] gives raw ones.
pub fn plan(ctx: &PlanContext<'_>, objective: Objective, cfg: &PlannerConfig) -> Result<Plan> {
    let cfg = cfg.validated()?;
    ctx.workspace.check_free("robot", ctx.robot)?;
    let ev = Evaluator::new(ctx, objective)?;
    greedy_batch(
        ctx.robot,
        &cfg,
        |q| ev.admissible(q),
        |qs| Ok(ev.values(qs)?.into_iter().map(|v| v.normalized).collect()),
    )
}

/// Configuration of the receding-horizon planner ([`plan_horizon`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HorizonConfig {
    /// Steps looked ahead H (1: the greedy planner, [`plan`]).
    pub horizon: usize,
    /// Paths kept per step B (beam search).
    pub beam_width: usize,
}

impl HorizonConfig {
    /// H = 12 steps, B = 16 paths (about 1 ms a decision at k = 300; BENCHMARKS.md).
    pub const DEFAULT: Self = Self { horizon: 12, beam_width: 16 };
    /// Largest horizon accepted.
    pub const MAX_HORIZON: usize = 64;
    /// Largest beam accepted.
    pub const MAX_BEAM: usize = 4096;

    /// Checks 1 <= horizon <= 64 and 1 <= beam_width <= 4096.
    pub fn validated(self) -> Result<Self> {
        if !(1..=Self::MAX_HORIZON).contains(&self.horizon) {
            return Err(CoreError::invalid(
                "horizon",
                format!("must be in 1..={}, got {}", Self::MAX_HORIZON, self.horizon),
            ));
        }
        if !(1..=Self::MAX_BEAM).contains(&self.beam_width) {
            return Err(CoreError::invalid(
                "beam_width",
                format!("must be in 1..={}, got {}", Self::MAX_BEAM, self.beam_width),
            ));
        }
        Ok(self)
    }
}

impl Default for HorizonConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A partial path of the beam search.
#[derive(Debug, Clone)]
struct PathNode {
    /// Position after the last step [m].
    pos: Point,
    /// Index of the first control in [`candidate_controls`].
    first: usize,
    /// Sum of the step values so far.
    value: f64,
    /// Belief points measured along the path (indices into the decision's cache), in order.
    path: Vec<usize>,
}

/// The non-myopic (receding-horizon) planner: the first control of the H-step path that
/// maximises the sum of the objective's normalised step values, found by beam search; the
/// robot then replans every step.
///
/// - Step h (1..=H) of a path at position p_h scores the objective there as [`plan`] does,
///   with the target predicted h steps ahead, x^(t+h|t) = A^(h-1) x^(t+1|t)
///   ([`PlanContext::target_a`]), and J_chnl replaced by the variance at p_h *after measuring
///   the path's earlier points* ([`ChannelPredictor::variance_after_path`]): kriging variances
///   do not depend on the values to be measured, so J_chnl along a path is exact.
/// - P(connected at p_h) is the current belief's Q((T - mean) / std): by the tower property
///   it is exactly the probability, given what the robot knows now, that the packet sent from
///   p_h will be received, whatever the path measures before, so the expected J_tgt along the
///   path is exact too.
/// - `Tot` keeps gamma = gamma(t) over the horizon. `ChnlOptimal` is not supported (its
///   one-step value is already O(kM) per candidate).
/// - Moves: at step 1 the greedy planner's candidate set ([`candidate_controls`], no
///   refinement); from step 2 on stay + the `n_headings` moves of length u_max (the outer
///   ring), so a decision costs about `n_candidates + B (H - 1) (n_headings + 1)` step
///   evaluations. Next positions must be admissible as in [`plan`].
/// - Beam: after each step the children are ranked by value (ties: expansion order, i.e.
///   parent rank, then control index), only the best one per end cell (of
///   [`PlanContext::cells`], or per exact end position without cells) is kept (diversity), then
///   the best `beam_width`. With a beam at least as wide as the number of paths and no cells,
///   the search is exhaustive for the objectives whose step value depends only on the
///   position and the step (`Tgt`, `Unaware`); with `Chnl`/`Tot` it is a heuristic.
/// - `horizon = 1` is exactly [`plan`] (with its refinement).
///
/// `Plan::value` is the chosen path's value, `Plan::candidate` its first control's index,
/// `Plan::evaluations` the number of step values computed.
pub fn plan_horizon(
    ctx: &PlanContext<'_>,
    objective: Objective,
    cfg: &PlannerConfig,
    hz: &HorizonConfig,
) -> Result<Plan> {
    let cfg = cfg.validated()?;
    let hz = hz.validated()?;
    if hz.horizon == 1 {
        return plan(ctx, objective, &cfg);
    }
    if objective == Objective::ChnlOptimal {
        return Err(CoreError::invalid(
            "objective",
            "\"chnl_optimal\" has no receding-horizon form; use \"chnl\" (Eq. 12) with horizon > 1",
        ));
    }
    ctx.workspace.check_free("robot", ctx.robot)?;
    let ev = Evaluator::new(ctx, objective)?;
    if let Some(a) = ctx.target_a {
        check_all_finite("target_a", &[a[0][0], a[0][1], a[1][0], a[1][1]])?;
    }
    let a = ctx.target_a.unwrap_or([[1.0, 0.0], [0.0, 1.0]]);
    let mut targets = vec![ev.target];
    for h in 1..hz.horizon {
        let x = targets[h - 1];
        targets.push([a[0][0] * x[0] + a[0][1] * x[1], a[1][0] * x[0] + a[1][1] * x[1]]);
    }
    let first_controls = candidate_controls(&cfg);
    let mut later_controls = vec![[0.0, 0.0]];
    later_controls.extend((0..cfg.n_headings).map(|j| polar(cfg.u_max_m, heading(j, cfg.n_headings))));
    let needs_belief = objective != Objective::Unaware;
    let wants_chnl = matches!(objective, Objective::Chnl | Objective::Tot { .. });

    // Beliefs of the belief points met so far, keyed by the point's bits.
    let mut cache: Vec<PointBelief> = Vec::new();
    let mut index: std::collections::HashMap<[u64; 2], usize> = std::collections::HashMap::new();
    let key = |p: Point| [p[0].to_bits(), p[1].to_bits()];
    let mut beam = vec![PathNode { pos: ctx.robot, first: usize::MAX, value: 0.0, path: Vec::new() }];
    let mut evaluations = 0;
    for (h, target) in targets.iter().enumerate() {
        let controls = if h == 0 { &first_controls } else { &later_controls };
        // Children in expansion order (parent rank, then control index).
        let mut children: Vec<(usize, usize, Point)> = Vec::new();
        for (b, node) in beam.iter().enumerate() {
            for (c, u) in controls.iter().enumerate() {
                let p = step(node.pos, *u);
                if ev.admissible(p) {
                    children.push((b, c, p));
                }
            }
        }
        if children.is_empty() {
            return Err(CoreError::InvalidState(format!(
                "no admissible control: every candidate step from {:?} leaves the free space",
                ctx.robot
            )));
        }
        let belief_pts: Vec<Point> = children.iter().map(|&(_, _, p)| ev.belief_point(p)).collect();
        if needs_belief {
            let mut new_pts = Vec::new();
            for bp in &belief_pts {
                if let std::collections::hash_map::Entry::Vacant(e) = index.entry(key(*bp)) {
                    e.insert(cache.len() + new_pts.len());
                    new_pts.push(*bp);
                }
            }
            cache.extend(ctx.predictor.point_beliefs(&new_pts)?);
        }
        let mut scored: Vec<PathNode> = Vec::with_capacity(children.len());
        for (&(b, c, p), bp) in children.iter().zip(&belief_pts) {
            let parent = &beam[b];
            let mut path = parent.path.clone();
            let (mean, var, chnl_var) = if needs_belief {
                let i = index[&key(*bp)];
                let pb = &cache[i];
                let chnl_var = if wants_chnl {
                    let refs: Vec<&PointBelief> = parent.path.iter().map(|&j| &cache[j]).collect();
                    ctx.predictor.variance_after_path(pb, &refs)
                } else {
                    pb.var_db2
                };
                path.push(i);
                (pb.mean_db, pb.var_db2, chnl_var)
            } else {
                (f64::NAN, f64::NAN, f64::NAN)
            };
            let v = ev.pointwise(p, *target, mean, var, chnl_var).normalized;
            if !v.is_finite() {
                return Err(CoreError::InvalidState(format!("the objective is not finite at {p:?}: {v}")));
            }
            let first = if h == 0 { c } else { parent.first };
            scored.push(PathNode { pos: p, first, value: parent.value + v, path });
        }
        evaluations += scored.len();
        // A stable sort: ties keep the expansion order. Then the best per end cell, then the best B.
        let mut ranked: Vec<(PathNode, [u64; 2])> =
            scored.into_iter().zip(belief_pts.iter().map(|p| key(*p))).collect();
        ranked.sort_by(|a, b| b.0.value.total_cmp(&a.0.value));
        let mut seen = std::collections::HashSet::new();
        beam = ranked.into_iter().filter(|(_, k)| seen.insert(*k)).map(|(node, _)| node).take(hz.beam_width).collect();
    }
    let best = &beam[0];
    let u = first_controls[best.first];
    Ok(Plan { u, next: step(ctx.robot, u), value: best.value, candidate: best.first, evaluations })
}

/// The objective at each of `points` [m] (any finite positions, feasible or not; not at the
/// base station), from the same context as [`plan`] (`ctx.robot` is not used).
pub fn objective_values(ctx: &PlanContext<'_>, objective: Objective, points: &[Point]) -> Result<Vec<ObjectiveValue>> {
    let ev = Evaluator::new(ctx, objective)?;
    for q in points {
        check_all_finite("points", q)?;
        if objective != Objective::Unaware {
            checked_regressor("points", *q, ctx.predictor.config().base_station)?;
        }
    }
    ev.values(points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn open(side: f64) -> Workspace {
        Workspace::new((0.0, side), (0.0, side), 1.0, &[]).unwrap()
    }

    pub(super) fn brute_force(
        ws: &Workspace,
        robot: Point,
        cfg: &PlannerConfig,
        f: &dyn Fn(Point) -> f64,
    ) -> (usize, f64) {
        let mut best = (usize::MAX, f64::NEG_INFINITY);
        for (i, u) in candidate_controls(cfg).into_iter().enumerate() {
            let next = step(robot, u);
            if ws.is_free(next) && f(next) > best.1 {
                best = (i, f(next));
            }
        }
        best
    }

    #[test]
    fn config_is_validated_and_names_u_max() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = PlannerConfig::with_u_max(bad).unwrap_err();
            assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "u_max"), "{e}");
        }
        let e = PlannerConfig { n_headings: 0, ..PlannerConfig::DEFAULT }.validated().unwrap_err();
        assert!(e.to_string().contains("n_headings"));
        let e = PlannerConfig { n_radii: 0, ..PlannerConfig::DEFAULT }.validated().unwrap_err();
        assert!(e.to_string().contains("n_radii"));
        let e = greedy(&open(10.0), [5.0, 5.0], &PlannerConfig { u_max_m: f64::NAN, ..PlannerConfig::DEFAULT }, |_| {
            Ok(0.0)
        })
        .unwrap_err();
        assert!(e.to_string().contains("u_max"));
    }

    #[test]
    fn candidates_are_ordered_stay_rings_headings() {
        let cfg = PlannerConfig { u_max_m: 2.0, n_headings: 4, n_radii: 2, refine: false };
        let c = candidate_controls(&cfg);
        assert_eq!(c.len(), cfg.n_candidates());
        assert_eq!(c[0], [0.0, 0.0]);
        assert_relative_eq!(c[1][0], 1.0);
        assert_relative_eq!(c[2][1], 1.0);
        assert_relative_eq!(c[5][0], 2.0);
        assert_relative_eq!(c[8][1], -2.0);
        for u in &c {
            assert!(u[0].hypot(u[1]) <= 2.0 * (1.0 + 1e-15));
        }
    }

    #[test]
    fn constant_objective_stays_put() {
        let plan = greedy(&open(10.0), [5.0, 5.0], &PlannerConfig::DEFAULT, |_| Ok(1.0)).unwrap();
        assert_eq!(plan.u, [0.0, 0.0]);
        assert_eq!(plan.candidate, 0);
    }

    #[test]
    fn refinement_finds_an_interior_optimum_between_candidates() {
        // Peak at robot + (0.37, 0.21): no candidate is there; refinement gets within 1 mm.
        let (robot, peak) = ([5.0, 5.0], [5.37, 5.21]);
        let f = |p: Point| Ok(-((p[0] - peak[0]).powi(2) + (p[1] - peak[1]).powi(2)));
        let coarse = greedy(&open(10.0), robot, &PlannerConfig { refine: false, ..PlannerConfig::DEFAULT }, f).unwrap();
        let fine = greedy(&open(10.0), robot, &PlannerConfig::DEFAULT, f).unwrap();
        assert!(fine.value >= coarse.value);
        assert!((fine.next[0] - peak[0]).hypot(fine.next[1] - peak[1]) < 1e-3, "{fine:?}");
        assert!(coarse.value < -1e-3);
    }

    #[test]
    fn refinement_slides_along_the_disk_boundary() {
        // Far goal at heading 0.3 rad: the optimum is u = u_max (cos 0.3, sin 0.3).
        let goal = [5.0 + 100.0 * 0.3f64.cos(), 5.0 + 100.0 * 0.3f64.sin()];
        let f = |p: Point| Ok(-(p[0] - goal[0]).hypot(p[1] - goal[1]));
        let plan = greedy(
            &Workspace::new((0.0, 200.0), (0.0, 200.0), 1.0, &[]).unwrap(),
            [5.0, 5.0],
            &PlannerConfig::DEFAULT,
            f,
        )
        .unwrap();
        assert_relative_eq!(plan.u[0].hypot(plan.u[1]), 1.0, max_relative = 1e-12);
        assert!((plan.u[1].atan2(plan.u[0]) - 0.3).abs() < 1e-3, "{plan:?}");
    }

    #[test]
    fn stay_best_refines_outwards() {
        // Peak at robot + 0.1 (1, 1) / sqrt 2: inside the innermost ring (radius 0.25).
        let peak = [5.0 + 0.1 / 2f64.sqrt(), 5.0 + 0.1 / 2f64.sqrt()];
        let f = |p: Point| Ok(-((p[0] - peak[0]).powi(2) + (p[1] - peak[1]).powi(2)));
        let plan = greedy(&open(10.0), [5.0, 5.0], &PlannerConfig::DEFAULT, f).unwrap();
        assert_eq!(plan.candidate, 0);
        assert!((plan.next[0] - peak[0]).hypot(plan.next[1] - peak[1]) < 2e-3, "{plan:?}");
    }

    #[test]
    fn errors_are_reported() {
        let ws = Workspace::new((0.0, 10.0), (0.0, 10.0), 1.0, &[[4.0, 4.0, 6.0, 6.0]]).unwrap();
        assert!(matches!(
            greedy(&ws, [5.0, 5.0], &PlannerConfig::DEFAULT, |_| Ok(0.0)),
            Err(CoreError::OutsideWorkspace { .. })
        ));
        let e = greedy(&ws, [1.0, 1.0], &PlannerConfig::DEFAULT, |_| Ok(f64::NAN)).unwrap_err();
        assert!(matches!(e, CoreError::InvalidState(_)));
        let e = greedy(&ws, [1.0, 1.0], &PlannerConfig::DEFAULT, |_| Err(CoreError::invalid("target", "missing")))
            .unwrap_err();
        assert!(e.to_string().contains("target"));
        let e = greedy_constrained([1.0, 1.0], &PlannerConfig::DEFAULT, |_| false, |_| Ok(0.0)).unwrap_err();
        assert!(matches!(e, CoreError::InvalidState(_)));
    }

    #[test]
    fn autotraits() {
        fn has<T: Send + Sync>() {}
        has::<PlannerConfig>();
        has::<Plan>();
    }

    fn workspace_with(obstacles: &[[f64; 4]]) -> Workspace {
        Workspace::new((0.0, 20.0), (0.0, 20.0), 1.0, obstacles).unwrap()
    }

    prop_compose! {
        fn scene()(
            obs in prop::collection::vec((0.0..18.0f64, 0.0..18.0f64, 0.2..3.0f64, 0.2..3.0f64), 0..6),
            robot in (0.0..20.0f64, 0.0..20.0f64),
            peak in (-5.0..25.0f64, -5.0..25.0f64),
            wiggle in 0.0..3.0f64,
            u_max in 0.1..4.0f64,
            n_headings in 1usize..24,
            n_radii in 1usize..6,
        ) -> (Vec<[f64; 4]>, Point, Point, f64, PlannerConfig) {
            let obstacles = obs.iter().map(|&(x, y, w, h)| [x, y, x + w, y + h]).collect();
            (obstacles, [robot.0, robot.1], [peak.0, peak.1], wiggle, PlannerConfig { u_max_m: u_max, n_headings, n_radii, refine: false })
        }
    }

    proptest! {
        #[test]
        fn choice_is_the_brute_force_argmax_and_refinement_never_worse((obstacles, robot, peak, wiggle, cfg) in scene()) {
            let ws = workspace_with(&obstacles);
            prop_assume!(ws.is_free(robot));
            // Multi-modal objective: a bump plus a ripple.
            let f = move |p: Point| -((p[0] - peak[0]).powi(2) + (p[1] - peak[1]).powi(2)).sqrt() + wiggle * (p[0] * 1.7).sin() * (p[1] * 1.3).cos();
            let (idx, v) = brute_force(&ws, robot, &cfg, &f);
            let coarse = greedy(&ws, robot, &cfg, |p| Ok(f(p))).unwrap();
            prop_assert_eq!(coarse.candidate, idx);
            prop_assert_eq!(coarse.value, v);
            prop_assert_eq!(coarse.u, candidate_controls(&cfg)[idx]);
            let fine = greedy(&ws, robot, &PlannerConfig { refine: true, ..cfg }, |p| Ok(f(p))).unwrap();
            prop_assert!(fine.value >= v);
            prop_assert_eq!(fine.value, f(fine.next));
            for plan in [coarse, fine] {
                prop_assert!(ws.is_free(plan.next));
                prop_assert_eq!(plan.next, step(robot, plan.u));
                prop_assert!(plan.u[0].hypot(plan.u[1]) <= cfg.u_max_m * (1.0 + 1e-12));
            }
        }
    }
}

#[cfg(test)]
mod objective_tests {
    use super::*;
    use crate::prediction::PredictorConfig;
    use approx::assert_relative_eq;

    const BS: Point = [30.0, 30.0];

    fn ws() -> Workspace {
        Workspace::new((0.0, 50.0), (0.0, 50.0), 1.0, &[[10.0, 10.0, 20.0, 14.0]]).unwrap()
    }

    /// A predictor with known parameters (Eq. 11) or estimated theta (Eq. 10), fitted to a
    /// deterministic scatter of positions.
    fn predictor(theta_known: bool, k: usize) -> ChannelPredictor {
        let pts: Vec<Point> = (0..k)
            .map(|i| {
                let t = i as f64;
                [2.0 + (t * 7.31) % 46.0, 2.0 + (t * 3.17 + 0.5 * t * t * 0.013) % 46.0]
            })
            .collect();
        let y: Vec<f64> = pts
            .iter()
            .enumerate()
            .map(|(i, p)| -12.89 - 30.0 * dist(*p, BS).log10() + (i as f64 * 1.3).sin())
            .collect();
        let cfg = PredictorConfig {
            base_station: BS,
            theta: theta_known.then_some([-12.89, 3.0]),
            alpha_db2: Some(4.0),
            beta_m: Some(10.0),
            noise_var_db2: 0.0,
        };
        let mut p = ChannelPredictor::new(cfg).unwrap();
        p.fit(&pts, &y).unwrap();
        p.set_belief_grid(ws().regrid(16, 16).unwrap().grid_points()).unwrap();
        p
    }

    fn ctx<'a>(
        ws: &'a Workspace,
        p: &'a ChannelPredictor,
        s: &'a SensingModel,
        robot: Point,
        target: Option<Point>,
    ) -> PlanContext<'a> {
        PlanContext {
            workspace: ws,
            predictor: p,
            robot,
            target_pred: target,
            sensing: s,
            threshold_db: -55.0,
            cells: None,
            target_a: None,
        }
    }

    type Case<'a> = (Objective, Box<dyn Fn(Point) -> f64 + 'a>);

    const COARSE: PlannerConfig = PlannerConfig { u_max_m: 2.0, n_headings: 12, n_radii: 3, refine: false };

    /// The brute-force argmax of the generic tests, on the coarse candidate set.
    fn brute(ws: &Workspace, robot: Point, f: impl Fn(Point) -> f64) -> (usize, f64) {
        super::tests::brute_force(ws, robot, &COARSE, &f)
    }

    #[test]
    fn names_round_trip() {
        for name in Objective::NAMES {
            assert_eq!(Objective::from_name(name, Some(0.5)).unwrap().name(), name);
        }
        assert_eq!(Objective::from_name("tot", Some(0.5)).unwrap(), Objective::Tot { gamma: 0.5 });
        let e = Objective::from_name("tot", None).unwrap_err();
        assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "gamma"));
        assert!(Objective::from_name("tot", Some(-1.0)).is_err());
        let e = Objective::from_name("greedy", None).unwrap_err();
        assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "objective"));
    }

    #[test]
    fn gamma_schedules() {
        assert_eq!(GammaSchedule::from_spec("constant", 2.0, None, None, None).unwrap().gamma(9), 2.0);
        let e = GammaSchedule::from_spec("exponential", 2.0, Some(0.5), None, None).unwrap();
        assert_relative_eq!(e.gamma(3), 0.25);
        let s = GammaSchedule::from_spec("step", 1.0, None, Some(3.0), Some(4)).unwrap();
        assert_eq!([s.gamma(0), s.gamma(3), s.gamma(4), s.gamma(100)], [1.0, 1.0, 3.0, 3.0]);
        assert!(
            GammaSchedule::from_spec("exponential", 2.0, None, None, None).unwrap_err().to_string().contains("decay")
        );
        assert!(GammaSchedule::from_spec("exponential", 2.0, Some(0.0), None, None).is_err());
        assert!(
            GammaSchedule::from_spec("step", 1.0, None, Some(-3.0), Some(4)).unwrap_err().to_string().contains("g1")
        );
        assert!(GammaSchedule::Constant(f64::NAN).validated().is_err());
        assert!(GammaSchedule::from_spec("cosine", 1.0, None, None, None).is_err());
    }

    #[test]
    fn each_objective_is_the_brute_force_argmax() {
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let tr_max = max_info_trace(&s);
        let (robot, target) = ([24.0, 22.0], [27.0, 25.0]);
        for known in [true, false] {
            let p = predictor(known, 40);
            let c = ctx(&ws, &p, &s, robot, Some(target));
            let var = |q| p.predict(q).unwrap().1;
            let jt = |q| p.connection_probability(q, -55.0).unwrap() * s.info_trace(q, target) / tr_max;
            let cases: [Case<'_>; 4] = [
                (Objective::Chnl, Box::new(|q| var(q) / 4.0)),
                (Objective::Tgt, Box::new(jt)),
                (Objective::Tot { gamma: 0.7 }, Box::new(|q| jt(q) + 0.7 * var(q) / 4.0)),
                (Objective::Unaware, Box::new(|q| s.info_trace(q, target) / tr_max)),
            ];
            for (obj, f) in cases {
                let plan = plan(&c, obj, &COARSE).unwrap();
                let (idx, v) = brute(&ws, robot, f);
                assert_eq!(plan.candidate, idx, "{obj:?}");
                assert_relative_eq!(plan.value, v, max_relative = 1e-12);
                let refined = super::plan(&c, obj, &PlannerConfig { refine: true, ..COARSE }).unwrap();
                assert!(refined.value >= plan.value);
                let ov = objective_values(&c, obj, &[refined.next]).unwrap()[0];
                assert_eq!(ov.normalized, refined.value);
            }
        }
    }

    #[test]
    fn chnl_optimal_maximises_the_averaged_variance_reduction() {
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(false, 30);
        let robot = [40.0, 8.0];
        let c = ctx(&ws, &p, &s, robot, None);
        let mask: Vec<bool> = p.belief_grid().iter().map(|q| ws.is_free(*q)).collect();
        let now = p.averaged_variance(Some(&mask));
        let plan = plan(&c, Objective::ChnlOptimal, &COARSE).unwrap();
        let (idx, v) =
            brute(&ws, robot, |q| (now - p.averaged_variance_after(q, Some(&mask)).unwrap()) / p.alpha_db2());
        assert_eq!(plan.candidate, idx);
        assert_relative_eq!(plan.value, v, max_relative = 1e-12);
        assert!(plan.value > 0.0);
        let raw = objective_values(&c, Objective::ChnlOptimal, &[plan.next]).unwrap()[0].raw;
        assert_relative_eq!(raw, v * p.alpha_db2(), max_relative = 1e-12);
    }

    #[test]
    fn gamma_interpolates_between_tracking_and_learning() {
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(true, 40);
        let c = ctx(&ws, &p, &s, [24.0, 22.0], Some([27.0, 25.0]));
        let tgt = plan(&c, Objective::Tgt, &COARSE).unwrap();
        let chnl = plan(&c, Objective::Chnl, &COARSE).unwrap();
        assert_eq!(plan(&c, Objective::Tot { gamma: 0.0 }, &COARSE).unwrap().candidate, tgt.candidate);
        assert_eq!(plan(&c, Objective::Tot { gamma: 1e9 }, &COARSE).unwrap().candidate, chnl.candidate);
    }

    #[test]
    fn unaware_stays_at_the_sweet_spot() {
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(true, 10);
        let c = ctx(&ws, &p, &s, [30.0, 40.0], Some([30.0, 45.0]));
        let plan = plan(&c, Objective::Unaware, &PlannerConfig::DEFAULT).unwrap();
        assert_eq!(plan.u, [0.0, 0.0]);
        assert_relative_eq!(plan.value, 1.0, max_relative = 1e-12);
    }

    #[test]
    fn missing_or_bad_inputs_are_named() {
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(true, 10);
        for obj in [Objective::Tgt, Objective::Tot { gamma: 1.0 }, Objective::Unaware] {
            let e = plan(&ctx(&ws, &p, &s, [30.0, 40.0], None), obj, &COARSE).unwrap_err();
            assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "target"), "{e}");
        }
        let e = plan(&ctx(&ws, &p, &s, [30.0, 40.0], Some([f64::NAN, 0.0])), Objective::Tgt, &COARSE).unwrap_err();
        assert!(e.to_string().contains("target"));
        let e = plan(&ctx(&ws, &p, &s, [15.0, 12.0], None), Objective::Chnl, &COARSE).unwrap_err();
        assert!(matches!(e, CoreError::OutsideWorkspace { .. }));
        let mut c = ctx(&ws, &p, &s, [30.0, 40.0], None);
        c.threshold_db = f64::NAN;
        assert!(plan(&c, Objective::Chnl, &COARSE).unwrap_err().to_string().contains("threshold_db"));
        let bad = SensingModel { eps: 0.0, ..SensingModel::DEFAULT };
        assert!(
            plan(&ctx(&ws, &p, &bad, [30.0, 40.0], None), Objective::Chnl, &COARSE)
                .unwrap_err()
                .to_string()
                .contains("eps")
        );
        let bare = ChannelPredictor::new(*p.config()).unwrap();
        assert!(matches!(
            plan(&ctx(&ws, &bare, &s, [30.0, 40.0], None), Objective::Chnl, &COARSE),
            Err(CoreError::InvalidState(_))
        ));
        let mut no_grid = ChannelPredictor::new(*p.config()).unwrap();
        no_grid.fit(p.measurements().0, p.measurements().1).unwrap();
        assert!(matches!(
            plan(&ctx(&ws, &no_grid, &s, [30.0, 40.0], None), Objective::ChnlOptimal, &COARSE),
            Err(CoreError::InvalidState(_))
        ));
    }

    /// Every path of `h` steps over the horizon planner's moves (first: `cfg`'s candidates,
    /// then stay + the outer ring), as (first control index, positions).
    fn all_paths(robot: Point, cfg: &PlannerConfig, h: usize) -> Vec<(usize, Vec<Point>)> {
        let first = candidate_controls(cfg);
        let mut later = vec![[0.0, 0.0]];
        later.extend((0..cfg.n_headings).map(|j| polar(cfg.u_max_m, heading(j, cfg.n_headings))));
        let mut paths: Vec<(usize, Vec<Point>)> =
            first.iter().enumerate().map(|(i, u)| (i, vec![step(robot, *u)])).collect();
        for _ in 1..h {
            paths = paths
                .into_iter()
                .flat_map(|(i, p)| {
                    later.iter().map(move |u| {
                        let mut q = p.clone();
                        q.push(step(*p.last().unwrap(), *u));
                        (i, q)
                    })
                })
                .collect();
        }
        paths
    }

    #[test]
    fn horizon_one_is_the_greedy_planner() {
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(false, 40);
        let c = ctx(&ws, &p, &s, [24.0, 22.0], Some([27.0, 25.0]));
        for obj in [Objective::Chnl, Objective::Tgt, Objective::Tot { gamma: 0.4 }, Objective::Unaware] {
            let one = HorizonConfig { horizon: 1, beam_width: 3 };
            assert_eq!(
                plan_horizon(&c, obj, &PlannerConfig::DEFAULT, &one).unwrap(),
                plan(&c, obj, &PlannerConfig::DEFAULT).unwrap()
            );
        }
        let e = plan_horizon(&c, Objective::ChnlOptimal, &COARSE, &HorizonConfig::DEFAULT).unwrap_err();
        assert!(e.to_string().contains("objective"));
        for (h, b, name) in [(0, 4, "horizon"), (65, 4, "horizon"), (3, 0, "beam_width")] {
            let e =
                plan_horizon(&c, Objective::Tgt, &COARSE, &HorizonConfig { horizon: h, beam_width: b }).unwrap_err();
            assert!(matches!(&e, CoreError::InvalidParameter { name: n, .. } if n == name), "{e}");
        }
    }

    #[test]
    fn a_wide_beam_is_the_exhaustive_search() {
        // Brute force over every path: the tracking objective with the target moving by A, and
        // J_chnl along the path from a predictor that really adds the path's measurements.
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let tr_max = max_info_trace(&s);
        let cfg = PlannerConfig { u_max_m: 2.0, n_headings: 4, n_radii: 1, refine: false };
        let a: Mat2 = [[0.9, -0.2], [0.25, 0.95]];
        let (robot, x1) = ([24.0, 22.0], [27.0, 25.0]);
        for known in [true, false] {
            let p = predictor(known, 40);
            let mut c = ctx(&ws, &p, &s, robot, Some(x1));
            c.target_a = Some(a);
            let tgt_value = |path: &[Point]| {
                let mut x = x1;
                let mut v = 0.0;
                for q in path {
                    v += p.connection_probability(*q, -55.0).unwrap() * s.info_trace(*q, x) / tr_max;
                    x = [a[0][0] * x[0] + a[0][1] * x[1], a[1][0] * x[0] + a[1][1] * x[1]];
                }
                v
            };
            let chnl_value = |path: &[Point]| {
                let mut added = p.clone();
                let mut v = 0.0;
                for q in path {
                    v += added.predict(*q).unwrap().1 / 4.0;
                    if !added.measurements().0.contains(q) {
                        added.add(*q, -60.0).unwrap();
                    }
                }
                v
            };
            for (obj, h, f) in
                [(Objective::Tgt, 3, &tgt_value as &dyn Fn(&[Point]) -> f64), (Objective::Chnl, 2, &chnl_value)]
            {
                let paths = all_paths(robot, &cfg, h);
                let best = paths.iter().map(|(_, q)| f(q)).fold(f64::NEG_INFINITY, f64::max);
                let plan = plan_horizon(&c, obj, &cfg, &HorizonConfig { horizon: h, beam_width: paths.len() }).unwrap();
                assert_relative_eq!(plan.value, best, max_relative = 1e-9);
                let chosen = paths
                    .iter()
                    .filter(|(i, _)| *i == plan.candidate)
                    .map(|(_, q)| f(q))
                    .fold(f64::NEG_INFINITY, f64::max);
                assert_relative_eq!(chosen, best, max_relative = 1e-9);
                // A narrow beam can only do worse.
                let narrow = plan_horizon(&c, obj, &cfg, &HorizonConfig { horizon: h, beam_width: 2 }).unwrap();
                assert!(narrow.value <= plan.value * (1.0 + 1e-12), "{obj:?}");
            }
        }
    }

    #[test]
    fn the_belief_is_read_at_cell_centres() {
        // With `cells`, every position of a cell scores the belief at its centre, and the
        // sensing term at the position itself.
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(true, 20);
        let centre = ws.cell_center(ws.cell_of(p.measurements().0[3]).unwrap());
        let mut c = ctx(&ws, &p, &s, [24.0, 22.0], Some([27.0, 25.0]));
        c.cells = Some(&ws);
        let inside = [centre[0] + 0.3, centre[1] - 0.2];
        let v = objective_values(&c, Objective::Chnl, &[inside, centre]).unwrap();
        assert_eq!(v[0], v[1]);
        assert_eq!(v[1].raw, p.predict(centre).unwrap().1);
        let t = objective_values(&c, Objective::Tgt, &[inside]).unwrap()[0].raw;
        let want = p.connection_probability(centre, -55.0).unwrap() * s.info_trace(inside, [27.0, 25.0]);
        assert_relative_eq!(t, want, max_relative = 1e-12);
    }

    #[test]
    fn the_base_station_is_never_chosen() {
        // The candidate at heading pi/2, radius 5 lands exactly on q_b.
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(true, 10);
        let c = ctx(&ws, &p, &s, [30.0, 25.0], Some([30.0, 31.0]));
        let cfg = PlannerConfig { u_max_m: 5.0, n_headings: 4, n_radii: 1, refine: true };
        let plan = plan(&c, Objective::Tgt, &cfg).unwrap();
        assert!(dist(plan.next, BS) >= MIN_BS_DISTANCE_M);
    }
}
