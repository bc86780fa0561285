//! Channel prediction (Sec. II-B/C, Eq. 7-11), incremental (ARCHITECTURE.md sec. 4).
//!
//! | paper | code | unit |
//! |---|---|---|
//! | Y_k, y_i (measured SNR) | `y_db` | dB |
//! | q_i, q_b | `points`, `base_station` | m |
//! | h(q) = [1, -10 log10 ||q - q_b||] | [`crate::channel::regressor`] | |
//! | theta = [K_dB, n_pl] | [`ChannelPredictor::theta`] | dB, - |
//! | alpha | [`ChannelPredictor::alpha_db2`] | dB^2 |
//! | beta | [`ChannelPredictor::beta_m`] | m |
//! | R'(q_i, q_j) = e^{-d / beta} | [`crate::channel::correlation`] | |
//! | nugget (measurement noise) | `noise_var_db2` | dB^2 |
//!
//! **Model.** `Y = H theta + xi + n`, `xi ~ N(0, alpha R')`, `n ~ N(0, noise_var I)`, so the
//! measurement covariance is `R = alpha R' + noise_var I = alpha (R' + tau I)` with
//! `tau = noise_var / alpha`. The predicted quantity is the *noise-free* field
//! `h(q)^T theta + xi(q)` (path loss + shadowing); with a nugget the variance is that of this
//! latent field, which is why a prediction at a measured position has a positive variance.
//!
//! * Mean (Eq. 7): `h(q)^T theta + phi(q)^T R^-1 (Y - H theta)`, `phi(q) = alpha r'(q)`.
//! * Variance, theta given (Eq. 11): `alpha - phi^T R^-1 phi`.
//! * Variance, theta estimated by GLS (Eq. 4) (Eq. 10): Eq. 11 `+ g^T P^theta g`,
//!   `g = h(q) - H^T R^-1 phi(q)`, `P^theta = (H^T R^-1 H)^-1`.
//!
//! **Incremental state** (beta fixed between refits). `L` is the Cholesky factor of
//! `R' + tau I`; whitened data `y~ = L^-1 Y`, `H~ = L^-1 H`; for every belief-grid cell q,
//! `w(q) = L^-1 r'(q)` (k x M, one row per measurement, stored in blocks of 16 cells whose rows
//! are contiguous) with `|w|^2`, `a = w^T y~` and `B = H~^T w`. Then
//! `mean(q) = h^T theta + a - B^T theta` and
//! `var(q) = alpha (1 - |w|^2) [+ alpha g^T (H~^T H~)^-1 g]`, `g = h - B`, cost O(M).
//! Adding a measurement appends one row to `L` (O(k^2)) and to `w` (O(kM)).
//!
//! **Speed.** The O(kM) pass reads every stored w once, so a step costs at least the time to
//! stream 8kM bytes (BENCHMARKS.md, "the memory floor"); the kernels run near it with AVX-512 or
//! AVX2 chosen at run time, bit-identical on every CPU ([`crate::simd`]). w stays float64: float32
//! storage moves the variance by ~2e-6 relative at k = 300, outside the 1e-8 of the tests.
//! The GLS sums `H~^T H~`, `H~^T y~`, `|y~|^2` are kept as the 3 x 3 triangular factor of
//! `[H~ y~]^T [H~ y~]`, updated by Givens rotations (O(1), numerically stable: no
//! `|y~|^2 - ...` cancellation); theta (Eq. 4) and `alpha = |y~ - H~ theta|^2 / k` (Eq. 4)
//! follow in O(1).
//!
//! **Nugget and alpha.** `tau = noise_var / alpha` enters the factor, so with a nugget an
//! estimated alpha is estimated at each fit/refit and *held* (with beta) until the next
//! refit; theta is still updated in O(1) (GLS with the held alpha), and between refits the
//! predictor is exact for `R = alpha R' + noise_var I` with that alpha. At a fit/refit:
//! theta estimated: alpha is the exact ML estimate of [`crate::estimation::gls`] (the
//! likelihood of `alpha R' + noise_var I`, theta profiled out, as `estimate_path_loss`);
//! theta given: alpha solves the self-consistent Eq. 4,
//! `alpha = (1/k) (Y - H theta)^T (R' + (noise_var / alpha) I)^-1 (Y - H theta)` (a 1-D root,
//! a few O(k^3) factorisations). Without a nugget alpha is Eq. 4's closed form, updated in
//! O(1) with every measurement, and nothing is held.
//!
//! **beta** is given or estimated by [`crate::estimation::estimate_beta_ml`] (profile
//! likelihood) at every fit/refit; adding a measurement keeps it.

use crate::channel::{MAX_ABS_DB, MAX_ALPHA_DB2, MAX_N_PL, checked_regressor, correlation};
use crate::error::{CoreError, Result, check_finite, check_non_negative, check_positive};
use crate::estimation::{estimate_beta_ml, gls};
use crate::geometry::{Point, dist};
use crate::linalg::Cholesky;
use crate::simd::{dot, multiversion};

mod block;
pub use block::Extension;

/// Gaussian tail probability `Q(x) = P(N(0, 1) > x) = erfc(x / sqrt 2) / 2`, accurate to a few
/// ulp in relative terms over the whole range (fdlibm's `erfc` through the `libm` crate); no
/// `1 - Phi` cancellation in the upper tail. `Q(-inf) = 1`, `Q(inf) = 0`, `Q(NaN) = NaN`.
pub fn gaussian_q(x: f64) -> f64 {
    0.5 * libm::erfc(x * std::f64::consts::FRAC_1_SQRT_2)
}

/// Numerical Recipes' `erfcc` Chebyshev coefficients (2nd ed., sec. 6.2), constant first:
/// `erfc(z) = t exp(-z^2 + P(t))`, `t = 1 / (1 + z / 2)`, relative error < 1.2e-7 for z >= 0.
const ERFCC: [f64; 10] = [
    -1.265_512_23,
    1.000_023_68,
    0.374_091_96,
    0.096_784_18,
    -0.186_288_06,
    0.278_868_07,
    -1.135_203_98,
    1.488_515_87,
    -0.822_152_23,
    0.170_872_77,
];

/// `Q(x)` to float32 resolution (relative error < 2e-7: the fit's 1.2e-7 plus the rounding to
/// float32): the `erfcc` fit ([`ERFCC`]) with the vectorisable [`crate::special::exp`],
/// branch-free. The exact [`gaussian_q`] serves every float64 use; this one the float32
/// connection-probability maps, about 1 ns a cell instead of 25.
#[inline(always)]
pub fn gaussian_q_f32(x: f64) -> f32 {
    let z = (x * std::f64::consts::FRAC_1_SQRT_2).abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let mut p = ERFCC[9];
    for c in ERFCC[..9].iter().rev() {
        p = p * t + c;
    }
    let half_erfc = 0.5 * t * crate::special::exp(-z * z + p);
    (if x >= 0.0 { half_erfc } else { 1.0 - half_erfc }) as f32
}

multiversion! {
    /// `out_i = P(N(mean_i, var_i) >= T)` to float32 resolution ([`probability_above_f32`])
    /// for whole maps, vectorised.
    pub fn probability_above_f32_into(mean: &[f64], var: &[f64], threshold_db: f64, out: &mut [f32]) {
        for ((o, m), v) in out.iter_mut().zip(mean).zip(var) {
            *o = probability_above_f32(*m, *v, threshold_db);
        }
    }
}

/// Configuration of a [`ChannelPredictor`]: `None` parameters are estimated at `fit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictorConfig {
    /// Base-station position q_b [m].
    pub base_station: Point,
    /// theta = [K_dB, n_pl] if known (held fixed: Eq. 11); `None`: GLS (Eq. 4), variance Eq. 10.
    pub theta: Option<[f64; 2]>,
    /// Shadowing variance alpha [dB^2] if known; `None`: Eq. 4.
    pub alpha_db2: Option<f64>,
    /// Decorrelation distance beta [m] if known; `None`: profile likelihood at each fit/refit.
    pub beta_m: Option<f64>,
    /// Measurement-noise variance (nugget) [dB^2], >= 0; 0 = noise-free kriging.
    pub noise_var_db2: f64,
}

impl PredictorConfig {
    /// Checks every field (names as the Python arguments).
    pub fn validated(self) -> Result<Self> {
        check_finite("base_station", self.base_station[0])?;
        check_finite("base_station", self.base_station[1])?;
        // The bounds of the channel model (`channel::MAX_*`): outputs stay finite.
        if let Some(t) = self.theta {
            crate::channel::check_db("theta", t[0])?;
            check_finite("theta", t[1])?;
            if t[1].abs() > MAX_N_PL {
                return Err(CoreError::invalid(
                    "theta",
                    format!("n_pl = theta[1] must be in [-{MAX_N_PL}, {MAX_N_PL}], got {}", t[1]),
                ));
            }
        }
        if let Some(a) = self.alpha_db2 {
            check_positive("alpha", a)?;
            if a > MAX_ALPHA_DB2 {
                return Err(CoreError::invalid("alpha", format!("must be <= {MAX_ALPHA_DB2:e} dB^2, got {a}")));
            }
        }
        if let Some(b) = self.beta_m {
            check_positive("beta", b)?;
        }
        check_non_negative("noise_var", self.noise_var_db2)?;
        if self.noise_var_db2 > MAX_ALPHA_DB2 {
            return Err(CoreError::invalid(
                "noise_var",
                format!("must be <= {MAX_ALPHA_DB2:e} dB^2, got {}", self.noise_var_db2),
            ));
        }
        if let Some(a) = self.alpha_db2 {
            check_noise_ratio(self.noise_var_db2, a)?;
        }
        Ok(self)
    }
}

/// Largest nugget-to-shadowing ratio tau = noise_var / alpha. Beyond it the shadowing is numerically
/// zero against the noise, and H^T (R + tau I)^-1 H underflows (theta's variance, Eq. 10, overflows).
pub const MAX_NOISE_RATIO: f64 = 1e12;

/// noise_var / alpha <= [`MAX_NOISE_RATIO`].
fn check_noise_ratio(noise_var_db2: f64, alpha_db2: f64) -> Result<()> {
    if noise_var_db2 / alpha_db2 > MAX_NOISE_RATIO {
        return Err(CoreError::invalid(
            "alpha",
            format!(
                "alpha = {alpha_db2:e} dB^2 is numerically zero against noise_var = {noise_var_db2:e} dB^2 \
                 (noise_var / alpha must be <= {MAX_NOISE_RATIO:e})"
            ),
        ));
    }
    Ok(())
}

/// sin of the angle between the whitened columns of H below which theta is not estimable.
const COLLINEAR_TOL: f64 = 1e-8;
/// Relative residual below which alpha would be 0 (the path-loss model fits exactly).
const RSS_TOL: f64 = 1e-24;
/// Cells per block of the belief state. A block's new row (16 f64) stays in registers while
/// its k old rows stream past, contiguous in memory (the one O(kM) pass of a step).
const BLOCK: usize = 16;

/// Everything derived from the measurements with beta and tau fixed.
#[derive(Debug, Clone, PartialEq)]
struct Model {
    points: Vec<Point>,
    y_db: Vec<f64>,
    h: Vec<[f64; 2]>,
    beta_m: f64,
    /// Nugget ratio tau = noise_var / alpha_factor on the diagonal of the factor.
    tau: f64,
    /// alpha held inside the factor (the last fit/refit value) [dB^2]; unused (1) without a nugget.
    alpha_factor_db2: f64,
    /// Cholesky factor L of R' + tau I.
    chol: Cholesky,
    /// y~ = L^-1 Y.
    y_w: Vec<f64>,
    /// H~ = L^-1 H (rows).
    h_w: Vec<[f64; 2]>,
    /// Upper-triangular T with T^T T = [H~ y~]^T [H~ y~] (row-major 3 x 3).
    tri: [[f64; 3]; 3],
    /// |y~ - H~ theta|^2 for a given theta (accumulated entry by entry).
    rss_given: f64,
    theta: [f64; 2],
    alpha_db2: f64,
}

/// A new row of the factor and the whitened data it produced.
struct NewRow {
    y_w: f64,
    h_w: [f64; 2],
}

impl Model {
    fn empty(beta_m: f64, alpha_factor_db2: f64, noise_var_db2: f64) -> Self {
        Self {
            points: Vec::new(),
            y_db: Vec::new(),
            h: Vec::new(),
            beta_m,
            tau: if noise_var_db2 > 0.0 { noise_var_db2 / alpha_factor_db2 } else { 0.0 },
            alpha_factor_db2,
            chol: Cholesky::new(),
            y_w: Vec::new(),
            h_w: Vec::new(),
            tri: [[0.0; 3]; 3],
            rss_given: 0.0,
            theta: [f64::NAN; 2],
            alpha_db2: f64::NAN,
        }
    }

    fn k(&self) -> usize {
        self.points.len()
    }

    /// Appends one measurement (O(k^2)); fails, unchanged, if R' + tau I would be singular.
    fn push(&mut self, name: &str, q: Point, y_db: f64, h: [f64; 2], theta_given: Option<[f64; 2]>) -> Result<NewRow> {
        let mut l = corr_vec(&self.points, q, self.beta_m);
        self.chol.solve_lower_in_place(&mut l);
        self.push_solved(name, q, y_db, h, theta_given, l)
    }

    /// [`Model::push`] given `l = L^-1 r'(points, q)`.
    fn push_solved(
        &mut self,
        name: &str,
        q: Point,
        y_db: f64,
        h: [f64; 2],
        theta_given: Option<[f64; 2]>,
        l: Vec<f64>,
    ) -> Result<NewRow> {
        let Ok(row) = self.chol.push_solved(l, 1.0 + self.tau) else {
            let (j, d) = self
                .points
                .iter()
                .enumerate()
                .map(|(j, p)| (j, dist(*p, q)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, f64::NAN));
            return Err(CoreError::invalid(
                name,
                format!(
                    "duplicate position {q:?}: {d:.3e} m from measurement {j} makes the correlation matrix \
                     singular at beta = {} m; drop the duplicate or use noise_var > 0",
                    self.beta_m
                ),
            ));
        };
        let k = row.len() - 1;
        let d = row[k];
        let (mut sy, mut sh) = (0.0, [0.0; 2]);
        for ((li, yw), hw) in row[..k].iter().zip(&self.y_w).zip(&self.h_w) {
            sy += li * yw;
            sh[0] += li * hw[0];
            sh[1] += li * hw[1];
        }
        let y_w = (y_db - sy) / d;
        let h_w = [(h[0] - sh[0]) / d, (h[1] - sh[1]) / d];
        givens_append(&mut self.tri, [h_w[0], h_w[1], y_w]);
        if let Some(t) = theta_given {
            let e = y_w - h_w[0] * t[0] - h_w[1] * t[1];
            self.rss_given += e * e;
        }
        self.points.push(q);
        self.y_db.push(y_db);
        self.h.push(h);
        self.y_w.push(y_w);
        self.h_w.push(h_w);
        Ok(NewRow { y_w, h_w })
    }

    /// theta and alpha from the current sums (Eq. 4), O(1). Needs a model that passed
    /// [`Model::check_estimable`] once: adding rows keeps it estimable.
    fn update_estimates(&mut self, config: &PredictorConfig) {
        (self.theta, self.alpha_db2) = self.estimates_for(self.k(), config);
    }

    /// theta and alpha (Eq. 4) from the sums, with `k` measurements behind them.
    fn estimates_for(&self, k: usize, config: &PredictorConfig) -> ([f64; 2], f64) {
        let t = &self.tri;
        let (theta, rss) = if let Some(th) = config.theta {
            (th, self.rss_given)
        } else {
            let t1 = t[1][2] / t[1][1];
            let t0 = (t[0][2] - t[0][1] * t1) / t[0][0];
            ([t0, t1], t[2][2] * t[2][2])
        };
        let alpha = match config.alpha_db2 {
            Some(a) => a,
            None if self.tau > 0.0 => self.alpha_factor_db2,
            None => rss / k as f64,
        };
        (theta, alpha)
    }

    /// Eq. 4's closed form `|y~ - H~ theta|^2 / k` in the metric of the current factor.
    fn eq4_alpha(&self, theta_given: bool) -> f64 {
        let rss = if theta_given { self.rss_given } else { self.tri[2][2] * self.tri[2][2] };
        rss / self.k() as f64
    }

    /// Whether theta and alpha are estimable from the current measurements.
    fn check_estimable(&self, config: &PredictorConfig) -> Result<()> {
        let k = self.k();
        if k == 0 {
            return Err(CoreError::invalid("X", "needs at least one measurement"));
        }
        let t = &self.tri;
        if config.theta.is_none() && !(t[1][1].abs() > COLLINEAR_TOL * t[0][1].hypot(t[1][1])) {
            return Err(CoreError::invalid(
                "X",
                format!(
                    "need >= 2 measurements at distinct distances from the base station to estimate theta \
                     (got {k}); give theta or add measurements"
                ),
            ));
        }
        if config.alpha_db2.is_none() {
            let p = if config.theta.is_none() { 2 } else { 0 };
            let rss = if config.theta.is_none() { t[2][2] * t[2][2] } else { self.rss_given };
            let scale: f64 = self.y_w.iter().map(|v| v * v).sum();
            if k <= p || !(rss > RSS_TOL * scale) {
                return Err(CoreError::invalid(
                    "X",
                    format!(
                        "alpha cannot be estimated: the path-loss model fits the {k} measurements exactly \
                         (need more than {p} measurements with a non-zero residual); give alpha"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// w = L^-1 r'(q) for one point, O(k^2).
    fn whiten_correlation(&self, q: Point) -> Vec<f64> {
        let mut w = corr_vec(&self.points, q, self.beta_m);
        self.chol.solve_lower_in_place(&mut w);
        w
    }

    /// `[|w|^2, w^T y~, H~^T w]` of a whitened correlation vector `w = L^-1 r'(q)` (the
    /// per-cell accumulators of [`Belief`] for one arbitrary point), O(k).
    fn acc_of(&self, w: &[f64]) -> [f64; 4] {
        let (mut b0, mut b1) = (0.0, 0.0);
        for (v, hw) in w.iter().zip(&self.h_w) {
            b0 += v * hw[0];
            b1 += v * hw[1];
        }
        [dot(w, w), dot(w, &self.y_w), b0, b1]
    }

    /// The theta term's vector z = T_HH^-T g with g^T (H~^T H~)^-1 g = |z|^2.
    #[inline(always)]
    fn theta_z(&self, g: [f64; 2]) -> [f64; 2] {
        let t = &self.tri;
        let z0 = g[0] / t[0][0];
        let z1 = (g[1] - t[0][1] * z0) / t[1][1];
        [z0, z1]
    }
}

/// R'(a, b) = e^{-||a - b|| / beta} ([`correlation`]); the distance without `hypot`'s overflow
/// guard (positions are metres), which is the hot loop of every update.
#[inline(always)]
fn corr(a: Point, b: Point, beta_m: f64) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    correlation((dx * dx + dy * dy).sqrt(), beta_m)
}

/// Rotates the row `v` into the upper-triangular `t` (Givens), so that `t^T t` gains `v v^T`.
fn givens_append(t: &mut [[f64; 3]; 3], mut v: [f64; 3]) {
    for j in 0..3 {
        if v[j] == 0.0 {
            continue;
        }
        let rho = t[j][j].hypot(v[j]);
        let (c, s) = (t[j][j] / rho, v[j] / rho);
        for l in j..3 {
            let (a, b) = (t[j][l], v[l]);
            t[j][l] = c * a + s * b;
            v[l] = c * b - s * a;
        }
    }
}

multiversion! {
    /// `tmp -= sum_i l[i] row_i` for one block of cells (`rows`: `l.len()` rows of [`BLOCK`]
    /// cells, contiguous), the rows in order four at a time. Every update of w (add, rebuild,
    /// the look-ahead of `averaged_variance_after`) runs this arithmetic, so an incremental
    /// add and a rebuild produce bit-identical maps on every CPU ([`crate::simd`]).
    fn eliminate_block(tmp: &mut [f64; BLOCK], l: &[f64], rows: &[f64]) {
        let mut t = *tmp;
        let quads = l.len() / 4;
        for (c, r) in l.chunks_exact(4).zip(rows.chunks_exact(4 * BLOCK)) {
            for j in 0..BLOCK {
                t[j] -= c[0] * r[j] + c[1] * r[BLOCK + j] + c[2] * r[2 * BLOCK + j] + c[3] * r[3 * BLOCK + j];
            }
        }
        for (li, r) in l[4 * quads..].iter().zip(rows[4 * quads * BLOCK..].chunks_exact(BLOCK)) {
            for j in 0..BLOCK {
                t[j] -= li * r[j];
            }
        }
        *tmp = t;
    }
}

multiversion! {
    /// `r'(cells, q)` into the first `cells.len()` entries of a block (the rest 0).
    fn corr_block(cells: &[Point], q: Point, beta_m: f64) -> [f64; BLOCK] {
        let mut t = [0.0; BLOCK];
        for (t, p) in t.iter_mut().zip(cells) {
            *t = corr(*p, q, beta_m);
        }
        t
    }
}

multiversion! {
    /// `r'(points, q)`, O(k), vectorised.
    fn corr_vec(points: &[Point], q: Point, beta_m: f64) -> Vec<f64> {
        points.iter().map(|p| corr(*p, q, beta_m)).collect()
    }
}

/// The belief grid and its cached per-cell quantities (k rows of w).
#[derive(Debug, Clone)]
struct Belief {
    points: Vec<Point>,
    h: Vec<[f64; 2]>,
    /// w(q) = L^-1 r'(q) in blocks of [`BLOCK`] cells: row i of block b at `(b cap + i) BLOCK`;
    /// cells past M in the last block are 0.
    w: Vec<f64>,
    /// Rows each block has room for (>= `rows`).
    cap: usize,
    /// Rows stored (k).
    rows: usize,
    /// Per cell [|w|^2, a = w^T y~, B0, B1] with B = H~^T w.
    acc: Vec<[f64; 4]>,
}

/// The logical state (points, rows of w, accumulators), whatever the capacity.
impl PartialEq for Belief {
    fn eq(&self, other: &Self) -> bool {
        self.points == other.points
            && self.h == other.h
            && self.acc == other.acc
            && self.rows == other.rows
            && (0..self.blocks()).all(|b| self.block(b)[..self.rows * BLOCK] == other.block(b)[..other.rows * BLOCK])
    }
}

impl Belief {
    fn new(name: &str, points: Vec<Point>, base_station: Point) -> Result<Self> {
        let h = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(CoreError::invalid(name, format!("must be finite, row {i} is {p:?}")));
                }
                checked_regressor(name, *p, base_station)
            })
            .collect::<Result<Vec<_>>>()?;
        let m = points.len();
        Ok(Self { points, h, w: Vec::new(), cap: 0, rows: 0, acc: vec![[0.0; 4]; m] })
    }

    /// The same grid with no rows.
    fn emptied(&self) -> Self {
        let m = self.points.len();
        Self { points: self.points.clone(), h: self.h.clone(), w: Vec::new(), cap: 0, rows: 0, acc: vec![[0.0; 4]; m] }
    }

    fn m(&self) -> usize {
        self.points.len()
    }

    fn blocks(&self) -> usize {
        self.m().div_ceil(BLOCK)
    }

    /// Block `b`'s storage (`cap` rows of [`BLOCK`] cells).
    fn block(&self, b: usize) -> &[f64] {
        &self.w[b * self.cap * BLOCK..(b + 1) * self.cap * BLOCK]
    }

    /// Re-lays out w with room for `cap >= rows` rows per block.
    fn set_capacity(&mut self, cap: usize) {
        let cap = cap.max(self.rows);
        if cap == self.cap {
            return;
        }
        let used = self.rows * BLOCK;
        let mut w = vec![0.0; self.blocks() * cap * BLOCK];
        for (b, dst) in w.chunks_exact_mut(cap * BLOCK).enumerate() {
            dst[..used].copy_from_slice(&self.block(b)[..used]);
        }
        self.w = w;
        self.cap = cap;
    }

    /// Appends row `i` (measurement `q`, factor row `lrow` = row i of L) to one block
    /// (`blk`: its storage, rows 0..i filled; `cells`, `acc`: its cells and their accumulators):
    /// `w_i = (r'(cells, q) - sum_j L_ij w_j) / L_ii`, then |w|^2, a, B gain the new entry.
    /// The only place a row of w is made, so an add and a rebuild give the same bits.
    #[inline]
    fn append_row(
        blk: &mut [f64],
        acc: &mut [[f64; 4]],
        cells: &[Point],
        q: Point,
        beta_m: f64,
        lrow: &[f64],
        row: &NewRow,
    ) {
        let i = lrow.len() - 1;
        let (old, new) = blk.split_at_mut(i * BLOCK);
        let mut tmp = corr_block(cells, q, beta_m);
        eliminate_block(&mut tmp, &lrow[..i], old);
        for (t, a) in tmp.iter_mut().zip(acc) {
            *t /= lrow[i];
            let v = *t;
            a[0] += v * v;
            a[1] += row.y_w * v;
            a[2] += row.h_w[0] * v;
            a[3] += row.h_w[1] * v;
        }
        new[..BLOCK].copy_from_slice(&tmp);
    }

    /// Appends the row of the newest measurement (the last row of `model`), O(kM): the one
    /// k x M pass per step (`w_{k+1}(q) = (r'(q, q_{k+1}) - l^T w(q)) / d`), streaming each
    /// block's rows once. Capacity doubles when full (amortised O(kM)).
    fn push_row(&mut self, model: &Model, row: &NewRow) {
        let k = model.k() - 1;
        debug_assert_eq!(self.rows, k, "belief rows out of step with the model");
        if k == self.cap {
            self.set_capacity((2 * self.cap).max(16));
        }
        let (lrow, q, beta) = (model.chol.row(k), model.points[k], model.beta_m);
        let cells = self.points.chunks(BLOCK);
        for ((blk, acc), cells) in self.w.chunks_exact_mut(self.cap * BLOCK).zip(self.acc.chunks_mut(BLOCK)).zip(cells)
        {
            Self::append_row(blk, acc, cells, q, beta, lrow, row);
        }
        self.rows += 1;
    }

    /// Recomputes every row from `model`, O(k^2 M), block by block (each block's k rows stay
    /// in cache; on the calling thread, no pool: docs/design.md). The same
    /// [`Belief::append_row`] as k calls of [`Belief::push_row`].
    fn rebuild(&mut self, model: &Model) {
        let k = model.k();
        // Room for k / 2 more rows: adds after a fit do not re-lay out at once (the unused tail
        // of each block is zero pages the OS maps only when written).
        let cap = k + (k / 2).max(16);
        let mut w = vec![0.0; self.blocks() * cap * BLOCK];
        let mut acc = vec![[0.0; 4]; self.m()];
        let cells = self.points.chunks(BLOCK);
        for ((blk, acc), cells) in w.chunks_exact_mut(cap * BLOCK).zip(acc.chunks_mut(BLOCK)).zip(cells) {
            for i in 0..k {
                let row = NewRow { y_w: model.y_w[i], h_w: model.h_w[i] };
                Self::append_row(blk, acc, cells, model.points[i], model.beta_m, model.chol.row(i), &row);
            }
        }
        self.w = w;
        self.acc = acc;
        self.cap = cap;
        self.rows = k;
    }
}

/// The incremental kriging predictor of the channel (Eq. 7, 10, 11); see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelPredictor {
    config: PredictorConfig,
    model: Option<Model>,
    belief: Option<Belief>,
}

impl ChannelPredictor {
    /// A predictor with no measurements; validates `config`.
    pub fn new(config: PredictorConfig) -> Result<Self> {
        Ok(Self { config: config.validated()?, model: None, belief: None })
    }

    /// The configuration (which parameters are given).
    pub fn config(&self) -> &PredictorConfig {
        &self.config
    }

    /// Replaces the measurements (positions `points` [m], SNR `y_db` [dB]) and fits: beta by
    /// profile likelihood if not given, then theta/alpha by GLS (Eq. 4) if not given.
    /// O(k^3 + k^2 M). On error the predictor is unchanged.
    pub fn fit(&mut self, points: &[Point], y_db: &[f64]) -> Result<()> {
        if points.len() != y_db.len() {
            return Err(CoreError::invalid(
                "y",
                format!("must have one entry per row of X: got {} values for {} positions", y_db.len(), points.len()),
            ));
        }
        if points.is_empty() {
            return Err(CoreError::invalid("X", "needs at least one measurement"));
        }
        let mut h = Vec::with_capacity(points.len());
        for (i, (p, y)) in points.iter().zip(y_db).enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(CoreError::invalid("X", format!("must be finite, row {i} is {p:?}")));
            }
            if !(y.is_finite() && y.abs() <= MAX_ABS_DB) {
                return Err(CoreError::invalid(
                    "y",
                    format!("must be finite with |y| <= {MAX_ABS_DB:e} dB, entry {i} is {y}"),
                ));
            }
            h.push(checked_regressor("X", *p, self.config.base_station)?);
        }
        self.rebuild(points, y_db, &h)
    }

    /// Re-estimates beta (if not given) and the alpha held in the nugget (if estimated) from
    /// the current measurements and rebuilds everything, O(k^3 + k^2 M).
    pub fn refit(&mut self) -> Result<()> {
        let Some(m) = &self.model else {
            return Err(CoreError::InvalidState("refit before fit: the predictor has no measurements".into()));
        };
        let (points, y, h) = (m.points.clone(), m.y_db.clone(), m.h.clone());
        self.rebuild(&points, &y, &h)
    }

    fn rebuild(&mut self, points: &[Point], y_db: &[f64], h: &[[f64; 2]]) -> Result<()> {
        let c = self.config;
        let beta = match c.beta_m {
            Some(b) => b,
            None => check_positive("beta", estimate_beta_ml(points, y_db, c.base_station, c.noise_var_db2)?)?,
        };
        let model = match (c.alpha_db2, c.noise_var_db2 > 0.0) {
            (Some(a), _) => self.build_model(points, y_db, h, beta, a)?,
            (None, false) => self.build_model(points, y_db, h, beta, 1.0)?,
            (None, true) if c.theta.is_none() => {
                let a = gls(points, y_db, c.base_station, beta, c.noise_var_db2)?.alpha_db2;
                self.build_model(points, y_db, h, beta, check_positive("alpha", a)?)?
            }
            (None, true) => self.alpha_fixed_point(points, y_db, h, beta)?,
        };
        check_noise_ratio(c.noise_var_db2, model.alpha_factor_db2)?;
        // A fresh grid state (not a clone: the old rows would only be overwritten).
        let belief = self.belief.as_ref().map(|b| {
            let mut fresh = b.emptied();
            fresh.rebuild(&model);
            fresh
        });
        self.model = Some(model);
        self.belief = belief;
        Ok(())
    }

    fn build_model(&self, points: &[Point], y_db: &[f64], h: &[[f64; 2]], beta: f64, alpha_f: f64) -> Result<Model> {
        let mut m = Model::empty(beta, alpha_f, self.config.noise_var_db2);
        for ((p, y), hh) in points.iter().zip(y_db).zip(h) {
            let i = m.k();
            m.push("X", *p, *y, *hh, self.config.theta).map_err(|e| match e {
                CoreError::InvalidParameter { reason, .. } => CoreError::invalid("X", format!("row {i}: {reason}")),
                e => e,
            })?;
        }
        m.check_estimable(&self.config)?;
        m.update_estimates(&self.config);
        Ok(m)
    }

    /// alpha with a nugget and theta given: the root of F(u) = ln g(e^u) - u, g(alpha) = Eq. 4
    /// with tau = noise_var / alpha (F decreases in u: g(alpha) / alpha falls from
    /// |Y - H theta|^2 / (k noise_var) at alpha -> 0 to 0), by a bracketed secant in log alpha.
    fn alpha_fixed_point(&self, points: &[Point], y_db: &[f64], h: &[[f64; 2]], beta: f64) -> Result<Model> {
        let s = self.config.noise_var_db2;
        // Start: the residual variance with a huge alpha (tau -> 0 relative to R').
        let mut m = self.build_model(points, y_db, h, beta, s * 1e6)?;
        let f = |m: &Model| m.eq4_alpha(true).ln() - m.alpha_factor_db2.ln();
        let mut u = m.eq4_alpha(true).ln();
        let mut lo: Option<(f64, f64)> = None; // (u, F) with F > 0
        let mut hi: Option<(f64, f64)> = None; // (u, F) with F < 0
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..200 {
            m = self.build_model(points, y_db, h, beta, u.exp())?;
            let fu = f(&m);
            if fu.abs() < 1e-12 {
                return Ok(m);
            }
            if fu > 0.0 {
                lo = Some((u, fu));
            } else {
                hi = Some((u, fu));
            }
            let mut next = u + fu; // the plain fixed-point step alpha <- g(alpha)
            if let Some((up, fp)) = prev
                && fp != fu
            {
                next = u - fu * (u - up) / (fu - fp);
            }
            if let (Some((ul, _)), Some((uh, _))) = (lo, hi)
                && !(next > ul.min(uh) && next < ul.max(uh))
            {
                next = 0.5 * (ul + uh);
            }
            next = next.clamp(u - 3.0, u + 3.0);
            if (next - u).abs() < 1e-13 * (1.0 + u.abs()) {
                return Ok(m);
            }
            if !(next.exp() > 1e-12 * s) {
                return Err(CoreError::invalid(
                    "noise_var",
                    format!(
                        "noise_var = {s} dB^2 explains all of the measurement spread (the alpha estimate tends to 0); \
                         give alpha or a smaller noise_var"
                    ),
                ));
            }
            prev = Some((u, fu));
            u = next;
        }
        Err(CoreError::InvalidState("the alpha estimate with a nugget did not converge in 200 steps".into()))
    }

    /// Adds one measurement `y_db` [dB] at `q` [m]: O(k^2 + kM). beta is held; theta (if
    /// estimated) and, without a nugget, alpha (if estimated) are updated in O(1); with a nugget
    /// an estimated alpha is held until the next refit (module docs). Before any fit this is a
    /// fit with one measurement. On error the predictor is unchanged.
    pub fn add(&mut self, q: Point, y_db: f64) -> Result<()> {
        if self.model.is_none() {
            return self.fit(&[q], &[y_db]).map_err(|e| match e {
                CoreError::InvalidParameter { name, reason } if name == "X" => CoreError::invalid("x", reason),
                CoreError::InvalidParameter { name, reason } if name == "y" => CoreError::invalid("y_i", reason),
                e => e,
            });
        }
        let h = self.checked_measurement(q, y_db)?;
        let model = self.model.as_mut().expect("checked above");
        let row = model.push("x", q, y_db, h, self.config.theta)?;
        self.finish_add(&row);
        Ok(())
    }

    /// [`predict`](Self::predict) at `q`, then [`add`](Self::add) of `measurement` = (x, y_i)
    /// if given: the pattern of an environment step (predict the next position, then measure
    /// there). Both triangular solves share one pass over the factor; the results are those of
    /// the two calls, bit for bit. Returns the prediction made before the add.
    pub fn predict_then_add(&mut self, q: Point, measurement: Option<(Point, f64)>) -> Result<(f64, f64)> {
        let (Some((x, y_db)), Some(_)) = (measurement, &self.model) else {
            let out = self.predict(q)?;
            if let Some((x, y_db)) = measurement {
                self.add(x, y_db)?;
            }
            return Ok(out);
        };
        let hq = self.checked_query(0, q)?;
        let hx = self.checked_measurement(x, y_db)?;
        let est = self.theta_estimated();
        let model = self.model.as_mut().expect("matched above");
        let mut solved = [corr_vec(&model.points, q, model.beta_m), corr_vec(&model.points, x, model.beta_m)];
        model.chol.solve_lower_many_in_place(&mut solved);
        let [wq, lx] = solved;
        let out = Self::mean_var(model, est, hq, &model.acc_of(&wq));
        let row = model.push_solved("x", x, y_db, hx, self.config.theta, lx)?;
        self.finish_add(&row);
        Ok(out)
    }

    /// The regressor h(q) of query point `i` of `Q` after checking it.
    fn checked_query(&self, i: usize, q: Point) -> Result<[f64; 2]> {
        if !(q[0].is_finite() && q[1].is_finite()) {
            return Err(CoreError::invalid("Q", format!("must be finite, row {i} is {q:?}")));
        }
        checked_regressor("Q", q, self.config.base_station)
    }

    /// The regressor h(x) of a new measurement (x [m], y_i [dB]) after checking both.
    fn checked_measurement(&self, x: Point, y_db: f64) -> Result<[f64; 2]> {
        if !(x[0].is_finite() && x[1].is_finite()) {
            return Err(CoreError::invalid("x", format!("must be finite, got {x:?}")));
        }
        crate::channel::check_db("y_i", y_db)?;
        checked_regressor("x", x, self.config.base_station)
    }

    /// The O(1) estimates and the O(kM) belief row after a measurement was pushed.
    fn finish_add(&mut self, row: &NewRow) {
        let model = self.model.as_mut().expect("a row was just pushed");
        model.update_estimates(&self.config);
        if let Some(b) = &mut self.belief {
            b.push_row(model, row);
        }
    }

    /// Reserves memory for `additional` more measurements (factor, whitened data and belief
    /// rows), so that the next `add` calls do not reallocate (e.g. once per episode).
    pub fn reserve(&mut self, additional: usize) {
        if let Some(m) = &mut self.model {
            m.chol.reserve(additional);
            m.points.reserve(additional);
            m.y_db.reserve(additional);
            m.h.reserve(additional);
            m.y_w.reserve(additional);
            m.h_w.reserve(additional);
        }
        if let Some(b) = &mut self.belief
            && b.rows + additional > b.cap
        {
            b.set_capacity(b.rows + additional);
        }
    }

    fn model(&self) -> Result<&Model> {
        self.model.as_ref().ok_or_else(|| CoreError::InvalidState("the predictor has no measurements: call fit".into()))
    }

    fn belief(&self) -> Result<(&Model, &Belief)> {
        let m = self.model()?;
        let b = self
            .belief
            .as_ref()
            .ok_or_else(|| CoreError::InvalidState("no belief grid: call set_belief_grid".into()))?;
        Ok((m, b))
    }

    /// Whether `fit` (or `add`) has succeeded.
    pub fn is_fitted(&self) -> bool {
        self.model.is_some()
    }

    /// theta = [K_dB, n_pl]: given, or the current GLS estimate (NaN before a fit if estimated).
    pub fn theta(&self) -> [f64; 2] {
        self.model.as_ref().map_or(self.config.theta.unwrap_or([f64::NAN; 2]), |m| m.theta)
    }

    /// alpha [dB^2]: given, or the current Eq. 4 estimate (NaN before a fit if estimated).
    pub fn alpha_db2(&self) -> f64 {
        self.model.as_ref().map_or(self.config.alpha_db2.unwrap_or(f64::NAN), |m| m.alpha_db2)
    }

    /// beta [m]: given, or the estimate of the last fit/refit (NaN before a fit if estimated).
    pub fn beta_m(&self) -> f64 {
        self.model.as_ref().map_or(self.config.beta_m.unwrap_or(f64::NAN), |m| m.beta_m)
    }

    /// The alpha held inside the nugget ratio of the factor [dB^2] (the last fit/refit value
    /// when alpha is estimated; alpha itself when given or without a nugget).
    pub fn alpha_in_factor_db2(&self) -> f64 {
        self.model.as_ref().map_or(f64::NAN, |m| if m.tau > 0.0 { m.alpha_factor_db2 } else { m.alpha_db2 })
    }

    /// Measurement-noise variance (nugget) [dB^2].
    pub fn noise_var_db2(&self) -> f64 {
        self.config.noise_var_db2
    }

    /// Number of measurements k.
    pub fn n_measurements(&self) -> usize {
        self.model.as_ref().map_or(0, Model::k)
    }

    /// The measurements: positions [m] and SNR [dB].
    pub fn measurements(&self) -> (&[Point], &[f64]) {
        self.model.as_ref().map_or((&[], &[]), |m| (&m.points, &m.y_db))
    }

    /// Whether theta is estimated (variance Eq. 10) rather than given (Eq. 11).
    pub fn theta_estimated(&self) -> bool {
        self.config.theta.is_none()
    }

    /// (mean, variance) from a cell's accumulators `acc = [|w|^2, a = w^T y~, b = H~^T w]`.
    #[inline(always)]
    fn mean_var(m: &Model, estimated: bool, h: [f64; 2], acc: &[f64; 4]) -> (f64, f64) {
        let (w_sq, a, b) = (acc[0], acc[1], [acc[2], acc[3]]);
        let t = m.theta;
        let mean = h[0] * t[0] + h[1] * t[1] + a - (b[0] * t[0] + b[1] * t[1]);
        let mut v = 1.0 - w_sq;
        if estimated {
            let z = m.theta_z([h[0] - b[0], h[1] - b[1]]);
            v += z[0] * z[0] + z[1] * z[1];
        }
        (mean, (m.alpha_db2 * v).max(0.0))
    }

    /// Predicted SNR mean [dB] (Eq. 7) and variance [dB^2] (Eq. 10 if theta is estimated, else
    /// Eq. 11) of the noise-free field at `q`, O(k^2). Variances are clamped at 0 (rounding).
    pub fn predict(&self, q: Point) -> Result<(f64, f64)> {
        let (m, v) = self.predict_many(&[q])?;
        Ok((m[0], v[0]))
    }

    /// [`predict`](Self::predict) at many points, O(k^2) each: forward substitutions four
    /// points per pass over the factor for a few points, the belief-grid kernel (blocks of 16
    /// points) for 8 or more. Deterministic; the two paths agree to rounding, not bit for bit.
    pub fn predict_many(&self, qs: &[Point]) -> Result<(Vec<f64>, Vec<f64>)> {
        let m = self.model()?;
        let est = self.theta_estimated();
        if qs.len() < BLOCK / 2 {
            // A few points (e.g. a refinement's probes): four per pass over the factor.
            let (out, _) = self.predict_solved(qs)?;
            return Ok(out);
        }
        // Many points (e.g. a planner's candidates): the belief-grid kernel with the points as
        // cells, which reads the factor once per 16 points instead of once per point.
        let mut b = Belief::new("Q", qs.to_vec(), self.config.base_station)?;
        b.rebuild(m);
        Ok(b.h.iter().zip(&b.acc).map(|(h, c)| Self::mean_var(m, est, *h, c)).unzip())
    }

    /// [`predict_many`](Self::predict_many) at a few points (four per pass over the factor, as
    /// `predict_many` below 8 points, bit for bit) and each point's `L^-1 r'(points, q)` (for
    /// [`Extension::push_solved`] at q).
    #[allow(clippy::type_complexity)]
    pub fn predict_solved(&self, qs: &[Point]) -> Result<((Vec<f64>, Vec<f64>), Vec<Vec<f64>>)> {
        let m = self.model()?;
        let est = self.theta_estimated();
        let hs: Vec<[f64; 2]> = qs.iter().enumerate().map(|(i, q)| self.checked_query(i, *q)).collect::<Result<_>>()?;
        let mut ws: Vec<Vec<f64>> = qs.iter().map(|q| corr_vec(&m.points, *q, m.beta_m)).collect();
        m.chol.solve_lower_many_in_place(&mut ws);
        let out = hs.iter().zip(&ws).map(|(h, w)| Self::mean_var(m, est, *h, &m.acc_of(w))).unzip();
        Ok((out, ws))
    }

    /// P(Y(q) >= T) = Q((T - mean) / std), the connection-probability factor of Eq. 19, with
    /// mean and variance from [`predict`](Self::predict). With std = 0 it is the step
    /// function: 1 if mean >= T, else 0.
    pub fn connection_probability(&self, q: Point, threshold_db: f64) -> Result<f64> {
        check_finite("threshold_db", threshold_db)?;
        let (mean, var) = self.predict(q)?;
        Ok(probability_above(mean, var, threshold_db))
    }

    /// [`connection_probability`](Self::connection_probability) at many points.
    pub fn connection_probabilities(&self, qs: &[Point], threshold_db: f64) -> Result<Vec<f64>> {
        check_finite("threshold_db", threshold_db)?;
        let (mean, var) = self.predict_many(qs)?;
        Ok(mean.iter().zip(&var).map(|(m, v)| probability_above(*m, *v, threshold_db)).collect())
    }

    /// Sets the belief grid (M cells, e.g. `Workspace::grid_points` of a coarse grid) on which
    /// mean and variance maps are kept, O(k^2 M). On error the predictor is unchanged.
    pub fn set_belief_grid(&mut self, points: Vec<Point>) -> Result<()> {
        if points.is_empty() {
            return Err(CoreError::invalid("points", "the belief grid needs at least one cell"));
        }
        let mut b = Belief::new("points", points, self.config.base_station)?;
        if let Some(m) = &self.model {
            b.rebuild(m);
        }
        self.belief = Some(b);
        Ok(())
    }

    /// The belief-grid cells [m] (empty if none is set).
    pub fn belief_grid(&self) -> &[Point] {
        self.belief.as_ref().map_or(&[], |b| &b.points)
    }

    /// Mean [dB] (Eq. 7) and variance [dB^2] (Eq. 10/11) maps on the belief grid from the
    /// cached quantities, O(M), vectorised; both empty before a fit or without a grid.
    pub fn belief_maps_into(&self, mean: &mut Vec<f64>, var: &mut Vec<f64>) {
        mean.clear();
        var.clear();
        let Ok((m, b)) = self.belief() else { return };
        mean.resize(b.m(), 0.0);
        var.resize(b.m(), 0.0);
        fill_maps(m, self.theta_estimated(), &b.h, &b.acc, mean, var);
    }

    /// Maps over the belief grid from the cached quantities, O(M).
    fn maps(&self, want_mean: bool) -> Vec<f64> {
        let (mut mean, mut var) = (Vec::new(), Vec::new());
        self.belief_maps_into(&mut mean, &mut var);
        if want_mean { mean } else { var }
    }

    /// Predicted mean [dB] (Eq. 7) on the belief grid, O(M); empty before a fit or without a grid.
    pub fn belief_mean(&self) -> Vec<f64> {
        self.maps(true)
    }

    /// Predicted variance [dB^2] (Eq. 10/11) on the belief grid, O(M); empty before a fit or
    /// without a grid.
    pub fn belief_var(&self) -> Vec<f64> {
        self.maps(false)
    }

    /// `(belief_mean, belief_var)`, or an error before a fit or without a belief grid.
    pub fn belief_maps(&self) -> Result<(Vec<f64>, Vec<f64>)> {
        self.belief()?;
        let (mut mean, mut var) = (Vec::new(), Vec::new());
        self.belief_maps_into(&mut mean, &mut var);
        Ok((mean, var))
    }

    /// sigma^2_{k,ave}: mean of the belief variance over the cells selected by `weights`
    /// (e.g. the free mask; `None`: all cells). NaN before a fit, without a grid, or if no cell
    /// is selected.
    ///
    /// # Panics
    /// If `weights` does not have one entry per belief cell (a programming error).
    pub fn averaged_variance(&self, weights: Option<&[bool]>) -> f64 {
        let var = self.belief_var();
        if var.is_empty() {
            return f64::NAN;
        }
        if let Some(w) = weights {
            assert_eq!(w.len(), var.len(), "averaged_variance: weights must have one entry per belief cell");
        }
        let (mut s, mut n) = (0.0, 0usize);
        for (i, v) in var.iter().enumerate() {
            if weights.is_none_or(|w| w[i]) {
                s += v;
                n += 1;
            }
        }
        if n == 0 { f64::NAN } else { s / n as f64 }
    }

    /// [`averaged_variance`](Self::averaged_variance) with errors instead of NaN or a panic:
    /// no fit, no belief grid, or a `weights` mask of the wrong length or selecting no cell.
    pub fn try_averaged_variance(&self, weights: Option<&[bool]>) -> Result<f64> {
        self.check_weights(weights)?;
        Ok(self.averaged_variance(weights))
    }

    fn check_weights(&self, weights: Option<&[bool]>) -> Result<()> {
        let (_, b) = self.belief()?;
        if let Some(w) = weights {
            if w.len() != b.m() {
                return Err(CoreError::invalid(
                    "mask",
                    format!("must have one entry per belief cell ({}), got {}", b.m(), w.len()),
                ));
            }
            if !w.iter().any(|x| *x) {
                return Err(CoreError::invalid("mask", "selects no cell"));
            }
        }
        Ok(())
    }

    /// sigma^2_{k+1,ave} (Sec. III-A): the mean over the selected belief cells of the variance
    /// after one more measurement at `c` (beta, alpha held):
    /// `var_{k+1}(q) = var_k(q) - C_k(q,c)^2 / (C_k(c,c) + noise_var)`, with the posterior
    /// covariance `C_k(q,c) = alpha [r'(q,c) - w(q)^T w(c) (+ g(q)^T (H~^T H~)^-1 g(c) for
    /// Eq. 10)]`. A candidate at an already-measured position without a nugget adds nothing.
    /// O(kM) per candidate.
    pub fn averaged_variance_after(&self, c: Point, weights: Option<&[bool]>) -> Result<f64> {
        self.check_weights(weights)?;
        self.avg_after(c, weights)
    }

    /// [`averaged_variance_after`](Self::averaged_variance_after) for many candidates, in
    /// order, on the calling thread (no thread pool: safe in a forked child;
    /// docs/design.md).
    pub fn averaged_variance_after_many(&self, cs: &[Point], weights: Option<&[bool]>) -> Result<Vec<f64>> {
        self.check_weights(weights)?;
        cs.iter().map(|c| self.avg_after(*c, weights)).collect()
    }

    fn avg_after(&self, c: Point, weights: Option<&[bool]>) -> Result<f64> {
        let (m, b) = self.belief()?;
        if !(c[0].is_finite() && c[1].is_finite()) {
            return Err(CoreError::invalid("points", format!("must be finite, got {c:?}")));
        }
        let hc = checked_regressor("points", c, self.config.base_station)?;
        let est = self.theta_estimated();
        let wc = m.whiten_correlation(c);
        let (mut wc_sq, mut bc) = (0.0, [0.0; 2]);
        for (v, hw) in wc.iter().zip(&m.h_w) {
            wc_sq += v * v;
            bc[0] += v * hw[0];
            bc[1] += v * hw[1];
        }
        let zc = if est { m.theta_z([hc[0] - bc[0], hc[1] - bc[1]]) } else { [0.0; 2] };
        // Posterior covariance in units of alpha.
        let ccc = 1.0 - wc_sq + zc[0] * zc[0] + zc[1] * zc[1];
        let den = ccc.max(0.0) + m.tau;
        let mut cross = Vec::with_capacity(b.m());
        for (i, cells) in b.points.chunks(BLOCK).enumerate() {
            let mut tmp = corr_block(cells, c, m.beta_m);
            eliminate_block(&mut tmp, &wc, &b.block(i)[..b.rows * BLOCK]);
            cross.extend_from_slice(&tmp[..cells.len()]);
        }
        let (mut s, mut n) = (0.0, 0usize);
        for (i, ((x, h), acc)) in cross.iter().zip(&b.h).zip(&b.acc).enumerate() {
            if weights.is_some_and(|w| !w[i]) {
                continue;
            }
            let (_, var) = Self::mean_var(m, est, *h, acc);
            let mut cq = *x;
            if est {
                let z = m.theta_z([h[0] - acc[2], h[1] - acc[3]]);
                cq += z[0] * zc[0] + z[1] * zc[1];
            }
            let red = if den > 1e-12 { m.alpha_db2 * cq * cq / den } else { 0.0 };
            s += (var - red).max(0.0);
            n += 1;
        }
        Ok(s / n as f64)
    }
}

/// The posterior at one point, with what its covariance with other points needs: the whitened
/// correlation w(q) = L^-1 r'(q) and (theta estimated) z(q) = T_HH^-T g(q), so that
/// `C_k(a, b) = alpha [r'(a, b) - w(a)^T w(b) + z(a)^T z(b)]` (Eq. 10/11 off the diagonal).
/// Made by [`ChannelPredictor::point_beliefs`] for one predictor state.
#[derive(Debug, Clone, PartialEq)]
pub struct PointBelief {
    /// The point q [m].
    pub point: Point,
    /// Predicted mean [dB] (Eq. 7).
    pub mean_db: f64,
    /// Predicted variance [dB^2] (Eq. 10/11, clamped at 0).
    pub var_db2: f64,
    w: Vec<f64>,
    z: [f64; 2],
}

impl ChannelPredictor {
    /// [`PointBelief`]s at `qs` (O(k^2) each; four points per pass over the factor).
    pub fn point_beliefs(&self, qs: &[Point]) -> Result<Vec<PointBelief>> {
        let m = self.model()?;
        let est = self.theta_estimated();
        let hs: Vec<[f64; 2]> = qs.iter().enumerate().map(|(i, q)| self.checked_query(i, *q)).collect::<Result<_>>()?;
        let mut ws: Vec<Vec<f64>> = qs.iter().map(|q| corr_vec(&m.points, *q, m.beta_m)).collect();
        m.chol.solve_lower_many_in_place(&mut ws);
        Ok(qs
            .iter()
            .zip(hs)
            .zip(ws)
            .map(|((q, h), w)| {
                let acc = m.acc_of(&w);
                let (mean_db, var_db2) = Self::mean_var(m, est, h, &acc);
                let z = if est { m.theta_z([h[0] - acc[2], h[1] - acc[3]]) } else { [0.0; 2] };
                PointBelief { point: *q, mean_db, var_db2, w, z }
            })
            .collect())
    }

    /// The posterior covariance C_k(a, b) [dB^2] of the noise-free field between two points of
    /// [`point_beliefs`](Self::point_beliefs) of this state, O(k).
    pub fn posterior_cov(&self, a: &PointBelief, b: &PointBelief) -> f64 {
        let Ok(m) = self.model() else { return f64::NAN };
        let z = a.z[0] * b.z[0] + a.z[1] * b.z[1];
        m.alpha_db2 * (corr(a.point, b.point, m.beta_m) - dot(&a.w, &b.w) + z)
    }

    /// The variance [dB^2] at `q` after measuring the channel at each point of `path` in turn
    /// (with the predictor's nugget; beta and alpha held): `C(q, q) - c^T (C_PP + noise I)^-1 c`
    /// with the posterior covariances of [`posterior_cov`](Self::posterior_cov). Kriging
    /// variances do not depend on the measured values, so this is exact: it equals the
    /// variance after `add`ing the path with any values. A path point whose variance given the
    /// earlier ones is already 0 (measured, no nugget) adds nothing and is skipped.
    /// O(n^2 k + n^3) for a path of n points; a search that extends paths one point at a time
    /// keeps each path's [`PathFactor`] instead (O(n k + n^2) per extension, the same bits).
    pub fn variance_after_path(&self, q: &PointBelief, path: &[&PointBelief]) -> f64 {
        if self.model.is_none() {
            return f64::NAN;
        }
        let mut factor = PathFactor::default();
        let mut c = Vec::with_capacity(path.len());
        for (i, p) in path.iter().enumerate() {
            c.clear();
            c.extend(factor.kept().iter().map(|&j| self.posterior_cov(path[j], p)));
            let (_, sum_sq) = self.variance_given_factor(&factor, p, &mut c);
            self.extend_path_factor(&mut factor, i, p, &c, sum_sq);
        }
        c.clear();
        c.extend(factor.kept().iter().map(|&j| self.posterior_cov(path[j], q)));
        self.variance_given_factor(&factor, q, &mut c).0
    }

    /// One step of [`variance_after_path`](Self::variance_after_path): given the factor of a
    /// path and `c` = C_k(p_j, q) for its accepted points `factor.kept()` (in that order),
    /// solves `c <- L^-1 c` in place and returns (the variance at `q` after the path [dB^2],
    /// |L^-1 c|^2 [dB^2]).
    pub fn variance_given_factor(&self, factor: &PathFactor, q: &PointBelief, c: &mut [f64]) -> (f64, f64) {
        assert_eq!(c.len(), factor.kept.len(), "variance_given_factor: one covariance per accepted point");
        for i in 0..c.len() {
            let row = &factor.rows[i * (i + 1) / 2..][..=i];
            let s: f64 = row[..i].iter().zip(&c[..i]).map(|(l, x)| l * x).sum();
            c[i] = (c[i] - s) / row[i];
        }
        let sum_sq = c.iter().map(|x| x * x).sum::<f64>();
        ((q.var_db2 - sum_sq).max(0.0), sum_sq)
    }

    /// Appends the point `q` (the caller's index `index`) to the path of `factor`, given `c`
    /// and `sum_sq` from [`variance_given_factor`](Self::variance_given_factor) of this factor:
    /// kept only if its variance given the accepted points (plus the nugget) exceeds
    /// 1e-10 alpha, as in [`variance_after_path`](Self::variance_after_path).
    pub fn extend_path_factor(&self, factor: &mut PathFactor, index: usize, q: &PointBelief, c: &[f64], sum_sq: f64) {
        let Ok(m) = self.model() else { return };
        let d2 = q.var_db2 + m.tau * m.alpha_db2 - sum_sq;
        if d2 > 1e-10 * m.alpha_db2 {
            factor.rows.extend_from_slice(c);
            factor.rows.push(d2.sqrt());
            factor.kept.push(index);
        }
    }
}

/// The Cholesky factor of `C_PP + noise I` over the accepted points of a path (posterior
/// covariances of [`PointBelief`]s of one predictor state), extended one point at a time by
/// [`ChannelPredictor::extend_path_factor`]; empty for the empty path.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PathFactor {
    /// The caller's indices of the accepted points, in path order.
    kept: Vec<usize>,
    /// Rows of the factor, packed (row i, of i + 1 entries, at i (i + 1) / 2).
    rows: Vec<f64>,
}

impl PathFactor {
    /// The caller's indices of the path points the factor holds (a point whose variance given
    /// the earlier ones was already 0 is not held), in path order.
    pub fn kept(&self) -> &[usize] {
        &self.kept
    }
}

multiversion! {
    /// `ChannelPredictor::mean_var` of every cell (h, acc) into `mean`, `var`.
    fn fill_maps(m: &Model, estimated: bool, h: &[[f64; 2]], acc: &[[f64; 4]], mean: &mut [f64], var: &mut [f64]) {
        for (((h, c), mu), v) in h.iter().zip(acc).zip(mean.iter_mut()).zip(var.iter_mut()) {
            (*mu, *v) = ChannelPredictor::mean_var(m, estimated, *h, c);
        }
    }
}

/// P(N(mean_db, var_db2) >= T) = Q((T - mean) / sd), the connection probability of Eq. 19;
/// the step function (1 if mean >= T) when var = 0. Shared by the planner and the environment.
pub fn probability_above(mean: f64, var: f64, threshold_db: f64) -> f64 {
    let sd = var.sqrt();
    if sd > 0.0 {
        gaussian_q((threshold_db - mean) / sd)
    } else if mean >= threshold_db {
        1.0
    } else {
        0.0
    }
}

/// [`probability_above`] to float32 resolution ([`gaussian_q_f32`]), for float32 maps.
#[inline(always)]
pub fn probability_above_f32(mean: f64, var: f64, threshold_db: f64) -> f32 {
    let sd = var.sqrt();
    let q = gaussian_q_f32((threshold_db - mean) / sd);
    let step = if mean >= threshold_db { 1.0 } else { 0.0 };
    if sd > 0.0 { q } else { step }
}

#[cfg(test)]
mod tests;
