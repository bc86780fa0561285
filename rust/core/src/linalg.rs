//! A growable Cholesky factor: the engine of every incremental update (ARCHITECTURE.md sec. 4).
//!
//! `R = L L^T` with `L` lower triangular, stored as packed rows (row `i` holds `i + 1`
//! entries). Appending one row/column to `R` appends one row to `L` in O(k^2) (one forward
//! substitution), which is what makes adding a measurement incremental instead of a re-solve.

use crate::error::{CoreError, Result};

/// Relative pivot floor: a new pivot `d^2 <= PIVOT_FLOOR * diag` means the new row is
/// (numerically) a linear combination of the old ones.
pub const PIVOT_FLOOR: f64 = 1e-12;

/// Lower-triangular Cholesky factor, grown one row at a time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cholesky {
    n: usize,
    /// Packed rows: row `i` starts at `i (i + 1) / 2`.
    data: Vec<f64>,
}

impl Cholesky {
    /// An empty (0 x 0) factor.
    pub fn new() -> Self {
        Self::default()
    }

    /// Dimension k.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the factor is 0 x 0.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Row `i` of `L` (its `i + 1` entries, the last one the pivot).
    #[inline]
    pub fn row(&self, i: usize) -> &[f64] {
        let s = i * (i + 1) / 2;
        &self.data[s..=s + i]
    }

    /// Appends the row/column (`cross` = R[new, 0..k], `diag` = R[new, new]) and returns the
    /// new row of `L`. Fails, leaving the factor unchanged, if the extended matrix is not
    /// numerically positive definite (`d^2 <= PIVOT_FLOOR * diag`).
    pub fn push(&mut self, cross: &[f64], diag: f64) -> Result<&[f64]> {
        assert_eq!(cross.len(), self.n, "Cholesky::push: cross has the wrong length");
        let mut l = cross.to_vec();
        self.solve_lower_in_place(&mut l);
        let d2 = diag - l.iter().map(|v| v * v).sum::<f64>();
        if !(d2.is_finite() && d2 > PIVOT_FLOOR * diag.abs()) {
            return Err(CoreError::not_pd(
                "covariance",
                format!("pivot {d2:.3e} of row {} is not positive (duplicate or dependent position?)", self.n),
            ));
        }
        l.push(d2.sqrt());
        self.data.extend_from_slice(&l);
        self.n += 1;
        Ok(self.row(self.n - 1))
    }

    /// Solves `L x = b` in place (forward substitution), O(k^2).
    pub fn solve_lower_in_place(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n, "Cholesky::solve_lower_in_place: wrong length");
        for i in 0..self.n {
            let r = self.row(i);
            let s = dot(&r[..i], &b[..i]);
            b[i] = (b[i] - s) / r[i];
        }
    }

    /// Reserves memory for `additional` more rows (so that pushing them does not reallocate).
    pub fn reserve(&mut self, additional: usize) {
        let n = self.n + additional;
        self.data.reserve((n * (n + 1) / 2).saturating_sub(self.data.len()));
    }

    /// Solves `L^T x = b` in place (back substitution), O(k^2).
    pub fn solve_upper_in_place(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n, "Cholesky::solve_upper_in_place: wrong length");
        for i in (0..self.n).rev() {
            let r = self.row(i);
            b[i] /= r[i];
            let bi = b[i];
            for (bj, lij) in b[..i].iter_mut().zip(&r[..i]) {
                *bj -= lij * bi;
            }
        }
    }

    /// Solves `R x = b` in place.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        self.solve_lower_in_place(b);
        self.solve_upper_in_place(b);
    }

    /// `log det R = 2 sum log L_ii`.
    pub fn log_det(&self) -> f64 {
        2.0 * (0..self.n).map(|i| self.row(i)[i].ln()).sum::<f64>()
    }

    /// Factor of the symmetric matrix given by `entry(i, j)` for `j <= i`, O(k^3).
    pub fn from_fn(n: usize, mut entry: impl FnMut(usize, usize) -> f64) -> Result<Self> {
        let mut c = Self { n: 0, data: Vec::with_capacity(n * (n + 1) / 2) };
        let mut cross = Vec::with_capacity(n);
        for i in 0..n {
            cross.clear();
            cross.extend((0..i).map(|j| entry(i, j)));
            c.push(&cross, entry(i, i))?;
        }
        Ok(c)
    }
}

/// Dot product with four independent accumulators (fixed order: deterministic), so the
/// forward substitution is not bound by the latency of one serial sum.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        for j in 0..4 {
            acc[j] += x[j] * y[j];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn spd(n: usize) -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (-((i as f64) - (j as f64)).abs() / 3.0).exp() + if i == j { 0.1 } else { 0.0 })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn incremental_factor_solves_the_system() {
        let a = spd(6);
        let c = Cholesky::from_fn(6, |i, j| a[i][j]).unwrap();
        let b: Vec<f64> = (0..6).map(|i| f64::from(i) - 2.5).collect();
        let mut x = b.clone();
        c.solve_in_place(&mut x);
        for i in 0..6 {
            let ax: f64 = (0..6).map(|j| a[i][j] * x[j]).sum();
            assert_relative_eq!(ax, b[i], epsilon = 1e-12);
        }
    }

    #[test]
    fn dependent_row_is_rejected_without_change() {
        let mut c = Cholesky::from_fn(2, |i, j| if i == j { 1.0 } else { 0.5 }).unwrap();
        let before = c.clone();
        assert!(c.push(&[1.0, 0.5], 1.0).is_err());
        assert_eq!(c, before);
    }
}
