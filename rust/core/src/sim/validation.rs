//! Validation helpers of a [`Scenario`]: memory budgets (refuse a scenario that would not fit
//! before allocating it), the growth bound of the target's state over an episode (Eq. 15-16 stay
//! finite), covariance checks, and the edit distance behind "did you mean" messages.
use super::scenario::Scenario;
use crate::error::{CoreError, Result};
use crate::geometry::Workspace;

/// The most memory one structure of an environment may need: 4 GiB. [`Scenario::validated`]
/// refuses a scenario whose truth grid (`resolution` / `truth_snr_db`), belief state or Cholesky
/// factor (`max_episode_steps`: the predictor reserves room for the prior measurements plus one
/// per step at reset) would be larger, with an error that says how much it would need.
pub const MAX_STRUCTURE_BYTES: u64 = 4 << 30;

/// The most memory a batch of environments ([`Scenario::check_batch_memory`]) may need: 16 GiB.
pub const MAX_BATCH_BYTES: u64 = 16 << 30;

/// Largest range of the target (and of the workspace) [m] a scenario may reach within an
/// episode (see [`Scenario::validated`]): Lambda, P and the observation stay finite below it.
pub const MAX_TARGET_RANGE_M: f64 = 1e50;

/// Largest beta, in truth cells (1e4): neighbouring measurements have a correlation of at most
/// e^(-1e-4), so that the predictor's pivots (about 2 d / beta relative) stay far above rounding.
pub const MAX_BETA_CELLS: f64 = 1e4;

/// Largest condition number of the target filter's P(t|t) a scenario may reach within an episode
/// (with every packet dropped): the filter needs P numerically positive definite (pivot 1e-12).
pub const MAX_FILTER_COND: f64 = 1e10;

/// Upper estimate of the bytes per truth cell: the channel map's four components, the path
/// loss, the free and measured masks, and the circulant embedding (about 4 N complex values
/// while a field is drawn, and its N-sized spectrum).
const TRUTH_BYTES_PER_CELL: f64 = 160.0;

/// `37.2 GiB`, `512.0 MiB`, `12 B`.
fn format_bytes(b: f64) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} B")
    } else if v < 1e6 {
        format!("{v:.1} {}", UNITS[u])
    } else {
        format!("{v:.3e} {}", UNITS[u])
    }
}

impl Scenario {
    /// The number of truth cells N (from `x`, `y`, `resolution` or the user's map) and the key
    /// that sets it, computed in f64 from the raw fields (no overflow; unvalidated input gives
    /// any number, NaN included).
    fn truth_cells_estimate(&self) -> (f64, &'static str) {
        if let Some(t) = &self.truth {
            ((t.nx as f64) * (t.ny as f64), "truth_snr_db")
        } else {
            let n = |(lo, hi): (f64, f64)| ((hi - lo) / self.resolution_m).round().max(1.0);
            (n(self.x_m) * n(self.y_m), "resolution")
        }
    }

    /// The most measurements of an episode: the prior ones plus one per step.
    fn k_max_estimate(&self) -> f64 {
        (self.prior_fraction * self.truth_cells_estimate().0).round().max(0.0) + self.max_episode_steps as f64
    }

    /// The memory [bytes] of the largest structures of one environment of this scenario, as
    /// `(key to blame, what, bytes, how)`; [`Scenario::check_memory`] compares each with
    /// [`MAX_STRUCTURE_BYTES`]. Non-finite sizes (unvalidated nonsense) are left out.
    pub fn memory_needs(&self) -> Vec<(&'static str, &'static str, f64, String)> {
        let (n, key) = self.truth_cells_estimate();
        let (h, w) = self.map_shape;
        let m = (h as f64) * (w as f64);
        let m_pad = (m / 16.0).ceil() * 16.0; // the belief rows are stored in blocks of 16 cells
        let k = self.k_max_estimate();
        let steps = self.max_episode_steps as f64;
        // Blame the larger part of k_max.
        let k_key = if k - steps > steps { "prior_fraction" } else { "max_episode_steps" };
        let kdesc = format!("k_max = {k:.0}: {:.0} prior measurements + max_episode_steps {steps:.0}", k - steps);
        [
            (key, "the truth grid", n * TRUTH_BYTES_PER_CELL, format!("N x 160 B, N = {n:.0} cells")),
            (k_key, "the belief state", k * m_pad * 8.0, format!("k_max x M x 8 B, {kdesc}, M = {m:.0}")),
            (k_key, "the Cholesky factor", k * (k + 1.0) * 4.0, format!("k_max^2 / 2 x 8 B, {kdesc}")),
        ]
        .into_iter()
        .filter(|x| x.2.is_finite())
        .collect()
    }

    /// Errors (naming the key, with the size) if one structure would need more than
    /// [`MAX_STRUCTURE_BYTES`]: refused up front instead of an out-of-memory kill mid-reset.
    pub fn check_memory(&self) -> Result<()> {
        for (key, what, bytes, how) in self.memory_needs() {
            if bytes > MAX_STRUCTURE_BYTES as f64 {
                return Err(CoreError::invalid(
                    key,
                    format!(
                        "needs {} for {what} ({how}); the limit is {} per structure",
                        format_bytes(bytes),
                        format_bytes(MAX_STRUCTURE_BYTES as f64)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Errors (naming `num_envs`) if `num_envs` environments of this scenario would need more
    /// than [`MAX_BATCH_BYTES`] together (the sum of [`Scenario::memory_needs`] per env).
    pub fn check_batch_memory(&self, num_envs: usize) -> Result<()> {
        let per_env: f64 = self.memory_needs().iter().map(|n| n.2).sum();
        let total = per_env * num_envs as f64;
        if !(total <= MAX_BATCH_BYTES as f64) {
            return Err(CoreError::invalid(
                "num_envs",
                format!(
                    "{num_envs} environments need {} ({} each); the limit is {}",
                    format_bytes(total),
                    format_bytes(per_env),
                    format_bytes(MAX_BATCH_BYTES as f64)
                ),
            ));
        }
        Ok(())
    }

    /// Errors unless the target stays representable for `max_episode_steps` steps: a bound of
    /// its range, `max(1, ||A||_2)^T (|x0| + 10 sqrt(tr P0) + 10 T sqrt(tr Theta))` (a 10-sigma
    /// bound of every draw), and the workspace extent must stay below [`MAX_TARGET_RANGE_M`],
    /// so that the state, P(t|t) and Lambda(q, x) are finite (an unstable A with a long episode,
    /// or an absurd noise, is refused here instead of a NaN observation mid-episode).
    pub(super) fn check_target_growth(&self, ws: &Workspace) -> Result<()> {
        let t = self.max_episode_steps as f64;
        // The spectral norm ||A||_2: sqrt of the largest eigenvalue of A^T A (1 for a rotation),
        // of A scaled to max |a_ij| = 1 so that no square overflows (1e300 entries once passed
        // as a NaN norm).
        let scale = self.target_a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let a = self.target_a.map(|v| if scale > 0.0 { v / scale } else { 0.0 });
        let (p, q, r) = (a[0] * a[0] + a[2] * a[2], a[0] * a[1] + a[2] * a[3], a[1] * a[1] + a[3] * a[3]);
        let norm_a = scale * (0.5 * (p + r) + (0.25 * (p - r) * (p - r) + q * q).sqrt()).sqrt();
        let x0 = self.target_x0[0].abs().max(self.target_x0[1].abs());
        let p0 = 10.0 * (self.target_p0[0] + self.target_p0[3]).max(0.0).sqrt();
        let theta = 10.0 * t * (self.process_cov[0] + self.process_cov[3]).max(0.0).sqrt();
        let (x_lo, x_hi) = ws.x_bounds();
        let (y_lo, y_hi) = ws.y_bounds();
        let extent = [x_lo, x_hi, y_lo, y_hi].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let log10_range = t * norm_a.max(1.0).log10() + (x0 + p0 + theta + extent).max(1.0).log10();
        // The filter's P(t|t) with every packet dropped grows like ||A||^(2t) (tr P0 + t tr Theta)
        // while staying >= lambda_min(Theta): its condition number must stay far below the
        // 1e12 at which it is no longer numerically positive definite (the filter errors).
        let th = self.process_cov;
        let lam_min = 0.5 * (th[0] + th[3]) - (0.25 * (th[0] - th[3]) * (th[0] - th[3]) + th[1] * th[1]).sqrt();
        let log10_cond = 2.0 * t * norm_a.max(1.0).log10()
            + ((self.target_p0[0] + self.target_p0[3]).max(0.0) + t * (th[0] + th[3])).max(f64::MIN_POSITIVE).log10()
            - lam_min.max(f64::MIN_POSITIVE).log10();
        if norm_a.is_finite() && log10_range <= MAX_TARGET_RANGE_M.log10() && log10_cond <= MAX_FILTER_COND.log10() {
            return Ok(());
        }
        if norm_a.is_finite() && log10_range <= MAX_TARGET_RANGE_M.log10() {
            let key = if norm_a > 1.0 && t * norm_a.log10() > 1.0 { "target_a" } else { "process_cov" };
            return Err(CoreError::invalid(
                key,
                format!(
                    "the filter's covariance could reach a condition number of 1e{log10_cond:.0} within \
                     max_episode_steps = {} steps with every packet dropped (||A||_2 = {norm_a}, P0, Theta); it must \
                     stay below {MAX_FILTER_COND:e}: use a stable A (||A|| <= 1), fewer steps or a larger Theta",
                    self.max_episode_steps
                ),
            ));
        }
        let key = if norm_a > 1.0 && t * norm_a.log10() > 1.0 {
            "target_a"
        } else if theta >= p0.max(x0) {
            "process_cov"
        } else if p0 >= x0 {
            "target_p0"
        } else {
            "target_x0"
        };
        Err(CoreError::invalid(
            key,
            format!(
                "the target could reach 1e{log10_range:.0} m within max_episode_steps = {} steps (||A||_2 = {norm_a}, \
                 x0, P0, Theta); the state must stay below {MAX_TARGET_RANGE_M:e} m: use a stable A (||A|| <= 1) or \
                 fewer steps",
                self.max_episode_steps
            ),
        ))
    }
}

/// The error of an unknown override key: names the nearest valid key ("did you mean ...?") when
/// one is within edit distance 3 (and less than the key's length), else points to
/// `Scenario.keys()`.
pub(crate) fn unknown_key(key: &str, valid: &[&str]) -> CoreError {
    let best = valid.iter().map(|k| (edit_distance(key, k), *k)).min_by_key(|(d, _)| *d);
    let hint = match best {
        Some((d, k)) if d <= 3 && d < key.chars().count() => format!("did you mean {k:?}?"),
        _ => "see Scenario.keys() for the valid keys".to_owned(),
    };
    CoreError::invalid(key, format!("unknown scenario key {key:?}; {hint}"))
}

/// Levenshtein distance (insertions, deletions, substitutions; an adjacent transposition counts
/// as one edit), case-insensitive, O(|a| |b|).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    // Three rows of the optimal-string-alignment table: i - 2, i - 1, i.
    let mut prev2: Vec<usize> = vec![0; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut d = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d = d.min(prev2[j - 2] + 1);
            }
            cur[j] = d;
        }
        std::mem::swap(&mut prev2, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// Checks a row-major 2x2 matrix is finite, symmetric and positive semi-definite (definite if `strict`).
/// Theta must be definite: the information form (Eq. 16) needs an invertible P(t+1|t).
pub(super) fn check_sym_psd(name: &str, m: [f64; 4], strict: bool) -> Result<()> {
    crate::error::check_all_finite(name, &m)?;
    let [a, b, c, d] = m;
    if (b - c).abs() > 1e-12 * (a.abs() + d.abs()).max(1.0) {
        return Err(CoreError::invalid(name, format!("must be symmetric, got {m:?}")));
    }
    let det = a * d - b * c;
    let ok = if strict { a > 0.0 && det > 0.0 } else { a >= 0.0 && d >= 0.0 && det >= -1e-15 * (a * d).abs() };
    if ok {
        Ok(())
    } else {
        let what = if strict { "positive definite" } else { "positive semi-definite" };
        Err(CoreError::invalid(name, format!("must be {what}, got {m:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Value;
    use crate::sim::value::float_list;

    #[test]
    fn edit_distance_is_levenshtein_with_transpositions() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("abc", ""), 3);
        assert_eq!(edit_distance("", "ab"), 2);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("alhpa", "alpha"), 1);
        assert_eq!(edit_distance("ALPHA", "alpha"), 0);
        assert_eq!(edit_distance("beta", "betas"), 1);
        for k in Scenario::KEYS {
            assert_eq!(edit_distance(k, k), 0);
        }
    }

    #[test]
    fn memory_hungry_scenarios_are_refused_up_front_with_the_size() {
        let err = |over: Vec<(&str, Value)>| {
            Scenario::preset("paper_tracking").unwrap().with_overrides(over).unwrap_err().to_string()
        };
        // 10^7 steps x (32 x 32) cells x 8 B = 76 GiB of belief rows.
        let msg = err(vec![("max_episode_steps", Value::Int(10_000_000))]);
        assert!(msg.contains("max_episode_steps") && msg.contains("GiB") && msg.contains("belief state"), "{msg}");
        assert!(msg.contains("limit is 4.0 GiB"), "{msg}");
        // A 50 km workspace at 1 cm: 2.5e13 cells.
        let msg = err(vec![("x", float_list(&[0.0, 50_000.0])), ("resolution", Value::Float(0.01))]);
        assert!(msg.starts_with("invalid resolution: needs") && msg.contains("truth grid"), "{msg}");
        // Too many prior measurements: their factor is the problem.
        let msg = err(vec![("resolution", Value::Float(0.05)), ("prior_fraction", Value::Float(0.5))]);
        assert!(msg.starts_with("invalid prior_fraction: needs") && msg.contains("Cholesky"), "{msg}");
        // The largest episode length that fits: fine.
        Scenario::preset("paper_tracking")
            .unwrap()
            .with_overrides([("max_episode_steps", Value::Int(30_000))])
            .unwrap();
        // A batch: 16 GiB in all.
        let s = Scenario::preset("paper_tracking").unwrap().with_overrides([("max_episode_steps", Value::Int(20_000))]);
        let s = s.unwrap();
        s.check_batch_memory(4).unwrap();
        let msg = s.check_batch_memory(64).unwrap_err().to_string();
        assert!(msg.contains("num_envs") && msg.contains("GiB"), "{msg}");
        assert_eq!(format_bytes(512.0), "512 B");
        assert_eq!(format_bytes(1.5 * 1024.0 * 1024.0), "1.5 MiB");
    }

    #[test]
    fn an_unstable_target_is_refused_when_it_would_overflow_within_an_episode() {
        let with = |a: f64, steps: i64| {
            Scenario::preset("paper_tracking")
                .unwrap()
                .with_overrides([("target_a", float_list(&[a, 0.0, 0.0, a])), ("max_episode_steps", Value::Int(steps))])
        };
        with(1.0, 30_000).unwrap(); // a random walk: fine for any length
        with(1.01, 200).unwrap(); // 1.01^200 = 7.3: fine
        let e = with(2.0, 1000).unwrap_err().to_string();
        assert!(e.starts_with("invalid target_a:") && e.contains("1e304 m"), "{e}");
        // Huge noise is named too.
        let e = Scenario::preset("paper_tracking")
            .unwrap()
            .with_overrides([("process_cov", float_list(&[1e200, 0.0, 0.0, 1e200]))])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("invalid process_cov:"), "{e}");
    }
}
