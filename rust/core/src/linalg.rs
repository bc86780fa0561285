//! A growable Cholesky factor: the engine of every incremental update (ARCHITECTURE.md sec. 4).
//!
//! `R = L L^T` with `L` lower triangular, stored as packed rows (row `i` holds `i + 1`
//! entries). Appending one row/column to `R` appends one row to `L` in O(k^2) (one forward
//! substitution), which is what makes adding a measurement incremental instead of a re-solve.

use crate::error::{CoreError, Result};
use crate::simd::{dot_n, multiversion};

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
        self.push_solved(l, diag)
    }

    /// [`Cholesky::push`] with `l = L^-1 cross` already solved (e.g. together with another
    /// right-hand side by [`Cholesky::solve_lower_many_in_place`]).
    pub fn push_solved(&mut self, mut l: Vec<f64>, diag: f64) -> Result<&[f64]> {
        assert_eq!(l.len(), self.n, "Cholesky::push_solved: l has the wrong length");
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
        forward_substitute(&self.data, b);
    }

    /// Solves `L x = b` in place for each of `bs`, four right-hand sides per pass over `L`;
    /// each bit-identical to [`Cholesky::solve_lower_in_place`].
    pub fn solve_lower_many_in_place(&self, bs: &mut [Vec<f64>]) {
        assert!(bs.iter().all(|b| b.len() == self.n), "Cholesky::solve_lower_many_in_place: wrong length");
        for chunk in bs.chunks_mut(4) {
            match chunk {
                [a, b, c, d] => forward_substitute_four(&self.data, a, b, c, d),
                [a, b, c] => forward_substitute_four(&self.data, a, b, c, &mut vec![0.0; self.n]),
                [a, b] => forward_substitute_two(&self.data, a, b),
                [a] => forward_substitute(&self.data, a),
                _ => unreachable!("chunks of 1 to 4"),
            }
        }
    }

    /// The factor of the leading `k x k` block (its first k rows), bit for bit.
    #[must_use]
    pub fn leading(&self, k: usize) -> Self {
        assert!(k <= self.n, "Cholesky::leading: k > n");
        Self { n: k, data: self.data[..k * (k + 1) / 2].to_vec() }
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

/// Rows solved together in [`forward_substitute_n`].
const SUB_ROWS: usize = 4;

/// `b_r <- L^-1 b_r` for each right-hand side, for the packed rows `data` of `L` (row `i` at
/// `i (i + 1) / 2`). Rows go in groups of [`SUB_ROWS`]: their dot products with the solved
/// prefix are independent (they overlap instead of waiting on each other), then the group's
/// small triangle is solved in order. The arithmetic of each right-hand side does not depend
/// on the others or on the CPU ([`crate::simd`]).
#[inline(always)]
fn forward_substitute_n<const N: usize>(data: &[f64], mut bs: [&mut [f64]; N]) {
    let n = bs[0].len();
    let mut i0 = 0;
    while i0 < n {
        let i1 = (i0 + SUB_ROWS).min(n);
        let mut s = [[0.0; N]; SUB_ROWS];
        for (si, i) in s.iter_mut().zip(i0..i1) {
            let start = i * (i + 1) / 2;
            let prefixes: [&[f64]; N] = std::array::from_fn(|r| &bs[r][..i0]);
            *si = dot_n(&data[start..start + i0], prefixes);
        }
        for i in i0..i1 {
            let row = &data[i * (i + 1) / 2..][..=i];
            for (r, b) in bs.iter_mut().enumerate() {
                let mut v = b[i] - s[i - i0][r];
                for j in i0..i {
                    v -= row[j] * b[j];
                }
                b[i] = v / row[i];
            }
        }
        i0 = i1;
    }
}

multiversion! {
    /// [`forward_substitute_n`] for one right-hand side.
    fn forward_substitute(data: &[f64], b: &mut [f64]) {
        forward_substitute_n(data, [b]);
    }
}

multiversion! {
    /// [`forward_substitute_n`] for four right-hand sides.
    fn forward_substitute_four(data: &[f64], a: &mut [f64], b: &mut [f64], c: &mut [f64], d: &mut [f64]) {
        forward_substitute_n(data, [a, b, c, d]);
    }
}

multiversion! {
    /// [`forward_substitute_n`] for two right-hand sides.
    fn forward_substitute_two(data: &[f64], a: &mut [f64], b: &mut [f64]) {
        forward_substitute_n(data, [a, b]);
    }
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
    fn many_right_hand_sides_solve_as_single_solves() {
        let a = spd(37);
        let c = Cholesky::from_fn(37, |i, j| a[i][j]).unwrap();
        let b1: Vec<f64> = (0..37).map(|i| (f64::from(i) * 0.3).sin()).collect();
        let b2: Vec<f64> = (0..37).map(|i| f64::from(i) - 9.5).collect();
        let (mut y1, mut y2) = (b1.clone(), b2.clone());
        c.solve_lower_in_place(&mut y1);
        c.solve_lower_in_place(&mut y2);
        for n in 1..=9 {
            let mut many: Vec<Vec<f64>> = (0..n).map(|i| if i % 2 == 0 { b1.clone() } else { b2.clone() }).collect();
            c.solve_lower_many_in_place(&mut many);
            for (i, x) in many.iter().enumerate() {
                assert_eq!(x, if i % 2 == 0 { &y1 } else { &y2 });
            }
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
