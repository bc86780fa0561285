//! Channel model and simulator (Sec. II-A, Eq. 1-2; the Rician example of Sec. III-A).
//!
//! Notation: theta = [K_dB, n_pl] -> `k_db` [dB], `n_pl` [-]; alpha -> `alpha_db2` [dB^2],
//! the shadowing variance; beta -> `beta_m` [m], the decorrelation distance; q_b -> base
//! station [m]. The received SNR in dB is (Eq. 1)
//! `Y_dB(q) = K_dB - 10 n_pl log10(||q - q_b||) + xi(q) + omega(q)`
//! with xi zero-mean Gaussian, `E{xi(q1) xi(q2)} = alpha e^{-||q1 - q2|| / beta}` (Eq. 2), and
//! omega the multipath term in dB with its mean removed.
//!
//! The simulator below the parameter types draws the ground truth [`ChannelMap`] on a
//! workspace grid: path loss at the cell centres, shadowing xi sampled exactly by FFT circulant
//! embedding ([`ShadowingSampler`]), and i.i.d. multipath omega per cell ([`Fading`]).

use std::f64::consts::LN_10;
use std::sync::Arc;

use rand::Rng;
use rand_distr::{Distribution, Gamma, StandardNormal};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::error::{CoreError, Result, check_finite, check_positive};
use crate::geometry::{Point, Workspace, dist};
use crate::rng::{self, Stream};
use crate::special;

/// Multipath fading model of Upsilon_mp (unit mean power).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fading {
    /// No multipath: omega = 0.
    None,
    /// Rician with K-factor `k` >= 0 (k = 0 is Rayleigh).
    Rician {
        /// Rician K-factor K_b (linear, not dB).
        k: f64,
    },
    /// Nakagami-m with shape `m` >= 0.5 (power is Gamma(m, 1/m)).
    Nakagami {
        /// Nakagami shape parameter m.
        m: f64,
    },
}

impl Fading {
    /// Rician K-factor used when the fading is Rician and no K is given (the paper's K_b = 5).
    pub const DEFAULT_RICIAN_K: f64 = 5.0;
    /// Nakagami m used when the fading is Nakagami and no m is given (m = 1 is Rayleigh).
    pub const DEFAULT_NAKAGAMI_M: f64 = 1.0;

    /// Validates the fading parameters.
    pub fn validated(self) -> Result<Self> {
        match self {
            Self::None => {}
            Self::Rician { k } => {
                if !(k.is_finite() && k >= 0.0) {
                    return Err(CoreError::invalid("rician_k", format!("must be finite and >= 0, got {k}")));
                }
            }
            Self::Nakagami { m } => {
                if !(m.is_finite() && m >= 0.5) {
                    return Err(CoreError::invalid("nakagami_m", format!("must be finite and >= 0.5, got {m}")));
                }
            }
        }
        Ok(self)
    }
}

/// Largest |value| [dB] of an SNR, a threshold or K_dB anywhere in commaware (1e4 dB: far
/// beyond any physical link). It keeps sums of squared dB values finite, so no NaN can come
/// out of a map, a prediction or an ANMSE.
pub const MAX_ABS_DB: f64 = 1e4;

/// Largest |n_pl|, the path-loss exponent (free space is 2, indoor up to ~6).
pub const MAX_N_PL: f64 = 100.0;

/// Largest shadowing variance alpha [dB^2] (a 100 dB standard deviation).
pub const MAX_ALPHA_DB2: f64 = 1e4;

/// Checks a value in dB: finite and |v| <= [`MAX_ABS_DB`].
pub fn check_db(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v.abs() <= MAX_ABS_DB {
        Ok(v)
    } else {
        Err(CoreError::invalid(name, format!("must be a finite dB value with |v| <= {MAX_ABS_DB:e}, got {v}")))
    }
}

/// Checks every entry of a dB array ([`check_db`]); the message names the first bad index.
pub fn check_all_db(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !(v.is_finite() && v.abs() <= MAX_ABS_DB)) {
        None => Ok(()),
        Some(i) => Err(CoreError::invalid(
            name,
            format!("must be finite dB values with |v| <= {MAX_ABS_DB:e}, entry {i} is {}", values[i]),
        )),
    }
}

/// Parameters of the channel model (Eq. 1-2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelParams {
    /// K_dB [dB]: first entry of theta.
    pub k_db: f64,
    /// n_pl: path-loss exponent, second entry of theta.
    pub n_pl: f64,
    /// alpha [dB^2]: shadowing variance.
    pub alpha_db2: f64,
    /// beta [m]: shadowing decorrelation distance.
    pub beta_m: f64,
    /// Multipath model.
    pub fading: Fading,
}

impl ChannelParams {
    /// The paper's learning scenario (Sec. III-A): theta = [-12.89, 3.0], alpha = 4 dB^2,
    /// beta = 10 m, Rician K = 5.
    pub const DEFAULT: Self = Self {
        k_db: -12.89,
        n_pl: 3.0,
        alpha_db2: 4.0,
        beta_m: 10.0,
        fading: Fading::Rician { k: Fading::DEFAULT_RICIAN_K },
    };

    /// Checks every field; constructors call this so invalid parameters never reach an algorithm.
    pub fn validated(self) -> Result<Self> {
        check_db("k_db", self.k_db)?;
        check_finite("n_pl", self.n_pl)?;
        if self.n_pl.abs() > MAX_N_PL {
            return Err(CoreError::invalid("n_pl", format!("must be in [-{MAX_N_PL}, {MAX_N_PL}], got {}", self.n_pl)));
        }
        check_positive("alpha", self.alpha_db2)?;
        if self.alpha_db2 > MAX_ALPHA_DB2 {
            return Err(CoreError::invalid(
                "alpha",
                format!(
                    "must be <= {MAX_ALPHA_DB2:e} dB^2 (a {}-dB shadowing std), got {}",
                    MAX_ALPHA_DB2.sqrt(),
                    self.alpha_db2
                ),
            ));
        }
        check_positive("beta", self.beta_m)?;
        self.fading.validated()?;
        Ok(self)
    }

    /// The parameters with each `None` taken from [`ChannelParams::DEFAULT`] and the fading
    /// from [`Fading::from_name`], validated (the Python constructor).
    pub fn from_options(
        k_db: Option<f64>,
        n_pl: Option<f64>,
        alpha_db2: Option<f64>,
        beta_m: Option<f64>,
        fading: Option<&str>,
        rician_k: Option<f64>,
        nakagami_m: Option<f64>,
    ) -> Result<Self> {
        let d = Self::DEFAULT;
        Self {
            k_db: k_db.unwrap_or(d.k_db),
            n_pl: n_pl.unwrap_or(d.n_pl),
            alpha_db2: alpha_db2.unwrap_or(d.alpha_db2),
            beta_m: beta_m.unwrap_or(d.beta_m),
            fading: Fading::from_name(fading, rician_k, nakagami_m)?,
        }
        .validated()
    }

    /// theta = [K_dB, n_pl].
    pub fn theta(&self) -> [f64; 2] {
        [self.k_db, self.n_pl]
    }
}

impl Default for ChannelParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Smallest distance to the base station used in the path-loss regressor [m]; closer
/// positions are rejected, since `log10(0)` diverges.
pub const MIN_BS_DISTANCE_M: f64 = 1e-6;

/// Row h(q) = [1, -10 log10(||q - q_b||)] of the regressor H_k (Eq. 3, Eq. 7).
#[inline]
pub fn regressor(q: Point, base_station: Point) -> [f64; 2] {
    [1.0, -10.0 * dist(q, base_station).log10()]
}

/// h(q) with the distance checked: errors if q is (numerically) at the base station.
pub fn checked_regressor(name: &str, q: Point, base_station: Point) -> Result<[f64; 2]> {
    let d = dist(q, base_station);
    if !(d >= MIN_BS_DISTANCE_M) {
        return Err(CoreError::invalid(
            name,
            format!("position {q:?} is at the base station {base_station:?} (distance {d:e} m)"),
        ));
    }
    Ok(regressor(q, base_station))
}

/// Path loss in dB, h(q)^T theta = K_dB - 10 n_pl log10(||q - q_b||) (Eq. 1).
#[inline]
pub fn path_loss_db(q: Point, base_station: Point, theta: [f64; 2]) -> f64 {
    let h = regressor(q, base_station);
    h[0] * theta[0] + h[1] * theta[1]
}

/// Normalised shadowing correlation R'(d) = e^{-d / beta} (Eq. 2 divided by alpha), with the
/// vectorisable [`crate::special::exp`] (the hot loop of every predictor update).
#[inline(always)]
pub fn correlation(d_m: f64, beta_m: f64) -> f64 {
    crate::special::exp(-d_m / beta_m)
}

// ---- simulator (ground truth): path loss + shadowing (circulant embedding) + multipath ----

/// dB per neper of power: 10 log10(y) = DB_PER_NEPER ln(y).
const DB_PER_NEPER: f64 = 10.0 / LN_10;

/// Above this Rician K, Var{ln Upsilon_mp} uses the asymptotic series in 1/K instead of the
/// Poisson sum (both agree to ~1e-15 relative from K ~ 100 on; see the tests).
const RICIAN_ASYMPTOTIC_K: f64 = 1e4;

impl Fading {
    /// The fading model named `fading` (`"rician"`, `"nakagami"` or `"none"`; `None` is the
    /// fading of [`ChannelParams::DEFAULT`]) with its parameter; a missing K or m takes
    /// [`Fading::DEFAULT_RICIAN_K`] / [`Fading::DEFAULT_NAKAGAMI_M`]. A parameter given for
    /// another model is an error naming it.
    pub fn from_name(fading: Option<&str>, rician_k: Option<f64>, nakagami_m: Option<f64>) -> Result<Self> {
        let name = fading.unwrap_or(ChannelParams::DEFAULT.fading.name());
        let unused = |param: &str, value: Option<f64>| match value {
            Some(v) => Err(CoreError::invalid(param, format!("= {v} does not apply to fading = '{name}'"))),
            None => Ok(()),
        };
        let out = match name {
            "rician" => {
                unused("nakagami_m", nakagami_m)?;
                Self::Rician { k: rician_k.unwrap_or(Self::DEFAULT_RICIAN_K) }
            }
            "nakagami" => {
                unused("rician_k", rician_k)?;
                Self::Nakagami { m: nakagami_m.unwrap_or(Self::DEFAULT_NAKAGAMI_M) }
            }
            "none" => {
                unused("rician_k", rician_k)?;
                unused("nakagami_m", nakagami_m)?;
                Self::None
            }
            other => {
                return Err(CoreError::invalid(
                    "fading",
                    format!("must be one of 'rician', 'nakagami', 'none', got {other:?}"),
                ));
            }
        };
        out.validated()
    }

    /// The model's name as accepted by [`Fading::from_name`].
    pub fn name(&self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Rician { .. } => "rician",
            Self::Nakagami { .. } => "nakagami",
        }
    }

    /// One draw of the unit-mean power Upsilon_mp. Rician: |h|^2 with
    /// h ~ CN(sqrt(K / (K + 1)), 1 / (K + 1)); Nakagami: Gamma(shape m, scale 1/m); None: 1.
    /// An unvalidated, out-of-range parameter gives NaN.
    pub fn sample_power<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        PowerSampler::new(*self).sample(rng)
    }

    /// Density of Upsilon_mp at `y` >= 0 (0 for y < 0; NaN for [`Fading::None`], a point mass).
    ///
    /// Rician (Sec. III-A): f(y) = (1 + K) e^{-K - (1 + K) y} I0(2 sqrt(K (K + 1) y)).
    /// The paper prints the Bessel argument as 2 sqrt(y) K (K + 1), a typo: with it the density
    /// does not integrate to one; 2 sqrt(K (K + 1) y) is the noncentral chi-square density with
    /// two degrees of freedom of |h|^2 above. Nakagami: m^m y^{m-1} e^{-m y} / Gamma(m).
    pub fn pdf(&self, y: f64) -> f64 {
        if y.is_nan() {
            return f64::NAN;
        }
        if y < 0.0 {
            return 0.0;
        }
        match *self {
            Self::None => f64::NAN,
            Self::Rician { k } => {
                let z = 2.0 * (k * (k + 1.0) * y).sqrt();
                // e^{-K - (1+K) y} I0(z) = e^{-(sqrt K - sqrt((1+K) y))^2} I0e(z): no overflow.
                (1.0 + k) * (-k - (1.0 + k) * y + z).exp() * special::bessel_i0e(z)
            }
            Self::Nakagami { m } => {
                if y == 0.0 {
                    return match m.partial_cmp(&1.0) {
                        Some(std::cmp::Ordering::Less) => f64::INFINITY,
                        Some(std::cmp::Ordering::Equal) => 1.0,
                        _ => 0.0,
                    };
                }
                (m * m.ln() + (m - 1.0) * y.ln() - m * y - special::ln_gamma(m)).exp()
            }
        }
    }

    /// 10 E{log10 Upsilon_mp} [dB], the multipath share of K_dB in Eq. 1.
    ///
    /// Rician: (10 / ln 10) (ln(K / (K + 1)) + E1(K)), the log-moment of the noncentral
    /// chi-square (K = 0: -(10 / ln 10) gamma_Euler); evaluated as Ein(K) - gamma - ln(1 + K)
    /// for K <= 1 so that K -> 0 is exact. Nakagami: (10 / ln 10) (psi(m) - ln m).
    pub fn db_mean(&self) -> f64 {
        match *self {
            Self::None => 0.0,
            Self::Rician { k } => DB_PER_NEPER * rician_ln_mean(k),
            Self::Nakagami { m } => DB_PER_NEPER * (special::digamma(m) - m.ln()),
        }
    }

    /// sigma_omega^2 = Var{10 log10 Upsilon_mp} [dB^2], the variance of omega in Eq. 1.
    ///
    /// Nakagami: (10 / ln 10)^2 psi'(m). Rician: |h|^2 (K + 1) given J is Gamma(1 + J, 1) with
    /// J ~ Poisson(K) (the noncentral chi-square as a Poisson mixture), so by the law of total
    /// variance Var{ln Upsilon} = E{psi'(1 + J)} + Var{psi(1 + J)}, summed over J (terms with
    /// Poisson weight below 1e-20 of the mode's dropped). For K > 1e4 the asymptotic series
    /// 2 sum_{n >= 1} (n - 1)! / (n K^n) is used (from ln|1 + n/sqrt(K)|^2, n ~ CN(0, 1)).
    /// K = 0 (Rayleigh) gives (10 / ln 10)^2 pi^2 / 6 (5.57 dB standard deviation).
    pub fn db_variance(&self) -> f64 {
        match *self {
            Self::None => 0.0,
            Self::Rician { k } => DB_PER_NEPER * DB_PER_NEPER * rician_ln_variance(k),
            Self::Nakagami { m } => DB_PER_NEPER * DB_PER_NEPER * special::trigamma(m),
        }
    }
}

/// E{ln Upsilon_mp} of unit-mean Rician power: ln(K / (K + 1)) + E1(K).
fn rician_ln_mean(k: f64) -> f64 {
    if !(k >= 0.0) {
        f64::NAN
    } else if k <= 1.0 {
        // ln K + E1(K) = Ein(K) - gamma, finite at K = 0.
        special::ein(k) - special::EULER_GAMMA - k.ln_1p()
    } else {
        special::exp_int_e1(k) - (1.0 / k).ln_1p()
    }
}

/// Var{ln Upsilon_mp} of unit-mean Rician power (see [`Fading::db_variance`]).
fn rician_ln_variance(k: f64) -> f64 {
    if !(k >= 0.0) || k.is_infinite() {
        return f64::NAN;
    }
    if k > RICIAN_ASYMPTOTIC_K { rician_ln_variance_asymptotic(k) } else { rician_ln_moments_poisson(k).1 }
}

/// (E{ln Y}, Var{ln Y}) of unit-mean Rician power Y by the Poisson mixture:
/// ln((K + 1) Y) | J has mean psi(1 + J) and variance psi'(1 + J), J ~ Poisson(K).
fn rician_ln_moments_poisson(k: f64) -> (f64, f64) {
    const REL_WEIGHT: f64 = 1e-20;
    let mode = k.floor();
    // Unnormalised weights relative to the mode: w_{j+1} = w_j K / (j + 1), w_{j-1} = w_j j / K.
    let mut terms: Vec<(f64, f64, f64)> = Vec::new();
    let mut push = |j: f64, w: f64| terms.push((w, special::digamma(1.0 + j), special::trigamma(1.0 + j)));
    push(mode, 1.0);
    let (mut j, mut w) = (mode, 1.0);
    while j > 0.0 {
        w *= j / k;
        j -= 1.0;
        if w < REL_WEIGHT {
            break;
        }
        push(j, w);
    }
    let (mut j, mut w) = (mode, 1.0);
    loop {
        w *= k / (j + 1.0);
        j += 1.0;
        if w < REL_WEIGHT {
            break;
        }
        push(j, w);
    }
    let total: f64 = terms.iter().map(|t| t.0).sum();
    let mean = terms.iter().map(|t| t.0 * t.1).sum::<f64>() / total;
    let var = terms.iter().map(|t| t.0 * (t.2 + (t.1 - mean).powi(2))).sum::<f64>() / total;
    (mean - k.ln_1p(), var)
}

/// Var{ln Y} ~ 2 sum_{n >= 1} (n - 1)! / (n K^n) for large K (asymptotic; exponentially small
/// terms e^{-K} neglected).
fn rician_ln_variance_asymptotic(k: f64) -> f64 {
    let mut a = 1.0 / k; // (n - 1)! / K^n
    let mut sum = 0.0;
    for n in 1..40 {
        let term = 2.0 * a / f64::from(n);
        sum += term;
        if term <= 1e-18 * sum {
            break;
        }
        a *= f64::from(n) / k;
    }
    sum
}

/// A power sampler with its distribution set up once (for a whole map).
enum PowerSampler {
    Unit,
    Rician { los: f64, sd: f64 },
    Gamma(Gamma<f64>),
    Invalid,
}

impl PowerSampler {
    fn new(fading: Fading) -> Self {
        match fading {
            Fading::None => Self::Unit,
            Fading::Rician { k } if k >= 0.0 && k.is_finite() => {
                Self::Rician { los: (k / (k + 1.0)).sqrt(), sd: (0.5 / (k + 1.0)).sqrt() }
            }
            Fading::Nakagami { m } => Gamma::new(m, 1.0 / m).map_or(Self::Invalid, Self::Gamma),
            Fading::Rician { .. } => Self::Invalid,
        }
    }

    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match self {
            Self::Unit => 1.0,
            Self::Rician { los, sd } => {
                let re: f64 = StandardNormal.sample(rng);
                let im: f64 = StandardNormal.sample(rng);
                (los + sd * re).powi(2) + (sd * im).powi(2)
            }
            Self::Gamma(g) => g.sample(rng),
            Self::Invalid => f64::NAN,
        }
    }
}

/// omega(q) = 10 log10(Upsilon_mp(q)) - db_mean for `n` cells, i.i.d. (the paper's spatially
/// uncorrelated multipath) [dB]. [`Fading::None`] gives zeros and draws nothing. A power that
/// underflows to 0 (probability below 1e-150) is raised to the smallest positive f64.
pub fn sample_multipath<R: Rng + ?Sized>(fading: Fading, n: usize, rng: &mut R) -> Vec<f64> {
    if fading == Fading::None {
        return vec![0.0; n];
    }
    let sampler = PowerSampler::new(fading);
    let mean = fading.db_mean();
    (0..n).map(|_| 10.0 * sampler.sample(rng).max(f64::MIN_POSITIVE).log10() - mean).collect()
}

/// Tolerance on negative embedding eigenvalues, relative to the largest: above it they are
/// rounding and are set to zero; below it the embedding is padded.
const EIGEN_TOL: f64 = 1e-10;

/// Largest circulant embedding (cells) tried before giving up.
pub const MAX_EMBEDDING_CELLS: usize = 1 << 24;

/// Exact sampler of the shadowing field xi on a workspace grid (Eq. 2): zero mean,
/// `Cov(xi_i, xi_j) = alpha e^{-d_ij / beta}` with d_ij the distance between cell centres
/// (cells may be non-square).
///
/// Circulant embedding (Dietrich & Newsam 1997; Wood & Chan 1994): the covariance on the
/// `ny x nx` grid is the top-left block of a block-circulant matrix on an `my x mx` torus,
/// `mx >= 2 (nx - 1)`, `my >= 2 (ny - 1)` (5-smooth lengths for fast FFTs), whose base is
/// `alpha e^{-d / beta}` at the wrapped lags `min(j, m - j)`. Its eigenvalues are the 2-D FFT of
/// the base. Negative eigenvalues down to -1e-10 times the largest are rounding and are set to
/// zero (changing the covariance by at most 1e-10 lambda_max n_neg / M); if one is more negative,
/// the torus is doubled along its physically shorter side(s) until none is; more than [`MAX_EMBEDDING_CELLS`] is an error naming `beta` (beta much longer than the
/// workspace at a fine resolution), or `resolution` if even the minimal torus is larger
/// (grids beyond about 2048 x 2048). Then `F (sqrt(lambda / M) (z1 + i z2))`, z1, z2 standard
/// normal, has real and imaginary parts that are two independent fields with exactly the
/// target covariance on the grid. Cost: O(M log M) per field, M = mx my ~ 4 N unpadded.
pub struct ShadowingSampler {
    nx: usize,
    ny: usize,
    mx: usize,
    my: usize,
    /// sqrt(max(lambda_k, 0) / M), row-major over the torus (`my` rows of `mx`).
    scale: Vec<f64>,
    fft_x: Arc<dyn Fft<f64>>,
    fft_y: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for ShadowingSampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShadowingSampler")
            .field("grid", &(self.ny, self.nx))
            .field("embedding", &(self.my, self.mx))
            .finish_non_exhaustive()
    }
}

impl ShadowingSampler {
    /// Sets up the embedding for `ws`'s grid, variance `alpha_db2` [dB^2] and decorrelation
    /// distance `beta_m` [m]: one 2-D FFT per embedding size tried.
    pub fn new(ws: &Workspace, alpha_db2: f64, beta_m: f64) -> Result<Self> {
        Self::with_max_cells(ws, alpha_db2, beta_m, MAX_EMBEDDING_CELLS)
    }

    fn with_max_cells(ws: &Workspace, alpha_db2: f64, beta_m: f64, max_cells: usize) -> Result<Self> {
        check_positive("alpha", alpha_db2)?;
        check_positive("beta", beta_m)?;
        let (nx, ny, dx, dy) = (ws.nx(), ws.ny(), ws.dx(), ws.dy());
        let embed_len = |n: usize| if n <= 1 { 1 } else { next_smooth(2 * (n - 1)) };
        let (mut mx, mut my) = (embed_len(nx), embed_len(ny));
        if mx * my > max_cells {
            return Err(CoreError::invalid(
                "resolution",
                format!("a {ny} x {nx} grid needs a circulant embedding of {my} x {mx} > {max_cells} cells"),
            ));
        }
        let mut planner = FftPlanner::new();
        loop {
            let fft_x = planner.plan_fft_forward(mx);
            let fft_y = planner.plan_fft_forward(my);
            let mut base: Vec<Complex<f64>> = (0..my)
                .flat_map(|jy| {
                    let ly = jy.min(my - jy) as f64 * dy;
                    (0..mx).map(move |jx| {
                        let lx = jx.min(mx - jx) as f64 * dx;
                        Complex::new(alpha_db2 * correlation(lx.hypot(ly), beta_m), 0.0)
                    })
                })
                .collect();
            let eig_t = fft2(&mut base, mx, my, mx, fft_x.as_ref(), fft_y.as_ref());
            // eig_t is column-major (kx * my + ky); the sampler multiplies row-major noise.
            let eig: Vec<f64> = (0..my * mx).map(|i| eig_t[(i % mx) * my + i / mx].re).collect();
            let max = eig.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let min = eig.iter().copied().fold(f64::INFINITY, f64::min);
            if min >= -EIGEN_TOL * max {
                let inv_m = 1.0 / (mx * my) as f64;
                let scale = eig.iter().map(|&l| (l.max(0.0) * inv_m).sqrt()).collect();
                return Ok(Self { nx, ny, mx, my, scale, fft_x, fft_y });
            }
            let (lx, ly) = (mx as f64 * dx, my as f64 * dy);
            let grow_x = nx > 1 && (ny <= 1 || lx <= ly);
            let grow_y = ny > 1 && (nx <= 1 || ly <= lx);
            let (next_x, next_y) = (if grow_x { 2 * mx } else { mx }, if grow_y { 2 * my } else { my });
            if next_x * next_y > max_cells {
                return Err(CoreError::invalid(
                    "beta",
                    format!(
                        "the circulant embedding of alpha e^(-d/beta), beta = {beta_m} m, on this {ny} x {nx} grid \
                         ({dx} m x {dy} m cells) is not non-negative definite within {max_cells} cells \
                         (smallest eigenvalue {:.3e} of the largest at {my} x {mx}); use a coarser grid or a \
                         smaller beta",
                        min / max
                    ),
                ));
            }
            (mx, my) = (next_x, next_y);
        }
    }

    /// The torus `(my, mx)` the grid is embedded in.
    pub fn embedding_shape(&self) -> (usize, usize) {
        (self.my, self.mx)
    }

    /// One field xi on the grid [dB], flat x-fastest order: 2 M standard normals from `rng`.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        self.sample_pair(rng).0
    }

    /// Two independent fields from one FFT (the real and imaginary parts), same cost as one.
    pub fn sample_pair<R: Rng + ?Sized>(&self, rng: &mut R) -> (Vec<f64>, Vec<f64>) {
        let mut buf: Vec<Complex<f64>> = self
            .scale
            .iter()
            .map(|&s| {
                let re: f64 = StandardNormal.sample(rng);
                let im: f64 = StandardNormal.sample(rng);
                Complex::new(s * re, s * im)
            })
            .collect();
        let t = fft2(&mut buf, self.mx, self.my, self.nx, self.fft_x.as_ref(), self.fft_y.as_ref());
        let n = self.nx * self.ny;
        let (mut re, mut im) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for y in 0..self.ny {
            for x in 0..self.nx {
                let v = t[x * self.my + y];
                re.push(v.re);
                im.push(v.im);
            }
        }
        (re, im)
    }
}

/// 2-D forward DFT of the row-major `my x mx` array `buf` by 1-D passes: all rows (length
/// `mx`, in place), then the first `keep_cols` columns (length `my`). Returns those columns,
/// column-major: entry `(ky, kx)` at `kx * my + ky`.
fn fft2(
    buf: &mut [Complex<f64>],
    mx: usize,
    my: usize,
    keep_cols: usize,
    fft_x: &dyn Fft<f64>,
    fft_y: &dyn Fft<f64>,
) -> Vec<Complex<f64>> {
    fft_x.process(buf);
    let mut t = vec![Complex::new(0.0, 0.0); keep_cols * my];
    for (y, row) in buf.chunks_exact(mx).enumerate() {
        for (x, v) in row[..keep_cols].iter().enumerate() {
            t[x * my + y] = *v;
        }
    }
    fft_y.process(&mut t);
    t
}

/// Smallest 2^a 3^b 5^c >= n (n >= 1); there is one below 2n (a power of two).
fn next_smooth(n: usize) -> usize {
    let is_smooth = |m: usize| {
        let mut r = m;
        for p in [2, 3, 5] {
            while r % p == 0 {
                r /= p;
            }
        }
        r == 1
    };
    let mut m = n.max(1);
    while !is_smooth(m) {
        m += 1;
    }
    m
}

/// Shadowing field xi on `ws`'s grid [dB], flat x-fastest order, exactly exponentially
/// correlated (Eq. 2); see [`ShadowingSampler`].
pub fn sample_shadowing(ws: &Workspace, alpha_db2: f64, beta_m: f64, rng: &mut impl Rng) -> Result<Vec<f64>> {
    Ok(ShadowingSampler::new(ws, alpha_db2, beta_m)?.sample(rng))
}

/// Distance floor of the simulated path loss [m]: half the smaller cell side (at least
/// [`MIN_BS_DISTANCE_M`]). A cell centre closer to the base station than this (at most the one
/// cell containing it) takes the path loss at this distance instead of diverging.
pub fn path_loss_floor_m(ws: &Workspace) -> f64 {
    (0.5 * ws.dx().min(ws.dy())).max(MIN_BS_DISTANCE_M)
}

/// A channel map on a workspace grid: the received SNR and its components, one value per cell
/// (flat x-fastest order, at the cell centres).
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelMap {
    workspace: Workspace,
    base_station: Point,
    path_loss_db: Vec<f64>,
    shadowing_db: Vec<f64>,
    multipath_db: Vec<f64>,
    snr_db: Vec<f64>,
}

impl ChannelMap {
    /// A map from a given SNR (measured, ray-traced ...) [dB]: `snr_db` must be finite with one
    /// value per cell. Its decomposition is unknown: the component vectors are empty
    /// ([`ChannelMap::has_components`] is false).
    pub fn from_snr_db(ws: &Workspace, base_station: Point, snr_db: Vec<f64>) -> Result<Self> {
        check_point("base_station", base_station)?;
        if snr_db.len() != ws.n_cells() {
            return Err(CoreError::invalid(
                "snr_db",
                format!("must have one value per cell ({} x {}), got {}", ws.ny(), ws.nx(), snr_db.len()),
            ));
        }
        check_all_db("snr_db", &snr_db)?;
        Ok(Self {
            workspace: ws.clone(),
            base_station,
            path_loss_db: Vec::new(),
            shadowing_db: Vec::new(),
            multipath_db: Vec::new(),
            snr_db,
        })
    }

    /// The workspace and grid of the map.
    pub fn workspace(&self) -> &Workspace {
        &self.workspace
    }
    /// q_b [m].
    pub fn base_station(&self) -> Point {
        self.base_station
    }
    /// Whether the components are known (simulated maps) or empty ([`ChannelMap::from_snr_db`]).
    pub fn has_components(&self) -> bool {
        !self.path_loss_db.is_empty()
    }
    /// K_dB - 10 n_pl log10 d per cell [dB] (Eq. 1; d floored at [`path_loss_floor_m`]).
    pub fn path_loss_db(&self) -> &[f64] {
        &self.path_loss_db
    }
    /// xi per cell [dB] (Eq. 2).
    pub fn shadowing_db(&self) -> &[f64] {
        &self.shadowing_db
    }
    /// omega per cell [dB].
    pub fn multipath_db(&self) -> &[f64] {
        &self.multipath_db
    }
    /// Y_dB = path loss + xi + omega per cell [dB] (Eq. 1).
    pub fn snr_db(&self) -> &[f64] {
        &self.snr_db
    }

    /// The SNR [dB] of the grid cell containing `p` (nearest-cell, piecewise constant; points on
    /// a shared edge belong to the upper cell, on the upper bound to the last cell). Errors
    /// outside the workspace bounds; cells inside obstacles have values too.
    pub fn at(&self, p: Point) -> Result<f64> {
        self.value_at("point", p)
    }

    /// [`ChannelMap::at`] for each point; errors name `name[i]`.
    pub fn at_points(&self, name: &str, points: &[Point]) -> Result<Vec<f64>> {
        points.iter().enumerate().map(|(i, p)| self.value_at(&format!("{name}[{i}]"), *p)).collect()
    }

    fn value_at(&self, name: &str, p: Point) -> Result<f64> {
        check_point(name, p)?;
        match self.workspace.cell_of(p) {
            Some(i) => Ok(self.snr_db[i]),
            None => Err(CoreError::OutsideWorkspace {
                name: name.into(),
                x: p[0],
                y: p[1],
                reason: format!(
                    "workspace is x in {:?}, y in {:?}",
                    self.workspace.x_bounds(),
                    self.workspace.y_bounds()
                ),
            }),
        }
    }
}

fn check_point(name: &str, p: Point) -> Result<()> {
    if p.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(CoreError::invalid(name, format!("must be finite, got {p:?}")))
    }
}

/// The ground truth (Eq. 1): at every cell centre q, path loss K_dB - 10 n_pl log10 ||q - q_b||
/// (distance floored at [`path_loss_floor_m`]), plus shadowing xi (Eq. 2, exact, from
/// `rng::stream(seed, Stream::Field)`), plus i.i.d. multipath omega (from `Stream::Multipath`).
/// The base station may lie outside the workspace. Same as
/// `ChannelSimulator::new(ws, base_station, params)?.sample(seed)`.
pub fn simulate(ws: &Workspace, base_station: Point, params: &ChannelParams, seed: u64) -> Result<ChannelMap> {
    Ok(ChannelSimulator::new(ws, base_station, params)?.sample(seed))
}

/// [`simulate`] for one configuration set up once: the path loss and the shadowing embedding
/// are computed by [`ChannelSimulator::new`], so each [`ChannelSimulator::sample`] (e.g. one
/// per episode reset) only draws xi and omega.
#[derive(Debug)]
pub struct ChannelSimulator {
    workspace: Workspace,
    base_station: Point,
    params: ChannelParams,
    path_loss_db: Vec<f64>,
    shadowing: ShadowingSampler,
}

impl ChannelSimulator {
    /// Validates the inputs and sets up the path loss and the shadowing sampler.
    pub fn new(ws: &Workspace, base_station: Point, params: &ChannelParams) -> Result<Self> {
        let params = params.validated()?;
        check_point("base_station", base_station)?;
        let floor = path_loss_floor_m(ws);
        let path_loss_db = (0..ws.n_cells())
            .map(|i| {
                let d = dist(ws.cell_center(i), base_station).max(floor);
                // Same expression as `path_loss_db` (h(q)^T theta), so values agree bit for bit.
                params.k_db + (-10.0 * d.log10()) * params.n_pl
            })
            .collect();
        let shadowing = ShadowingSampler::new(ws, params.alpha_db2, params.beta_m)?;
        Ok(Self { workspace: ws.clone(), base_station, params, path_loss_db, shadowing })
    }

    /// The (validated) parameters.
    pub fn params(&self) -> &ChannelParams {
        &self.params
    }

    /// The workspace and grid.
    pub fn workspace(&self) -> &Workspace {
        &self.workspace
    }

    /// The map for `seed`: xi from `rng::stream(seed, Stream::Field)`, omega from
    /// `rng::stream(seed, Stream::Multipath)`.
    pub fn sample(&self, seed: u64) -> ChannelMap {
        let shadowing_db = self.shadowing.sample(&mut rng::stream(seed, Stream::Field));
        let multipath_db =
            sample_multipath(self.params.fading, self.workspace.n_cells(), &mut rng::stream(seed, Stream::Multipath));
        let snr_db =
            self.path_loss_db.iter().zip(&shadowing_db).zip(&multipath_db).map(|((p, s), m)| p + s + m).collect();
        ChannelMap {
            workspace: self.workspace.clone(),
            base_station: self.base_station,
            path_loss_db: self.path_loss_db.clone(),
            shadowing_db,
            multipath_db,
            snr_db,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn ws(nx: usize, ny: usize, w: f64, h: f64) -> Workspace {
        Workspace::with_cells((0.0, w), (0.0, h), nx, ny, &[]).unwrap()
    }

    /// Covariance of the sampler's real part at grid lag (lx, ly), by a direct DFT of the
    /// clamped eigenvalues (independent of `fft2`): sum_k lambda_k / M cos(2 pi k . lag / m).
    fn implied_covariance(s: &ShadowingSampler, lx: usize, ly: usize) -> f64 {
        let mut acc = 0.0;
        for ky in 0..s.my {
            for kx in 0..s.mx {
                let phase =
                    2.0 * std::f64::consts::PI * ((kx * lx) as f64 / s.mx as f64 + (ky * ly) as f64 / s.my as f64);
                acc += s.scale[ky * s.mx + kx].powi(2) * phase.cos();
            }
        }
        acc
    }

    fn assert_exact_embedding(w: &Workspace, alpha: f64, beta: f64) -> (usize, usize) {
        let s = ShadowingSampler::new(w, alpha, beta).unwrap();
        for ly in 0..w.ny() {
            for lx in 0..w.nx() {
                let d = (lx as f64 * w.dx()).hypot(ly as f64 * w.dy());
                let want = alpha * correlation(d, beta);
                let got = implied_covariance(&s, lx, ly);
                assert!((got - want).abs() <= 1e-9 * alpha, "lag ({lx}, {ly}): {got} vs {want}");
            }
        }
        s.embedding_shape()
    }

    #[test]
    fn embedding_covariance_is_exact_on_non_square_cells() {
        // 7 x 5 cells of 1 m x 0.5 m, beta short: the minimal embedding (12 x 8) suffices.
        assert_eq!(assert_exact_embedding(&ws(7, 5, 7.0, 2.5), 4.0, 0.5), (8, 12));
        assert_exact_embedding(&ws(7, 5, 7.0, 2.5), 4.0, 1.5);
    }

    #[test]
    fn embedding_pads_until_non_negative_and_stays_exact() {
        // beta = 20 m on a 6 m x 5 m grid: the minimal 10 x 8 torus has negative eigenvalues.
        let (my, mx) = assert_exact_embedding(&ws(6, 5, 6.0, 5.0), 2.0, 20.0);
        assert!(mx > 10 && my > 8, "embedding {my} x {mx} was not padded");
        // Degenerate grids: one row, one column, one cell.
        assert_exact_embedding(&ws(9, 1, 9.0, 1.0), 1.0, 50.0);
        assert_exact_embedding(&ws(1, 9, 1.0, 9.0), 1.0, 50.0);
        assert_eq!(assert_exact_embedding(&ws(1, 1, 1.0, 1.0), 3.0, 1.0), (1, 1));
    }

    #[test]
    fn embedding_too_large_is_an_error_naming_beta() {
        let e = ShadowingSampler::with_max_cells(&ws(20, 20, 10.0, 10.0), 1.0, 1e4, 4096).unwrap_err();
        assert!(e.to_string().contains("invalid beta"), "{e}");
        let e = ShadowingSampler::with_max_cells(&ws(40, 40, 10.0, 10.0), 1.0, 1.0, 4096).unwrap_err();
        assert!(e.to_string().contains("invalid resolution"), "{e}");
        assert!(ShadowingSampler::new(&ws(3, 3, 3.0, 3.0), 0.0, 1.0).unwrap_err().to_string().contains("alpha"));
        assert!(ShadowingSampler::new(&ws(3, 3, 3.0, 3.0), 1.0, f64::NAN).unwrap_err().to_string().contains("beta"));
    }

    #[test]
    fn next_smooth_is_5_smooth() {
        assert_eq!(next_smooth(1), 1);
        assert_eq!(next_smooth(7), 8);
        assert_eq!(next_smooth(398), 400);
        assert_eq!(next_smooth(26), 27);
        assert_eq!(next_smooth(121), 125);
    }

    #[test]
    fn fading_from_name_and_errors() {
        assert_eq!(Fading::from_name(None, None, None).unwrap(), ChannelParams::DEFAULT.fading);
        assert_eq!(Fading::from_name(Some("rician"), Some(2.0), None).unwrap(), Fading::Rician { k: 2.0 });
        assert_eq!(
            Fading::from_name(Some("nakagami"), None, None).unwrap(),
            Fading::Nakagami { m: Fading::DEFAULT_NAKAGAMI_M }
        );
        assert_eq!(Fading::from_name(Some("none"), None, None).unwrap(), Fading::None);
        let err = |f, k, m| Fading::from_name(f, k, m).unwrap_err().to_string();
        assert!(err(Some("rayleigh"), None, None).contains("invalid fading"));
        assert!(err(Some("rician"), Some(-1.0), None).contains("invalid rician_k"));
        assert!(err(Some("rician"), None, Some(2.0)).contains("invalid nakagami_m"));
        assert!(err(Some("nakagami"), None, Some(0.4)).contains("invalid nakagami_m"));
        assert!(err(Some("none"), Some(1.0), None).contains("invalid rician_k"));
    }

    #[test]
    fn rician_db_mean_closed_form() {
        let k0 = Fading::Rician { k: 0.0 };
        assert_relative_eq!(k0.db_mean(), -DB_PER_NEPER * special::EULER_GAMMA, max_relative = 1e-15);
        // Both branches agree at K = 1, and the Poisson sum reproduces the closed form.
        assert_relative_eq!(rician_ln_mean(1.0 - 1e-12), rician_ln_mean(1.0 + 1e-12), max_relative = 1e-10);
        for k in [0.0, 1e-6, 0.3, 1.0, 5.0, 37.5, 1000.0] {
            // Absolute: the Poisson form cancels psi(1 + J) ~ ln K against ln(1 + K).
            assert_relative_eq!(rician_ln_moments_poisson(k).0, rician_ln_mean(k), epsilon = 1e-13);
        }
        assert!(Fading::Rician { k: 1e9 }.db_mean().abs() < 1e-8);
    }

    #[test]
    fn rician_db_variance_series_agree() {
        let pi2_6 = std::f64::consts::PI.powi(2) / 6.0;
        assert_relative_eq!(rician_ln_variance(0.0), pi2_6, max_relative = 1e-15);
        for k in [100.0, 1e3, 1e4] {
            assert_relative_eq!(rician_ln_moments_poisson(k).1, rician_ln_variance_asymptotic(k), max_relative = 1e-12);
        }
        // Continuity across the switch, and ~2/K for large K.
        assert_relative_eq!(rician_ln_variance(1e4), rician_ln_variance(1e4 * (1.0 + 1e-12)), max_relative = 1e-10);
        assert_relative_eq!(rician_ln_variance(1e8), 2e-8, max_relative = 1e-7);
    }

    #[test]
    fn rayleigh_is_rician_zero_and_nakagami_one() {
        let (r, n) = (Fading::Rician { k: 0.0 }, Fading::Nakagami { m: 1.0 });
        assert_relative_eq!(r.db_mean(), n.db_mean(), max_relative = 1e-14);
        assert_relative_eq!(r.db_variance(), n.db_variance(), max_relative = 1e-14);
        for y in [0.0, 0.1, 1.0, 3.0] {
            assert_relative_eq!(r.pdf(y), n.pdf(y), max_relative = 1e-13);
        }
        assert_eq!(Fading::None.db_mean(), 0.0);
        assert_eq!(Fading::None.db_variance(), 0.0);
    }

    /// int g(y) f(y) dy by Simpson's rule in t = ln y on [-120, 6].
    fn integrate_ln(f: &Fading, g: impl Fn(f64) -> f64) -> f64 {
        let (a, b, n) = (-120.0_f64, 6.0_f64, 100_000);
        let h = (b - a) / f64::from(n);
        (0..=n)
            .map(|i| {
                let t = a + f64::from(i) * h;
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let y = t.exp();
                w * g(y) * f.pdf(y) * y
            })
            .sum::<f64>()
            * h
            / 3.0
    }

    #[test]
    fn pdf_quadrature_matches_moments() {
        let cases = [
            Fading::Rician { k: 0.0 },
            Fading::Rician { k: 0.7 },
            Fading::Rician { k: 5.0 },
            Fading::Rician { k: 40.0 },
            Fading::Nakagami { m: 0.5 },
            Fading::Nakagami { m: 3.3 },
        ];
        for f in cases {
            let mass = integrate_ln(&f, |_| 1.0);
            let mean = integrate_ln(&f, |y| y);
            let db_mean = integrate_ln(&f, |y| 10.0 * y.log10());
            let db_var = integrate_ln(&f, |y| (10.0 * y.log10() - db_mean).powi(2));
            assert_relative_eq!(mass, 1.0, max_relative = 1e-9);
            assert_relative_eq!(mean, 1.0, max_relative = 1e-9);
            assert_relative_eq!(db_mean, f.db_mean(), epsilon = 1e-8);
            assert_relative_eq!(db_var, f.db_variance(), max_relative = 1e-8);
        }
        // The paper's printed argument 2 sqrt(y) K (K + 1) is not a density (K = 5: mass != 1).
        let k: f64 = 5.0;
        let typo = |y: f64| {
            (1.0 + k)
                * (-k - (1.0 + k) * y).exp()
                * special::bessel_i0e(2.0 * y.sqrt() * k * (k + 1.0))
                * (2.0 * y.sqrt() * k * (k + 1.0)).exp()
        };
        let h = 1e-4;
        let mass: f64 = (0..200_000).map(|i| typo((f64::from(i) + 0.5) * h) * h).sum();
        assert!(mass > 1e3, "typo'd density has mass {mass}");
    }

    #[test]
    fn simulate_components_add_up_and_are_reproducible() {
        let w = Workspace::new((0.0, 20.0), (0.0, 10.0), 0.5, &[]).unwrap();
        let bs = [30.0, 30.0];
        let p = ChannelParams::DEFAULT;
        let a = simulate(&w, bs, &p, 7).unwrap();
        assert_eq!(a, simulate(&w, bs, &p, 7).unwrap());
        assert_eq!(a, ChannelSimulator::new(&w, bs, &p).unwrap().sample(7));
        assert_ne!(a.snr_db(), simulate(&w, bs, &p, 8).unwrap().snr_db());
        assert!(a.has_components());
        for i in 0..w.n_cells() {
            let q = w.cell_center(i);
            assert_eq!(a.path_loss_db()[i], path_loss_db(q, bs, p.theta()));
            assert_eq!(a.snr_db()[i], a.path_loss_db()[i] + a.shadowing_db()[i] + a.multipath_db()[i]);
        }
        // The shadowing uses only the field stream: the same field with another fading.
        let none = ChannelParams { fading: Fading::None, ..p };
        let b = simulate(&w, bs, &none, 7).unwrap();
        assert_eq!(a.shadowing_db(), b.shadowing_db());
        assert!(b.multipath_db().iter().all(|v| *v == 0.0));
        let direct = sample_shadowing(&w, p.alpha_db2, p.beta_m, &mut rng::stream(7, Stream::Field)).unwrap();
        assert_eq!(a.shadowing_db(), &direct[..]);
    }

    #[test]
    fn simulate_floors_the_distance_at_half_a_cell() {
        let w = Workspace::new((0.0, 4.0), (0.0, 4.0), 1.0, &[]).unwrap();
        let p = ChannelParams { fading: Fading::None, ..ChannelParams::DEFAULT };
        let m = simulate(&w, [1.5, 2.5], &p, 0).unwrap(); // at the centre of cell (2, 1)
        let i = w.cell_of([1.5, 2.5]).unwrap();
        assert_relative_eq!(m.path_loss_db()[i], p.k_db - 10.0 * p.n_pl * 0.5_f64.log10(), max_relative = 1e-14);
        assert!(m.snr_db().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn simulate_rejects_bad_input() {
        let w = Workspace::new((0.0, 4.0), (0.0, 4.0), 1.0, &[]).unwrap();
        let p = ChannelParams::DEFAULT;
        let err = |bs: Point, p: ChannelParams| simulate(&w, bs, &p, 0).unwrap_err().to_string();
        assert!(err([f64::NAN, 0.0], p).contains("base_station"));
        assert!(err([0.0, 0.0], ChannelParams { alpha_db2: -1.0, ..p }).contains("alpha"));
        assert!(err([0.0, 0.0], ChannelParams { beta_m: 0.0, ..p }).contains("beta"));
        assert!(err([0.0, 0.0], ChannelParams { n_pl: f64::INFINITY, ..p }).contains("n_pl"));
        assert!(err([0.0, 0.0], ChannelParams { fading: Fading::Nakagami { m: 0.1 }, ..p }).contains("nakagami_m"));
    }

    #[test]
    fn map_lookup_is_nearest_cell() {
        let w = Workspace::new((0.0, 2.0), (0.0, 1.0), 0.5, &[]).unwrap();
        let snr: Vec<f64> = (0..8).map(f64::from).collect();
        let m = ChannelMap::from_snr_db(&w, [5.0, 5.0], snr).unwrap();
        assert!(!m.has_components() && m.path_loss_db().is_empty());
        assert_eq!(m.at([0.1, 0.1]).unwrap(), 0.0);
        assert_eq!(m.at([0.6, 0.2]).unwrap(), 1.0);
        assert_eq!(m.at([0.5, 0.5]).unwrap(), 5.0); // shared corner: upper cell
        assert_eq!(m.at([2.0, 1.0]).unwrap(), 7.0); // upper bound: last cell
        assert_eq!(m.at_points("points", &[[0.1, 0.6], [1.9, 0.1]]).unwrap(), vec![4.0, 3.0]);
        let e = m.at_points("points", &[[0.1, 0.1], [2.1, 0.5]]).unwrap_err();
        assert!(matches!(&e, CoreError::OutsideWorkspace { name, .. } if name == "points[1]"), "{e}");
        assert!(m.at([f64::NAN, 0.0]).unwrap_err().to_string().contains("invalid point"));
        let bad = |v: Vec<f64>| ChannelMap::from_snr_db(&w, [5.0, 5.0], v).unwrap_err().to_string();
        assert!(bad(vec![0.0; 7]).contains("snr_db"));
        assert!(bad(vec![f64::NAN; 8]).contains("snr_db"));
    }

    #[test]
    fn autotraits() {
        fn has<T: Send + Sync>() {}
        has::<ChannelMap>();
        has::<ShadowingSampler>();
        has::<ChannelSimulator>();
        has::<ChannelParams>();
    }
}
