//! Parameter estimation (Sec. II-B, Eq. 3-6): path loss theta, shadowing power alpha,
//! decorrelation distance beta, and the base-station position.
//!
//! Notation: theta = [K_dB, n_pl]; alpha -> `alpha_db2` [dB^2]; beta -> `beta_m` [m];
//! q_b -> `base_station` [m]; Y_k -> `y_db` [dB]; H_k the k x 2 regressor with rows
//! h(q_i) = [1, -10 log10 ||q_i - q_b||] (Eq. 3); R'(beta) = [e^{-||q_i - q_j|| / beta}] the
//! normalised shadowing correlation, R = alpha R' (Eq. 2); `noise_var_db2` a known nugget
//! (white measurement noise, e.g. the multipath term), R = alpha R' + noise_var I.
//!
//! | function | paper | method |
//! |---|---|---|
//! | [`ols`] | Eq. 5 | beta -> 0: ordinary least squares, alpha = RSS / k |
//! | [`gls`] | Eq. 4 | ML theta, alpha given beta (whitened by the Cholesky factor of R') |
//! | [`estimate_path_loss`] | Eq. 4 / 5 | `beta = None` -> [`ols`], else [`gls`] |
//! | [`empirical_correlation`] | Sec. II-B | rho~(d): binned products of residual pairs |
//! | [`estimate_beta_empirical`] | Eq. 6 | beta from rho~(d), plain or pair-count weighted |
//! | [`estimate_beta_ml`] | (better) | profile likelihood over beta |
//! | [`estimate_base_station`] | Sec. II-B, last paragraph | q_b jointly with theta, alpha |
//!
//! The paper's Eq. 5 puts the 1/k outside the underbrace that names alpha^uncor; the limit of
//! Eq. 4 (and what [`ols`] returns) is alpha = RSS / k.

use nalgebra::DMatrix;

use crate::channel::{checked_regressor, correlation};
use crate::error::{CoreError, Result, check_all_finite, check_non_negative, check_positive};
use crate::geometry::{Point, dist};
use crate::linalg::Cholesky;

/// Path-loss parameters and shadowing variance from one fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathLossFit {
    /// theta = [K_dB, n_pl].
    pub theta: [f64; 2],
    /// alpha [dB^2].
    pub alpha_db2: f64,
}

/// Smallest number of measurements: two path-loss parameters plus one for alpha.
pub const MIN_MEASUREMENTS: usize = 3;

/// Relative determinant floor of the 2 x 2 normal matrix: below it the second regressor
/// column is (numerically) constant, i.e. all positions are at one distance from q_b.
const SINGULAR_REL_DET: f64 = 1e-12;

// ---------------------------------------------------------------------------------------
// Input validation and the regressor
// ---------------------------------------------------------------------------------------

/// Checks the measurements: matching lengths, k >= 3, finite positions and values.
fn check_data(points: &[Point], y_db: &[f64]) -> Result<()> {
    let k = points.len();
    if y_db.len() != k {
        return Err(CoreError::invalid("y", format!("has length {} but X has {k} rows", y_db.len())));
    }
    if k < MIN_MEASUREMENTS {
        return Err(CoreError::invalid(
            "X",
            format!("need at least {MIN_MEASUREMENTS} measurements (2 path-loss parameters + alpha), got {k}"),
        ));
    }
    if let Some(i) = points.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(CoreError::invalid("X", format!("must be finite, row {i} is {:?}", points[i])));
    }
    check_all_finite("y", y_db)
}

/// The second regressor column `-10 log10 ||q_i - q_b||` (the first is all ones); errors
/// if a position is at the base station.
fn log_distance_column(points: &[Point], base_station: Point) -> Result<Vec<f64>> {
    points.iter().map(|&q| checked_regressor("X", q, base_station).map(|h| h[1])).collect()
}

/// Checks `(points, y_db, base_station)` and returns [`log_distance_column`].
fn regressor_column(points: &[Point], y_db: &[f64], base_station: Point) -> Result<Vec<f64>> {
    check_data(points, y_db)?;
    if !(base_station[0].is_finite() && base_station[1].is_finite()) {
        return Err(CoreError::invalid("base_station", format!("must be finite, got {base_station:?}")));
    }
    log_distance_column(points, base_station)
}

/// Errors if two positions coincide: R' is then singular unless a nugget is added.
fn check_distinct(points: &[Point]) -> Result<()> {
    for (i, p) in points.iter().enumerate() {
        if let Some(j) = points[..i].iter().position(|q| q == p) {
            return Err(CoreError::invalid(
                "X",
                format!(
                    "rows {j} and {i} are the same position {p:?}: R' is singular without a nugget (noise_var > 0)"
                ),
            ));
        }
    }
    Ok(())
}

/// Weighted least squares with the two columns `g0`, `g1`: minimises
/// `sum_i w_i (z_i - g0_i t0 - g1_i t1)^2` (weights 1 if `w` is `None`) and returns
/// `(theta, weighted RSS)`.
fn wls(g0: &[f64], g1: &[f64], z: &[f64], w: Option<&[f64]>) -> Result<([f64; 2], f64)> {
    let wi = |i: usize| w.map_or(1.0, |w| w[i]);
    let (mut a00, mut a01, mut a11, mut b0, mut b1) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..z.len() {
        let c = wi(i);
        a00 += c * g0[i] * g0[i];
        a01 += c * g0[i] * g1[i];
        a11 += c * g1[i] * g1[i];
        b0 += c * g0[i] * z[i];
        b1 += c * g1[i] * z[i];
    }
    let det = a00 * a11 - a01 * a01;
    if !(det > SINGULAR_REL_DET * a00 * a11) {
        return Err(CoreError::invalid(
            "X",
            "all positions are (numerically) at the same distance from the base station: \
             the path-loss parameters are not identifiable (H^T R'^-1 H is singular)",
        ));
    }
    let theta = [(a11 * b0 - a01 * b1) / det, (a00 * b1 - a01 * b0) / det];
    let rss = (0..z.len())
        .map(|i| {
            let r = z[i] - g0[i] * theta[0] - g1[i] * theta[1];
            wi(i) * r * r
        })
        .sum();
    Ok((theta, rss))
}

/// alpha = RSS / k, which must be positive.
fn alpha_from_rss(rss: f64, k: usize) -> Result<f64> {
    let alpha = rss / k as f64;
    if alpha > 0.0 && alpha.is_finite() {
        Ok(alpha)
    } else {
        Err(CoreError::InvalidState(format!(
            "the residuals of the path-loss fit are all zero (alpha = {alpha}): alpha is not identifiable"
        )))
    }
}

// ---------------------------------------------------------------------------------------
// Eq. 5 and Eq. 4
// ---------------------------------------------------------------------------------------

/// Eq. 5 (the beta -> 0 limit of Eq. 4): `theta = (H^T H)^-1 H^T Y`, `alpha = RSS / k`.
pub fn ols(points: &[Point], y_db: &[f64], base_station: Point) -> Result<PathLossFit> {
    ols_fit(&regressor_column(points, y_db, base_station)?, y_db)
}

/// Eq. 5 given the log-distance column.
fn ols_fit(h1: &[f64], y_db: &[f64]) -> Result<PathLossFit> {
    let (theta, rss) = wls(&vec![1.0; h1.len()], h1, y_db, None)?;
    Ok(PathLossFit { theta, alpha_db2: alpha_from_rss(rss, h1.len())? })
}

/// Cholesky factor of R'(beta), O(k^3).
/// A singular R' is the user's input: an error naming `X` (duplicate or too close positions)
/// or `beta` (much longer than their spacing), never an unnamed matrix error.
fn factor_correlation(points: &[Point], beta_m: f64) -> Result<Cholesky> {
    Cholesky::from_fn(points.len(), |i, j| if i == j { 1.0 } else { correlation(dist(points[i], points[j]), beta_m) })
        .map_err(|e| match e {
            CoreError::NotPositiveDefinite { reason, .. } => CoreError::invalid(
                "X",
                format!(
                    "the correlation matrix of the positions is singular at beta = {beta_m} m ({reason}): drop \
                     duplicate positions, or use a beta closer to their spacing"
                ),
            ),
            e => e,
        })
}

/// Whitened regressor columns and data: `L^-1 1`, `L^-1 h1`, `L^-1 y` with `L L^T = R'`.
struct Whitened {
    g0: Vec<f64>,
    g1: Vec<f64>,
    z: Vec<f64>,
    log_det: f64,
}

impl Whitened {
    fn new(l: &Cholesky, h1: &[f64], y_db: &[f64]) -> Self {
        let mut g0 = vec![1.0; h1.len()];
        let mut g1 = h1.to_vec();
        let mut z = y_db.to_vec();
        l.solve_lower_in_place(&mut g0);
        l.solve_lower_in_place(&mut g1);
        l.solve_lower_in_place(&mut z);
        Self { g0, g1, z, log_det: l.log_det() }
    }

    /// Eq. 4 on whitened data: `(theta, alpha)`.
    fn fit(&self) -> Result<PathLossFit> {
        let (theta, rss) = wls(&self.g0, &self.g1, &self.z, None)?;
        Ok(PathLossFit { theta, alpha_db2: alpha_from_rss(rss, self.z.len())? })
    }
}

/// `ln(2 pi)`.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Spectral form of the nugget model: `R' = U diag(lambda) U^T`, data rotated by `U^T`, so
/// that `R(alpha) = U diag(alpha lambda + noise_var) U^T` and one likelihood evaluation is O(k).
struct Spectral {
    lambda: Vec<f64>,
    g0: Vec<f64>,
    g1: Vec<f64>,
    z: Vec<f64>,
    noise_var: f64,
    /// Scale of alpha for the search: the OLS residual variance [dB^2].
    scale: f64,
}

/// Bounds of the alpha search with a nugget, relative to the OLS residual variance.
const ALPHA_SEARCH_REL: (f64, f64) = (1e-8, 1e4);
/// Grid points per decade of the coarse log-spaced searches (alpha with a nugget, beta).
const GRID_PER_DECADE: f64 = 8.0;
/// Relative tolerance of the Brent refinement on log alpha / log beta.
const BRENT_TOL: f64 = 1e-7;

impl Spectral {
    fn new(points: &[Point], h1: &[f64], y_db: &[f64], beta_m: f64, noise_var: f64, scale: f64) -> Self {
        let k = points.len();
        let r =
            DMatrix::from_fn(k, k, |i, j| if i == j { 1.0 } else { correlation(dist(points[i], points[j]), beta_m) });
        let eig = r.symmetric_eigen();
        let u = &eig.eigenvectors;
        let rot = |v: &[f64]| -> Vec<f64> { (0..k).map(|c| (0..k).map(|i| u[(i, c)] * v[i]).sum()).collect() };
        Self {
            lambda: eig.eigenvalues.iter().copied().collect(),
            g0: rot(&vec![1.0; k]),
            g1: rot(h1),
            z: rot(y_db),
            noise_var,
            scale,
        }
    }

    /// `(fit, log-likelihood)` at `alpha`, theta profiled out (GLS with R(alpha)).
    fn at(&self, alpha: f64) -> Result<(PathLossFit, f64)> {
        let var: Vec<f64> = self.lambda.iter().map(|l| alpha * l + self.noise_var).collect();
        if let Some(v) = var.iter().find(|v| !(**v > 0.0)) {
            return Err(CoreError::not_pd("R", format!("alpha R' + noise_var I has eigenvalue {v:e}")));
        }
        let w: Vec<f64> = var.iter().map(|v| 1.0 / v).collect();
        let (theta, q) = wls(&self.g0, &self.g1, &self.z, Some(&w))?;
        let log_det: f64 = var.iter().map(|v| v.ln()).sum();
        let ll = -0.5 * (log_det + q + self.z.len() as f64 * LN_2PI);
        Ok((PathLossFit { theta, alpha_db2: alpha }, ll))
    }

    /// ML alpha with the nugget held at `noise_var`: log-spaced grid over
    /// `scale * ALPHA_SEARCH_REL`, then Brent on log alpha; a maximum at a grid end returns
    /// that bound.
    fn maximise(&self) -> Result<(PathLossFit, f64)> {
        let (lo, hi) = (self.scale * ALPHA_SEARCH_REL.0, self.scale * ALPHA_SEARCH_REL.1);
        let t = maximise_log_scale(lo, hi, |a| self.at(a).map(|r| r.1))?;
        self.at(t)
    }
}

/// Maximises `f` over `[lo, hi]` on a log scale: a log-spaced grid (`GRID_PER_DECADE`), then
/// Brent's method on `[x_{i-1}, x_{i+1}]` around the best grid point `x_i`. A best grid point
/// at either end returns that bound exactly. Evaluations that fail count as `-inf`.
fn maximise_log_scale(lo: f64, hi: f64, mut f: impl FnMut(f64) -> Result<f64>) -> Result<f64> {
    let (tlo, thi) = (lo.ln(), hi.ln());
    let n = (((thi - tlo) / std::f64::consts::LN_10 * GRID_PER_DECADE).ceil() as usize).max(8) + 1;
    let grid: Vec<f64> = (0..n).map(|i| tlo + (thi - tlo) * i as f64 / (n - 1) as f64).collect();
    let mut first_err = None;
    let values: Vec<f64> = grid
        .iter()
        .map(|&t| match f(t.exp()) {
            Ok(v) if !v.is_nan() => v,
            Ok(_) => f64::NEG_INFINITY,
            Err(e) => {
                first_err.get_or_insert(e);
                f64::NEG_INFINITY
            }
        })
        .collect();
    let (best, fbest) =
        values.iter().enumerate().fold((0, f64::NEG_INFINITY), |acc, (i, &v)| if v > acc.1 { (i, v) } else { acc });
    if fbest == f64::NEG_INFINITY {
        return Err(first_err.unwrap_or_else(|| CoreError::InvalidState("the likelihood is -inf everywhere".into())));
    }
    if best == 0 {
        return Ok(lo);
    }
    if best == n - 1 {
        return Ok(hi);
    }
    let neg = |t: f64| f(t.exp()).ok().filter(|v| !v.is_nan()).map_or(f64::INFINITY, |v| -v);
    let (t, ft) = brent_min(neg, grid[best - 1], grid[best + 1], BRENT_TOL);
    Ok(if -ft >= fbest { t.exp() } else { grid[best].exp() })
}

/// Brent's minimiser (golden section with parabolic steps; Brent 1973, as in Numerical
/// Recipes `brent`) of `f` on `[a, b]`; returns `(x, f(x))`.
fn brent_min(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, tol: f64) -> (f64, f64) {
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    const ZEPS: f64 = 1e-12;
    let (mut a, mut b) = (a.min(b), a.max(b));
    let mut x = a + CGOLD * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e) = (0.0_f64, 0.0_f64);
    for _ in 0..200 {
        let xm = 0.5 * (a + b);
        let tol1 = tol * x.abs() + ZEPS;
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let etemp = e;
            e = d;
            if !(p.abs() >= (0.5 * q * etemp).abs() || p <= q * (a - x) || p >= q * (b - x)) {
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol1.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 { x + d } else { x + tol1.copysign(d) };
        let fu = f(u);
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx)
}

/// The checks shared by every fit at a given beta: the regressor column of H (Eq. 3),
/// beta > 0, noise_var >= 0, and distinct positions when there is no nugget (R' singular).
fn checked_fit_inputs(
    points: &[Point],
    y_db: &[f64],
    base_station: Point,
    beta_m: f64,
    noise_var_db2: f64,
) -> Result<Vec<f64>> {
    let h1 = regressor_column(points, y_db, base_station)?;
    check_positive("beta", beta_m)?;
    check_non_negative("noise_var", noise_var_db2)?;
    if noise_var_db2 == 0.0 {
        check_distinct(points)?;
    }
    Ok(h1)
}

/// Eq. 4: ML (GLS) theta and alpha given beta.
///
/// * `noise_var_db2 = 0`: the closed form of Eq. 4. With `L L^T = R'(beta)`,
///   `y~ = L^-1 Y`, `H~ = L^-1 H`: `theta = (H~^T H~)^-1 H~^T y~`,
///   `alpha = |y~ - H~ theta|^2 / k`. Positions must be distinct.
/// * `noise_var_db2 > 0`: the known nugget enters `R = alpha R' + noise_var I`, and the ML
///   alpha has no closed form. We maximise the exact likelihood (theta profiled out by GLS
///   with R(alpha)) over alpha: one eigendecomposition `R' = U Lambda U^T` makes each
///   evaluation O(k); a log-spaced grid over `[1e-8, 1e4]` x the OLS residual variance, then
///   Brent on log alpha. If the likelihood still rises at a grid end (e.g. the nugget explains
///   all variation, alpha -> 0) that bound is returned.
pub fn gls(
    points: &[Point],
    y_db: &[f64],
    base_station: Point,
    beta_m: f64,
    noise_var_db2: f64,
) -> Result<PathLossFit> {
    let h1 = checked_fit_inputs(points, y_db, base_station, beta_m, noise_var_db2)?;
    if noise_var_db2 == 0.0 {
        let l = factor_correlation(points, beta_m)?;
        Whitened::new(&l, &h1, y_db).fit()
    } else {
        let scale = ols(points, y_db, base_station)?.alpha_db2;
        Ok(Spectral::new(points, &h1, y_db, beta_m, noise_var_db2, scale).maximise()?.0)
    }
}

/// Eq. 4 if `beta_m` is given, Eq. 5 if it is `None` (the Python `estimate_path_loss`).
/// A nugget needs beta: with `beta_m = None` `noise_var_db2` must be 0 (Eq. 5 has no nugget).
pub fn estimate_path_loss(
    points: &[Point],
    y_db: &[f64],
    base_station: Point,
    beta_m: Option<f64>,
    noise_var_db2: f64,
) -> Result<PathLossFit> {
    let Some(beta) = beta_m else {
        check_non_negative("noise_var", noise_var_db2)?;
        if noise_var_db2 != 0.0 {
            return Err(CoreError::invalid(
                "noise_var",
                "must be 0 when beta is None (Eq. 5, the uncorrelated limit, has no nugget)",
            ));
        }
        return ols(points, y_db, base_station);
    };
    gls(points, y_db, base_station, beta, noise_var_db2)
}

// ---------------------------------------------------------------------------------------
// Profile likelihood over beta
// ---------------------------------------------------------------------------------------

/// The concentrated (profile) Gaussian log-likelihood of beta, theta and alpha maximised out,
/// including every constant:
///
/// * `noise_var = 0`: `-(k/2) (ln alpha^(beta) + 1 + ln 2 pi) - (1/2) ln det R'(beta)` with
///   alpha^ from Eq. 4;
/// * `noise_var > 0`: `max_alpha -(1/2) [ln det R + r^T R^-1 r + k ln 2 pi]`,
///   `R = alpha R'(beta) + noise_var I`, r the GLS residual (see [`gls`]).
pub fn profile_log_likelihood(
    points: &[Point],
    y_db: &[f64],
    base_station: Point,
    beta_m: f64,
    noise_var_db2: f64,
) -> Result<f64> {
    let h1 = checked_fit_inputs(points, y_db, base_station, beta_m, noise_var_db2)?;
    let scale = ols(points, y_db, base_station)?.alpha_db2;
    ProfileLikelihood { points, h1: &h1, y_db, noise_var: noise_var_db2, scale }.at(beta_m)
}

struct ProfileLikelihood<'a> {
    points: &'a [Point],
    h1: &'a [f64],
    y_db: &'a [f64],
    noise_var: f64,
    scale: f64,
}

impl ProfileLikelihood<'_> {
    fn at(&self, beta_m: f64) -> Result<f64> {
        let k = self.points.len() as f64;
        if self.noise_var == 0.0 {
            let l = factor_correlation(self.points, beta_m)?;
            let wh = Whitened::new(&l, self.h1, self.y_db);
            let alpha = wh.fit()?.alpha_db2;
            Ok(-0.5 * k * (alpha.ln() + 1.0 + LN_2PI) - 0.5 * wh.log_det)
        } else {
            Ok(Spectral::new(self.points, self.h1, self.y_db, beta_m, self.noise_var, self.scale).maximise()?.1)
        }
    }
}

/// Search interval of [`estimate_beta_ml`] [m]: from a tenth of the smallest positive pair
/// distance (below it every off-diagonal of R' is < e^-10: the likelihood is flat, equal to
/// the uncorrelated limit) to ten times the largest pair distance (above it R' is within
/// 10 % of its beta -> inf form over the sample: the likelihood flattens again).
pub fn beta_search_bounds(points: &[Point]) -> Result<(f64, f64)> {
    let (mut dmin, mut dmax) = (f64::INFINITY, 0.0_f64);
    for (i, p) in points.iter().enumerate() {
        for q in &points[..i] {
            let d = dist(*p, *q);
            if d > 0.0 {
                dmin = dmin.min(d);
            }
            dmax = dmax.max(d);
        }
    }
    if !(dmax > 0.0 && dmin.is_finite()) {
        return Err(CoreError::invalid("X", "all positions coincide: beta is not identifiable"));
    }
    Ok((0.1 * dmin, 10.0 * dmax))
}

/// The default beta estimator [m]: maximises [`profile_log_likelihood`] over beta in
/// [`beta_search_bounds`]: a log-spaced grid (8 per decade), then Brent's method on log beta
/// around the best grid point (relative tolerance 1e-7). If the best grid point is a bound
/// (no correlation visible: beta -> 0; or a field smooth over the whole sample: beta -> inf),
/// that bound is returned.
pub fn estimate_beta_ml(points: &[Point], y_db: &[f64], base_station: Point, noise_var_db2: f64) -> Result<f64> {
    let h1 = regressor_column(points, y_db, base_station)?;
    check_non_negative("noise_var", noise_var_db2)?;
    if noise_var_db2 == 0.0 {
        check_distinct(points)?;
    }
    let (lo, hi) = beta_search_bounds(points)?;
    let scale = ols(points, y_db, base_station)?.alpha_db2;
    let pl = ProfileLikelihood { points, h1: &h1, y_db, noise_var: noise_var_db2, scale };
    maximise_log_scale(lo, hi, |b| pl.at(b))
}

// ---------------------------------------------------------------------------------------
// Eq. 6: beta from the empirical correlation
// ---------------------------------------------------------------------------------------

/// Number of distance bins of [`empirical_correlation`] when no bin width is given.
pub const DEFAULT_CORRELATION_BINS: usize = 20;
/// Most bins [`empirical_correlation`] accepts (guards a tiny `bin_width`).
pub const MAX_CORRELATION_BINS: usize = 100_000;

/// One distance bin of the empirical correlation rho~(d).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrelationBin {
    /// Lower edge [m] (inclusive).
    pub lo_m: f64,
    /// Upper edge [m].
    pub hi_m: f64,
    /// d: the mean distance of the pairs in the bin [m].
    pub d_m: f64,
    /// rho~(d): the mean product of the residuals of those pairs [dB^2].
    pub rho_db2: f64,
    /// tau(d): number of pairs.
    pub n_pairs: usize,
}

/// The empirical correlation rho~(d) ("numerical averaging", Sec. II-B) of the residuals
/// `r_i = y_i - h(q_i)^T theta`. The paper does not say how to bin; we use:
///
/// * pairs `i < j` with `d_ij = ||q_i - q_j|| <= d_max`, `d_max` half the largest pair
///   distance (the usual variogram rule: longer lags have few pairs, all near the edges);
/// * bins `[b w, (b + 1) w)`, `b = min(floor(d_ij / w), n - 1)`; by default
///   `n = DEFAULT_CORRELATION_BINS` (20) and `w = d_max / n`; with `bin_width_m = w`,
///   `n = ceil(d_max / w)`;
/// * per non-empty bin: `d` = the mean pair distance, `rho~ = mean(r_i r_j)`, `tau` = the pair
///   count. Empty bins are left out.
pub fn empirical_correlation(
    points: &[Point],
    y_db: &[f64],
    base_station: Point,
    theta: [f64; 2],
    bin_width_m: Option<f64>,
) -> Result<Vec<CorrelationBin>> {
    let h1 = regressor_column(points, y_db, base_station)?;
    if !(theta[0].is_finite() && theta[1].is_finite()) {
        return Err(CoreError::invalid("theta", format!("must be finite, got {theta:?}")));
    }
    let resid: Vec<f64> = y_db.iter().zip(&h1).map(|(y, h)| y - theta[0] - h * theta[1]).collect();
    let dmax_pair = points
        .iter()
        .enumerate()
        .flat_map(|(i, p)| points[..i].iter().map(move |q| dist(*p, *q)))
        .fold(0.0_f64, f64::max);
    if !(dmax_pair > 0.0) {
        return Err(CoreError::invalid("X", "all positions coincide: no pair distances"));
    }
    let d_max = 0.5 * dmax_pair;
    let (w, n) = match bin_width_m {
        None => (d_max / DEFAULT_CORRELATION_BINS as f64, DEFAULT_CORRELATION_BINS),
        Some(w) => {
            check_positive("bin_width", w)?;
            let n = (d_max / w).ceil();
            if !(n <= MAX_CORRELATION_BINS as f64) {
                return Err(CoreError::invalid(
                    "bin_width",
                    format!("{w} m gives more than {MAX_CORRELATION_BINS} bins up to d_max = {d_max} m"),
                ));
            }
            (w, (n as usize).max(1))
        }
    };
    let mut sum_d = vec![0.0; n];
    let mut sum_rr = vec![0.0; n];
    let mut count = vec![0_usize; n];
    for (i, p) in points.iter().enumerate() {
        for (j, q) in points[..i].iter().enumerate() {
            let d = dist(*p, *q);
            if d <= d_max {
                let b = ((d / w) as usize).min(n - 1);
                sum_d[b] += d;
                sum_rr[b] += resid[i] * resid[j];
                count[b] += 1;
            }
        }
    }
    Ok((0..n)
        .filter(|&b| count[b] > 0)
        .map(|b| {
            let c = count[b] as f64;
            CorrelationBin {
                lo_m: b as f64 * w,
                hi_m: (b + 1) as f64 * w,
                d_m: sum_d[b] / c,
                rho_db2: sum_rr[b] / c,
                n_pairs: count[b],
            }
        })
        .collect())
}

/// Eq. 6: `beta = (1/|D|) sum_{d in D} d / (log alpha - log rho~(d))`, or with `weighted`
/// the tau-weighted mean `sum tau(d) d / (log alpha - log rho~(d)) / sum tau(d)`,
/// tau(d) = the number of pairs in the bin. rho~ and the bins are those of
/// [`empirical_correlation`].
///
/// The paper's D_k = {d : rho~(d) <= alpha} also admits rho~ <= 0 (log undefined) and
/// rho~ = alpha (division by zero); only bins with `0 < rho~(d) < alpha` and `d > 0` enter.
/// Errors if no bin qualifies.
pub fn estimate_beta_empirical(
    points: &[Point],
    y_db: &[f64],
    base_station: Point,
    alpha_db2: f64,
    theta: [f64; 2],
    weighted: bool,
    bin_width_m: Option<f64>,
) -> Result<f64> {
    check_positive("alpha", alpha_db2)?;
    let bins = empirical_correlation(points, y_db, base_station, theta, bin_width_m)?;
    let (mut num, mut den) = (0.0, 0.0);
    for b in bins.iter().filter(|b| b.rho_db2 > 0.0 && b.rho_db2 < alpha_db2 && b.d_m > 0.0) {
        let tau = if weighted { b.n_pairs as f64 } else { 1.0 };
        num += tau * b.d_m / (alpha_db2.ln() - b.rho_db2.ln());
        den += tau;
    }
    if den > 0.0 {
        Ok(num / den)
    } else {
        Err(CoreError::InvalidState(format!(
            "Eq. 6: no distance bin has 0 < rho~(d) < alpha = {alpha_db2} dB^2 (of {} non-empty bins)",
            bins.len()
        )))
    }
}

// ---------------------------------------------------------------------------------------
// Unknown base station
// ---------------------------------------------------------------------------------------

/// Grid nodes per side of the coarse base-station search.
const BS_GRID: usize = 25;
/// Number of grid nodes refined by Nelder-Mead.
const BS_STARTS: usize = 5;

/// Joint estimate of the base-station position q_b with theta and alpha.
///
/// For a candidate q_b, theta and alpha are in closed form (Eq. 5 if `beta_m` is `None`,
/// Eq. 4 with that beta otherwise); since R'(beta) does not depend on q_b, maximising the
/// likelihood over q_b is minimising alpha^(q_b) (the generalised residual variance). We
/// evaluate it on a 25 x 25 grid over `bounds` (`[lower-left, upper-right]` corners; by
/// default the bounding box of the positions widened by its larger side on every side),
/// run Nelder-Mead from the 5 best nodes (and from `initial`, if given), and return the best.
/// Candidates within `MIN_BS_DISTANCE_M` of a position or outside the bounds are rejected.
pub fn estimate_base_station(
    points: &[Point],
    y_db: &[f64],
    beta_m: Option<f64>,
    bounds: Option<[Point; 2]>,
    initial: Option<Point>,
) -> Result<(Point, PathLossFit)> {
    check_data(points, y_db)?;
    let [lo, hi] = search_box(points, bounds)?;
    if let Some(q) = initial
        && !(q.iter().all(|v| v.is_finite()) && (0..2).all(|a| q[a] >= lo[a] && q[a] <= hi[a]))
    {
        return Err(CoreError::invalid("initial", format!("must be finite and inside the bounds, got {q:?}")));
    }
    let whitening = beta_m
        .map(|beta| {
            check_positive("beta", beta)?;
            check_distinct(points)?;
            factor_correlation(points, beta)
        })
        .transpose()?;
    let fit_at = |q: Point| -> Result<PathLossFit> {
        let h1 = log_distance_column(points, q)?;
        if let Some(l) = &whitening { Whitened::new(l, &h1, y_db).fit() } else { ols_fit(&h1, y_db) }
    };
    let objective = |q: Point| -> f64 {
        if (0..2).any(|a| !(q[a] >= lo[a] && q[a] <= hi[a])) {
            return f64::INFINITY;
        }
        fit_at(q).map_or(f64::INFINITY, |f| f.alpha_db2)
    };
    let step = [(hi[0] - lo[0]) / BS_GRID as f64, (hi[1] - lo[1]) / BS_GRID as f64];
    let mut nodes: Vec<(f64, Point)> = (0..BS_GRID * BS_GRID)
        .map(|i| {
            let q = [
                lo[0] + (i % BS_GRID) as f64 * step[0] + 0.5 * step[0],
                lo[1] + (i / BS_GRID) as f64 * step[1] + 0.5 * step[1],
            ];
            (objective(q), q)
        })
        .filter(|(f, _)| f.is_finite())
        .collect();
    nodes.sort_by(|a, b| a.0.total_cmp(&b.0));
    let starts = nodes.iter().take(BS_STARTS).map(|n| n.1).chain(initial);
    let best = starts
        .map(|q0| nelder_mead_2d(objective, q0, step))
        .filter(|(_, f)| f.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| CoreError::InvalidState("base-station search: no admissible candidate".into()))?;
    Ok((best.0, fit_at(best.0)?))
}

/// The search box `[lower-left, upper-right]` [m]: `bounds` checked, or the bounding box of
/// the positions widened by its larger side (at least 1 m) on every side.
fn search_box(points: &[Point], bounds: Option<[Point; 2]>) -> Result<[Point; 2]> {
    if let Some([lo, hi]) = bounds {
        if !(lo.iter().chain(&hi).all(|v| v.is_finite()) && lo[0] < hi[0] && lo[1] < hi[1]) {
            return Err(CoreError::invalid(
                "bounds",
                format!("must be finite ((x0, y0), (x1, y1)) with x0 < x1, y0 < y1, got {:?}", [lo, hi]),
            ));
        }
        return Ok([lo, hi]);
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let pad = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    Ok([[lo[0] - pad, lo[1] - pad], [hi[0] + pad, hi[1] + pad]])
}

/// Nelder-Mead in 2-D (reflection 1, expansion 2, contraction 1/2, shrink 1/2) from `x0`
/// with the initial simplex `x0, x0 + step_x e_x, x0 + step_y e_y`; stops when the simplex is
/// smaller than 1e-9 of `step` or after 1000 iterations. Returns `(x, f(x))`.
fn nelder_mead_2d(f: impl Fn(Point) -> f64, x0: Point, step: [f64; 2]) -> (Point, f64) {
    let mut s = [x0, [x0[0] + step[0], x0[1]], [x0[0], x0[1] + step[1]]];
    let mut fs = s.map(&f);
    let lin = |a: Point, b: Point, t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    for _ in 0..1000 {
        let mut idx = [0, 1, 2];
        idx.sort_by(|&i, &j| fs[i].total_cmp(&fs[j]));
        s = idx.map(|i| s[i]);
        fs = idx.map(|i| fs[i]);
        let size = (1..3)
            .map(|i| ((s[i][0] - s[0][0]) / step[0]).abs().max(((s[i][1] - s[0][1]) / step[1]).abs()))
            .fold(0.0, f64::max);
        if size < 1e-9 {
            break;
        }
        let c = [0.5 * (s[0][0] + s[1][0]), 0.5 * (s[0][1] + s[1][1])];
        let xr = lin(c, s[2], -1.0);
        let fr = f(xr);
        if fr < fs[0] {
            let xe = lin(c, s[2], -2.0);
            let fe = f(xe);
            (s[2], fs[2]) = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < fs[1] {
            (s[2], fs[2]) = (xr, fr);
        } else {
            let (xc, fc) = if fr < fs[2] {
                let xc = lin(c, xr, 0.5);
                (xc, f(xc))
            } else {
                let xc = lin(c, s[2], 0.5);
                (xc, f(xc))
            };
            if fc < fs[2].min(fr) {
                (s[2], fs[2]) = (xc, fc);
            } else {
                for i in 1..3 {
                    s[i] = lin(s[0], s[i], 0.5);
                    fs[i] = f(s[i]);
                }
            }
        }
    }
    let best = (0..3).min_by(|&i, &j| fs[i].total_cmp(&fs[j])).unwrap_or(0);
    (s[best], fs[best])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channel::path_loss_db;
    use crate::rng::{Stream, stream};
    use approx::assert_relative_eq;
    use rand::RngExt;
    use rand_distr::StandardNormal;

    const BS: Point = [30.0, 30.0];
    const THETA: [f64; 2] = [-12.89, 3.0];

    /// `k` distinct random positions on the 0.5 m grid of [0, 50]^2, away from `BS`.
    fn positions(k: usize, seed: u64) -> Vec<Point> {
        let mut rng = stream(seed, Stream::Prior);
        let mut out: Vec<Point> = Vec::with_capacity(k);
        while out.len() < k {
            let c = [rng.random_range(0..100_u32), rng.random_range(0..100_u32)];
            let p = [0.25 + 0.5 * f64::from(c[0]), 0.25 + 0.5 * f64::from(c[1])];
            if !out.contains(&p) && dist(p, BS) > 0.1 {
                out.push(p);
            }
        }
        out
    }

    /// Path loss + exact shadowing (alpha R'(beta)) + white noise at `points`.
    fn sample(points: &[Point], bs: Point, alpha: f64, beta: f64, noise_var: f64, seed: u64) -> Vec<f64> {
        let mut rng = stream(seed, Stream::Field);
        let l = factor_correlation(points, beta).unwrap();
        let z: Vec<f64> = (0..points.len()).map(|_| rng.sample(StandardNormal)).collect();
        (0..points.len())
            .map(|i| {
                let xi: f64 = l.row(i).iter().zip(&z).map(|(a, b)| a * b).sum();
                let e: f64 = rng.sample(StandardNormal);
                path_loss_db(points[i], bs, THETA) + alpha.sqrt() * xi + noise_var.sqrt() * e
            })
            .collect()
    }

    fn dense_r(points: &[Point], beta: f64) -> DMatrix<f64> {
        DMatrix::from_fn(points.len(), points.len(), |i, j| correlation(dist(points[i], points[j]), beta))
    }

    fn design(points: &[Point], bs: Point) -> DMatrix<f64> {
        DMatrix::from_fn(points.len(), 2, |i, j| crate::channel::regressor(points[i], bs)[j])
    }

    /// Gaussian log-density of `y` under N(H theta, R) with theta the GLS estimate for R.
    fn dense_profile_in_theta(points: &[Point], y: &[f64], bs: Point, r: &DMatrix<f64>) -> f64 {
        let h = design(points, bs);
        let y = nalgebra::DVector::from_column_slice(y);
        let ri = r.clone().try_inverse().unwrap();
        let theta = (h.transpose() * &ri * &h).try_inverse().unwrap() * h.transpose() * &ri * &y;
        let e = &y - &h * theta;
        let q = (e.transpose() * &ri * &e)[(0, 0)];
        let k = y.len() as f64;
        -0.5 * (r.determinant().ln() + q + k * LN_2PI)
    }

    #[test]
    fn ols_solves_the_normal_equations() {
        let pts = positions(40, 1);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 1);
        let fit = ols(&pts, &y, BS).unwrap();
        let h = design(&pts, BS);
        let yv = nalgebra::DVector::from_column_slice(&y);
        let theta = (h.transpose() * &h).try_inverse().unwrap() * h.transpose() * &yv;
        let e = &yv - &h * &theta;
        assert_relative_eq!(fit.theta[0], theta[0], max_relative = 1e-10);
        assert_relative_eq!(fit.theta[1], theta[1], max_relative = 1e-10);
        assert_relative_eq!(fit.alpha_db2, e.norm_squared() / 40.0, max_relative = 1e-10);
    }

    #[test]
    fn gls_matches_the_dense_ml_solution() {
        let pts = positions(60, 2);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 2);
        let fit = gls(&pts, &y, BS, 7.0, 0.0).unwrap();
        let h = design(&pts, BS);
        let ri = dense_r(&pts, 7.0).try_inverse().unwrap();
        let yv = nalgebra::DVector::from_column_slice(&y);
        let theta = (h.transpose() * &ri * &h).try_inverse().unwrap() * h.transpose() * &ri * &yv;
        let e = &yv - &h * &theta;
        assert_relative_eq!(fit.theta[0], theta[0], max_relative = 1e-9);
        assert_relative_eq!(fit.theta[1], theta[1], max_relative = 1e-9);
        assert_relative_eq!(fit.alpha_db2, (e.transpose() * &ri * &e)[(0, 0)] / 60.0, max_relative = 1e-9);
    }

    #[test]
    fn gls_tends_to_ols_as_beta_vanishes() {
        let pts = positions(30, 3);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 3);
        let (a, b) = (gls(&pts, &y, BS, 1e-3, 0.0).unwrap(), ols(&pts, &y, BS).unwrap());
        assert_relative_eq!(a.theta[0], b.theta[0], max_relative = 1e-12);
        assert_relative_eq!(a.theta[1], b.theta[1], max_relative = 1e-12);
        assert_relative_eq!(a.alpha_db2, b.alpha_db2, max_relative = 1e-12);
    }

    #[test]
    fn gls_with_a_nugget_maximises_the_exact_likelihood() {
        let pts = positions(50, 4);
        let (beta, s) = (8.0, 1.5);
        let y = sample(&pts, BS, 4.0, beta, s, 4);
        let fit = gls(&pts, &y, BS, beta, s).unwrap();
        let ll = |alpha: f64| {
            let r = dense_r(&pts, beta) * alpha + DMatrix::identity(50, 50) * s;
            dense_profile_in_theta(&pts, &y, BS, &r)
        };
        let l0 = ll(fit.alpha_db2);
        assert!(l0 > ll(fit.alpha_db2 * 1.001) && l0 > ll(fit.alpha_db2 * 0.999), "alpha = {}", fit.alpha_db2);
        assert_relative_eq!(l0, profile_log_likelihood(&pts, &y, BS, beta, s).unwrap(), max_relative = 1e-10);
        // theta is the GLS solution for R(alpha^).
        let r = dense_r(&pts, beta) * fit.alpha_db2 + DMatrix::identity(50, 50) * s;
        let ri = r.try_inverse().unwrap();
        let h = design(&pts, BS);
        let theta = (h.transpose() * &ri * &h).try_inverse().unwrap()
            * h.transpose()
            * &ri
            * nalgebra::DVector::from_column_slice(&y);
        assert_relative_eq!(fit.theta[1], theta[1], max_relative = 1e-9);
    }

    #[test]
    fn a_vanishing_nugget_recovers_the_closed_form() {
        let pts = positions(40, 5);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 5);
        let (a, b) = (gls(&pts, &y, BS, 10.0, 1e-9).unwrap(), gls(&pts, &y, BS, 10.0, 0.0).unwrap());
        assert_relative_eq!(a.theta[1], b.theta[1], max_relative = 1e-5);
        assert_relative_eq!(a.alpha_db2, b.alpha_db2, max_relative = 1e-5);
    }

    #[test]
    fn profile_likelihood_equals_the_dense_density_at_the_ml_parameters() {
        let pts = positions(45, 6);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 6);
        let fit = gls(&pts, &y, BS, 12.0, 0.0).unwrap();
        let dense = dense_profile_in_theta(&pts, &y, BS, &(dense_r(&pts, 12.0) * fit.alpha_db2));
        assert_relative_eq!(profile_log_likelihood(&pts, &y, BS, 12.0, 0.0).unwrap(), dense, max_relative = 1e-10);
    }

    #[test]
    fn beta_ml_is_a_maximum_of_the_profile_likelihood() {
        for (seed, s) in [(7, 0.0), (8, 0.5)] {
            let pts = positions(80, seed);
            let y = sample(&pts, BS, 4.0, 10.0, s, seed);
            let beta = estimate_beta_ml(&pts, &y, BS, s).unwrap();
            let ll = |b: f64| profile_log_likelihood(&pts, &y, BS, b, s).unwrap();
            let l0 = ll(beta);
            assert!(l0 >= ll(beta * 1.001) && l0 >= ll(beta / 1.001), "beta = {beta}");
            let (lo, hi) = beta_search_bounds(&pts).unwrap();
            for i in 0..=200 {
                let b = lo * (hi / lo).powf(f64::from(i) / 200.0);
                assert!(l0 >= ll(b) - 1e-9, "ll({b}) > ll(beta^ = {beta})");
            }
        }
    }

    #[test]
    fn beta_ml_recovers_beta_on_average() {
        // 12 fields of 150 samples: the ML estimate is roughly unbiased (its spread on one
        // field is ~25 %, so the mean of 12 has a ~7 % standard error; 30 % is a loose bound).
        let est: Vec<f64> = (0..12)
            .map(|s| {
                let pts = positions(150, 100 + s);
                let y = sample(&pts, BS, 4.0, 10.0, 0.0, 100 + s);
                estimate_beta_ml(&pts, &y, BS, 0.0).unwrap()
            })
            .collect();
        let mut sorted = est.clone();
        sorted.sort_by(f64::total_cmp);
        let median = 0.5 * (sorted[5] + sorted[6]);
        assert!((7.0..13.0).contains(&median), "median beta^ = {median}, estimates {est:?}");
    }

    #[test]
    fn uncorrelated_data_return_the_lower_bound() {
        let pts = positions(60, 9);
        let mut rng = stream(9, Stream::Field);
        // White residuals: the ML beta is at (or near) the lower bound.
        let y: Vec<f64> =
            pts.iter().map(|p| path_loss_db(*p, BS, THETA) + rng.sample::<f64, _>(StandardNormal)).collect();
        let beta = estimate_beta_ml(&pts, &y, BS, 0.0).unwrap();
        let (lo, hi) = beta_search_bounds(&pts).unwrap();
        assert!(beta >= lo && beta <= hi);
        if beta > lo {
            // An interior maximum must beat the bound.
            let ll = |b: f64| profile_log_likelihood(&pts, &y, BS, b, 0.0).unwrap();
            assert!(ll(beta) >= ll(lo));
        }
    }

    /// Residuals r placed on top of the path loss.
    fn with_residuals(points: &[Point], r: &[f64]) -> Vec<f64> {
        points.iter().zip(r).map(|(p, r)| path_loss_db(*p, BS, THETA) + r).collect()
    }

    #[test]
    fn empirical_correlation_bins_pair_products() {
        // Five positions on a line 1 m apart: pair distances 1 (4 pairs), 2 (3), 3 (2), 4 (1);
        // d_max = 2 keeps d = 1, 2.
        let pts: Vec<Point> = (0..5).map(|i| [f64::from(i), 0.0]).collect();
        let r = [1.0, 2.0, -1.0, 0.5, 3.0];
        let y = with_residuals(&pts, &r);
        let bins = empirical_correlation(&pts, &y, BS, THETA, Some(0.75)).unwrap();
        assert_eq!(bins.len(), 2);
        let rho1 = (r[0] * r[1] + r[1] * r[2] + r[2] * r[3] + r[3] * r[4]) / 4.0;
        let rho2 = (r[0] * r[2] + r[1] * r[3] + r[2] * r[4]) / 3.0;
        assert_eq!((bins[0].n_pairs, bins[1].n_pairs), (4, 3));
        assert_relative_eq!(bins[0].d_m, 1.0);
        assert_relative_eq!(bins[1].d_m, 2.0);
        assert_relative_eq!(bins[0].rho_db2, rho1, max_relative = 1e-12);
        assert_relative_eq!(bins[1].rho_db2, rho2, max_relative = 1e-12);
        assert_relative_eq!(bins[0].lo_m, 0.75);
        assert_relative_eq!(bins[1].lo_m, 1.5);
        // Default: 20 bins of width d_max / 20 = 0.1 m; d = 2 = d_max is kept in the last bin.
        let bins = empirical_correlation(&pts, &y, BS, THETA, None).unwrap();
        assert_eq!(bins.iter().map(|b| b.n_pairs).collect::<Vec<_>>(), [4, 3]);
        assert_relative_eq!(bins[1].lo_m, 1.9, max_relative = 1e-12);
    }

    #[test]
    fn eq6_plain_and_weighted() {
        let pts: Vec<Point> = (0..5).map(|i| [f64::from(i), 0.0]).collect();
        let r = [1.0, 1.5, 1.2, 0.9, 0.4];
        let y = with_residuals(&pts, &r);
        let rho1 = (r[0] * r[1] + r[1] * r[2] + r[2] * r[3] + r[3] * r[4]) / 4.0;
        let rho2 = (r[0] * r[2] + r[1] * r[3] + r[2] * r[4]) / 3.0;
        let alpha = 2.0_f64;
        let (b1, b2) = (1.0 / (alpha.ln() - rho1.ln()), 2.0 / (alpha.ln() - rho2.ln()));
        let plain = estimate_beta_empirical(&pts, &y, BS, alpha, THETA, false, Some(0.75)).unwrap();
        let weighted = estimate_beta_empirical(&pts, &y, BS, alpha, THETA, true, Some(0.75)).unwrap();
        assert_relative_eq!(plain, 0.5 * (b1 + b2), max_relative = 1e-12);
        assert_relative_eq!(weighted, (4.0 * b1 + 3.0 * b2) / 7.0, max_relative = 1e-12);
        // alpha below rho1 leaves only the d = 2 bin; below both: no bin qualifies.
        let a = 0.5 * (rho1 + rho2);
        assert!(rho2 < a && a < rho1);
        let only2 = estimate_beta_empirical(&pts, &y, BS, a, THETA, false, Some(0.75)).unwrap();
        assert_relative_eq!(only2, 2.0 / (a.ln() - rho2.ln()), max_relative = 1e-12);
        let e = estimate_beta_empirical(&pts, &y, BS, 0.1, THETA, false, Some(0.75)).unwrap_err();
        assert!(matches!(e, CoreError::InvalidState(_)), "{e}");
    }

    #[test]
    fn eq6_is_close_to_beta_on_a_dense_noiseless_sample() {
        // Sanity, not the study: with the true alpha and theta, Eq. 6 is in the right range.
        let pts = positions(400, 10);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 10);
        let b = estimate_beta_empirical(&pts, &y, BS, 4.0, THETA, true, None).unwrap();
        assert!(b > 1.0 && b < 40.0, "beta = {b}");
    }

    #[test]
    fn base_station_is_recovered() {
        let pts = positions(200, 11);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 11);
        for beta in [None, Some(10.0)] {
            let (q, fit) = estimate_base_station(&pts, &y, beta, None, None).unwrap();
            assert!(dist(q, BS) < 2.0, "q_b^ = {q:?} (beta {beta:?})");
            assert!((fit.theta[1] - 3.0).abs() < 0.6, "{fit:?}");
            // The returned fit is the closed form at q_b^.
            let direct = estimate_path_loss(&pts, &y, q, beta, 0.0).unwrap();
            assert_relative_eq!(fit.alpha_db2, direct.alpha_db2, max_relative = 1e-12);
            // And no grid node is better.
            for i in 0..50 {
                for j in 0..50 {
                    let c = [-50.0 + 3.0 * f64::from(i) + 0.1, -50.0 + 3.0 * f64::from(j) + 0.1];
                    if let Ok(f) = estimate_path_loss(&pts, &y, c, beta, 0.0) {
                        assert!(f.alpha_db2 >= fit.alpha_db2 * (1.0 - 1e-9), "{c:?} beats {q:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn bad_input_is_named() {
        let pts = positions(10, 12);
        let y = sample(&pts, BS, 4.0, 10.0, 0.0, 12);
        let name = |e: CoreError| match e {
            CoreError::InvalidParameter { name, .. } => name,
            other => panic!("expected InvalidParameter, got {other}"),
        };
        assert_eq!(name(ols(&pts[..2], &y[..2], BS).unwrap_err()), "X");
        assert_eq!(name(ols(&pts, &y[..9], BS).unwrap_err()), "y");
        let mut bad = y.clone();
        bad[3] = f64::NAN;
        assert_eq!(name(gls(&pts, &bad, BS, 10.0, 0.0).unwrap_err()), "y");
        let mut at_bs = pts.clone();
        at_bs[0] = BS;
        assert_eq!(name(ols(&at_bs, &y, BS).unwrap_err()), "X");
        assert_eq!(name(ols(&pts, &y, [f64::NAN, 0.0]).unwrap_err()), "base_station");
        assert_eq!(name(gls(&pts, &y, BS, 0.0, 0.0).unwrap_err()), "beta");
        assert_eq!(name(gls(&pts, &y, BS, 10.0, -1.0).unwrap_err()), "noise_var");
        assert_eq!(name(estimate_path_loss(&pts, &y, BS, None, 1.0).unwrap_err()), "noise_var");
        assert_eq!(name(estimate_beta_empirical(&pts, &y, BS, 0.0, THETA, true, None).unwrap_err()), "alpha");
        assert_eq!(name(estimate_beta_empirical(&pts, &y, BS, 4.0, [f64::NAN, 3.0], true, None).unwrap_err()), "theta");
        assert_eq!(
            name(estimate_beta_empirical(&pts, &y, BS, 4.0, THETA, true, Some(1e-12)).unwrap_err()),
            "bin_width"
        );
        // All positions at one distance from q_b: H is singular.
        let circle: Vec<Point> =
            (0..6).map(f64::from).map(|t| [BS[0] + 5.0 * t.cos(), BS[1] + 5.0 * t.sin()]).collect();
        let yc = vec![-30.0, -31.0, -29.0, -30.5, -30.2, -29.1];
        assert_eq!(name(ols(&circle, &yc, BS).unwrap_err()), "X");
        assert_eq!(name(gls(&circle, &yc, BS, 5.0, 0.0).unwrap_err()), "X");
        // Duplicate positions: singular R' without a nugget, fine with one.
        let mut dup = pts.clone();
        dup[1] = dup[0];
        assert_eq!(name(gls(&dup, &y, BS, 10.0, 0.0).unwrap_err()), "X");
        assert_eq!(name(estimate_beta_ml(&dup, &y, BS, 0.0).unwrap_err()), "X");
        assert!(gls(&dup, &y, BS, 10.0, 0.5).is_ok());
        // Exact path loss: zero residuals.
        let exact: Vec<f64> = pts.iter().map(|p| path_loss_db(*p, BS, THETA)).collect();
        let mut e = ols(&pts, &exact, BS);
        if let Ok(f) = e {
            // Rounding may leave a tiny positive alpha; it must then be tiny.
            assert!(f.alpha_db2 < 1e-20);
            e = Err(CoreError::InvalidState(String::new()));
        }
        assert!(e.is_err());
        assert_eq!(
            name(estimate_base_station(&pts, &y, None, Some([[1.0, 1.0], [0.0, 2.0]]), None).unwrap_err()),
            "bounds"
        );
        assert_eq!(name(estimate_base_station(&pts, &y, None, None, Some([1e6, 0.0])).unwrap_err()), "initial");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

        /// Shifting y by c shifts K_dB by c; translating positions and q_b together changes
        /// nothing else (Eq. 4 depends on distances only).
        #[test]
        fn gls_is_equivariant(seed in 0_u64..1000, c in -20.0..20.0_f64, tx in -100.0..100.0_f64,
                              ty in -100.0..100.0_f64, beta in 0.5..50.0_f64, s in 0.0..2.0_f64) {
            let pts = positions(20, seed);
            let y = sample(&pts, BS, 4.0, 10.0, 0.5, seed);
            let a = gls(&pts, &y, BS, beta, s).unwrap();
            let moved: Vec<Point> = pts.iter().map(|p| [p[0] + tx, p[1] + ty]).collect();
            let shifted: Vec<f64> = y.iter().map(|v| v + c).collect();
            let b = gls(&moved, &shifted, [BS[0] + tx, BS[1] + ty], beta, s).unwrap();
            let close = |u: f64, v: f64, tol: f64| (u - v).abs() <= tol * u.abs().max(v.abs()).max(1.0);
            proptest::prop_assert!(close(b.theta[0], a.theta[0] + c, 1e-6), "{a:?} {b:?}");
            proptest::prop_assert!(close(b.theta[1], a.theta[1], 1e-6), "{a:?} {b:?}");
            proptest::prop_assert!(close(b.alpha_db2, a.alpha_db2, 1e-6), "{a:?} {b:?}");
        }

        /// Scaling every position (and q_b) by c scales the Eq. 6 and the ML beta by c (the
        /// default bins and the ML search bounds scale with the geometry). Positions are
        /// jittered off the grid: on a lattice many pair distances sit exactly on bin edges,
        /// where rounding decides the bin.
        #[test]
        fn beta_estimates_scale_with_the_geometry(seed in 0_u64..1000, c in 0.1..10.0_f64) {
            let mut rng = stream(seed, Stream::Episode);
            let pts: Vec<Point> = positions(40, seed)
                .iter()
                .map(|p| [p[0] + rng.random_range(-0.2..0.2), p[1] + rng.random_range(-0.2..0.2)])
                .collect();
            let y = sample(&pts, BS, 4.0, 10.0, 0.0, seed);
            let fit = ols(&pts, &y, BS).unwrap();
            let scaled: Vec<Point> = pts.iter().map(|p| [c * p[0], c * p[1]]).collect();
            let bs = [c * BS[0], c * BS[1]];
            let fit_c = ols(&scaled, &y, bs).unwrap();
            if let Ok(b) = estimate_beta_empirical(&pts, &y, BS, fit.alpha_db2, fit.theta, true, None) {
                let bc = estimate_beta_empirical(&scaled, &y, bs, fit_c.alpha_db2, fit_c.theta, true, None).unwrap();
                proptest::prop_assert!((bc - c * b).abs() <= 1e-8 * c * b, "{bc} vs {c} * {b}");
            }
            let (b, bc) = (estimate_beta_ml(&pts, &y, BS, 0.0).unwrap(), estimate_beta_ml(&scaled, &y, bs, 0.0).unwrap());
            proptest::prop_assert!((bc - c * b).abs() <= 1e-4 * c * b, "{bc} vs {c} * {b}");
        }
    }
}
