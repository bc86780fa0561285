//! Target tracking over a packet-dropping link (Sec. III-B, Eq. 14-18).
//!
//! | paper | here | unit |
//! |---|---|---|
//! | x(t), A, Theta(t) | target position, [`TargetModel::a`], [`TargetModel::process_cov`] | m, -, m^2 |
//! | z(t) = x(t) + v(t), Lambda(t) | observation, `meas_cov` ([`SensingModel::noise_cov`]) | m, m^2 |
//! | lambda(t) (Eq. 14) | `received`: the packet reached the base station | - |
//! | x^(t\|t), P_x(t\|t) (Eq. 15) | [`PacketDropKalman::x`], [`PacketDropKalman::p`] | m, m^2 |
//! | J_x(t\|t) = P_x^-1 (Eq. 16) | [`PacketDropKalman::information`] | m^-2 |
//! | E{J_x(t+1\|t+1)} (Eq. 17) | [`PacketDropKalman::expected_information`] | m^-2 |
//! | E{I_x(t+1)} = Prob{connected} Lambda^-1 (Eq. 18) | [`expected_innovation`] | m^-2 |
//! | eta, eps, rho, r_s | [`SensingModel`] `eta` [-], `eps` [m^2], `rho` [-], `r_s_m` [m] | |
//!
//! Sensing model (Sec. III-B example, after [11]): `Lambda = T^T L T`,
//! `L = diag(g(r), rho g(r))`, `g(r) = eta (r - r_s)^2 + eps`, `r = ||q - x||`. The paper
//! calls `T` "the 2D rotation matrix" of the line-of-sight angle phi without fixing its sign
//! convention. With the usual counter-clockwise rotation `R(phi) = [[c, -s], [s, c]]`,
//! `R^T L R` has its eigenvalue `g` along `(c, -s)`, i.e. the line of sight mirrored about
//! the x-axis, which contradicts "g is the range noise variance" unless phi is 0 or pi. We
//! therefore take `T = R(phi)^T = [[c, s], [-s, c]]`, the world-to-line-of-sight rotation:
//! then `Lambda = g u u^T + rho g w w^T` with `u = (c, s) = (q - x) / r` and `w = (-s, c)`,
//! so `g` is the variance along the line of sight and `rho g` across it.
//!
//! All 2x2 algebra is closed form; covariances are stored exactly symmetric.

use rand::{Rng, RngExt};
use rand_distr::StandardNormal;

use crate::error::{CoreError, Result, check_all_finite};
use crate::geometry::Point;
use crate::linalg::PIVOT_FLOOR;

/// A 2x2 matrix, row-major: `m[i][j]` is row `i`, column `j`.
pub type Mat2 = [[f64; 2]; 2];

/// The 2x2 identity.
pub const IDENTITY: Mat2 = [[1.0, 0.0], [0.0, 1.0]];

/// Relative asymmetry `|m01 - m10| <= SYMMETRY_TOL * max|m_ij|` accepted (and averaged away)
/// in user-supplied covariances, so that matrices built in floating point (e.g. `R D R^T`)
/// pass.
pub const SYMMETRY_TOL: f64 = 1e-10;

// ---------------------------------------------------------------------------------------
// Sensing model
// ---------------------------------------------------------------------------------------

/// Distance-dependent sensing noise (Sec. III-B, after [11]): variance `g(r)` along the line
/// of sight robot-target, `rho g(r)` across it, `g(r) = eta (r - r_s)^2 + eps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensingModel {
    /// eta [-] (m^2 of variance per m^2 of range offset): curvature of g, > 0.
    pub eta: f64,
    /// eps [m^2]: the variance at the sweet spot r = r_s, > 0.
    pub eps: f64,
    /// rho [-]: ratio of cross-range to range variance, > 0.
    pub rho: f64,
    /// r_s [m]: sweet-spot radius, >= 0.
    pub r_s_m: f64,
}

impl SensingModel {
    /// The paper's values (Fig. 7): eta = 0.05, eps = 0.01 m^2, rho = 5, r_s = 5 m.
    pub const DEFAULT: Self = Self { eta: 0.05, eps: 0.01, rho: 5.0, r_s_m: 5.0 };

    /// Checks every field: eta in (0, 1e6] [1/m^2 * m^2], eps in [1e-12, 1e6] [m^2], rho in
    /// [1e-6, 1e6], r_s in [0, 1e6] [m]. The bounds keep Lambda and tr(Lambda^-1) finite at
    /// any range up to 1e50 m (`g(r) <= 1e106`, `(1 + 1/rho) / g <= 1e18`); beyond them a
    /// model is not physical anyway.
    pub fn validated(self) -> Result<Self> {
        for (name, v, lo, hi) in [
            ("eta", self.eta, 0.0, 1e6),
            ("eps", self.eps, 1e-12, 1e6),
            ("rho", self.rho, 1e-6, 1e6),
            ("r_s", self.r_s_m, 0.0, 1e6),
        ] {
            let ok = v.is_finite() && v <= hi && if name == "r_s" { v >= lo } else { v > 0.0 && v >= lo };
            if !ok {
                let low = if name == "eta" { "(0".to_owned() } else { format!("[{lo:e}") };
                return Err(CoreError::invalid(name, format!("must be in {low}, {hi:e}], got {v}")));
            }
        }
        Ok(self)
    }

    /// `g(r) = eta (r - r_s)^2 + eps` [m^2]: the range (line-of-sight) noise variance.
    #[inline]
    pub fn range_variance(&self, r_m: f64) -> f64 {
        let d = r_m - self.r_s_m;
        self.eta * d * d + self.eps
    }

    /// Range r = ||q - x|| [m], the line-of-sight unit vector u = (cos phi, sin phi) of
    /// `q - x`, and g(r). At r = 0 the angle is undefined: we take phi = 0, u = (1, 0).
    #[inline]
    fn geometry(&self, robot: Point, target: Point) -> (f64, f64, f64, f64) {
        let (dx, dy) = (robot[0] - target[0], robot[1] - target[1]);
        let r = dx.hypot(dy);
        let (c, s) = if r > 0.0 { (dx / r, dy / r) } else { (1.0, 0.0) };
        (r, c, s, self.range_variance(r))
    }

    /// Lambda(q, x) = T^T L T [m^2] with T = R(phi)^T (see the module docs): eigenvalue
    /// g(r) along q - x, rho g(r) across. Exactly symmetric. Non-finite input gives
    /// non-finite output; see [`Self::checked_noise_cov`].
    pub fn noise_cov(&self, robot: Point, target: Point) -> Mat2 {
        let (_, c, s, g) = self.geometry(robot, target);
        let across = self.rho * g;
        let xy = (g - across) * c * s;
        [[g * c * c + across * s * s, xy], [xy, g * s * s + across * c * c]]
    }

    /// Lambda^-1(q, x) [m^-2] in closed form: `u u^T / g + w w^T / (rho g)`.
    pub fn noise_info(&self, robot: Point, target: Point) -> Mat2 {
        let (_, c, s, g) = self.geometry(robot, target);
        let (along, across) = (1.0 / g, 1.0 / (self.rho * g));
        let xy = (along - across) * c * s;
        [[along * c * c + across * s * s, xy], [xy, along * s * s + across * c * c]]
    }

    /// tr(Lambda^-1) = (1 / g(r)) (1 + 1 / rho) [m^-2]: the trace of the information one
    /// received observation carries (the sensing factor of Eq. 18-19).
    pub fn info_trace(&self, robot: Point, target: Point) -> f64 {
        let (_, _, _, g) = self.geometry(robot, target);
        (1.0 + 1.0 / self.rho) / g
    }

    /// [`Self::noise_cov`] for user input: `robot` and `target` must be finite and the
    /// result representable (no overflow at absurd ranges).
    pub fn checked_noise_cov(&self, robot: Point, target: Point) -> Result<Mat2> {
        check_all_finite("robot", &robot)?;
        check_all_finite("target", &target)?;
        let lam = self.noise_cov(robot, target);
        check_all_finite("target", &flat(&lam))
            .map_err(|_| CoreError::invalid("target", "the range robot-target is too large: Lambda overflows"))?;
        Ok(lam)
    }

    /// [`Self::info_trace`] for user input (finite positions).
    pub fn checked_info_trace(&self, robot: Point, target: Point) -> Result<f64> {
        check_all_finite("robot", &robot)?;
        check_all_finite("target", &target)?;
        Ok(self.info_trace(robot, target))
    }
}

impl Default for SensingModel {
    fn default() -> Self {
        Self::DEFAULT
    }
}

// ---------------------------------------------------------------------------------------
// Target dynamics and sensing draws
// ---------------------------------------------------------------------------------------

/// Target dynamics x(t+1) = A x(t) + zeta(t), zeta ~ N(0, Theta).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetModel {
    /// A [-]: the state transition.
    a: Mat2,
    /// Theta [m^2]: process noise covariance (symmetric positive semi-definite).
    process_cov: Mat2,
    /// Lower Cholesky factor of Theta (zeta = chol n, n ~ N(0, I)).
    chol: Mat2,
}

impl TargetModel {
    /// Validates A (finite) and Theta (finite, symmetric PSD; Theta = 0 is a deterministic
    /// target).
    pub fn new(a: Mat2, process_cov: Mat2) -> Result<Self> {
        check_all_finite("A", &flat(&a))?;
        let process_cov = check_sym_psd("process_cov", process_cov)?;
        Ok(Self { a, process_cov, chol: cholesky_psd(&process_cov) })
    }

    /// A [-].
    pub fn a(&self) -> Mat2 {
        self.a
    }

    /// Theta [m^2].
    pub fn process_cov(&self) -> Mat2 {
        self.process_cov
    }

    /// One draw of x(t+1) = A x(t) + zeta(t) [m].
    pub fn step<R: Rng + ?Sized>(&self, x: Point, rng: &mut R) -> Point {
        add_v(mat_vec(&self.a, x), gaussian(&self.chol, rng))
    }
}

/// One draw of z = x + v, v ~ N(0, Lambda) [m]. Lambda must be finite symmetric PSD.
pub fn sample_observation<R: Rng + ?Sized>(x: Point, meas_cov: Mat2, rng: &mut R) -> Result<Point> {
    check_all_finite("x", &x)?;
    let lam = check_sym_psd("meas_cov", meas_cov)?;
    Ok(add_v(x, gaussian(&cholesky_psd(&lam), rng)))
}

/// `chol n` with n ~ N(0, I_2), drawing n[0] then n[1].
fn gaussian<R: Rng + ?Sized>(chol: &Mat2, rng: &mut R) -> Point {
    let n0: f64 = rng.sample(StandardNormal);
    let n1: f64 = rng.sample(StandardNormal);
    [chol[0][0] * n0, chol[1][0] * n0 + chol[1][1] * n1]
}

// ---------------------------------------------------------------------------------------
// Kalman filter over a packet-dropping link
// ---------------------------------------------------------------------------------------

/// The base station's Kalman filter over a packet-dropping link (Eq. 15), with the
/// information form (Eq. 16) propagated alongside as its own recursion.
///
/// State after `t` steps: x^(t|t), P_x(t|t) and J_x(t|t). P is propagated in Joseph form,
/// `P = (I - K) P^- (I - K)^T + K Lambda K^T`, which is positive semi-definite by
/// construction, and its off-diagonal entries are then averaged so that P is exactly
/// symmetric; J likewise.
#[derive(Debug, Clone, PartialEq)]
pub struct PacketDropKalman {
    a: Mat2,
    process_cov: Mat2,
    x: Point,
    p: Mat2,
    j: Mat2,
}

impl PacketDropKalman {
    /// A filter with transition `a` (finite), process noise `process_cov` (Theta, symmetric
    /// positive definite), initial estimate `x0` and covariance `p0` (symmetric positive
    /// definite). Theta must be definite (not just semi-definite) so that P_x(t+1|t) is
    /// always invertible and the information form (Eq. 16) exists for every A.
    pub fn new(a: Mat2, process_cov: Mat2, x0: Point, p0: Mat2) -> Result<Self> {
        check_all_finite("A", &flat(&a))?;
        let process_cov = check_spd("process_cov", process_cov)?;
        check_all_finite("x0", &x0)?;
        let p = check_spd("P0", p0)?;
        let j = inv_spd("P0", &p)?;
        Ok(Self { a, process_cov, x: x0, p, j })
    }

    /// Rebuilds a filter from its full state (as returned by the accessors), e.g. to
    /// unpickle it. P and J are validated as symmetric positive definite; J is not required
    /// to equal P^-1, because the two recursions agree only to about cond(P) eps, and an
    /// error made when P was badly conditioned persists in J.
    pub fn from_state(a: Mat2, process_cov: Mat2, x: Point, p: Mat2, information: Mat2) -> Result<Self> {
        let mut kf = Self::new(a, process_cov, x, p)?;
        kf.j = check_spd("information", information)?;
        Ok(kf)
    }

    /// A [-].
    pub fn a(&self) -> Mat2 {
        self.a
    }

    /// Theta [m^2].
    pub fn process_cov(&self) -> Mat2 {
        self.process_cov
    }

    /// x^(t|t) [m].
    pub fn x(&self) -> Point {
        self.x
    }

    /// P_x(t|t) [m^2].
    pub fn p(&self) -> Mat2 {
        self.p
    }

    /// tr P_x(t|t) [m^2].
    pub fn trace_p(&self) -> f64 {
        self.p[0][0] + self.p[1][1]
    }

    /// J_x(t|t) [m^-2], propagated by Eq. 16 (equal to P_x(t|t)^-1 up to rounding).
    pub fn information(&self) -> Mat2 {
        self.j
    }

    /// The prediction step of Eq. 15: (x^(t+1|t), P_x(t+1|t)) = (A x^, A P A^T + Theta).
    pub fn predict(&self) -> (Point, Mat2) {
        (mat_vec(&self.a, self.x), sym(&add(&congruence(&self.a, &self.p), &self.process_cov)))
    }

    /// J_x(t+1|t) = (A J_x(t|t)^-1 A^T + Theta)^-1 (Eq. 16, first line) [m^-2].
    pub fn predicted_information(&self) -> Mat2 {
        let p_pred = sym(&add(&congruence(&self.a, &inv_sym_unchecked(&self.j)), &self.process_cov));
        inv_sym_unchecked(&p_pred)
    }

    /// One step of Eq. 15 with lambda(t+1) = `received` (Eq. 14): predict, then, if the packet
    /// arrived, update with `z` = z(t+1) [m] and `meas_cov` = Lambda(t+1) [m^2]. When it was
    /// dropped the update is skipped (x = A x^, P = A P A^T + Theta). `z` and `meas_cov` are
    /// validated in both cases (finite; Lambda symmetric positive definite). On error
    /// (including a diverged estimate: P or J no longer finite and numerically positive
    /// definite, cond >~ 1e12) the filter is unchanged. Returns (x^(t+1|t+1), P_x(t+1|t+1)).
    /// This is [`Self::step_many`] with one observation.
    pub fn step(&mut self, z: Point, meas_cov: Mat2, received: bool) -> Result<(Point, Mat2)> {
        self.step_many(&[(z, meas_cov, received)])
    }

    /// One step of Eq. 15 fusing several observations of the same x(t+1) with independent
    /// noises (a team's robots: `(z_i, Lambda_i, lambda_i)`, each validated as in
    /// [`Self::step`], received or not), in information form: the received ones'
    /// `H^T Lambda_i^-1 H = Lambda_i^-1` and `Lambda_i^-1 z_i` add (H = I),
    /// `J(t+1|t+1) = J(t+1|t) + sum_i lambda_i Lambda_i^-1`,
    /// `x^(t+1|t+1) = P(t+1|t+1) (J(t+1|t) x^(t+1|t) + sum_i lambda_i Lambda_i^-1 z_i)`.
    /// The covariance update is that of one observation `z_c = Lambda_c sum Lambda_i^-1 z_i`
    /// with `Lambda_c = (sum Lambda_i^-1)^-1` (the same posterior: the likelihoods multiply),
    /// in the Joseph form of [`Self::step`]. With no received observation it is the prediction,
    /// with exactly one the single-observation update of [`Self::step`] bit for bit.
    pub fn step_many(&mut self, observations: &[(Point, Mat2, bool)]) -> Result<(Point, Mat2)> {
        let mut received: Vec<(Point, Mat2, Mat2)> = Vec::with_capacity(observations.len());
        for &(z, meas_cov, rec) in observations {
            check_all_finite("z", &z)?;
            let lam = check_spd("meas_cov", meas_cov)?;
            let lam_inv = inv_spd("meas_cov", &lam)?;
            if rec {
                received.push((z, lam, lam_inv));
            }
        }
        let (x_pred, p_pred) = self.predict();
        let j_pred = self.predicted_information();
        let fused = match received.as_slice() {
            [] => None,
            [one] => Some(*one),
            many => {
                // sum Lambda_i^-1 and sum Lambda_i^-1 z_i, then Lambda_c and z_c.
                let (mut info, mut iz) = ([[0.0; 2]; 2], [0.0; 2]);
                for (z, _, li) in many {
                    info = add(&info, li);
                    iz = add_v(iz, mat_vec(li, *z));
                }
                let info = sym(&info);
                let lam_c = sym(&inv_spd("meas_cov", &info)?);
                Some((mat_vec(&lam_c, iz), lam_c, info))
            }
        };
        let (x, p, j) = if let Some((z, lam, lam_inv)) = fused {
            // K = P^- S^-1 with S = P^- + Lambda (a sum of SPD matrices, hence SPD), and
            // I - K = Lambda S^-1 computed as such: after a run of drops P^- can be 1e10 times
            // Lambda, and `I - K` by subtraction would cancel to a few digits, which the Joseph
            // form then multiplies by P^- twice (13 % error in P, found by the property test).
            let s_inv = inv_sym_unchecked(&add(&p_pred, &lam));
            let k = mat_mul(&p_pred, &s_inv);
            let innovation = [z[0] - x_pred[0], z[1] - x_pred[1]];
            let i_k = mat_mul(&lam, &s_inv);
            (
                add_v(x_pred, mat_vec(&k, innovation)),
                sym(&add(&congruence(&i_k, &p_pred), &congruence(&k, &lam))),
                sym(&add(&j_pred, &lam_inv)),
            )
        } else {
            (x_pred, p_pred, j_pred)
        };
        // An unstable A with many drops lets P grow without bound (and its condition number
        // with it): report that instead of carrying inf/NaN or an indefinite P forward. The
        // test is that of `new`, so every state can be rebuilt (pickled).
        if !(x.iter().all(|v| v.is_finite()) && is_numerically_pd(&p) && is_numerically_pd(&j)) {
            return Err(CoreError::InvalidState(format!(
                "the estimate diverged: P = {p:?} is no longer finite and numerically positive definite \
                 (unstable A with too many dropped packets?); the filter is left at the previous step"
            )));
        }
        (self.x, self.p, self.j) = (x, p, j);
        Ok((self.x, self.p))
    }

    /// E{J_x(t+1|t+1) | link history} = J_x(t+1|t) + p Lambda^-1 (Eq. 17-18) [m^-2], for
    /// the connection probability `p_connect` in [0, 1] of the next position (from the
    /// channel predictor) and the sensing covariance `meas_cov` Lambda(t+1) there.
    pub fn expected_information(&self, meas_cov: Mat2, p_connect: f64) -> Result<Mat2> {
        let innovation = expected_innovation(meas_cov, p_connect)?;
        Ok(sym(&add(&self.predicted_information(), &innovation)))
    }
}

/// E{I_x(t+1)} = p Lambda^-1 (Eq. 18) [m^-2]: the expected information innovation for the
/// connection probability `p_connect` in [0, 1] and the sensing covariance `meas_cov`.
pub fn expected_innovation(meas_cov: Mat2, p_connect: f64) -> Result<Mat2> {
    if !(0.0..=1.0).contains(&p_connect) {
        return Err(CoreError::invalid("p_connect", format!("must be a probability in [0, 1], got {p_connect}")));
    }
    let lam = check_spd("meas_cov", meas_cov)?;
    Ok(scale(&inv_spd("meas_cov", &lam)?, p_connect))
}

// ---------------------------------------------------------------------------------------
// 2x2 algebra (closed form)
// ---------------------------------------------------------------------------------------

fn flat(m: &Mat2) -> [f64; 4] {
    [m[0][0], m[0][1], m[1][0], m[1][1]]
}

fn max_abs(m: &Mat2) -> f64 {
    flat(m).iter().fold(0.0, |acc: f64, v| acc.max(v.abs()))
}

fn mat_mul(a: &Mat2, b: &Mat2) -> Mat2 {
    [
        [a[0][0] * b[0][0] + a[0][1] * b[1][0], a[0][0] * b[0][1] + a[0][1] * b[1][1]],
        [a[1][0] * b[0][0] + a[1][1] * b[1][0], a[1][0] * b[0][1] + a[1][1] * b[1][1]],
    ]
}

fn transpose(a: &Mat2) -> Mat2 {
    [[a[0][0], a[1][0]], [a[0][1], a[1][1]]]
}

/// `a m a^T`.
fn congruence(a: &Mat2, m: &Mat2) -> Mat2 {
    mat_mul(&mat_mul(a, m), &transpose(a))
}

fn add(a: &Mat2, b: &Mat2) -> Mat2 {
    [[a[0][0] + b[0][0], a[0][1] + b[0][1]], [a[1][0] + b[1][0], a[1][1] + b[1][1]]]
}

#[cfg(test)]
fn sub(a: &Mat2, b: &Mat2) -> Mat2 {
    [[a[0][0] - b[0][0], a[0][1] - b[0][1]], [a[1][0] - b[1][0], a[1][1] - b[1][1]]]
}

fn scale(a: &Mat2, s: f64) -> Mat2 {
    [[a[0][0] * s, a[0][1] * s], [a[1][0] * s, a[1][1] * s]]
}

fn mat_vec(a: &Mat2, v: Point) -> Point {
    [a[0][0] * v[0] + a[0][1] * v[1], a[1][0] * v[0] + a[1][1] * v[1]]
}

fn add_v(a: Point, b: Point) -> Point {
    [a[0] + b[0], a[1] + b[1]]
}

/// The symmetric part (off-diagonals averaged): removes rounding asymmetry.
fn sym(m: &Mat2) -> Mat2 {
    let o = 0.5 * (m[0][1] + m[1][0]);
    [[m[0][0], o], [o, m[1][1]]]
}

/// Finite and symmetric up to [`SYMMETRY_TOL`]; returns the symmetric part.
fn check_sym(name: &str, m: Mat2) -> Result<Mat2> {
    check_all_finite(name, &flat(&m))?;
    let asym = (m[0][1] - m[1][0]).abs();
    if asym > SYMMETRY_TOL * max_abs(&m) {
        return Err(CoreError::not_pd(name, format!("not symmetric: [0][1] = {} != [1][0] = {}", m[0][1], m[1][0])));
    }
    Ok(sym(&m))
}

/// Symmetric positive definite: the 2x2 Cholesky pivots are positive, with the second one
/// above the relative floor [`PIVOT_FLOOR`] of [`crate::linalg`]. Returns the symmetric part.
fn check_spd(name: &str, m: Mat2) -> Result<Mat2> {
    let m = check_sym(name, m)?;
    if !(m[0][0] > 0.0) {
        return Err(CoreError::not_pd(name, format!("first pivot {} is not positive", m[0][0])));
    }
    if !is_numerically_pd(&m) {
        let d2 = m[1][1] - m[0][1] * m[0][1] / m[0][0];
        return Err(CoreError::not_pd(name, format!("second pivot {d2:.3e} is not positive (singular?)")));
    }
    Ok(m)
}

/// Finite with positive 2x2 Cholesky pivots, the second above the relative floor
/// [`PIVOT_FLOOR`] of [`crate::linalg`] (so cond(m) < ~1 / PIVOT_FLOOR). The test of
/// [`check_spd`], applied also to each new P and J, so that every filter state passes
/// [`PacketDropKalman::new`] again (pickling).
fn is_numerically_pd(m: &Mat2) -> bool {
    flat(m).iter().all(|v| v.is_finite())
        && m[0][0] > 0.0
        && m[1][1] - m[0][1] * m[1][0] / m[0][0] > PIVOT_FLOOR * m[1][1].abs()
}

/// Symmetric positive semi-definite (diagonal >= 0, det >= 0 up to rounding).
fn check_sym_psd(name: &str, m: Mat2) -> Result<Mat2> {
    let m = check_sym(name, m)?;
    let (a, b, d) = (m[0][0], m[0][1], m[1][1]);
    let det = a * d - b * b;
    if a < 0.0 || d < 0.0 || det < -1e-12 * (a * d).max(b * b) {
        return Err(CoreError::not_pd(name, format!("not positive semi-definite (diagonal {a}, {d}, det {det:.3e})")));
    }
    Ok(m)
}

/// Lower Cholesky factor of a symmetric PSD 2x2 (a zero pivot gives a zero column).
fn cholesky_psd(m: &Mat2) -> Mat2 {
    let l00 = m[0][0].max(0.0).sqrt();
    let l10 = if l00 > 0.0 { m[1][0] / l00 } else { 0.0 };
    let l11 = (m[1][1] - l10 * l10).max(0.0).sqrt();
    [[l00, 0.0], [l10, l11]]
}

/// Inverse of a symmetric matrix known to be positive definite (closed form, exactly
/// symmetric output).
fn inv_sym_unchecked(m: &Mat2) -> Mat2 {
    let r = 1.0 / (m[0][0] * m[1][1] - m[0][1] * m[0][1]);
    let o = -m[0][1] * r;
    [[m[1][1] * r, o], [o, m[0][0] * r]]
}

/// Inverse of a validated SPD matrix; fails if the determinant under- or overflows.
fn inv_spd(name: &str, m: &Mat2) -> Result<Mat2> {
    let inv = inv_sym_unchecked(m);
    check_all_finite(name, &flat(&inv))
        .map_err(|_| CoreError::not_pd(name, "the determinant under- or overflows: cannot invert"))?;
    Ok(inv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, stream};
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn assert_mat_eq(a: &Mat2, b: &Mat2, tol: f64) {
        let s = max_abs(a).max(max_abs(b)).max(f64::MIN_POSITIVE);
        assert!(max_abs(&sub(a, b)) <= tol * s, "{a:?} != {b:?} (rel tol {tol})");
    }

    fn eigvals(m: &Mat2) -> (f64, f64) {
        let (tr, det) = (m[0][0] + m[1][1], m[0][0] * m[1][1] - m[0][1] * m[1][0]);
        let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
        // The small eigenvalue from det / large: no cancellation.
        let large = tr / 2.0 + disc;
        (det / large, large)
    }

    #[test]
    fn autotraits() {
        fn has<T: Send + Sync>() {}
        has::<SensingModel>();
        has::<TargetModel>();
        has::<PacketDropKalman>();
    }

    #[test]
    fn default_is_the_papers() {
        let m = SensingModel::DEFAULT.validated().unwrap();
        assert_eq!((m.eta, m.eps, m.rho, m.r_s_m), (0.05, 0.01, 5.0, 5.0));
        assert_eq!(SensingModel::default(), m);
    }

    #[test]
    fn invalid_sensing_parameters_are_named() {
        let d = SensingModel::DEFAULT;
        for (m, name) in [
            (SensingModel { eta: 0.0, ..d }, "eta"),
            (SensingModel { eps: -1.0, ..d }, "eps"),
            (SensingModel { rho: f64::NAN, ..d }, "rho"),
            (SensingModel { r_s_m: -0.1, ..d }, "r_s"),
            (SensingModel { r_s_m: f64::INFINITY, ..d }, "r_s"),
        ] {
            match m.validated() {
                Err(CoreError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{m:?}: expected InvalidParameter({name}), got {other:?}"),
            }
        }
    }

    #[test]
    fn range_variance_is_smallest_at_the_sweet_spot() {
        let m = SensingModel::DEFAULT;
        assert_eq!(m.range_variance(5.0), 0.01);
        assert_relative_eq!(m.range_variance(7.0), 0.05 * 4.0 + 0.01, max_relative = 1e-15);
        assert_relative_eq!(m.range_variance(3.0), m.range_variance(7.0), max_relative = 1e-15);
    }

    #[test]
    fn noise_variance_g_lies_along_the_line_of_sight() {
        let m = SensingModel { eta: 0.1, eps: 0.02, rho: 3.0, r_s_m: 2.0 };
        let target = [1.0, -2.0];
        // Every quadrant, including angles where R(phi)^T L R(phi) would be wrong.
        for k in 0..16 {
            let phi = 0.1 + f64::from(k) * std::f64::consts::PI / 8.0;
            let r = 0.5 + f64::from(k);
            let robot = [target[0] + r * phi.cos(), target[1] + r * phi.sin()];
            let lam = m.noise_cov(robot, target);
            assert_eq!(lam[0][1], lam[1][0]);
            let g = m.range_variance(r);
            let u = [phi.cos(), phi.sin()];
            let w = [-phi.sin(), phi.cos()];
            let lu = mat_vec(&lam, u);
            let lw = mat_vec(&lam, w);
            for i in 0..2 {
                assert_relative_eq!(lu[i], g * u[i], epsilon = 1e-12 * g);
                assert_relative_eq!(lw[i], m.rho * g * w[i], epsilon = 1e-12 * g);
            }
            // T^T L T with T = R(phi)^T, written out.
            let t = [[phi.cos(), phi.sin()], [-phi.sin(), phi.cos()]];
            let expect = mat_mul(&mat_mul(&transpose(&t), &[[g, 0.0], [0.0, m.rho * g]]), &t);
            assert_mat_eq(&lam, &expect, 1e-13);
        }
    }

    #[test]
    fn zero_range_takes_phi_zero() {
        let m = SensingModel::DEFAULT;
        let lam = m.noise_cov([3.0, 4.0], [3.0, 4.0]);
        let g = m.range_variance(0.0);
        assert_eq!(g, 0.05 * 25.0 + 0.01);
        assert_eq!(lam, [[g, 0.0], [0.0, 5.0 * g]]);
    }

    #[test]
    fn info_is_the_inverse_and_its_trace_the_closed_form() {
        let m = SensingModel::DEFAULT;
        for (robot, target) in [([0.0, 0.0], [3.0, 1.0]), ([-7.0, 2.5], [1.0, 9.0]), ([1.0, 1.0], [1.0, 1.0])] {
            let lam = m.noise_cov(robot, target);
            let info = m.noise_info(robot, target);
            assert_mat_eq(&mat_mul(&lam, &info), &IDENTITY, 1e-13);
            assert_mat_eq(&info, &inv_sym_unchecked(&lam), 1e-12);
            let g = m.range_variance(crate::geometry::dist(robot, target));
            assert_relative_eq!(m.info_trace(robot, target), (1.0 + 1.0 / m.rho) / g, max_relative = 1e-15);
            assert_relative_eq!(m.info_trace(robot, target), info[0][0] + info[1][1], max_relative = 1e-13);
        }
    }

    #[test]
    fn checked_noise_cov_rejects_non_finite_and_overflow() {
        let m = SensingModel::DEFAULT;
        assert!(
            matches!(m.checked_noise_cov([f64::NAN, 0.0], [0.0, 0.0]), Err(CoreError::InvalidParameter { name, .. }) if name == "robot")
        );
        assert!(
            matches!(m.checked_noise_cov([0.0, 0.0], [f64::INFINITY, 0.0]), Err(CoreError::InvalidParameter { name, .. }) if name == "target")
        );
        assert!(m.checked_noise_cov([0.0, 0.0], [1e200, 0.0]).is_err());
        assert_eq!(m.checked_noise_cov([1.0, 2.0], [3.0, 5.0]).unwrap(), m.noise_cov([1.0, 2.0], [3.0, 5.0]));
    }

    fn example_kf() -> PacketDropKalman {
        let a = [[1.0, 0.1], [-0.05, 0.95]];
        let theta = [[0.2, 0.05], [0.05, 0.1]];
        PacketDropKalman::new(a, theta, [1.0, 2.0], [[4.0, 1.0], [1.0, 3.0]]).unwrap()
    }

    #[test]
    fn dropped_packet_is_a_pure_prediction() {
        let mut kf = example_kf();
        let (x_pred, p_pred) = kf.predict();
        let lam = SensingModel::DEFAULT.noise_cov([0.0, 0.0], [1.0, 2.0]);
        let (x, p) = kf.step([100.0, -50.0], lam, false).unwrap();
        assert_eq!(x, x_pred);
        assert_eq!(p, p_pred);
        assert_eq!(x, [1.0 * 1.0 + 0.1 * 2.0, -0.05 + 0.95 * 2.0]);
    }

    #[test]
    fn received_update_matches_the_textbook_form() {
        let mut kf = example_kf();
        let (x_pred, p_pred) = kf.predict();
        let lam = [[0.5, -0.1], [-0.1, 0.8]];
        let z = [1.7, 1.2];
        let (x, p) = kf.step(z, lam, true).unwrap();
        // Eq. 15 as written: K = P^- (P^- + Lambda)^-1, P = P^- - K P^-.
        let k = mat_mul(&p_pred, &inv_sym_unchecked(&add(&p_pred, &lam)));
        let x_ref = add_v(x_pred, mat_vec(&k, [z[0] - x_pred[0], z[1] - x_pred[1]]));
        let p_ref = sub(&p_pred, &mat_mul(&k, &p_pred));
        assert_relative_eq!(x[0], x_ref[0], max_relative = 1e-14);
        assert_relative_eq!(x[1], x_ref[1], max_relative = 1e-14);
        assert_mat_eq(&p, &p_ref, 1e-13);
        assert_eq!(p[0][1], p[1][0]);
        assert_mat_eq(&mat_mul(&kf.information(), &kf.p()), &IDENTITY, 1e-13);
        assert_relative_eq!(kf.trace_p(), p[0][0] + p[1][1]);
    }

    #[test]
    fn expected_information_is_eq_17_and_18() {
        let kf = example_kf();
        let lam = SensingModel::DEFAULT.noise_cov([4.0, 0.0], [1.0, 2.0]);
        let (_, p_pred) = kf.predict();
        for p in [0.0, 0.3, 1.0] {
            let e_i = expected_innovation(lam, p).unwrap();
            assert_mat_eq(&e_i, &scale(&SensingModel::DEFAULT.noise_info([4.0, 0.0], [1.0, 2.0]), p), 1e-12);
            let e_j = kf.expected_information(lam, p).unwrap();
            assert_mat_eq(&e_j, &add(&inv_sym_unchecked(&p_pred), &e_i), 1e-12);
        }
        // p = 1 is the information after a received update.
        let mut kf2 = kf.clone();
        kf2.step([0.0, 0.0], lam, true).unwrap();
        assert_mat_eq(&kf.expected_information(lam, 1.0).unwrap(), &kf2.information(), 1e-12);
        assert!(expected_innovation(lam, 1.5).is_err());
        assert!(expected_innovation(lam, -0.01).is_err());
        assert!(expected_innovation(lam, f64::NAN).is_err());
    }

    #[test]
    fn bad_covariances_are_named() {
        let a = IDENTITY;
        let good = [[1.0, 0.0], [0.0, 1.0]];
        let not_pd = [[1.0, 2.0], [2.0, 1.0]];
        let asym = [[1.0, 0.5], [0.0, 1.0]];
        let nan = [[f64::NAN, 0.0], [0.0, 1.0]];
        let name_of = |r: Result<PacketDropKalman>| match r {
            Err(CoreError::NotPositiveDefinite { name, .. } | CoreError::InvalidParameter { name, .. }) => name,
            other => panic!("expected an error, got {other:?}"),
        };
        assert_eq!(name_of(PacketDropKalman::new(a, not_pd, [0.0; 2], good)), "process_cov");
        assert_eq!(name_of(PacketDropKalman::new(a, [[0.0; 2]; 2], [0.0; 2], good)), "process_cov");
        assert_eq!(name_of(PacketDropKalman::new(a, good, [0.0; 2], asym)), "P0");
        assert_eq!(name_of(PacketDropKalman::new(a, good, [0.0; 2], nan)), "P0");
        assert_eq!(name_of(PacketDropKalman::new(a, good, [f64::NAN, 0.0], good)), "x0");
        assert_eq!(name_of(PacketDropKalman::new(nan, good, [0.0; 2], good)), "A");
        let mut kf = PacketDropKalman::new(a, good, [0.0; 2], good).unwrap();
        let before = kf.clone();
        assert!(
            matches!(kf.step([0.0; 2], not_pd, true), Err(CoreError::NotPositiveDefinite { name, .. }) if name == "meas_cov")
        );
        assert!(matches!(kf.step([0.0; 2], not_pd, false), Err(CoreError::NotPositiveDefinite { .. })));
        assert!(
            matches!(kf.step([f64::NAN, 0.0], good, true), Err(CoreError::InvalidParameter { name, .. }) if name == "z")
        );
        assert_eq!(kf, before);
        // Rounding-level asymmetry is accepted and removed.
        let nearly = [[2.0, 0.3 + 1e-15], [0.3, 1.0]];
        let kf = PacketDropKalman::new(a, good, [0.0; 2], nearly).unwrap();
        assert_eq!(kf.p()[0][1], kf.p()[1][0]);
    }

    #[test]
    fn divergence_is_reported_not_propagated() {
        let mut kf = PacketDropKalman::new([[3.0, 0.0], [0.0, 3.0]], IDENTITY, [1.0, 1.0], IDENTITY).unwrap();
        let lam = IDENTITY;
        let mut last = kf.clone();
        let err = loop {
            match kf.step([0.0, 0.0], lam, false) {
                Ok(_) => last = kf.clone(),
                Err(e) => break e,
            }
        };
        assert!(matches!(err, CoreError::InvalidState(_)));
        assert_eq!(kf, last);
        assert!(kf.trace_p().is_finite());
    }

    #[test]
    fn from_state_round_trips_and_checks_information() {
        let mut kf = example_kf();
        kf.step([1.0, 1.0], [[0.3, 0.0], [0.0, 0.4]], true).unwrap();
        let back = PacketDropKalman::from_state(kf.a(), kf.process_cov(), kf.x(), kf.p(), kf.information()).unwrap();
        assert_eq!(back, kf);
        let bad = PacketDropKalman::from_state(kf.a(), kf.process_cov(), kf.x(), kf.p(), scale(&IDENTITY, -1.0));
        assert!(matches!(bad, Err(CoreError::NotPositiveDefinite { name, .. }) if name == "information"));
    }

    #[test]
    fn target_model_samples_have_covariance_theta() {
        let theta = [[0.5, 0.2], [0.2, 0.3]];
        let model = TargetModel::new([[0.9, 0.0], [0.0, 0.9]], theta).unwrap();
        let mut rng = stream(11, Stream::Target);
        let n = 200_000;
        let mut s = [[0.0; 2]; 2];
        let mut mean = [0.0; 2];
        for _ in 0..n {
            let x = model.step([10.0, -10.0], &mut rng);
            let e = [x[0] - 9.0, x[1] + 9.0];
            for i in 0..2 {
                mean[i] += e[i] / f64::from(n);
                for j in 0..2 {
                    s[i][j] += e[i] * e[j] / f64::from(n);
                }
            }
        }
        for i in 0..2 {
            // SE of a mean: sqrt(Theta_ii / n); of a second moment: sqrt((T_ii T_jj + T_ij^2) / n).
            assert!(mean[i].abs() < 5.0 * (theta[i][i] / f64::from(n)).sqrt(), "mean {mean:?}");
            for j in 0..2 {
                let se = ((theta[i][i] * theta[j][j] + theta[i][j] * theta[i][j]) / f64::from(n)).sqrt();
                assert!((s[i][j] - theta[i][j]).abs() < 5.0 * se, "cov {s:?} vs {theta:?}");
            }
        }
        // Deterministic target (Theta = 0) is allowed for the simulator.
        let still = TargetModel::new(IDENTITY, [[0.0; 2]; 2]).unwrap();
        assert_eq!(still.step([1.0, 2.0], &mut rng), [1.0, 2.0]);
        assert!(TargetModel::new(IDENTITY, [[1.0, 2.0], [2.0, 1.0]]).is_err());
    }

    #[test]
    fn observations_have_covariance_lambda() {
        let lam = SensingModel::DEFAULT.noise_cov([3.0, 8.0], [0.0, 0.0]);
        let mut rng = stream(5, Stream::Sensing);
        let n = 200_000;
        let mut s = [[0.0; 2]; 2];
        for _ in 0..n {
            let z = sample_observation([1.0, 1.0], lam, &mut rng).unwrap();
            let e = [z[0] - 1.0, z[1] - 1.0];
            for i in 0..2 {
                for j in 0..2 {
                    s[i][j] += e[i] * e[j] / f64::from(n);
                }
            }
        }
        for i in 0..2 {
            for j in 0..2 {
                let se = ((lam[i][i] * lam[j][j] + lam[i][j] * lam[i][j]) / f64::from(n)).sqrt();
                assert!((s[i][j] - lam[i][j]).abs() < 5.0 * se, "cov {s:?} vs {lam:?}");
            }
        }
        assert!(sample_observation([0.0; 2], [[-1.0, 0.0], [0.0, 1.0]], &mut rng).is_err());
    }

    /// Monte-Carlo calibration: with the true model, the normalised estimation error
    /// e^T P^-1 e is chi^2(2) (mean 2, variance 4) at every step, drops or not.
    #[test]
    fn filter_is_calibrated() {
        let a = [[0.98, 0.1], [-0.1, 0.98]];
        let theta = [[0.3, 0.1], [0.1, 0.2]];
        let model = TargetModel::new(a, theta).unwrap();
        let sensing = SensingModel::DEFAULT;
        let mut rng = stream(3, Stream::Target);
        let runs = 4000;
        let mut nees_sum = 0.0;
        for _ in 0..runs {
            let p0 = [[2.0, 0.0], [0.0, 2.0]];
            let x0 = [0.0, 0.0];
            let mut kf = PacketDropKalman::new(a, theta, x0, p0).unwrap();
            let mut x = add_v(x0, gaussian(&cholesky_psd(&p0), &mut rng));
            let robot = [4.0, 3.0];
            for _ in 0..25 {
                x = model.step(x, &mut rng);
                let lam = sensing.noise_cov(robot, x);
                let z = sample_observation(x, lam, &mut rng).unwrap();
                let received = rng.random::<f64>() < 0.6;
                kf.step(z, lam, received).unwrap();
            }
            let e = [x[0] - kf.x()[0], x[1] - kf.x()[1]];
            let je = mat_vec(&kf.information(), e);
            nees_sum += e[0] * je[0] + e[1] * je[1];
        }
        let mean = nees_sum / f64::from(runs);
        let se = 2.0 / f64::from(runs).sqrt();
        assert!((mean - 2.0).abs() < 4.0 * se, "mean NEES {mean}, expected 2 +- {se}");
    }

    fn spd_strategy(lo: f64, hi: f64) -> impl Strategy<Value = Mat2> {
        (lo..hi, lo..hi, -0.95f64..0.95).prop_map(|(s0, s1, c)| {
            let o = c * (s0 * s1).sqrt();
            [[s0, o], [o, s1]]
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        #[test]
        fn covariance_stays_spd_and_information_its_inverse(
            a in prop::array::uniform4(-1.1f64..1.1),
            theta in spd_strategy(1e-3, 2.0),
            p0 in spd_strategy(1e-2, 50.0),
            steps in prop::collection::vec(
                ((-30.0f64..30.0, -30.0f64..30.0), (-30.0f64..30.0, -30.0f64..30.0), any::<bool>()), 1..60),
            rho in 0.2f64..10.0,
        ) {
            let a = [[a[0], a[1]], [a[2], a[3]]];
            let sensing = SensingModel { rho, ..SensingModel::DEFAULT };
            let mut kf = PacketDropKalman::new(a, theta, [0.0, 0.0], p0).unwrap();
            let mut max_cond: f64 = 1.0;
            for ((qx, qy), (zx, zy), received) in steps {
                let lam = sensing.noise_cov([qx, qy], kf.x());
                let before = kf.clone();
                let Ok((_, p)) = kf.step([zx, zy], lam, received) else {
                    // Divergence (unstable A, drops) is reported and leaves the filter as it was.
                    prop_assert_eq!(&kf, &before);
                    // Only once the new P (textbook form) is numerically singular.
                    let (_, p_pred) = before.predict();
                    let p_new = if received {
                        let k = mat_mul(&p_pred, &inv_sym_unchecked(&add(&p_pred, &lam)));
                        sub(&p_pred, &mat_mul(&k, &p_pred))
                    } else {
                        p_pred
                    };
                    let (l0, l1) = eigvals(&p_new);
                    prop_assert!(!(l0 > 0.0) || l1 / l0 > 1e11, "reported divergence at cond(P) = {}", l1 / l0);
                    break;
                };
                prop_assert_eq!(p[0][1], p[1][0]);
                let j = kf.information();
                prop_assert_eq!(j[0][1], j[1][0]);
                let (l0, l1) = eigvals(&p);
                prop_assert!(p[0][0] > 0.0 && l0 > 0.0, "P not PD: {:?}", p);
                // J (Eq. 16) and P (Eq. 15) are separate recursions; an unstable A with drops
                // makes P ill-conditioned, and inverting it is accurate to cond(P) eps only;
                // an error made at the worst-conditioned step persists in J afterwards.
                max_cond = max_cond.max(l1 / l0);
                let err = max_abs(&sub(&mat_mul(&j, &p), &IDENTITY));
                prop_assert!(err < 1e-11 * max_cond, "J P - I = {} (P {:?}, J {:?})", err, p, j);
            }
        }

        /// The information-form fusion of `step_many` against an independent oracle: the
        /// prediction, then one textbook Kalman update (K = P (P + Lambda)^-1, P = (I - K) P)
        /// per received observation in turn, which gives the same posterior.
        #[test]
        fn fusing_observations_equals_sequential_updates(
            a in prop::array::uniform4(-1.1f64..1.1),
            theta in spd_strategy(1e-2, 2.0),
            p0 in spd_strategy(1e-1, 10.0),
            obs in prop::collection::vec(
                (spd_strategy(1e-2, 5.0), (-10.0f64..10.0, -10.0f64..10.0), any::<bool>()), 0..8),
        ) {
            let a = [[a[0], a[1]], [a[2], a[3]]];
            let mut kf = PacketDropKalman::new(a, theta, [1.0, -2.0], p0).unwrap();
            let (mut x, mut p) = kf.predict();
            let j_pred = kf.predicted_information();
            let mut j_sum = j_pred;
            for (lam, (zx, zy), received) in &obs {
                if *received {
                    let k = mat_mul(&p, &inv_sym_unchecked(&add(&p, lam)));
                    let inn = [zx - x[0], zy - x[1]];
                    x = add_v(x, mat_vec(&k, inn));
                    p = sym(&sub(&p, &mat_mul(&k, &p)));
                    j_sum = add(&j_sum, &inv_sym_unchecked(lam));
                }
            }
            let many: Vec<(Point, Mat2, bool)> = obs.iter().map(|(l, (zx, zy), r)| ([*zx, *zy], *l, *r)).collect();
            let (xf, pf) = kf.step_many(&many).unwrap();
            let scale = max_abs(&p);
            for r in 0..2 {
                prop_assert!((xf[r] - x[r]).abs() <= 1e-9 * (1.0 + x[r].abs()), "x {:?} vs {:?}", xf, x);
                for c in 0..2 {
                    prop_assert!((pf[r][c] - p[r][c]).abs() <= 1e-9 * scale, "P {:?} vs {:?}", pf, p);
                    let jf = kf.information();
                    prop_assert!((jf[r][c] - j_sum[r][c]).abs() <= 1e-12 * max_abs(&j_sum), "J {:?} vs {:?}", jf, j_sum);
                }
            }
            // One observation is `step` bit for bit; none is the prediction.
            let mut one = PacketDropKalman::new(a, theta, [1.0, -2.0], p0).unwrap();
            let mut two = one.clone();
            if let Some(&(z, l, r)) = many.first() {
                prop_assert_eq!(one.step(z, l, r).unwrap(), two.step_many(&[(z, l, r)]).unwrap());
                prop_assert_eq!(&one, &two);
            }
            let pred = one.predict();
            prop_assert_eq!(one.step_many(&[]).unwrap(), pred);
        }

        #[test]
        fn noise_cov_has_eigenpairs_g_along_and_rho_g_across(
            robot in prop::array::uniform2(-50.0f64..50.0),
            target in prop::array::uniform2(-50.0f64..50.0),
            eta in 1e-3f64..1.0, eps in 1e-3f64..1.0, rho in 0.1f64..10.0, r_s in 0.0f64..20.0,
        ) {
            let m = SensingModel { eta, eps, rho, r_s_m: r_s }.validated().unwrap();
            let lam = m.noise_cov(robot, target);
            let r = crate::geometry::dist(robot, target);
            prop_assume!(r > 1e-9);
            let g = m.range_variance(r);
            let u = [(robot[0] - target[0]) / r, (robot[1] - target[1]) / r];
            let lu = mat_vec(&lam, u);
            let lw = mat_vec(&lam, [-u[1], u[0]]);
            let tol = 1e-12 * g * rho.max(1.0);
            prop_assert!((lu[0] - g * u[0]).abs() < tol && (lu[1] - g * u[1]).abs() < tol);
            prop_assert!((lw[0] + rho * g * u[1]).abs() < tol && (lw[1] - rho * g * u[0]).abs() < tol);
        }
    }
}
