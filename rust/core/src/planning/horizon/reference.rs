//! The beam search as first written (one `variance_after_path` from scratch per child, the
//! path's belief points cloned per child), kept verbatim as the reference that the faster
//! [`plan_horizon`](super::plan_horizon) must equal bit for bit (tests only).

use super::super::greedy::{Plan, PlannerConfig, candidate_controls, heading, plan, polar, step};
use super::super::objectives::{Evaluator, Objective, PlanContext};
use super::HorizonConfig;
use crate::error::{CoreError, Result, check_all_finite};
use crate::geometry::Point;
use crate::prediction::PointBelief;

/// A partial path of the beam search.
#[derive(Debug, Clone)]
struct PathNode {
    pos: Point,
    first: usize,
    value: f64,
    path: Vec<usize>,
}

/// [`plan_horizon`](super::plan_horizon) as first written.
pub(super) fn plan_horizon_reference(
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
