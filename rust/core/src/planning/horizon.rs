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
//! | a team robot's path: sum over h of -tr(J_h^-1), J_h the expected information (Eq. 16-18 over the robots) | [`plan_horizon_trace_p`], [`TeamTrace`] | m^2 |
//! | the clairvoyant reference: 1{Y_dB(c) >= T} and x(t+h) of the truth (an analysis tool, not a policy) | [`plan_horizon_clairvoyant`], [`Clairvoyance`] | -, m |
//!
//! See [`plan_horizon`] for why both terms are exact along a path, the move set and the beam's
//! tie-breaking; `H = 1` is the greedy planner ([`plan`]).

use super::greedy::{Plan, PlannerConfig, candidate_controls, heading, plan, polar, step};
use super::objectives::{Evaluator, Objective, PlanContext, max_info_trace};
use super::value::{Leaf, LeafContext, add_scaled, expected_info_step, leaf_features, predicted_info, trace_inv2};
use crate::error::{CoreError, Result, check_all_finite};
use crate::geometry::{Point, Workspace};
use crate::prediction::{ChannelPredictor, PathFactor, PointBelief};
use crate::tracking::Mat2;
use std::collections::HashMap;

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

/// A path of the beam.
#[derive(Debug, Clone)]
struct PathNode {
    /// Position after the last step [m].
    pos: Point,
    /// Index of the first control in [`candidate_controls`].
    first: usize,
    /// Sum of the step values so far.
    value: f64,
    /// J_chnl only: the factor of the path's belief points (indices into [`BeliefTable`]).
    factor: PathFactor,
    /// Its belief point's index in the [`BeliefTable`] (`usize::MAX` at the root).
    cell: usize,
    /// With a [`LeafContext`] only: the expected information J_h along the path [m^-2].
    info: [[f64; 2]; 2],
}

/// A one-step extension of a beam path, in expansion order.
#[derive(Debug, Clone, Copy)]
struct Child {
    /// Rank of the parent in the beam.
    parent: usize,
    /// Index of the control in this step's move set.
    control: usize,
    /// Position [m].
    pos: Point,
    /// Its belief point's index in the [`BeliefTable`].
    cell: usize,
    /// Parent's value plus the step value.
    value: f64,
    /// J_chnl only: where its solved covariances start in the step's scratch, and their |.|^2.
    solved: usize,
    sum_sq: f64,
    /// [`TeamTrace`] only: the expected information J_h after this step [m^-2].
    info: Mat2,
}

/// The belief points met by one decision (the truth cells' centres, [`PlanContext::cells`], or
/// the positions themselves), each with its belief and P(connected) computed once: they depend
/// on the cell only, not on the path or the step.
struct BeliefTable<'a> {
    cells: Option<&'a Workspace>,
    /// Table index of each cell of `cells` (`usize::MAX`: not met yet).
    by_cell: Vec<usize>,
    /// Table index of a belief point outside `cells` (or without cells), by its bits.
    by_bits: HashMap<[u64; 2], usize>,
    points: Vec<Point>,
    /// The cell of `cells` of each table point (`usize::MAX`: a point outside `cells`).
    point_cells: Vec<usize>,
    beliefs: Vec<PointBelief>,
    p_connected: Vec<f64>,
    /// C_k(a, b) of pairs of table indices (J_chnl only).
    cov: HashMap<(usize, usize), f64>,
}

impl<'a> BeliefTable<'a> {
    fn new(ctx: &PlanContext<'a>) -> Self {
        Self {
            cells: ctx.cells,
            by_cell: vec![usize::MAX; ctx.cells.map_or(0, Workspace::n_cells)],
            by_bits: HashMap::new(),
            points: Vec::new(),
            point_cells: Vec::new(),
            beliefs: Vec::new(),
            p_connected: Vec::new(),
            cov: HashMap::new(),
        }
    }

    /// The table index of position `q`'s belief point ([`Evaluator::belief_point`]), added if new.
    fn index(&mut self, q: Point) -> usize {
        let n = self.points.len();
        if let Some(ws) = self.cells
            && let Some(c) = ws.cell_of(q)
        {
            if self.by_cell[c] == usize::MAX {
                self.by_cell[c] = n;
                self.points.push(ws.cell_center(c));
                self.point_cells.push(c);
            }
            return self.by_cell[c];
        }
        *self.by_bits.entry([q[0].to_bits(), q[1].to_bits()]).or_insert_with(|| {
            self.points.push(q);
            self.point_cells.push(usize::MAX);
            n
        })
    }

    /// Beliefs and P(connected) of the points added since the last call: the belief's, or with
    /// `truth` the truth's 1{Y_dB(c) >= T} of the point's cell ([`Clairvoyance`]).
    fn fetch(
        &mut self,
        ev: &Evaluator<'_>,
        predictor: &ChannelPredictor,
        truth: Option<&Clairvoyance<'_>>,
    ) -> Result<()> {
        let start = self.beliefs.len();
        let new = predictor.point_beliefs(&self.points[start..])?;
        match truth.and_then(|t| t.connected) {
            None => self.p_connected.extend(new.iter().map(|b| ev.connection_probability(b.mean_db, b.var_db2))),
            Some(truth) => {
                for &c in &self.point_cells[start..] {
                    let Some(&connected) = truth.get(c) else {
                        return Err(CoreError::InvalidState(
                            "the clairvoyant planner met a position outside the truth cells".into(),
                        ));
                    };
                    self.p_connected.push(if connected { 1.0 } else { 0.0 });
                }
            }
        }
        self.beliefs.extend(new);
        Ok(())
    }

    /// C_k(a, b) of two table points, computed once per decision.
    fn cov(&mut self, predictor: &ChannelPredictor, a: usize, b: usize) -> f64 {
        let beliefs = &self.beliefs;
        *self.cov.entry((a, b)).or_insert_with(|| predictor.posterior_cov(&beliefs[a], &beliefs[b]))
    }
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
/// - Cost: what depends only on the belief point is computed once per decision, not per path
///   (its [`PointBelief`], P(connected), the posterior covariance of each pair of points), and
///   each beam path keeps the factor of its belief points ([`PathFactor`]), so a child costs
///   one sensing term plus, for J_chnl, one row against its parent's factor (O(n k + n^2)
///   instead of the O(n^2 k + n^3) of conditioning on the path from scratch). The results are
///   those of the from-scratch search bit for bit (the tests keep it as the reference).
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
    Ok(search(ctx, objective, &cfg, &hz, None, None, None)?.0)
}

/// [`plan_horizon`] that also returns its final paths ([`Leaf`], in beam order) with their
/// leaf features ([`super::value`]) and the index of the chosen one, and, with `leaf.value`,
/// ranks them by objective + V(leaf):
/// the plan's control is the first control of the best `score` (ties: the better beam rank),
/// `Plan::value` that path's summed objective. The beam itself (every step's selection) is
/// that of [`plan_horizon`]; with `leaf.value = None` the plan is [`plan_horizon`]'s bit for
/// bit. Needs `horizon >= 2` and an objective with a target (`tgt`, `tot`, `unaware`).
pub fn plan_horizon_leaves(
    ctx: &PlanContext<'_>,
    objective: Objective,
    cfg: &PlannerConfig,
    hz: &HorizonConfig,
    leaf: &LeafContext<'_>,
) -> Result<(Plan, Vec<Leaf>, usize)> {
    let cfg = cfg.validated()?;
    let hz = hz.validated()?;
    if hz.horizon < 2 {
        return Err(CoreError::invalid("value", format!("a leaf value needs horizon >= 2, got {}", hz.horizon)));
    }
    if !objective.needs_target() {
        return Err(CoreError::invalid(
            "value",
            format!("a leaf value needs an objective with a target (tgt, tot, unaware), got {:?}", objective.name()),
        ));
    }
    for (name, m) in
        [("target_cov", leaf.target_cov), ("target_info", leaf.target_info), ("process_cov", leaf.process_cov)]
    {
        check_all_finite(name, &[m[0][0], m[0][1], m[1][0], m[1][1]])?;
    }
    let (plan, leaves, _) = search(ctx, objective, &cfg, &hz, Some(leaf), None, None)?;
    let (leaves, chosen) = leaves.expect("a leaf context gives leaves");
    Ok((plan, leaves, chosen))
}

/// A path of a team robot: per step h = 1..H its position q^(h) [m] and its P(connected) there
/// (from that robot's belief, at the belief point of q^(h)).
pub type TeamPath = Vec<(Point, f64)>;

/// The team's tracking objective along one robot's path ([`plan_horizon_trace_p`]): the
/// filter's predicted information and process noise, and the other robots' paths to condition on.
#[derive(Debug, Clone, Copy)]
pub struct TeamTrace<'a> {
    /// J_x(t+1|t) = (A J_x(t|t)^-1 A^T + Theta)^-1 [m^-2] (Eq. 16, first line; the filter's
    /// `predicted_information`), the prediction of step 1.
    pub predicted_info: Mat2,
    /// Theta [m^2], the prediction of steps 2..H (with [`PlanContext::target_a`] as A).
    pub process_cov: Mat2,
    /// The other robots' H-step paths (each of length H), added in this order at every step.
    pub others: &'a [TeamPath],
}

/// The receding-horizon planner of one team robot over the team's tracking objective: the
/// beam search of [`plan_horizon`] (the same moves, beam, diversity rule and tie-breaking)
/// over this robot's H-step paths q^(1..H), maximising
///
/// `sum over h = 1..H of -tr(J_h^-1)` [m^2],
/// `J_h = J^(h|0) + sum_j p_j^(h) Lambda_j^-1(q_j^(h), x^(t+h|t)) + p^(h) Lambda^-1(q^(h), x^(t+h|t))`,
///
/// with `J^(1|0) = J_x(t+1|t)` and `J^(h|0) = (A J_(h-1)^-1 A^T + Theta)^-1` for h >= 2: the
/// expected-information recursion (Eq. 16-18) with every robot's expected innovation p Lambda^-1
/// added at each step (exact by linearity of expectation, whatever the correlation of the
/// links), j over [`TeamTrace::others`]. -tr(J_h^-1) is minus a lower bound of E{tr P(t+h|t+h)}
/// (Jensen); its sum over the horizon is the station's expected tr P summed over the next H
/// steps. p^(h) = P(connected at q^(h)) from this belief ([`PlanContext::predictor`]), exact at
/// every step by the tower property (as in [`plan_horizon`]); x^(t+h|t) = A^(h-1) x^(t+1|t).
/// The step value depends on the path (through J_(h-1)), so the best-per-end-cell rule makes the
/// search a heuristic (as with J_chnl). With H = 1 and `cfg.refine = false` it is the candidate
/// scan of the greedy sequential team planner. Returns the plan (`Plan::value` the chosen
/// path's sum) and the chosen path ([`TeamPath`], for the robots that plan after this one).
pub fn plan_horizon_trace_p(
    ctx: &PlanContext<'_>,
    cfg: &PlannerConfig,
    hz: &HorizonConfig,
    team: &TeamTrace<'_>,
) -> Result<(Plan, TeamPath)> {
    let cfg = cfg.validated()?;
    let hz = hz.validated()?;
    for (name, m) in [("predicted_info", team.predicted_info), ("process_cov", team.process_cov)] {
        check_all_finite(name, &[m[0][0], m[0][1], m[1][0], m[1][1]])?;
    }
    for (j, path) in team.others.iter().enumerate() {
        if path.len() != hz.horizon {
            return Err(CoreError::invalid(
                "others",
                format!("path {j} must have horizon = {} steps, got {}", hz.horizon, path.len()),
            ));
        }
        for (q, p) in path {
            check_all_finite("others", q)?;
            if !(0.0..=1.0).contains(p) {
                return Err(CoreError::invalid("others", format!("P(connected) must be in [0, 1], got {p}")));
            }
        }
    }
    let (plan, _, path) = search(ctx, Objective::Tgt, &cfg, &hz, None, Some(team), None)?;
    Ok((plan, path))
}

/// The truth that the clairvoyant reference ([`plan_horizon_clairvoyant`]) plans with; a part
/// left `None` is the belief's (the reference with the channel's truth only, or the target's).
#[derive(Debug, Clone, Copy)]
pub struct Clairvoyance<'a> {
    /// Per cell of [`PlanContext::cells`] (row-major, `n_cells` entries): whether the true SNR
    /// there is >= T. In the environments a packet sent from a position is received iff the true
    /// SNR of its truth cell is >= T (Eq. 14, deterministic given the truth), so this is the
    /// true P(connected), 0 or 1. `None`: the belief's Q((T - mean) / sd).
    pub connected: Option<&'a [bool]>,
    /// The target's true positions x(t+1), ..., x(t+H) [m], replacing x^(t+h|t) = A^(h-1)
    /// x^(t+1|t). `None`: the prediction.
    pub targets: Option<&'a [Point]>,
}

/// The clairvoyant reference: the beam search of [`plan_horizon`] (the same code, moves, beam
/// and tie-breaking) with P(connected) at each cell from the truth ([`Clairvoyance::connected`])
/// instead of the belief's Q((T - mean) / sd), and the target's true path
/// ([`Clairvoyance::targets`]) instead of its prediction. An analysis tool, not a policy: it
/// reads the truth.
///
/// - J_chnl along a path is unchanged: kriging variances do not depend on the values measured,
///   so the truth adds nothing to it (with `Chnl` this is [`plan_horizon`] bit for bit; with
///   `Tot` only its J_tgt term changes).
/// - Not a bound: the search stays a heuristic, and with the truth's 0/1 P(connected) every
///   path through disconnected cells has J_tgt = 0, so far from a connected cell the children
///   tie at 0 and the beam keeps the first ones in expansion order (a blind beam); the belief's
///   P is never exactly 0 in an unmeasured cell, which guides it.
/// - Needs `ctx.cells` (the truth's grid) with `connected`, `targets.len() == horizon`.
/// - With the truth equal to the belief (every P(connected) 0 or 1 and the prediction the
///   true path) it is [`plan_horizon`] bit for bit for `horizon >= 2`; `horizon = 1` is the
///   search's candidate scan (without [`plan`]'s refinement).
pub fn plan_horizon_clairvoyant(
    ctx: &PlanContext<'_>,
    objective: Objective,
    cfg: &PlannerConfig,
    hz: &HorizonConfig,
    truth: &Clairvoyance<'_>,
) -> Result<Plan> {
    let cfg = cfg.validated()?;
    let hz = hz.validated()?;
    if let Some(connected) = truth.connected {
        let Some(cells) = ctx.cells else {
            return Err(CoreError::invalid("cells", "the clairvoyant planner needs the truth's cells"));
        };
        if connected.len() != cells.n_cells() {
            return Err(CoreError::invalid(
                "connected",
                format!("must have one entry per truth cell ({}), got {}", cells.n_cells(), connected.len()),
            ));
        }
    }
    if let Some(targets) = truth.targets {
        if targets.len() != hz.horizon {
            return Err(CoreError::invalid(
                "targets",
                format!("must have horizon = {} positions, got {}", hz.horizon, targets.len()),
            ));
        }
        for x in targets {
            check_all_finite("targets", x)?;
        }
    }
    Ok(search(ctx, objective, &cfg, &hz, None, None, Some(truth))?.0)
}

/// The final paths and the index of the chosen one.
type Leaves = (Vec<Leaf>, usize);

/// The beam search of [`plan_horizon`] (validated `cfg`, `hz`), with the final paths' leaves
/// when `leaf` is given; with `team` (then `leaf` is `None`) the step value is
/// [`plan_horizon_trace_p`]'s and the chosen path is returned (otherwise an empty path); with
/// `truth` P(connected) and the target's path are the truth's ([`plan_horizon_clairvoyant`]).
fn search(
    ctx: &PlanContext<'_>,
    objective: Objective,
    cfg: &PlannerConfig,
    hz: &HorizonConfig,
    leaf: Option<&LeafContext<'_>>,
    team: Option<&TeamTrace<'_>>,
    truth: Option<&Clairvoyance<'_>>,
) -> Result<(Plan, Option<Leaves>, TeamPath)> {
    let (cfg, hz) = (*cfg, *hz);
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
    if let Some(xs) = truth.and_then(|t| t.targets) {
        targets.copy_from_slice(xs);
    }
    let first_controls = candidate_controls(&cfg);
    let mut later_controls = vec![[0.0, 0.0]];
    later_controls.extend((0..cfg.n_headings).map(|j| polar(cfg.u_max_m, heading(j, cfg.n_headings))));
    let needs_belief = objective != Objective::Unaware;
    let fetch = needs_belief || leaf.is_some();
    let wants_chnl = matches!(objective, Objective::Chnl | Objective::Tot { .. });

    let predictor = ctx.predictor;
    let mut table = BeliefTable::new(ctx);
    let root_info = leaf.map_or([[0.0; 2]; 2], |l| l.target_info);
    let mut beam = vec![PathNode {
        pos: ctx.robot,
        first: usize::MAX,
        value: 0.0,
        factor: PathFactor::default(),
        cell: usize::MAX,
        info: root_info,
    }];
    let mut children: Vec<Child> = Vec::new();
    let mut solved: Vec<f64> = Vec::new();
    // Per table index: the best child ending there in this step (usize::MAX: none yet).
    let mut best_at: Vec<usize> = Vec::new();
    let mut ends: Vec<usize> = Vec::new();
    // With `team`: per beam path, J^(h|0) plus the other robots' terms of step h; per step, the
    // kept children's (parent rank, position, belief point) to trace the chosen path back.
    let mut bases: Vec<Mat2> = Vec::new();
    let mut trail: Vec<Vec<(usize, Point, usize)>> = Vec::new();
    let mut evaluations = 0;
    for (h, target) in targets.iter().enumerate() {
        let controls = if h == 0 { &first_controls } else { &later_controls };
        children.clear();
        for (parent, node) in beam.iter().enumerate() {
            for (control, u) in controls.iter().enumerate() {
                let pos = step(node.pos, *u);
                if ev.admissible(pos) {
                    let cell = table.index(pos);
                    children.push(Child {
                        parent,
                        control,
                        pos,
                        cell,
                        value: 0.0,
                        solved: 0,
                        sum_sq: 0.0,
                        info: [[0.0; 2]; 2],
                    });
                }
            }
        }
        if children.is_empty() {
            return Err(CoreError::InvalidState(format!(
                "no admissible control: every candidate step from {:?} leaves the free space",
                ctx.robot
            )));
        }
        if fetch {
            table.fetch(&ev, predictor, truth)?;
        }
        solved.clear();
        if let Some(tm) = team {
            bases.clear();
            for node in &beam {
                let mut base = if h == 0 { tm.predicted_info } else { predicted_info(&a, &tm.process_cov, &node.info) };
                for path in tm.others {
                    let (q, p) = path[h];
                    base = add_scaled(&base, &ctx.sensing.noise_info(q, *target), p);
                }
                bases.push(base);
            }
        }
        for child in &mut children {
            let parent = &beam[child.parent];
            let (p_connected, chnl_var) = if needs_belief {
                let chnl_var = if wants_chnl {
                    // J_chnl after the parent's path: one new row against its factor.
                    child.solved = solved.len();
                    for &j in parent.factor.kept() {
                        let c = table.cov(predictor, j, child.cell);
                        solved.push(c);
                    }
                    let (var, sum_sq) = predictor.variance_given_factor(
                        &parent.factor,
                        &table.beliefs[child.cell],
                        &mut solved[child.solved..],
                    );
                    child.sum_sq = sum_sq;
                    var
                } else {
                    table.beliefs[child.cell].var_db2
                };
                (table.p_connected[child.cell], chnl_var)
            } else {
                (f64::NAN, f64::NAN)
            };
            let v = match team {
                Some(_) => {
                    let lam_inv = ctx.sensing.noise_info(child.pos, *target);
                    child.info = add_scaled(&bases[child.parent], &lam_inv, p_connected);
                    -trace_inv2(&child.info)
                }
                None => ev.pointwise_connected(child.pos, *target, p_connected, chnl_var).normalized,
            };
            if !v.is_finite() {
                return Err(CoreError::InvalidState(format!("the objective is not finite at {:?}: {v}", child.pos)));
            }
            child.value = parent.value + v;
        }
        evaluations += children.len();
        // The best child per end cell (ties: the first in expansion order), then the best B, in
        // the order (value descending, expansion order): a stable sort of all children by value,
        // the first per cell, then the first B.
        best_at.resize(table.points.len(), usize::MAX);
        ends.clear();
        for (i, child) in children.iter().enumerate() {
            let slot = &mut best_at[child.cell];
            if *slot == usize::MAX {
                ends.push(child.cell);
                *slot = i;
            } else if child.value.total_cmp(&children[*slot].value) == std::cmp::Ordering::Greater {
                *slot = i;
            }
        }
        let mut kept: Vec<usize> = ends.iter().map(|&c| std::mem::replace(&mut best_at[c], usize::MAX)).collect();
        let order = |a: &usize, b: &usize| children[*b].value.total_cmp(&children[*a].value).then(a.cmp(b));
        if kept.len() > hz.beam_width {
            kept.select_nth_unstable_by(hz.beam_width - 1, order);
            kept.truncate(hz.beam_width);
        }
        kept.sort_unstable_by(order);
        if team.is_some() {
            trail.push(kept.iter().map(|&i| (children[i].parent, children[i].pos, children[i].cell)).collect());
        }
        beam = kept
            .iter()
            .map(|&i| {
                let child = &children[i];
                let parent = &beam[child.parent];
                let mut factor = PathFactor::default();
                if wants_chnl {
                    factor.clone_from(&parent.factor);
                    let n = parent.factor.kept().len();
                    let c = &solved[child.solved..child.solved + n];
                    predictor.extend_path_factor(&mut factor, child.cell, &table.beliefs[child.cell], c, child.sum_sq);
                }
                let first = if h == 0 { child.control } else { parent.first };
                let info = match (leaf, team) {
                    (Some(l), _) => expected_info_step(
                        &a,
                        &l.process_cov,
                        &parent.info,
                        table.p_connected[child.cell],
                        &ctx.sensing.noise_info(child.pos, *target),
                    ),
                    (None, Some(_)) => child.info,
                    (None, None) => parent.info,
                };
                PathNode { pos: child.pos, first, value: child.value, factor, cell: child.cell, info }
            })
            .collect();
    }
    let Some(leaf) = leaf else {
        let best = &beam[0];
        let u = first_controls[best.first];
        let mut path = vec![([0.0; 2], 0.0); trail.len()];
        let mut rank = 0;
        for (h, kept) in trail.iter().enumerate().rev() {
            let (parent, pos, cell) = kept[rank];
            path[h] = (pos, table.p_connected[cell]);
            rank = parent;
        }
        let plan = Plan { u, next: step(ctx.robot, u), value: best.value, candidate: best.first, evaluations };
        return Ok((plan, None, path));
    };
    let tr_max = max_info_trace(ctx.sensing);
    let x = targets[hz.horizon - 1];
    let mut leaves = Vec::with_capacity(beam.len());
    for node in &beam {
        let b = &table.beliefs[node.cell];
        let sensing = ctx.sensing.info_trace(node.pos, x) / tr_max;
        let features = leaf_features(
            leaf,
            hz.horizon,
            node.pos,
            x,
            table.p_connected[node.cell],
            b.mean_db,
            b.var_db2,
            sensing,
            &node.info,
        );
        let score = match leaf.value {
            Some(v) => node.value + v.eval(&features),
            None => node.value,
        };
        if !score.is_finite() {
            return Err(CoreError::InvalidState(format!("the leaf value is not finite at {:?}: {score}", node.pos)));
        }
        leaves.push(Leaf { first: node.first, u: first_controls[node.first], value: node.value, features, score });
    }
    // The best score; ties: the better beam rank (the first).
    let best = (1..leaves.len()).fold(0, |b, i| if leaves[i].score > leaves[b].score { i } else { b });
    let l = &leaves[best];
    let plan = Plan { u: l.u, next: step(ctx.robot, l.u), value: l.value, candidate: l.first, evaluations };
    Ok((plan, Some((leaves, best)), Vec::new()))
}

#[cfg(test)]
mod reference;

#[cfg(test)]
mod tests {
    use super::super::fixtures::{COARSE, brute, ctx, predictor, ws};
    use super::*;
    use crate::geometry::dist;
    use crate::planning::max_info_trace;
    use crate::prediction::{ChannelPredictor, PredictorConfig, probability_above};
    use crate::tracking::{Mat2, SensingModel};
    use approx::assert_relative_eq;

    fn inv(m: Mat2) -> Mat2 {
        let d = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        [[m[1][1] / d, -m[0][1] / d], [-m[1][0] / d, m[0][0] / d]]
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
    fn the_team_trace_objective_is_the_brute_force_over_two_step_paths() {
        // H = 2 with a beam as wide as the first step's children is exhaustive (the first
        // step's children all differ, the last step keeps the best): every path's value from
        // scratch, the expected-information recursion by explicit inverses, J_1 = J_pred +
        // others + p Lambda^-1, J_2 = (A J_1^-1 A^T + Theta)^-1 + others + p Lambda^-1.
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let cfg = PlannerConfig { u_max_m: 2.0, n_headings: 4, n_radii: 1, refine: false };
        let a: Mat2 = [[0.9, -0.2], [0.25, 0.95]];
        let theta: Mat2 = [[0.05, 0.01], [0.01, 0.04]];
        let j_pred: Mat2 = [[3.0, 0.4], [0.4, 1.5]];
        let (robot, x1) = ([24.0, 22.0], [27.0, 25.0]);
        let x2 = [a[0][0] * x1[0] + a[0][1] * x1[1], a[1][0] * x1[0] + a[1][1] * x1[1]];
        let p = predictor(false, 40);
        let mut c = ctx(&ws, &p, &s, robot, Some(x1));
        c.target_a = Some(a);
        let add = |m: Mat2, b: Mat2, w: f64| {
            [[m[0][0] + w * b[0][0], m[0][1] + w * b[0][1]], [m[1][0] + w * b[1][0], m[1][1] + w * b[1][1]]]
        };
        let other: TeamPath = vec![([30.0, 24.0], 0.7), ([31.0, 26.0], 0.9)];
        for others in [vec![], vec![other]] {
            let value = |path: &[Point]| {
                let mut j = j_pred;
                let mut v = 0.0;
                for (h, (q, x)) in path.iter().zip([x1, x2]).enumerate() {
                    if h > 0 {
                        let pp = inv(j);
                        let ap = [
                            [a[0][0] * pp[0][0] + a[0][1] * pp[1][0], a[0][0] * pp[0][1] + a[0][1] * pp[1][1]],
                            [a[1][0] * pp[0][0] + a[1][1] * pp[1][0], a[1][0] * pp[0][1] + a[1][1] * pp[1][1]],
                        ];
                        let mut pred = [[0.0; 2]; 2];
                        for r in 0..2 {
                            for k in 0..2 {
                                pred[r][k] = ap[r][0] * a[k][0] + ap[r][1] * a[k][1] + theta[r][k];
                            }
                        }
                        j = inv(pred);
                    }
                    for o in &others {
                        let (qo, po): (Point, f64) = o[h];
                        j = add(j, inv(s.noise_cov(qo, x)), po);
                    }
                    j = add(j, inv(s.noise_cov(*q, x)), p.connection_probability(*q, -55.0).unwrap());
                    let pj = inv(j);
                    v -= pj[0][0] + pj[1][1];
                }
                v
            };
            let paths = all_paths(robot, &cfg, 2);
            let (best_i, best) = paths
                .iter()
                .enumerate()
                .map(|(i, (_, q))| (i, value(q)))
                .fold((usize::MAX, f64::NEG_INFINITY), |b, (i, v)| if v > b.1 { (i, v) } else { b });
            let team = TeamTrace { predicted_info: j_pred, process_cov: theta, others: &others };
            let hz = HorizonConfig { horizon: 2, beam_width: cfg.n_candidates() };
            let (plan, path) = plan_horizon_trace_p(&c, &cfg, &hz, &team).unwrap();
            assert_relative_eq!(plan.value, best, max_relative = 1e-10);
            assert_eq!(plan.candidate, paths[best_i].0);
            let got: Vec<Point> = path.iter().map(|(q, _)| *q).collect();
            assert_eq!(got, paths[best_i].1);
            for (q, pc) in &path {
                assert_relative_eq!(*pc, p.connection_probability(*q, -55.0).unwrap(), max_relative = 1e-10);
            }
            assert_eq!(plan.next, path[0].0);
        }
        // Bad input names its parameter.
        let short: Vec<TeamPath> = vec![vec![([30.0, 24.0], 0.7)]];
        let bad_p: Vec<TeamPath> = vec![vec![([30.0, 24.0], 1.5), ([30.0, 24.0], 0.5)]];
        let hz = HorizonConfig { horizon: 2, beam_width: 4 };
        for (others, pi, name) in [
            (&short, j_pred, "others"),
            (&bad_p, j_pred, "others"),
            (&Vec::new(), [[f64::NAN, 0.0], [0.0, 1.0]], "predicted_info"),
        ] {
            let team = TeamTrace { predicted_info: pi, process_cov: theta, others };
            let e = plan_horizon_trace_p(&c, &cfg, &hz, &team).unwrap_err();
            assert!(matches!(&e, CoreError::InvalidParameter { name: n, .. } if n == name), "{e}");
        }
    }

    #[test]
    fn the_team_trace_search_at_horizon_one_is_the_candidate_scan() {
        // H = 1: the value of each first move is -tr((J_pred + others + p Lambda^-1)^-1), the
        // sequential greedy team objective, and the plan is its argmax over the candidates.
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(false, 40);
        let (robot, x1) = ([24.0, 22.0], [27.0, 25.0]);
        let c = ctx(&ws, &p, &s, robot, Some(x1));
        let j_pred: Mat2 = [[3.0, 0.4], [0.4, 1.5]];
        let others: Vec<TeamPath> = vec![vec![([30.0, 24.0], 0.7)]];
        let team = TeamTrace { predicted_info: j_pred, process_cov: [[0.04, 0.0], [0.0, 0.04]], others: &others };
        let (plan, path) =
            plan_horizon_trace_p(&c, &COARSE, &HorizonConfig { horizon: 1, beam_width: 1 }, &team).unwrap();
        let base = add_scaled(&j_pred, &s.noise_info([30.0, 24.0], x1), 0.7);
        let (i, best) = brute(&ws, robot, |q| {
            -trace_inv2(&add_scaled(&base, &s.noise_info(q, x1), p.connection_probability(q, -55.0).unwrap()))
        });
        assert_eq!(plan.candidate, i);
        assert_relative_eq!(plan.value, best, max_relative = 1e-12);
        assert_eq!(path.len(), 1);
    }

    #[test]
    fn the_clairvoyant_search_given_the_belief_as_truth_is_the_search_bit_for_bit() {
        // A fully known channel (every 5 m cell measured at its centre, no nugget: every
        // P(connected) of the belief is exactly 0 or 1) and the true target path equal to the
        // prediction A^h x^(t+1|t): the clairvoyant search is plan_horizon bit for bit.
        let ws = ws();
        let cells = Workspace::new((0.0, 50.0), (0.0, 50.0), 5.0, &[]).unwrap();
        let centres = cells.grid_points();
        let y: Vec<f64> = centres
            .iter()
            .enumerate()
            .map(|(i, q)| -30.0 * dist(*q, [30.0, 30.0]).log10() - 14.0 + (i as f64 * 0.7).sin())
            .collect();
        let mut p = ChannelPredictor::new(PredictorConfig {
            base_station: [30.0, 30.0],
            theta: None,
            alpha_db2: Some(4.0),
            beta_m: Some(10.0),
            noise_var_db2: 0.0,
        })
        .unwrap();
        p.fit(&centres, &y).unwrap();
        let s = SensingModel::DEFAULT;
        let a: Mat2 = [[0.9, -0.2], [0.25, 0.95]];
        let x1 = [27.0, 25.0];
        let mut connected = Vec::new();
        for q in &centres {
            let (mean, var) = p.predict(*q).unwrap();
            let pc = probability_above(mean, var, -55.0);
            assert!(pc == 0.0 || pc == 1.0, "{q:?}: {pc}");
            connected.push(pc == 1.0);
        }
        assert!(connected.iter().any(|c| *c) && !connected.iter().all(|c| *c));
        let (mut compared, mut differs) = (0, 0);
        for robot in [[24.0, 22.0], [9.5, 12.0], [31.5, 31.0], [40.0, 44.0]] {
            let mut c = ctx(&ws, &p, &s, robot, Some(x1));
            c.cells = Some(&cells);
            c.target_a = Some(a);
            for obj in [Objective::Tgt, Objective::Tot { gamma: 0.4 }, Objective::Chnl, Objective::Unaware] {
                for (h, b) in [(2, 4), (6, 16), (12, 16), (5, 64)] {
                    let hz = HorizonConfig { horizon: h, beam_width: b };
                    let mut targets = vec![x1];
                    for _ in 1..h {
                        let x = *targets.last().unwrap();
                        targets.push([a[0][0] * x[0] + a[0][1] * x[1], a[1][0] * x[0] + a[1][1] * x[1]]);
                    }
                    let truth = Clairvoyance { connected: Some(&connected), targets: Some(&targets) };
                    let plain = plan_horizon(&c, obj, &COARSE, &hz).unwrap();
                    let clair = plan_horizon_clairvoyant(&c, obj, &COARSE, &hz, &truth).unwrap();
                    assert_eq!(
                        (clair.u, clair.candidate, clair.evaluations),
                        (plain.u, plain.candidate, plain.evaluations)
                    );
                    assert_eq!(clair.value.to_bits(), plain.value.to_bits(), "{obj:?} {hz:?}");
                    // Another truth moves the tracking objectives (not J_chnl: its variances
                    // do not depend on the values).
                    let flipped: Vec<bool> = connected.iter().map(|c| !c).collect();
                    let other = Clairvoyance { connected: Some(&flipped), targets: Some(&targets) };
                    let moved = plan_horizon_clairvoyant(&c, obj, &COARSE, &hz, &other).unwrap();
                    if obj == Objective::Chnl || obj == Objective::Unaware {
                        assert_eq!(moved.value.to_bits(), plain.value.to_bits());
                    } else if moved.value.to_bits() != plain.value.to_bits() {
                        differs += 1;
                    }
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 64);
        assert!(differs >= 30, "{differs}");
        // No truth at all, or the true path equal to the prediction alone, is the search itself
        // for a belief whose P(connected) is not 0/1.
        let soft = predictor(false, 40);
        for robot in [[24.0, 22.0], [9.5, 12.0]] {
            let mut c = ctx(&ws, &soft, &s, robot, Some(x1));
            c.cells = Some(&cells);
            c.target_a = Some(a);
            for obj in [Objective::Tgt, Objective::Tot { gamma: 0.4 }] {
                let hz = HorizonConfig { horizon: 6, beam_width: 16 };
                let mut targets = vec![x1];
                for _ in 1..6 {
                    let x = *targets.last().unwrap();
                    targets.push([a[0][0] * x[0] + a[0][1] * x[1], a[1][0] * x[0] + a[1][1] * x[1]]);
                }
                let plain = plan_horizon(&c, obj, &COARSE, &hz).unwrap();
                for truth in [
                    Clairvoyance { connected: None, targets: None },
                    Clairvoyance { connected: None, targets: Some(&targets) },
                ] {
                    let got = plan_horizon_clairvoyant(&c, obj, &COARSE, &hz, &truth).unwrap();
                    assert_eq!((got.u, got.value.to_bits()), (plain.u, plain.value.to_bits()));
                }
            }
        }
        // Bad input names its parameter.
        let c = ctx(&ws, &p, &s, [24.0, 22.0], Some(x1));
        let hz = HorizonConfig { horizon: 2, beam_width: 4 };
        let two = [x1, x1];
        let truth = Clairvoyance { connected: Some(&connected), targets: Some(&two) };
        let e = plan_horizon_clairvoyant(&c, Objective::Tgt, &COARSE, &hz, &truth).unwrap_err();
        assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "cells"), "{e}");
        let mut c = c;
        c.cells = Some(&cells);
        for (conn, targets, name) in [
            (&connected[1..], &two[..], "connected"),
            (&connected[..], &two[..1], "targets"),
            (&connected[..], &[x1, [f64::NAN, 0.0]][..], "targets"),
        ] {
            let truth = Clairvoyance { connected: Some(conn), targets: Some(targets) };
            let e = plan_horizon_clairvoyant(&c, Objective::Tgt, &COARSE, &hz, &truth).unwrap_err();
            assert!(matches!(&e, CoreError::InvalidParameter { name: n, .. } if n == name), "{e}");
        }
    }

    #[test]
    fn the_search_is_the_first_version_bit_for_bit() {
        // The per-decision tables (beliefs, P(connected), covariances, path factors) change no
        // bit: every objective, beams from 1 path to wider than the children, with and without
        // truth cells (coarser and finer than a step), theta known or estimated, with a nugget,
        // robots next to the obstacle and the workspace's edge, the target moving by A.
        let ws = ws();
        let fine = ws.regrid(100, 100).unwrap();
        let s = SensingModel::DEFAULT;
        let mut nugget = predictor(false, 45);
        let (pts, y) = nugget.measurements();
        let (pts, y) = (pts.to_vec(), y.to_vec());
        nugget = ChannelPredictor::new(PredictorConfig { noise_var_db2: 0.3, ..*nugget.config() }).unwrap();
        nugget.fit(&pts, &y).unwrap();
        let preds = [predictor(true, 30), predictor(false, 60), nugget];
        let objectives = [Objective::Tgt, Objective::Tot { gamma: 0.4 }, Objective::Chnl, Objective::Unaware];
        let robots = [[24.0, 22.0], [9.5, 12.0], [1.0, 48.5], [31.5, 31.0]];
        let searches = [(2, 1), (3, 4), (6, 16), (12, 16), (5, 64), (3, 4096)];
        let (mut compared, mut case) = (0, 0);
        for (pi, p) in preds.iter().enumerate() {
            for (ri, robot) in robots.iter().enumerate() {
                for cells in [None, Some(&ws), Some(&fine)] {
                    let mut c = ctx(&ws, p, &s, *robot, Some([27.0 - ri as f64, 25.0]));
                    c.cells = cells;
                    c.target_a = (ri % 2 == 0).then_some([[0.9, -0.2], [0.25, 0.95]]);
                    for obj in objectives {
                        for _ in 0..2 {
                            let (h, b) = searches[case % searches.len()];
                            let cfg = if case % 4 < 2 { PlannerConfig::DEFAULT } else { COARSE };
                            case += 1;
                            let hz = HorizonConfig { horizon: h, beam_width: b };
                            let new = plan_horizon(&c, obj, &cfg, &hz);
                            let old = reference::plan_horizon_reference(&c, obj, &cfg, &hz);
                            match (new, old) {
                                (Ok(n), Ok(o)) => {
                                    assert_eq!((n.u, n.candidate, n.evaluations), (o.u, o.candidate, o.evaluations));
                                    assert_eq!(n.value.to_bits(), o.value.to_bits(), "{obj:?} {hz:?} {pi} {ri}");
                                    compared += 1;
                                }
                                (n, o) => assert_eq!(n.unwrap_err().to_string(), o.unwrap_err().to_string()),
                            }
                        }
                    }
                }
            }
        }
        assert!(compared > 250, "{compared}");
    }

    #[test]
    fn the_leaves_without_a_value_are_the_search_and_a_constant_changes_nothing() {
        use crate::planning::value::{LeafContext, LeafValue, N_LEAF_FEATURES};
        use crate::tracking::PacketDropKalman;
        let ws = ws();
        let s = SensingModel::DEFAULT;
        let p = predictor(false, 60);
        let constant = LeafValue::constant(123.25).unwrap();
        // V = 10 * robot_x: the chosen leaf is the final path ending furthest east.
        let mut w = vec![0.0; N_LEAF_FEATURES];
        w[4] = 10.0;
        let east = LeafValue::new(
            vec![(w, 1, N_LEAF_FEATURES, vec![0.0])],
            vec![0.0; N_LEAF_FEATURES],
            vec![1.0; N_LEAF_FEATURES],
            1.0,
            0.0,
        )
        .unwrap();
        let mut compared = 0;
        for robot in [[24.0, 22.0], [9.5, 12.0], [31.5, 31.0]] {
            let mut c = ctx(&ws, &p, &s, robot, Some([27.0, 25.0]));
            c.cells = Some(&ws);
            c.target_a = Some([[0.9, -0.2], [0.25, 0.95]]);
            for obj in [Objective::Tgt, Objective::Tot { gamma: 0.4 }, Objective::Unaware] {
                for (h, b) in [(2, 4), (6, 16), (12, 16)] {
                    let hz = HorizonConfig { horizon: h, beam_width: b };
                    let mut leaf = LeafContext {
                        value: None,
                        target_cov: [[1.5, 0.2], [0.2, 0.9]],
                        target_info: [[0.7, -0.15], [-0.15, 1.2]],
                        process_cov: [[0.1, 0.0], [0.0, 0.1]],
                        t: 20,
                        max_steps: 200,
                    };
                    let plain = plan_horizon(&c, obj, &PlannerConfig::DEFAULT, &hz).unwrap();
                    let (none, leaves, chosen) =
                        plan_horizon_leaves(&c, obj, &PlannerConfig::DEFAULT, &hz, &leaf).unwrap();
                    assert_eq!(
                        (none.u, none.candidate, none.evaluations),
                        (plain.u, plain.candidate, plain.evaluations)
                    );
                    assert_eq!(none.value.to_bits(), plain.value.to_bits());
                    assert_eq!(chosen, 0);
                    assert!(leaves.windows(2).all(|w| w[0].value >= w[1].value), "beam order");
                    assert!(leaves.iter().all(|l| l.score == l.value));
                    leaf.value = Some(&constant);
                    let (same, _, chosen) = plan_horizon_leaves(&c, obj, &PlannerConfig::DEFAULT, &hz, &leaf).unwrap();
                    assert_eq!((same, chosen), (none, 0));
                    leaf.value = Some(&east);
                    let (moved, leaves, chosen) =
                        plan_horizon_leaves(&c, obj, &PlannerConfig::DEFAULT, &hz, &leaf).unwrap();
                    let far = leaves.iter().map(|l| l.features[4]).fold(f64::NEG_INFINITY, f64::max);
                    assert_eq!(leaves[chosen].features[4], far);
                    assert_eq!(moved.u, leaves[chosen].u);
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 27);
        // The features of H = 2 leaves from independent code: the filter's own expected
        // information (Eq. 16-18) twice, the predictor's P(connected) at the cell centres.
        let (robot, x1) = ([24.0, 22.0], [27.0, 25.0]);
        let a: Mat2 = [[0.9, -0.2], [0.25, 0.95]];
        let theta: Mat2 = [[0.1, 0.02], [0.02, 0.15]];
        let pcov: Mat2 = [[1.5, 0.2], [0.2, 0.9]];
        let kf = PacketDropKalman::new(a, theta, [26.0, 24.0], pcov).unwrap();
        let mut c = ctx(&ws, &p, &s, robot, Some(x1));
        c.cells = Some(&ws);
        c.target_a = Some(a);
        let leaf = LeafContext {
            value: None,
            target_cov: kf.p(),
            target_info: kf.information(),
            process_cov: theta,
            t: 190,
            max_steps: 200,
        };
        let hz = HorizonConfig { horizon: 2, beam_width: 8 };
        let (_, leaves, _) = plan_horizon_leaves(&c, Objective::Tgt, &PlannerConfig::DEFAULT, &hz, &leaf).unwrap();
        assert_eq!(leaves.len(), 8);
        let centre = |q: Point| ws.cell_center(ws.cell_of(q).unwrap());
        let x2 = [a[0][0] * x1[0] + a[0][1] * x1[1], a[1][0] * x1[0] + a[1][1] * x1[1]];
        for l in &leaves {
            let f = l.features;
            let (q1, q2) = (step(robot, l.u), [f[4], f[5]]);
            let p1 = p.connection_probability(centre(q1), -55.0).unwrap();
            let p2 = p.connection_probability(centre(q2), -55.0).unwrap();
            let mut k1 = kf.clone();
            let j1 = kf.expected_information(s.noise_cov(q1, x1), p1).unwrap();
            k1 = PacketDropKalman::from_state(a, theta, k1.x(), inv(j1), j1).unwrap();
            let j2 = k1.expected_information(s.noise_cov(q2, x2), p2).unwrap();
            let tr = inv(j2)[0][0] + inv(j2)[1][1];
            let (mean, var) = p.predict(centre(q2)).unwrap();
            let want = [
                8.0 / 200.0,
                p2,
                mean,
                var.sqrt(),
                q2[0],
                q2[1],
                x2[0] - q2[0],
                x2[1] - q2[1],
                (x2[0] - q2[0]).hypot(x2[1] - q2[1]),
                s.info_trace(q2, x2) / max_info_trace(&s),
                tr,
                1.5,
                0.9,
                0.2,
            ];
            for (i, (g, w)) in f.iter().zip(&want).enumerate() {
                assert_relative_eq!(*g, *w, max_relative = 1e-9, epsilon = 1e-12);
                assert!(g.is_finite(), "feature {i}");
            }
        }
        let c = ctx(&ws, &p, &s, [24.0, 22.0], Some([27.0, 25.0]));
        let leaf = LeafContext {
            value: None,
            target_cov: [[1.0, 0.0], [0.0, 1.0]],
            target_info: [[1.0, 0.0], [0.0, 1.0]],
            process_cov: [[0.1, 0.0], [0.0, 0.1]],
            t: 0,
            max_steps: 10,
        };
        for (obj, h) in [(Objective::Tgt, 1), (Objective::Chnl, 4)] {
            let hz = HorizonConfig { horizon: h, beam_width: 4 };
            let e = plan_horizon_leaves(&c, obj, &PlannerConfig::DEFAULT, &hz, &leaf).unwrap_err();
            assert!(matches!(&e, CoreError::InvalidParameter { name, .. } if name == "value"), "{e}");
        }
    }
}
