//! The receding-horizon (non-myopic) planner: beam search over H-step paths of the objectives
//! (Eq. 12, 19, 21 summed along the path), replanned every step.
//!
//! | paper / here | code | unit |
//! |---|---|---|
//! | horizon H, beam width B | [`HorizonConfig`] | steps, paths |
//! | x^(t+h\|t) = A^(h-1) x^(t+1\|t) | [`PlanContext::target_a`](super::PlanContext::target_a) | m |
//! | sigma^2_dB(p_h \| path's earlier points) (J_chnl along the path) | `ChannelPredictor::variance_after_path` | dB^2 |
//! | Prob{connected at p_h} = Q((T - mean) / sd) of the current belief (J_tgt along the path) | `objectives::Evaluator` | - |
//! | value of a path: sum over h = 1..H of the normalised step values | [`Plan::value`] | - |
//!
//! See [`plan_horizon`] for why both terms are exact along a path, the move set and the beam's
//! tie-breaking; `H = 1` is the greedy planner ([`plan`]).

use super::greedy::{Plan, PlannerConfig, candidate_controls, heading, plan, polar, step};
use super::objectives::{Evaluator, Objective, PlanContext};
use crate::error::{CoreError, Result, check_all_finite};
use crate::geometry::Point;
use crate::prediction::PointBelief;

/// Configuration of the receding-horizon planner ([`plan_horizon`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HorizonConfig {
    /// Steps looked ahead H (1: the greedy planner, [`plan`]).
    pub horizon: usize,
    /// Paths kept per step B (beam search).
    pub beam_width: usize,
}

impl HorizonConfig {
    /// The `nonmyopic` planner's defaults, H = 12 steps, B = 16 paths (about 1 ms a decision at
    /// k = 300; BENCHMARKS.md). The one place these numbers live: the binding exports them as
    /// `commaware.NONMYOPIC_HORIZON`, `commaware.NONMYOPIC_BEAM_WIDTH`.
    pub const DEFAULT: Self = Self { horizon: 12, beam_width: 16 };
    /// `planner_action`'s defaults: H = 1, the greedy planner ([`plan`]), and the beam width of
    /// [`Self::DEFAULT`] for a horizon given alone (`commaware.GREEDY_HORIZON`).
    pub const GREEDY: Self = Self { horizon: 1, beam_width: Self::DEFAULT.beam_width };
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
///   the path's earlier points* ([`ChannelPredictor::variance_after_path`](crate::prediction::ChannelPredictor::variance_after_path)): kriging variances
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

#[cfg(test)]
mod tests {
    use super::super::fixtures::{COARSE, ctx, predictor, ws};
    use super::*;
    use crate::planning::max_info_trace;
    use crate::tracking::{Mat2, SensingModel};
    use approx::assert_relative_eq;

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
}
