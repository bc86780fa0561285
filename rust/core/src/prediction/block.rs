//! [`Extension`]: a predictor's measurements plus a few more, without a copy of the predictor
//! (the belief of a robot whose measurements have not reached the base station: the station's
//! predictor plus its backlog, `crate::team`).
//!
//! With the base's measurements S (factor L, rows w_S(q) on the belief grid) and the extra
//! ones E (b of them), the factor of `R' + tau I` over [S; E] is the block Cholesky factor
//! `[[L, 0], [B^T, C]]` with `B = L^-1 R'(S, E)` and `C C^T = R'(E, E) + tau I - B^T B`, and the
//! whitened rows of E are `w_E(q) = C^-1 (r'(E, q) - B^T w_S(q))` (likewise y~_E, H~_E). The
//! per-cell accumulators of the whole belief are the base's plus the b rows of E, so the maps cost
//! O(b M) beyond the base's, and nothing of the base is copied.
//!
//! When the base adds a measurement s (its factor row `[l^T, d]`, its whitened rows z = w_s, y~_s,
//! H~_s), the factor over [S; s; E] is `[[L, 0, 0], [l^T, d, 0], [B^T, beta, C']]` with
//! `beta = (r'(E, s) - B^T l) / d` and `C' C'^T = C C^T - beta beta^T`: a rank-one downdate of C,
//! b hyperbolic rotations H_j (O(b^2)). The same rotations carry every whitened vector of E:
//! `C'^-1 (C v - beta z)` is the first b entries of `H^-1 [v; -z]` (O(b) per cell, O(b M) in
//! all), instead of adding s to a copy of the whole belief (O(k M)). The rotations use the mixed
//! form (Stewart), stable for a positive definite downdate. A new measurement of E appends one
//! row: `[l_S, l_E, d]` with `l_S = L^-1 r'(S, q)`, `l_E = C^-1 (r'(E, q) - B^T l_S)`, its row of w
//! in one O((k + b) M) pass, as a plain `add`.
//!
//! The order of the measurements differs from the copy's (S as the base holds it now, then E),
//! so predictions agree with a copy that received the same measurements to rounding, not bit for
//! bit. Exact: nothing is approximated; beta, tau and (with a nugget) alpha are the base's.

use super::{BLOCK, ChannelPredictor, Model, corr, corr_block, corr_vec, eliminate_block, fill_maps};
use crate::error::{CoreError, Result};
use crate::geometry::Point;
use crate::linalg::PIVOT_FLOOR;

/// A base predictor's measurements plus `len()` more (module docs). Every method takes the
/// base; [`Extension::sync`] brings it up to the base's newest measurements.
#[derive(Debug, Clone, Default)]
pub struct Extension {
    points: Vec<Point>,
    y_db: Vec<f64>,
    h: Vec<[f64; 2]>,
    /// Row j: B[:, j] = L^-1 r'(S, e_j) (length `base_k`).
    bt: Vec<Vec<f64>>,
    /// Row j of C (j + 1 entries).
    c: Vec<Vec<f64>>,
    /// y~_E, H~_E (rows).
    y_w: Vec<f64>,
    h_w: Vec<[f64; 2]>,
    /// w_E on the base's belief grid, blocked as the base's (row j of block g at `(g cap + j) BLOCK`).
    w: Vec<f64>,
    cap: usize,
    /// The base's measurements this extension is built on.
    base_k: usize,
}

impl Extension {
    /// No extra measurements over `base` (which must be fitted and have a belief grid).
    pub fn new(base: &ChannelPredictor) -> Result<Self> {
        let (m, _) = base.belief()?;
        Ok(Self { base_k: m.k(), ..Self::default() })
    }

    /// Number of extra measurements b.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The extra measurements (positions [m], SNR [dB]), in order.
    pub fn measurements(&self) -> (&[Point], &[f64]) {
        (&self.points, &self.y_db)
    }

    /// Re-lays out w with room for `cap` rows per block.
    fn set_capacity(&mut self, cells: usize, cap: usize) {
        let used = self.len() * BLOCK;
        let mut w = vec![0.0; cells.div_ceil(BLOCK) * cap * BLOCK];
        for (g, dst) in w.chunks_exact_mut(cap * BLOCK).enumerate() {
            dst[..used].copy_from_slice(&self.w[g * self.cap * BLOCK..g * self.cap * BLOCK + used]);
        }
        self.w = w;
        self.cap = cap;
    }

    /// Adds the measurement `y_db` [dB] at `q` [m] (not one of the base's nor of these): one row
    /// of the block factor and of w, O(k^2 + (k + b) M). Call [`Extension::sync`] first if the
    /// base has grown. On error the extension is unchanged.
    pub fn push(&mut self, base: &ChannelPredictor, q: Point, y_db: f64) -> Result<()> {
        self.push_solved(base, q, y_db, Vec::new())
    }

    /// [`Extension::push`] given the first entries of `L^-1 r'(S, q)` (from
    /// [`Extension::predict_solved`] at `q` on the base as it was, which has grown since by
    /// appending rows): the rest are solved on (O(k) per new base row).
    pub fn push_solved(&mut self, base: &ChannelPredictor, q: Point, y_db: f64, mut ls: Vec<f64>) -> Result<()> {
        let hq = base.checked_measurement(q, y_db)?;
        let (m, bel) = base.belief()?;
        if m.k() != self.base_k {
            return Err(CoreError::InvalidState("the base predictor has grown: sync the extension first".into()));
        }
        if ls.len() > m.k() {
            return Err(CoreError::invalid("ls", format!("has {} entries for {} measurements", ls.len(), m.k())));
        }
        let b = self.len();
        for i in ls.len()..m.k() {
            let l = m.chol.row(i);
            ls.push((corr(m.points[i], q, m.beta_m) - dot(&l[..i], &ls)) / l[i]);
        }
        let mut le: Vec<f64> = self.points.iter().map(|p| corr(*p, q, m.beta_m)).collect();
        for j in 0..b {
            let s = le[j] - dot(&self.bt[j], &ls) - dot(&self.c[j][..j], &le[..j]);
            le[j] = s / self.c[j][j];
        }
        let diag = 1.0 + m.tau;
        let d2 = diag - dot(&ls, &ls) - dot(&le, &le);
        if !(d2.is_finite() && d2 > PIVOT_FLOOR * diag) {
            return Err(CoreError::invalid(
                "x",
                format!("position {q:?} makes the correlation matrix singular (a duplicate of a measurement?)"),
            ));
        }
        let d = d2.sqrt();
        let y_w = (y_db - dot(&ls, &m.y_w) - dot(&le, &self.y_w)) / d;
        let mut h_w = [0.0; 2];
        for (c, hw) in h_w.iter_mut().enumerate() {
            let s: f64 = ls.iter().zip(&m.h_w).map(|(l, v)| l * v[c]).sum::<f64>()
                + le.iter().zip(&self.h_w).map(|(l, v)| l * v[c]).sum::<f64>();
            *hw = (hq[c] - s) / d;
        }
        let cells = bel.m();
        if b == self.cap {
            self.set_capacity(cells, (2 * self.cap).max(16));
        }
        let k = m.k();
        let cap = self.cap;
        for (g, cells) in bel.points.chunks(BLOCK).enumerate() {
            let mut tmp = corr_block(cells, q, m.beta_m);
            eliminate_block(&mut tmp, &ls, &bel.block(g)[..k * BLOCK]);
            let own = &mut self.w[g * cap * BLOCK..(g + 1) * cap * BLOCK];
            let (old, new) = own.split_at_mut(b * BLOCK);
            eliminate_block(&mut tmp, &le, old);
            for t in &mut tmp {
                *t /= d;
            }
            new[..BLOCK].copy_from_slice(&tmp);
        }
        le.push(d);
        self.points.push(q);
        self.y_db.push(y_db);
        self.h.push(hq);
        self.bt.push(ls);
        self.c.push(le);
        self.y_w.push(y_w);
        self.h_w.push(h_w);
        Ok(())
    }

    /// Takes in the measurements the base added since the last call (each a rank-one downdate,
    /// O(b k + b^2 + b M), module docs). A base measurement at the position of one of these
    /// removes it from the extension (the belief holds it once), which rebuilds the extension
    /// from its remaining measurements, as does a downdate that is not positive definite.
    pub fn sync(&mut self, base: &ChannelPredictor) -> Result<()> {
        let (m, bel) = base.belief()?;
        if m.k() < self.base_k {
            return Err(CoreError::InvalidState("the base predictor lost measurements (refit?)".into()));
        }
        if self.is_empty() {
            self.base_k = m.k();
            return Ok(());
        }
        let new = &m.points[self.base_k..];
        if new.iter().any(|s| self.points.contains(s)) {
            return self.rebuild(base);
        }
        let (b, cells, cap) = (self.len(), bel.m(), self.cap);
        let mut rot = vec![(0.0, 0.0, 0.0); b];
        let mut beta = vec![0.0; b];
        for i in self.base_k..m.k() {
            let (l, s) = (m.chol.row(i), m.points[i]);
            let d = l[i];
            for (j, row) in self.bt.iter_mut().enumerate() {
                let bj = (corr(self.points[j], s, m.beta_m) - dot(row, &l[..i])) / d;
                row.push(bj);
                beta[j] = bj;
            }
            // Downdate C C^T - beta beta^T, column by column (mixed hyperbolic rotations).
            for j in 0..b {
                let t = beta[j] / self.c[j][j];
                if !(t.abs() < 1.0) || 1.0 - t * t <= PIVOT_FLOOR {
                    return self.rebuild(base);
                }
                let c = 1.0 / ((1.0 - t) * (1.0 + t)).sqrt();
                let sn = t * c;
                self.c[j][j] /= c;
                for (row, br) in self.c[j + 1..].iter_mut().zip(&mut beta[j + 1..]) {
                    let x = c * row[j] - sn * *br;
                    *br = (*br - sn * x) / c;
                    row[j] = x;
                }
                rot[j] = (c, sn, 1.0 / c);
            }
            // The vectors: [v; -z] -> H^-1 [v; -z], v' its first b entries.
            let rotate = |v: &mut [f64], e: f64, stride: usize| {
                let mut e = e;
                for (j, &(c, sn, inv_c)) in rot.iter().enumerate() {
                    let x = c * v[j * stride] + sn * e;
                    e = (e + sn * x) * inv_c;
                    v[j * stride] = x;
                }
            };
            rotate(&mut self.y_w, -m.y_w[i], 1);
            for col in 0..2 {
                let mut v: Vec<f64> = self.h_w.iter().map(|h| h[col]).collect();
                rotate(&mut v, -m.h_w[i][col], 1);
                for (h, x) in self.h_w.iter_mut().zip(v) {
                    h[col] = x;
                }
            }
            for g in 0..cells.div_ceil(BLOCK) {
                let z = &bel.block(g)[i * BLOCK..(i + 1) * BLOCK];
                let own = &mut self.w[g * cap * BLOCK..(g + 1) * cap * BLOCK];
                let mut e = [0.0; BLOCK];
                for (e, z) in e.iter_mut().zip(z) {
                    *e = -z;
                }
                for (j, &(c, sn, inv_c)) in rot.iter().enumerate() {
                    let r = &mut own[j * BLOCK..(j + 1) * BLOCK];
                    for (x, e) in r.iter_mut().zip(e.iter_mut()) {
                        let nx = c * *x + sn * *e;
                        *e = (*e + sn * nx) * inv_c;
                        *x = nx;
                    }
                }
            }
        }
        self.base_k = m.k();
        Ok(())
    }

    /// The extension of the same measurements built anew on the base as it is now (those the
    /// base holds dropped).
    fn rebuild(&mut self, base: &ChannelPredictor) -> Result<()> {
        let (held, _) = base.measurements();
        let mut fresh = Extension::new(base)?;
        for (p, y) in self.points.iter().zip(&self.y_db) {
            if !held.contains(p) {
                fresh.push(base, *p, *y)?;
            }
        }
        *self = fresh;
        Ok(())
    }

    /// The whole belief's estimates (theta, alpha, the GLS factor) as a [`Model`] with no
    /// measurements: the base's sums with the b rows of E rotated in (Eq. 4, O(b)).
    fn estimates(&self, base: &ChannelPredictor) -> Result<Model> {
        let m = base.model()?;
        let mut e = Model::empty(m.beta_m, m.alpha_factor_db2, base.config.noise_var_db2);
        e.tri = m.tri;
        e.rss_given = m.rss_given;
        for (hw, yw) in self.h_w.iter().zip(&self.y_w) {
            super::givens_append(&mut e.tri, [hw[0], hw[1], *yw]);
            if let Some(t) = base.config.theta {
                let r = yw - hw[0] * t[0] - hw[1] * t[1];
                e.rss_given += r * r;
            }
        }
        (e.theta, e.alpha_db2) = e.estimates_for(m.k() + self.len(), &base.config);
        Ok(e)
    }

    /// alpha [dB^2] of the whole belief (as [`ChannelPredictor::alpha_db2`]).
    pub fn alpha_db2(&self, base: &ChannelPredictor) -> Result<f64> {
        Ok(self.estimates(base)?.alpha_db2)
    }

    /// theta of the whole belief (as [`ChannelPredictor::theta`]).
    pub fn theta(&self, base: &ChannelPredictor) -> Result<[f64; 2]> {
        Ok(self.estimates(base)?.theta)
    }

    fn check_synced(&self, m: &Model) -> Result<()> {
        if m.k() == self.base_k || self.is_empty() {
            Ok(())
        } else {
            Err(CoreError::InvalidState("the base predictor has grown: sync the extension first".into()))
        }
    }

    /// Mean [dB] and variance [dB^2] of the whole belief at `q` (as [`ChannelPredictor::predict`]),
    /// O(k^2 + b k).
    pub fn predict(&self, base: &ChannelPredictor, q: Point) -> Result<(f64, f64)> {
        Ok(self.predict_solved(base, q)?.0)
    }

    /// [`Extension::predict`] and `L^-1 r'(S, q)` (for [`Extension::push_solved`] at `q`).
    pub fn predict_solved(&self, base: &ChannelPredictor, q: Point) -> Result<((f64, f64), Vec<f64>)> {
        let m = base.model()?;
        self.check_synced(m)?;
        let hq = base.checked_query(0, q)?;
        let mut ws = corr_vec(&m.points, q, m.beta_m);
        m.chol.solve_lower_in_place(&mut ws);
        let mut acc = m.acc_of(&ws);
        let b = self.len();
        let mut we: Vec<f64> = self.points.iter().map(|p| corr(*p, q, m.beta_m)).collect();
        for j in 0..b {
            let s = we[j] - dot(&self.bt[j], &ws) - dot(&self.c[j][..j], &we[..j]);
            we[j] = s / self.c[j][j];
        }
        add_rows(&mut acc, &we, &self.y_w, &self.h_w);
        let e = self.estimates(base)?;
        Ok((ChannelPredictor::mean_var(&e, base.theta_estimated(), hq, &acc), ws))
    }

    /// The whole belief's mean [dB] and variance [dB^2] maps on the base's belief grid (as
    /// [`ChannelPredictor::belief_maps_into`]), O((b + 1) M).
    pub fn belief_maps_into(&self, base: &ChannelPredictor, mean: &mut Vec<f64>, var: &mut Vec<f64>) -> Result<()> {
        let (m, bel) = base.belief()?;
        self.check_synced(m)?;
        let mut acc = bel.acc.clone();
        let b = self.len();
        for (g, a) in acc.chunks_mut(BLOCK).enumerate() {
            let own = &self.w[g * self.cap * BLOCK..];
            for j in 0..b {
                let r = &own[j * BLOCK..(j + 1) * BLOCK];
                let (y, h) = (self.y_w[j], self.h_w[j]);
                for (a, v) in a.iter_mut().zip(r) {
                    a[0] += v * v;
                    a[1] += y * v;
                    a[2] += h[0] * v;
                    a[3] += h[1] * v;
                }
            }
        }
        let e = self.estimates(base)?;
        mean.clear();
        var.clear();
        mean.resize(bel.m(), 0.0);
        var.resize(bel.m(), 0.0);
        fill_maps(&e, base.theta_estimated(), &bel.h, &acc, mean, var);
        Ok(())
    }

    /// The whole belief as one predictor: a copy of the base with these measurements added in
    /// order, O(k M + b (k + b) M) (for the planners, which read a predictor).
    pub fn to_predictor(&self, base: &ChannelPredictor) -> Result<ChannelPredictor> {
        self.check_synced(base.model()?)?;
        let mut p = base.clone();
        for (q, y) in self.points.iter().zip(&self.y_db) {
            p.add(*q, *y)?;
        }
        Ok(p)
    }
}

impl ChannelPredictor {
    /// The predictor as it was with its first `k` measurements, bit for bit, for a predictor
    /// built by a fit and adds since (no refit in between: a refit re-factors everything):
    /// the factor's, the data's and w's first k rows, the GLS sums and the per-cell accumulators
    /// summed again over those rows in order (as the adds summed them), O(k M).
    pub fn leading(&self, k: usize) -> Result<Self> {
        let m = self.model()?;
        if !(1..=m.k()).contains(&k) {
            return Err(CoreError::invalid("k", format!("must be in 1..={}, got {k}", m.k())));
        }
        let mut e = Model::empty(m.beta_m, m.alpha_factor_db2, self.config.noise_var_db2);
        e.tau = m.tau;
        e.chol = m.chol.leading(k);
        e.points = m.points[..k].to_vec();
        e.y_db = m.y_db[..k].to_vec();
        e.h = m.h[..k].to_vec();
        e.y_w = m.y_w[..k].to_vec();
        e.h_w = m.h_w[..k].to_vec();
        for (hw, yw) in e.h_w.iter().zip(&e.y_w) {
            super::givens_append(&mut e.tri, [hw[0], hw[1], *yw]);
            if let Some(t) = self.config.theta {
                let r = yw - hw[0] * t[0] - hw[1] * t[1];
                e.rss_given += r * r;
            }
        }
        e.update_estimates(&self.config);
        let belief = self.belief.as_ref().map(|b| {
            let mut out = b.emptied();
            out.set_capacity(k);
            out.rows = k;
            for g in 0..b.blocks() {
                let (src, acc) = (&b.block(g)[..k * BLOCK], &mut out.acc[g * BLOCK..((g + 1) * BLOCK).min(b.m())]);
                out.w[g * k * BLOCK..(g + 1) * k * BLOCK].copy_from_slice(src);
                for (i, row) in src.chunks_exact(BLOCK).enumerate() {
                    for (a, v) in acc.iter_mut().zip(row) {
                        a[0] += v * v;
                        a[1] += e.y_w[i] * v;
                        a[2] += e.h_w[i][0] * v;
                        a[3] += e.h_w[i][1] * v;
                    }
                }
            }
            out
        });
        Ok(Self { config: self.config, model: Some(e), belief })
    }
}

/// `acc` gains the rows `w` (with their y~, H~ entries).
fn add_rows(acc: &mut [f64; 4], w: &[f64], y_w: &[f64], h_w: &[[f64; 2]]) {
    for ((v, y), h) in w.iter().zip(y_w).zip(h_w) {
        acc[0] += v * v;
        acc[1] += y * v;
        acc[2] += h[0] * v;
        acc[3] += h[1] * v;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::prediction::PredictorConfig;

    const BS: Point = [10.1, 10.1];

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-3)
    }

    /// A base that gains measurements and an extension that gains its own, interleaved at random,
    /// against a copy of the base that receives both in the order they come: the same predictions
    /// and maps to ~1e-9, for every way theta and alpha are known or estimated, with and without
    /// a nugget; a base measurement at an extension's position moves it to the base.
    #[test]
    fn the_extension_predicts_as_a_copy_that_received_the_same_measurements() {
        let configs = [
            (None, None, 0.0),
            (Some([-12.89, 3.0]), Some(2.0), 0.0),
            (Some([-12.89, 3.0]), None, 0.0),
            (None, None, 0.5),
            (Some([-12.89, 3.0]), Some(2.0), 0.5),
        ];
        let grid: Vec<Point> =
            (0..9).flat_map(|i| (0..7).map(move |j| [0.3 + 2.3 * f64::from(i), 0.2 + 2.9 * f64::from(j)])).collect();
        let mut worst: f64 = 0.0;
        let mut moved = 0;
        for (ci, (theta, alpha, noise)) in configs.into_iter().enumerate() {
            let cfg =
                PredictorConfig { base_station: BS, theta, alpha_db2: alpha, beta_m: Some(4.0), noise_var_db2: noise };
            let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(ci as u64);
            // Measurements on a 0.5 m lattice (as truth cells): repeats happen, distinct ones never coincide.
            let cell = |rng: &mut rand::rngs::ChaCha8Rng| -> Point {
                [0.25 + 0.5 * f64::from(rng.random_range(0..40u8)), 0.25 + 0.5 * f64::from(rng.random_range(0..40u8))]
            };
            // A static channel: a cell's SNR is the same whoever measures it.
            let snr = |p: Point, _: &mut rand::rngs::ChaCha8Rng| {
                crate::channel::path_loss_db(p, BS, [-12.89, 3.0]) + 3.0 * (1.7 * p[0] + 2.3 * p[1]).sin()
            };
            let mut base = ChannelPredictor::new(cfg).unwrap();
            base.set_belief_grid(grid.clone()).unwrap();
            let mut held: Vec<Point> = Vec::new();
            while held.len() < 12 {
                let p = cell(&mut rng);
                if !held.contains(&p) {
                    held.push(p);
                }
            }
            let y0: Vec<f64> = held.iter().map(|p| snr(*p, &mut rng)).collect();
            base.fit(&held, &y0).unwrap();
            let mut copy = base.clone();
            let mut ext = Extension::new(&base).unwrap();
            for step in 0..60 {
                let p = cell(&mut rng);
                let y = snr(p, &mut rng);
                let in_ext = ext.measurements().0.contains(&p);
                if base.measurements().0.contains(&p) {
                    continue;
                }
                if rng.random_bool(0.5) {
                    // The base gains p (the copy too, unless it holds it already).
                    base.add(p, y).unwrap();
                    if in_ext {
                        moved += 1;
                    } else {
                        copy.add(p, y).unwrap();
                    }
                    ext.sync(&base).unwrap();
                } else if !in_ext {
                    if step % 3 == 0 {
                        ext.push(&base, p, y).unwrap();
                    } else {
                        // As a robot: predict at p, the base grows, then measure p (the solve carried on).
                        let (_, ls) = ext.predict_solved(&base, p).unwrap();
                        let s = cell(&mut rng);
                        if !base.measurements().0.contains(&s) && !ext.measurements().0.contains(&s) && s != p {
                            base.add(s, snr(s, &mut rng)).unwrap();
                            copy.add(s, snr(s, &mut rng)).unwrap();
                            ext.sync(&base).unwrap();
                        }
                        ext.push_solved(&base, p, y, ls).unwrap();
                    }
                    copy.add(p, y).unwrap();
                }
                assert_eq!(base.n_measurements() + ext.len(), copy.n_measurements(), "config {ci} step {step}");
                for q in [[3.3, 4.4], [17.0, 2.0], p] {
                    let (m0, v0) = copy.predict(q).unwrap();
                    let (m1, v1) = ext.predict(&base, q).unwrap();
                    worst = worst.max(rel(m1, m0)).max(rel(v1, v0));
                }
                let (mut mean, mut var) = (Vec::new(), Vec::new());
                ext.belief_maps_into(&base, &mut mean, &mut var).unwrap();
                let (m0, v0) = copy.belief_maps().unwrap();
                for i in 0..grid.len() {
                    worst = worst.max(rel(mean[i], m0[i])).max(rel(var[i], v0[i]));
                }
                worst = worst.max(rel(ext.alpha_db2(&base).unwrap(), copy.alpha_db2()));
                let t = ext.theta(&base).unwrap();
                worst = worst.max(rel(t[0], copy.theta()[0])).max(rel(t[1], copy.theta()[1]));
            }
            let whole = ext.to_predictor(&base).unwrap();
            assert_eq!(whole.n_measurements(), copy.n_measurements());
            let (m0, v0) = copy.belief_maps().unwrap();
            let (m1, v1) = whole.belief_maps().unwrap();
            for i in 0..grid.len() {
                worst = worst.max(rel(m1[i], m0[i])).max(rel(v1[i], v0[i]));
            }
        }
        assert!(moved > 0, "some base measurements were at an extension's position");
        assert!(worst < 1e-9, "worst relative difference {worst:e}");
    }

    #[test]
    fn an_extension_refuses_a_stale_base_and_a_duplicate() {
        let cfg =
            PredictorConfig { base_station: BS, theta: None, alpha_db2: None, beta_m: Some(4.0), noise_var_db2: 0.0 };
        let mut base = ChannelPredictor::new(cfg).unwrap();
        assert!(Extension::new(&base).is_err(), "no fit, no grid");
        base.set_belief_grid(vec![[1.0, 1.0], [5.0, 5.0]]).unwrap();
        base.fit(&[[1.0, 2.0], [3.0, 7.0], [8.0, 1.0]], &[-40.0, -50.0, -45.0]).unwrap();
        let mut ext = Extension::new(&base).unwrap();
        assert!(ext.push(&base, [1.0, 2.0], -41.0).is_err(), "a base position");
        ext.push(&base, [2.0, 2.0], -41.0).unwrap();
        assert!(ext.push(&base, [2.0, 2.0], -41.0).is_err(), "its own position");
        base.add([6.0, 6.0], -47.0).unwrap();
        assert!(ext.predict(&base, [4.0, 4.0]).is_err(), "not synced");
        assert!(ext.push(&base, [4.0, 2.0], -41.0).is_err(), "not synced");
        ext.sync(&base).unwrap();
        assert!(ext.predict(&base, [4.0, 4.0]).unwrap().1 > 0.0);
        assert_eq!(ext.len(), 1);
    }
}
