//! The lawnmower planner: a boustrophedon sweep of the workspace at full speed, the
//! channel-agnostic coverage baseline (it reads neither the belief of Eq. 7-11 nor the target).
//!
//! | here | code | unit |
//! |---|---|---|
//! | W = [x0, x1] x [y0, y1] | [`LawnmowerConfig::x_m`], [`LawnmowerConfig::y_m`] | m |
//! | u_max: the distance walked per step | [`LawnmowerConfig::u_max_m`] | m |
//! | L = max_episode_steps u_max: the path budget | [`LawnmowerConfig::budget_m`] | m |
//! | n lanes, s = extent_across / n apart | [`Sweep::plan`] | -, m |
//! | lane j on the line lo_across + s (j + 1/2) | [`Sweep::plan`] | m |
//! | margin m = min(s, extent_along / 2) / 2 at both ends of a lane | [`Sweep::plan`] | m |
//!
//! The lanes run along the longer side of W (along x for a square). The serpentine is entered
//! at the lane corner nearest the start (of the four orders: lanes up or down, first lane
//! forwards or backwards; ties: the first in that order). n is the lane count (1 up to
//! `ceil(extent_across / (u_max / 2))`) whose path length, start to the entry corner then every
//! lane and turn, is closest to L (ties: fewer lanes): the sweep spends the episode's path
//! budget once. The robot then walks u_max along the path per step and, past its end, walks it
//! back (it never idles). The planner is not obstacle-aware: a blocked step leaves the robot in
//! place, and the next step heads for the next point of the path.
//!
//! The arithmetic follows NumPy's, operation for operation (the path length is NumPy's pairwise
//! sum), so the actions equal those of the NumPy reference in `tests/test_lawnmower.py` bit for
//! bit.

use crate::error::{CoreError, Result, check_all_finite, check_non_negative, check_positive};
use crate::geometry::Point;

/// Most lanes a sweep may consider: `ceil(extent_across / (u_max / 2))` above it is refused
/// (the choice of n costs O(n^2)).
pub const MAX_LANES: usize = 4096;

/// What a sweep needs: the workspace bounds, the step and the path budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawnmowerConfig {
    /// Workspace x bounds [m].
    pub x_m: (f64, f64),
    /// Workspace y bounds [m].
    pub y_m: (f64, f64),
    /// u_max [m]: the distance walked per step.
    pub u_max_m: f64,
    /// L [m]: the path length the sweep should have (`max_episode_steps * u_max`).
    pub budget_m: f64,
}

impl LawnmowerConfig {
    /// Checks the bounds (finite, lo < hi), u_max (finite, > 0), the budget (finite, >= 0) and
    /// the lane count (at most [`MAX_LANES`]).
    pub fn validated(self) -> Result<Self> {
        for (name, (lo, hi)) in [("x", self.x_m), ("y", self.y_m)] {
            check_all_finite(name, &[lo, hi])?;
            if !(lo < hi) {
                return Err(CoreError::invalid(name, format!("must be (lo, hi) with lo < hi, got ({lo}, {hi})")));
            }
        }
        check_positive("u_max", self.u_max_m)?;
        check_non_negative("budget", self.budget_m)?;
        let lanes = self.max_lanes();
        if !(lanes <= MAX_LANES as f64) {
            return Err(CoreError::invalid(
                "u_max",
                format!(
                    "is too small for a sweep of this workspace: {lanes:e} lanes of u_max / 2 = {} m (at most \
                     {MAX_LANES})",
                    0.5 * self.u_max_m
                ),
            ));
        }
        Ok(self)
    }

    fn lo(&self) -> Point {
        [self.x_m.0, self.y_m.0]
    }

    fn hi(&self) -> Point {
        [self.x_m.1, self.y_m.1]
    }

    /// `max(1, ceil(extent_across / (u_max / 2)))`, as a float (unvalidated input: any number).
    fn max_lanes(&self) -> f64 {
        let extent = sub(self.hi(), self.lo());
        let across = 1 - along_axis(extent);
        (extent[across] / (0.5 * self.u_max_m)).ceil().max(1.0)
    }
}

/// The axis the lanes run along: the longer one (x when equal).
fn along_axis(extent: [f64; 2]) -> usize {
    usize::from(extent[0] < extent[1])
}

fn sub(a: Point, b: Point) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// ||v|| as NumPy's `linalg.norm` computes it: sqrt(v0 v0 + v1 v1), no fused multiply-add.
fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// NumPy's pairwise summation of float64 (`numpy.sum`, `pairwise_sum_DOUBLE`): 8 accumulators up
/// to 128 values, halving above, so the path length equals the NumPy implementation's bit for bit.
fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        a.iter().fold(0.0, |s, x| s + x)
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let full = n - n % 8;
        for chunk in a[8..full].chunks_exact(8) {
            for (acc, x) in r.iter_mut().zip(chunk) {
                *acc += x;
            }
        }
        let res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        a[full..].iter().fold(res, |s, x| s + x)
    } else {
        let half = n / 2;
        let half = half - half % 8;
        pairwise_sum(&a[..half]) + pairwise_sum(&a[half..])
    }
}

/// A planned sweep: its waypoints (the first is the start) and the arc length at each [m].
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    way: Vec<Point>,
    /// cum[i]: the path length from the start to `way[i]` (a running sum; cum[0] = 0).
    cum: Vec<f64>,
}

impl Sweep {
    /// The sweep from `start` [m] (module docs): the lane count whose path length is closest to
    /// the budget, entered at the nearest corner.
    pub fn plan(cfg: &LawnmowerConfig, start: Point) -> Result<Self> {
        let cfg = cfg.validated()?;
        check_all_finite("start", &start)?;
        let (lo, hi) = (cfg.lo(), cfg.hi());
        let extent = sub(hi, lo);
        let along = along_axis(extent);
        let across = 1 - along;
        let mut best: Option<(f64, Vec<Point>)> = None;
        for n in 1..=cfg.max_lanes() as usize {
            let s = extent[across] / n as f64;
            let m = 0.5 * s.min(0.5 * extent[along]);
            let (a0, a1) = (lo[along] + m, hi[along] - m);
            let lanes: Vec<f64> = (0..n).map(|j| lo[across] + s * (j as f64 + 0.5)).collect();
            let mut path: Option<(f64, Vec<Point>)> = None;
            for flip_lanes in [false, true] {
                for flip_dir in [false, true] {
                    let mut pts = Vec::with_capacity(2 * n);
                    for j in 0..n {
                        let c = if flip_lanes { lanes[n - 1 - j] } else { lanes[j] };
                        // Lane j runs a0 -> a1 when j is even (odd with flip_dir), else back.
                        let ends = if (j % 2 == 0) == flip_dir { [a1, a0] } else { [a0, a1] };
                        for e in ends {
                            let mut p = [0.0; 2];
                            (p[along], p[across]) = (e, c);
                            pts.push(p);
                        }
                    }
                    let d = norm(sub(pts[0], start));
                    if path.as_ref().is_none_or(|(best_d, _)| d < *best_d) {
                        path = Some((d, pts));
                    }
                }
            }
            let (_, path) = path.expect("four candidate orders");
            let mut way = Vec::with_capacity(path.len() + 1);
            way.push(start);
            way.extend(path);
            let steps: Vec<f64> = way.windows(2).map(|w| norm(sub(w[1], w[0]))).collect();
            let gap = (pairwise_sum(&steps) - cfg.budget_m).abs();
            if best.as_ref().is_none_or(|(best_gap, _)| gap < *best_gap) {
                best = Some((gap, way));
            }
        }
        let (_, way) = best.expect("at least one lane");
        let mut cum = Vec::with_capacity(way.len());
        cum.push(0.0);
        let mut total = 0.0;
        for w in way.windows(2) {
            total += norm(sub(w[1], w[0]));
            cum.push(total);
        }
        Ok(Self { way, cum })
    }

    /// The waypoints [m], the first the start.
    pub fn waypoints(&self) -> &[Point] {
        &self.way
    }

    /// The path length [m].
    pub fn length_m(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }

    /// The point at arc length `arc_m` >= 0 [m] along the path, walked back and forth
    /// (period twice the length); the start for a path of length 0.
    pub fn point_at(&self, arc_m: f64) -> Point {
        let total = self.length_m();
        if total <= 0.0 {
            return self.way[0];
        }
        let mut arc = arc_m % (2.0 * total);
        if arc > total {
            arc = 2.0 * total - arc; // walking the path back
        }
        // The last waypoint at or before `arc`, as a segment index in 0..=len - 2.
        let after = self.cum.partition_point(|&c| c <= arc);
        let k = after.saturating_sub(1).min(self.way.len() - 2);
        let seg = self.cum[k + 1] - self.cum[k];
        let w = if seg <= 0.0 { 0.0 } else { (arc - self.cum[k]) / seg };
        let (a, b) = (self.way[k], self.way[k + 1]);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }
}

/// The lawnmower planner of one robot: plans a [`Sweep`] at the start of an episode and walks it
/// at u_max per step.
#[derive(Debug, Clone, PartialEq)]
pub struct Lawnmower {
    cfg: LawnmowerConfig,
    sweep: Option<Sweep>,
    /// Arc length walked along the sweep [m].
    cursor_m: f64,
}

impl Lawnmower {
    /// A planner without a sweep (the first [`Lawnmower::control`] plans one).
    pub fn new(cfg: LawnmowerConfig) -> Result<Self> {
        Ok(Self { cfg: cfg.validated()?, sweep: None, cursor_m: 0.0 })
    }

    /// The configuration.
    pub fn config(&self) -> &LawnmowerConfig {
        &self.cfg
    }

    /// Forgets the sweep: the next control plans a new one.
    pub fn reset(&mut self) {
        self.sweep = None;
        self.cursor_m = 0.0;
    }

    /// The control u [m] from the robot's position `q` [m]: towards the point u_max further along
    /// the sweep, ||u|| <= u_max. A new sweep is planned from `q` first when `restart` (the
    /// episode's first step) or when there is none.
    pub fn control(&mut self, q: Point, restart: bool) -> Result<[f64; 2]> {
        check_all_finite("robot", &q)?;
        if restart || self.sweep.is_none() {
            self.sweep = Some(Sweep::plan(&self.cfg, q)?);
            self.cursor_m = 0.0;
        }
        let sweep = self.sweep.as_ref().expect("planned above");
        self.cursor_m += self.cfg.u_max_m;
        let mut u = sub(sweep.point_at(self.cursor_m), q);
        let n = norm(u);
        if n > self.cfg.u_max_m {
            let k = self.cfg.u_max_m / n;
            u = [u[0] * k, u[1] * k];
        }
        Ok(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const SQUARE: LawnmowerConfig =
        LawnmowerConfig { x_m: (0.0, 50.0), y_m: (0.0, 50.0), u_max_m: 1.0, budget_m: 200.0 };

    /// The path length of `n` lanes from `start` by the formula: start to the nearest entry
    /// corner, n lanes of the length between the margins, n - 1 turns of one spacing.
    fn length_by_formula(cfg: &LawnmowerConfig, start: Point, n: usize) -> f64 {
        let (along, across) = (cfg.x_m, cfg.y_m); // lanes along x (the square)
        let s = (across.1 - across.0) / n as f64;
        let m = 0.5 * s.min(0.5 * (along.1 - along.0));
        let (first, last) = (across.0 + 0.5 * s, across.1 - 0.5 * s);
        let corners = [[along.0 + m, first], [along.1 - m, first], [along.0 + m, last], [along.1 - m, last]];
        let entry = corners.iter().map(|c| norm(sub(*c, start))).fold(f64::INFINITY, f64::min);
        entry + n as f64 * (along.1 - along.0 - 2.0 * m) + (n - 1) as f64 * s
    }

    #[test]
    fn the_sweep_is_a_serpentine_whose_length_is_closest_to_the_budget() {
        let start = [8.25, 47.75];
        let sweep = Sweep::plan(&SQUARE, start).unwrap();
        let way = sweep.waypoints();
        assert_eq!(way[0], start);
        let lanes = &way[1..];
        assert_eq!(lanes.len() % 2, 0);
        let n = lanes.len() / 2;
        for (j, lane) in lanes.chunks_exact(2).enumerate() {
            assert_eq!(lane[0][1], lane[1][1], "lane {j} runs along x");
            assert!(lane.iter().all(|p| (0.0..=50.0).contains(&p[0]) && (0.0..=50.0).contains(&p[1])));
            if j > 0 {
                assert_relative_eq!((lane[0][1] - lanes[2 * j - 1][1]).abs(), 50.0 / n as f64, max_relative = 1e-12);
                assert_eq!(lane[0][0], lanes[2 * j - 1][0], "a turn keeps x");
            }
        }
        // Entered at the corner nearest the start (top left here), and the best lane count.
        assert!(lanes[0][0] < 25.0 && lanes[0][1] > 25.0, "{:?}", lanes[0]);
        assert_relative_eq!(sweep.length_m(), length_by_formula(&SQUARE, start, n), max_relative = 1e-12);
        let gap = (sweep.length_m() - SQUARE.budget_m).abs();
        for other in 1..=100 {
            assert!(gap <= (length_by_formula(&SQUARE, start, other) - SQUARE.budget_m).abs() + 1e-9, "n = {other}");
        }
    }

    #[test]
    fn lanes_run_along_the_longer_side() {
        let cfg = LawnmowerConfig { x_m: (0.0, 20.0), y_m: (-10.0, 40.0), ..SQUARE };
        let way = Sweep::plan(&cfg, [3.0, 3.0]).unwrap().waypoints().to_vec();
        assert!(way[1..].chunks_exact(2).all(|lane| lane[0][0] == lane[1][0]), "{way:?}");
    }

    #[test]
    fn point_at_walks_the_path_and_back() {
        let sweep = Sweep::plan(&SQUARE, [20.0, 3.0]).unwrap();
        let (way, total) = (sweep.waypoints(), sweep.length_m());
        assert_eq!(sweep.point_at(0.0), way[0]);
        let end = sweep.point_at(total);
        assert_relative_eq!(end[0], way[way.len() - 1][0], epsilon = 1e-9);
        assert_relative_eq!(end[1], way[way.len() - 1][1], epsilon = 1e-9);
        for d in [0.3, 7.0, 41.5] {
            let (fwd, back) = (sweep.point_at(total - d), sweep.point_at(total + d));
            assert_relative_eq!(fwd[0], back[0], epsilon = 1e-9);
            assert_relative_eq!(fwd[1], back[1], epsilon = 1e-9);
            let again = sweep.point_at(2.0 * total + d);
            let first = sweep.point_at(d);
            assert_relative_eq!(again[0], first[0], epsilon = 1e-9);
            assert_relative_eq!(again[1], first[1], epsilon = 1e-9);
        }
        let still = Sweep { way: vec![[1.0, 2.0], [1.0, 2.0]], cum: vec![0.0, 0.0] };
        assert_eq!(still.point_at(5.0), [1.0, 2.0]);
    }

    #[test]
    fn the_robot_walks_u_max_per_step_and_replans_on_restart() {
        let mut mower = Lawnmower::new(SQUARE).unwrap();
        let mut q = [30.0, 10.0];
        let mut walked = 0.0;
        for t in 0..200 {
            let u = mower.control(q, t == 0).unwrap();
            let step = norm(u);
            assert!(step <= SQUARE.u_max_m * (1.0 + 1e-12), "step {t}: {step}");
            walked += step;
            q = [q[0] + u[0], q[1] + u[1]];
        }
        assert!(walked > 190.0, "{walked}");
        let first = mower.sweep.clone().unwrap();
        mower.control(q, false).unwrap();
        assert_eq!(mower.sweep.as_ref(), Some(&first), "no restart: the same sweep");
        mower.control(q, true).unwrap();
        assert_eq!(mower.sweep.as_ref().unwrap().waypoints()[0], q, "a restart plans from q");
        mower.reset();
        assert!(mower.sweep.is_none());
    }

    #[test]
    fn pairwise_sum_is_numpys() {
        // Integers sum exactly in any order; the blocks of 8 and the halving are exercised.
        for n in [0, 1, 7, 8, 9, 16, 127, 128, 129, 300, 1000] {
            let a: Vec<f64> = (0..n).map(|i| f64::from(i % 13)).collect();
            assert_eq!(pairwise_sum(&a), a.iter().sum::<f64>(), "n = {n}");
        }
        // The order of NumPy's pairwise_sum_DOUBLE for 9 values: 8 accumulators, then the rest.
        let a = [1e16, 1.0, -1e16, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        assert_eq!(pairwise_sum(&a), ((1e16 + 1.0) + (-1e16 + 1.0)) + 1.0);
    }

    #[test]
    fn bad_input_names_the_parameter() {
        let name = |r: Result<Sweep>| match r.unwrap_err() {
            CoreError::InvalidParameter { name, .. } => name,
            e => panic!("{e}"),
        };
        let plan = |cfg: LawnmowerConfig| Sweep::plan(&cfg, [1.0, 1.0]);
        assert_eq!(name(plan(LawnmowerConfig { x_m: (5.0, 5.0), ..SQUARE })), "x");
        assert_eq!(name(plan(LawnmowerConfig { y_m: (0.0, f64::NAN), ..SQUARE })), "y");
        assert_eq!(name(plan(LawnmowerConfig { u_max_m: 0.0, ..SQUARE })), "u_max");
        assert_eq!(name(plan(LawnmowerConfig { u_max_m: 1e-3, ..SQUARE })), "u_max"); // 10^5 lanes
        assert_eq!(name(plan(LawnmowerConfig { budget_m: -1.0, ..SQUARE })), "budget");
        assert_eq!(name(Sweep::plan(&SQUARE, [f64::NAN, 0.0])), "start");
        let e = Lawnmower::new(SQUARE).unwrap().control([0.0, f64::INFINITY], true).unwrap_err();
        assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "robot"), "{e}");
    }

    #[test]
    fn autotraits() {
        fn has<T: Send + Sync>() {}
        has::<Lawnmower>();
        has::<Sweep>();
    }
}
