//! Fixtures shared by the planners' tests: brute-force argmax, a workspace with an obstacle and
//! a fitted predictor.

use super::greedy::{PlannerConfig, candidate_controls, step};
use super::objectives::PlanContext;
use crate::geometry::{Point, Workspace, dist};
use crate::prediction::{ChannelPredictor, PredictorConfig};
use crate::tracking::SensingModel;

/// The best admissible candidate of `cfg` by brute force: (index, value).
pub(super) fn brute_force(ws: &Workspace, robot: Point, cfg: &PlannerConfig, f: &dyn Fn(Point) -> f64) -> (usize, f64) {
    let mut best = (usize::MAX, f64::NEG_INFINITY);
    for (i, u) in candidate_controls(cfg).into_iter().enumerate() {
        let next = step(robot, u);
        if ws.is_free(next) && f(next) > best.1 {
            best = (i, f(next));
        }
    }
    best
}

pub(super) const BS: Point = [30.0, 30.0];

pub(super) fn ws() -> Workspace {
    Workspace::new((0.0, 50.0), (0.0, 50.0), 1.0, &[[10.0, 10.0, 20.0, 14.0]]).unwrap()
}

/// A predictor with known parameters (Eq. 11) or estimated theta (Eq. 10), fitted to a
/// deterministic scatter of positions.
pub(super) fn predictor(theta_known: bool, k: usize) -> ChannelPredictor {
    let pts: Vec<Point> = (0..k)
        .map(|i| {
            let t = i as f64;
            [2.0 + (t * 7.31) % 46.0, 2.0 + (t * 3.17 + 0.5 * t * t * 0.013) % 46.0]
        })
        .collect();
    let y: Vec<f64> =
        pts.iter().enumerate().map(|(i, p)| -12.89 - 30.0 * dist(*p, BS).log10() + (i as f64 * 1.3).sin()).collect();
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

pub(super) fn ctx<'a>(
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

pub(super) const COARSE: PlannerConfig = PlannerConfig { u_max_m: 2.0, n_headings: 12, n_radii: 3, refine: false };

/// The brute-force argmax of the generic tests, on the coarse candidate set.
pub(super) fn brute(ws: &Workspace, robot: Point, f: impl Fn(Point) -> f64) -> (usize, f64) {
    brute_force(ws, robot, &COARSE, &f)
}
