//! Parameter estimation (Sec. II-B, Eq. 3-6).
//!
//! INTERFACE ONLY (the estimation work replaces every `todo!`); the signatures are the
//! contract other modules code against.

use crate::error::Result;
use crate::geometry::Point;

/// Path-loss parameters and shadowing variance from one fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathLossFit {
    /// theta = [K_dB, n_pl].
    pub theta: [f64; 2],
    /// alpha [dB^2].
    pub alpha_db2: f64,
}

/// ML/GLS theta and alpha given beta (Eq. 4); `noise_var_db2` adds a nugget to R.
pub fn gls(
    points: &[Point],
    y_db: &[f64],
    base_station: Point,
    beta_m: f64,
    noise_var_db2: f64,
) -> Result<PathLossFit> {
    let _ = (points, y_db, base_station, beta_m, noise_var_db2);
    todo!("estimation")
}

/// The default beta estimator (profile likelihood over beta) [m].
pub fn estimate_beta_ml(points: &[Point], y_db: &[f64], base_station: Point, noise_var_db2: f64) -> Result<f64> {
    let _ = (points, y_db, base_station, noise_var_db2);
    todo!("estimation")
}
