//! The planners' objectives (Sec. III, Eq. 12, 19, 21) and the weight gamma(t) of J_tot.
//!
//! | paper | code | unit |
//! |---|---|---|
//! | J_chnl(q) = sigma^2_dB,k(q) (Eq. 12; its argmax is Eq. 13) | [`Objective::Chnl`] | dB^2 |
//! | J_tgt(q) = Prob{connected at q} tr(Lambda^-1(q, x^(t+1\|t))) (Eq. 19; argmax Eq. 20) | [`Objective::Tgt`] | m^-2 |
//! | J_tot = J_tgt + gamma(t) J_chnl (Eq. 21) | [`Objective::Tot`] | - (normalised) |
//! | gamma(t) | [`GammaSchedule`] | - |
//! | tr(Lambda^-1(q, x^(t+1\|t))) alone (comm-unaware baseline) | [`Objective::Unaware`] | m^-2 |
//! | sigma^2_k,ave - sigma^2_k+1,ave(q) (Sec. III-A's optimal step) | [`Objective::ChnlOptimal`] | dB^2 |
//! | Upsilon_dB,T | [`PlanContext::threshold_db`] | dB |
//! | x^(t+1\|t) | [`PlanContext::target_pred`] | m |
//! | tr_max = (1 + 1/rho) / eps | [`max_info_trace`] | m^-2 |
//!
//! Prob{connected at q} = Q((T - mean(q)) / sd(q)) from the predictor's mean (Eq. 7) and
//! variance (Eq. 10/11). Every planner reads the objectives through one [`PlanContext`] (the
//! robot's belief, never the truth); [`objective_values`] evaluates them at arbitrary points.

use crate::channel::{MIN_BS_DISTANCE_M, checked_regressor};
use crate::error::{CoreError, Result, check_all_finite, check_finite, check_non_negative};
use crate::geometry::{Point, Workspace, dist};
use crate::prediction::{ChannelPredictor, probability_above};
use crate::tracking::{Mat2, SensingModel};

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
    /// predictions x^(t+h|t) = A^(h-1) x^(t+1|t) ([`plan_horizon`](super::plan_horizon)); `None`: A = I.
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
pub(super) struct Evaluator<'a> {
    ctx: &'a PlanContext<'a>,
    objective: Objective,
    pub(super) target: Point,
    alpha_db2: f64,
    tr_max: f64,
    /// Belief cells in W_f and sigma^2_k,ave over them (ChnlOptimal only).
    mask: Vec<bool>,
    avg_now_db2: f64,
}

impl<'a> Evaluator<'a> {
    pub(super) fn new(ctx: &'a PlanContext<'a>, objective: Objective) -> Result<Self> {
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
    pub(super) fn belief_point(&self, q: Point) -> Point {
        self.ctx.cells.and_then(|ws| ws.cell_of(q).map(|c| ws.cell_center(c))).unwrap_or(q)
    }

    /// The objective at each of `qs` (one batch: `predict_many` and
    /// `averaged_variance_after_many` are much cheaper per point than single calls).
    pub(super) fn values(&self, qs: &[Point]) -> Result<Vec<ObjectiveValue>> {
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
    pub(super) fn pointwise(
        &self,
        q: Point,
        target: Point,
        mean_db: f64,
        var_db2: f64,
        chnl_var_db2: f64,
    ) -> ObjectiveValue {
        let p_connected = match self.objective {
            Objective::Tgt | Objective::Tot { .. } => self.connection_probability(mean_db, var_db2),
            _ => f64::NAN,
        };
        self.pointwise_connected(q, target, p_connected, chnl_var_db2)
    }

    /// Prob{connected} = Q((T - mean) / sd) of a belief (`mean_db` [dB], `var_db2` [dB^2]).
    pub(super) fn connection_probability(&self, mean_db: f64, var_db2: f64) -> f64 {
        probability_above(mean_db, var_db2, self.ctx.threshold_db)
    }

    /// [`Self::pointwise`] given P(connected) at q's belief point
    /// ([`Self::connection_probability`], read by `Tgt` and `Tot` only): the beam search
    /// computes it once per belief point and decision.
    pub(super) fn pointwise_connected(
        &self,
        q: Point,
        target: Point,
        p_connected: f64,
        chnl_var_db2: f64,
    ) -> ObjectiveValue {
        let out = |raw: f64, normalized: f64| ObjectiveValue { raw, normalized };
        let info = || self.ctx.sensing.info_trace(q, target);
        match self.objective {
            Objective::Unaware => out(info(), info() / self.tr_max),
            Objective::Chnl => out(chnl_var_db2, chnl_var_db2 / self.alpha_db2),
            Objective::Tgt | Objective::Tot { .. } => {
                let gamma = if let Objective::Tot { gamma } = self.objective { gamma } else { 0.0 };
                let j = p_connected * info();
                out(j + gamma * chnl_var_db2, j / self.tr_max + gamma * chnl_var_db2 / self.alpha_db2)
            }
            Objective::ChnlOptimal => out(f64::NAN, f64::NAN),
        }
    }

    /// Next positions the planner may choose: W_f, away from the base station (log10(0)).
    pub(super) fn admissible(&self, q: Point) -> bool {
        self.ctx.workspace.is_free(q) && dist(q, self.ctx.predictor.config().base_station) >= MIN_BS_DISTANCE_M
    }
}

/// The objective at each of `points` [m] (any finite positions, feasible or not; not at the
/// base station), from the same context as [`plan`](super::plan) (`ctx.robot` is not used).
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
    use super::super::fixtures::{BS, COARSE, brute, ctx, predictor, ws};
    use super::*;
    use crate::planning::{PlannerConfig, plan};
    use approx::assert_relative_eq;

    type Case<'a> = (Objective, Box<dyn Fn(Point) -> f64 + 'a>);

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
                let refined = crate::planning::plan(&c, obj, &PlannerConfig { refine: true, ..COARSE }).unwrap();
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
