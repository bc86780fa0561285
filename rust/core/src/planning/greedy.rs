//! The greedy one-step planner (Eq. 13, 20, 21): u* = argmax J(Psi(q(t), u)) over a fixed
//! candidate set, refined continuously.
//!
//! | paper | code | unit |
//! |---|---|---|
//! | q(t), u(t), Psi(q, u) = q + u | `robot`, [`Plan::u`], [`step`] | m |
//! | U = {u : \|\|u\|\| <= u_max} | [`PlannerConfig::u_max_m`] | m |
//! | W_f (bounds minus obstacles) | `Workspace::is_free` | |
//! | J (Eq. 12, 19, 21) | an [`Objective`](super::Objective), or any `Fn(Point) -> f64` | |
//!
//! Each decision solves `u* = argmax J(u) s.t. Psi(q, u) in W_f, u in U` (Eq. 13, 20, 21);
//! [`plan`] is the entry point for the paper's objectives, [`greedy`] the objective-agnostic
//! solver.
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

use super::objectives::{Evaluator, Objective, PlanContext};
use crate::error::{CoreError, Result, check_positive};
use crate::geometry::{Point, Workspace};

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
pub(super) fn heading(j: usize, n: usize) -> f64 {
    std::f64::consts::TAU * j as f64 / n as f64
}

#[inline]
pub(super) fn polar(r: f64, phi: f64) -> [f64; 2] {
    let (s, c) = phi.sin_cos();
    [r * c, r * s]
}

/// Psi(q, u) = q + u (Sec. III-A's holonomic dynamics).
#[inline]
pub fn step(q: Point, u: [f64; 2]) -> Point {
    [q[0] + u[0], q[1] + u[1]]
}

/// One greedy decision (Eq. 13, 20, 21, the unaware baseline or the optimal channel-learning
/// step): the control maximising the objective's normalised value at Psi(q(t), u) over the
/// admissible set (W_f, ||u|| <= u_max, not at the base station). `Plan::value` is the
/// normalised value; [`objective_values`](super::objective_values) gives raw ones.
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

#[cfg(test)]
mod tests {
    use super::super::fixtures::brute_force;
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn open(side: f64) -> Workspace {
        Workspace::new((0.0, side), (0.0, side), 1.0, &[]).unwrap()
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
