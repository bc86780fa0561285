//! Channel model and simulator (Sec. II-A, Eq. 1-2; the Rician example of Sec. III-A).
//!
//! Notation: theta = [K_dB, n_pl] -> `k_db` [dB], `n_pl` [-]; alpha -> `alpha_db2` [dB^2],
//! the shadowing variance; beta -> `beta_m` [m], the decorrelation distance; q_b -> base
//! station [m]. The received SNR in dB is (Eq. 1)
//! `Y_dB(q) = K_dB - 10 n_pl log10(||q - q_b||) + xi(q) + omega(q)`
//! with xi zero-mean Gaussian, `E{xi(q1) xi(q2)} = alpha e^{-||q1 - q2|| / beta}` (Eq. 2), and
//! omega the multipath term in dB with its mean removed.

use crate::error::{CoreError, Result, check_finite, check_positive};
use crate::geometry::{Point, dist};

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
    pub const DEFAULT: Self =
        Self { k_db: -12.89, n_pl: 3.0, alpha_db2: 4.0, beta_m: 10.0, fading: Fading::Rician { k: 5.0 } };

    /// Checks every field; constructors call this so invalid parameters never reach an algorithm.
    pub fn validated(self) -> Result<Self> {
        check_finite("k_db", self.k_db)?;
        check_finite("n_pl", self.n_pl)?;
        check_positive("alpha", self.alpha_db2)?;
        check_positive("beta", self.beta_m)?;
        self.fading.validated()?;
        Ok(self)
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

/// Normalised shadowing correlation R'(d) = e^{-d / beta} (Eq. 2 divided by alpha).
#[inline]
pub fn correlation(d_m: f64, beta_m: f64) -> f64 {
    (-d_m / beta_m).exp()
}

// ---- simulator (ground truth): path loss + shadowing (circulant embedding) + multipath ----
