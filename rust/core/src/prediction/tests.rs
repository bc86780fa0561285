//! Tests of the incremental predictor against a dense brute-force implementation (nalgebra).

use super::*;
use crate::channel::regressor;
use approx::assert_relative_eq;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rand::RngExt;

const BS: Point = [30.0, 30.0];

fn config(theta: Option<[f64; 2]>, alpha: Option<f64>, beta: f64, noise: f64) -> PredictorConfig {
    PredictorConfig { base_station: BS, theta, alpha_db2: alpha, beta_m: Some(beta), noise_var_db2: noise }
}

/// Random positions in [0, 20]^2 and a plausible SNR (path loss + noise) [dB].
fn data(seed: u64, k: usize) -> (Vec<Point>, Vec<f64>) {
    let mut rng = crate::rng::stream(seed, crate::rng::Stream::Prior);
    let pts: Vec<Point> = (0..k).map(|_| [rng.random_range(0.0..20.0), rng.random_range(0.0..20.0)]).collect();
    let y =
        pts.iter().map(|p| crate::channel::path_loss_db(*p, BS, [-12.89, 3.0]) + rng.random_range(-3.0..3.0)).collect();
    (pts, y)
}

fn grid(n: usize) -> Vec<Point> {
    (0..n * n).map(|i| [(i % n) as f64 * 20.0 / (n - 1) as f64, (i / n) as f64 * 20.0 / (n - 1) as f64]).collect()
}

/// Dense Eq. 7 / 10 / 11 with R = alpha (R' + tau I), tau = noise / alpha_in_factor, and the
/// GLS theta / Eq. 4 alpha when not given.
struct Brute {
    theta: [f64; 2],
    alpha: f64,
    rinv_resid: DVector<f64>,
    r: DMatrix<f64>,
    hm: DMatrix<f64>,
    pts: Vec<Point>,
    beta: f64,
    estimated: bool,
}

impl Brute {
    fn new(p: &ChannelPredictor) -> Self {
        let (pts, y) = p.measurements();
        let k = pts.len();
        let beta = p.beta_m();
        let tau = p.noise_var_db2() / p.alpha_in_factor_db2();
        let rp =
            DMatrix::from_fn(k, k, |i, j| correlation(dist(pts[i], pts[j]), beta) + if i == j { tau } else { 0.0 });
        let hm = DMatrix::from_fn(k, 2, |i, j| regressor(pts[i], BS)[j]);
        let yv = DVector::from_column_slice(y);
        let rp_inv = rp.clone().try_inverse().unwrap();
        let theta = p.config().theta.unwrap_or_else(|| {
            let a = hm.transpose() * &rp_inv * &hm;
            let b = hm.transpose() * &rp_inv * &yv;
            let t = a.lu().solve(&b).unwrap();
            [t[0], t[1]]
        });
        let resid = &yv - &hm * DVector::from_column_slice(&theta);
        // With a nugget an estimated alpha is held (tested on its own below).
        let alpha = p.config().alpha_db2.unwrap_or_else(|| {
            if tau > 0.0 { p.alpha_in_factor_db2() } else { (resid.transpose() * &rp_inv * &resid)[0] / k as f64 }
        });
        let r = rp * alpha;
        let rinv_resid = r.clone().lu().solve(&resid).unwrap();
        Self { theta, alpha, rinv_resid, r, hm, pts: pts.to_vec(), beta, estimated: p.theta_estimated() }
    }

    fn predict(&self, q: Point) -> (f64, f64) {
        let h = regressor(q, BS);
        let phi = DVector::from_iterator(
            self.pts.len(),
            self.pts.iter().map(|p| self.alpha * correlation(dist(*p, q), self.beta)),
        );
        let mean = h[0] * self.theta[0] + h[1] * self.theta[1] + phi.dot(&self.rinv_resid);
        let rinv_phi = self.r.clone().lu().solve(&phi).unwrap();
        let mut var = self.alpha - phi.dot(&rinv_phi);
        if self.estimated {
            let g = DVector::from_column_slice(&h) - self.hm.transpose() * &rinv_phi;
            let rinv_h = self.r.clone().lu().solve(&self.hm).unwrap();
            let p_theta = (self.hm.transpose() * rinv_h).try_inverse().unwrap();
            var += (g.transpose() * p_theta * &g)[0];
        }
        (mean, var)
    }
}

fn fitted(cfg: PredictorConfig, seed: u64, k: usize) -> ChannelPredictor {
    let (pts, y) = data(seed, k);
    let mut p = ChannelPredictor::new(cfg).unwrap();
    p.fit(&pts, &y).unwrap();
    p
}

fn all_configs() -> Vec<PredictorConfig> {
    let mut v = Vec::new();
    for theta in [None, Some([-12.0, 2.8])] {
        for alpha in [None, Some(4.0)] {
            for noise in [0.0, 0.5] {
                v.push(config(theta, alpha, 7.0, noise));
            }
        }
    }
    v
}

#[test]
fn gaussian_q_matches_high_precision_values() {
    // Reference values from a 700-digit series evaluation of erfc.
    for (x, q) in [
        (1.0, 1.586_552_539_314_570_5e-1),
        (2.5, 6.209_665_325_776_135e-3),
        (5.0, 2.866_515_718_791_939e-7),
        (10.0, 7.619_853_024_160_526e-24),
        (30.0, 4.906_713_927_148_187e-198),
    ] {
        assert_relative_eq!(gaussian_q(x), q, max_relative = 1e-14);
        assert_relative_eq!(gaussian_q(-x), 1.0 - q, max_relative = 1e-15);
    }
    assert_eq!(gaussian_q(0.0), 0.5);
    assert_eq!(gaussian_q(f64::INFINITY), 0.0);
    assert_eq!(gaussian_q(f64::NEG_INFINITY), 1.0);
}

#[test]
fn predictions_match_the_dense_equations() {
    for (n, cfg) in all_configs().into_iter().enumerate() {
        let p = fitted(cfg, n as u64, 25);
        let b = Brute::new(&p);
        assert_relative_eq!(p.theta()[0], b.theta[0], max_relative = 1e-9);
        assert_relative_eq!(p.theta()[1], b.theta[1], max_relative = 1e-9);
        assert_relative_eq!(p.alpha_db2(), b.alpha, max_relative = 1e-9);
        for q in [[1.0, 2.0], [10.5, 3.3], [19.0, 19.5], [25.0, 5.0]] {
            let (m, v) = p.predict(q).unwrap();
            let (mb, vb) = b.predict(q);
            assert_relative_eq!(m, mb, max_relative = 1e-10);
            assert_relative_eq!(v, vb, max_relative = 1e-8, epsilon = 1e-12);
        }
    }
}

#[test]
fn belief_maps_equal_pointwise_predictions() {
    for cfg in all_configs() {
        let mut p = fitted(cfg, 3, 30);
        let g = grid(9);
        p.set_belief_grid(g.clone()).unwrap();
        let (mean, var) = (p.belief_mean(), p.belief_var());
        let (pm, pv) = p.predict_many(&g).unwrap();
        for i in 0..g.len() {
            assert_relative_eq!(mean[i], pm[i], max_relative = 1e-11);
            assert_relative_eq!(var[i], pv[i], max_relative = 1e-9, epsilon = 1e-12);
        }
    }
}

#[test]
fn incremental_adds_equal_a_batch_fit_exactly() {
    for cfg in all_configs() {
        if cfg.alpha_db2.is_none() && cfg.noise_var_db2 > 0.0 {
            continue; // the alpha inside the nugget is held between refits: see the next test
        }
        let (pts, y) = data(11, 40);
        let mut inc = ChannelPredictor::new(cfg).unwrap();
        inc.set_belief_grid(grid(7)).unwrap();
        inc.fit(&pts[..5], &y[..5]).unwrap();
        for i in 5..40 {
            inc.add(pts[i], y[i]).unwrap();
        }
        let mut batch = ChannelPredictor::new(cfg).unwrap();
        batch.fit(&pts, &y).unwrap();
        batch.set_belief_grid(grid(7)).unwrap();
        // Same push order and the same kernel: the whole state is bit-identical.
        assert_eq!(inc, batch);
    }
}

#[test]
fn predict_then_add_equals_predict_and_add_bit_for_bit() {
    for cfg in all_configs() {
        let (pts, y) = data(21, 30);
        let mut fused = ChannelPredictor::new(cfg).unwrap();
        fused.set_belief_grid(grid(6)).unwrap();
        fused.fit(&pts[..6], &y[..6]).unwrap();
        let mut apart = fused.clone();
        for i in 6..30 {
            let q = [pts[i][1], pts[i][0]];
            let measurement = (i % 3 != 0).then_some((pts[i], y[i]));
            let got = fused.predict_then_add(q, measurement).unwrap();
            let want = apart.predict(q).unwrap();
            if let Some((x, yi)) = measurement {
                apart.add(x, yi).unwrap();
            }
            assert_eq!((got.0.to_bits(), got.1.to_bits()), (want.0.to_bits(), want.1.to_bits()));
            assert_eq!(fused, apart);
        }
        if cfg.noise_var_db2 == 0.0 {
            // A duplicate is rejected without a change, as by add.
            let before = fused.clone();
            assert!(fused.predict_then_add([1.0, 1.0], Some((pts[10], 0.0))).is_err());
            assert_eq!(fused, before);
        }
    }
}

#[test]
fn every_simd_variant_gives_the_same_bits() {
    let cfg = config(None, None, 7.0, 0.0);
    let (pts, y) = data(22, 60);
    let run = || {
        let mut p = ChannelPredictor::new(cfg).unwrap();
        p.set_belief_grid(grid(9)).unwrap();
        p.fit(&pts[..20], &y[..20]).unwrap();
        for i in 20..60 {
            p.add(pts[i], y[i]).unwrap();
        }
        let after = p.averaged_variance_after([3.3, 4.4], None).unwrap();
        (p.belief_maps().unwrap(), p.predict_many(&grid(5)).unwrap(), after)
    };
    let wide = run();
    crate::simd::force_baseline(true);
    let base = run();
    crate::simd::force_baseline(false);
    assert_eq!(wide, base);
}

#[test]
fn float32_connection_probability_is_within_float32_resolution() {
    let mut worst: f64 = 0.0;
    for i in 0..=240_000 {
        let x = -12.0 + 24.0 * f64::from(i) / 240_000.0;
        let exact = gaussian_q(x);
        worst = worst.max((f64::from(gaussian_q_f32(x)) - exact).abs() / exact);
    }
    assert!(worst < 2e-7, "worst relative error {worst:e}");
    assert_eq!(gaussian_q_f32(0.0), 0.5);
    let (mean, var) = (vec![-60.0, -55.0, -50.0, -55.0, -40.0], vec![4.0, 0.0, 2.5, 1e-300, 0.0]);
    let mut out = vec![0.0; 5];
    probability_above_f32_into(&mean, &var, -55.0, &mut out);
    for i in 0..5 {
        assert!((f64::from(out[i]) - probability_above(mean[i], var[i], -55.0)).abs() < 1e-7);
    }
    assert_eq!(out[1], 1.0); // sd = 0 and mean >= T: the step function
}

#[test]
fn nugget_alpha_is_held_between_refits_and_refit_restores_the_batch_fit() {
    for theta in [None, Some([-12.0, 2.8])] {
        let cfg = config(theta, None, 7.0, 0.5);
        let (pts, y) = data(12, 40);
        let mut inc = ChannelPredictor::new(cfg).unwrap();
        inc.fit(&pts[..20], &y[..20]).unwrap();
        let held = inc.alpha_db2();
        assert_eq!(inc.alpha_in_factor_db2(), held);
        let theta0 = inc.theta();
        for i in 20..40 {
            inc.add(pts[i], y[i]).unwrap();
        }
        assert_eq!(inc.alpha_db2(), held);
        if theta.is_none() {
            assert_ne!(inc.theta(), theta0); // GLS theta still follows the data
        }
        // Between refits the predictor is exact for R = held R' + noise I.
        let b = Brute::new(&inc);
        assert_relative_eq!(b.theta[0], inc.theta()[0], max_relative = 1e-10);
        let (m, v) = inc.predict([4.0, 4.0]).unwrap();
        let (mb, vb) = b.predict([4.0, 4.0]);
        assert_relative_eq!(m, mb, max_relative = 1e-10);
        assert_relative_eq!(v, vb, max_relative = 1e-8);
        inc.refit().unwrap();
        let mut batch = ChannelPredictor::new(cfg).unwrap();
        batch.fit(&pts, &y).unwrap();
        assert_eq!(inc, batch);
    }
}

#[test]
fn nugget_alpha_with_theta_estimated_is_the_gls_ml_estimate() {
    let p = fitted(config(None, None, 7.0, 0.8), 4, 30);
    let (pts, y) = p.measurements();
    let ml = gls(pts, y, BS, 7.0, 0.8).unwrap();
    assert_eq!(p.alpha_db2(), ml.alpha_db2);
    assert_relative_eq!(p.theta()[0], ml.theta[0], max_relative = 1e-10);
    assert_relative_eq!(p.theta()[1], ml.theta[1], max_relative = 1e-10);
}

#[test]
fn nugget_alpha_solves_the_self_consistent_eq4() {
    let p = fitted(config(Some([-12.0, 2.8]), None, 7.0, 0.8), 4, 30);
    let (pts, y) = p.measurements();
    let a = p.alpha_db2();
    assert_relative_eq!(p.alpha_in_factor_db2(), a, max_relative = 1e-11);
    let k = pts.len();
    let rp = DMatrix::from_fn(k, k, |i, j| correlation(dist(pts[i], pts[j]), 7.0) + if i == j { 0.8 / a } else { 0.0 });
    let r = DVector::from_iterator(
        k,
        pts.iter().zip(y).map(|(q, y)| y - crate::channel::path_loss_db(*q, BS, [-12.0, 2.8])),
    );
    let g = r.dot(&rp.lu().solve(&r).unwrap()) / k as f64;
    assert_relative_eq!(g, a, max_relative = 1e-10);
}

#[test]
fn zero_nugget_kriging_interpolates_its_samples() {
    for theta in [None, Some([-12.0, 2.8])] {
        let p = fitted(config(theta, None, 7.0, 0.0), 5, 30);
        let (pts, y) = p.measurements();
        for (q, yi) in pts.iter().zip(y) {
            let (m, v) = p.predict(*q).unwrap();
            assert_relative_eq!(m, *yi, max_relative = 1e-9);
            assert!(v <= 1e-9 * p.alpha_db2(), "variance {v} at a sample");
        }
    }
    // With a nugget the latent field's variance at a sample is positive.
    let p = fitted(config(None, Some(4.0), 7.0, 1.0), 5, 30);
    let (pts, _) = p.measurements();
    assert!(p.predict(pts[0]).unwrap().1 > 0.01);
}

#[test]
fn averaged_variance_after_equals_really_adding_the_point() {
    for cfg in all_configs() {
        let mut p = fitted(cfg, 6, 20);
        p.set_belief_grid(grid(8)).unwrap();
        let mask: Vec<bool> = (0..64).map(|i| i % 5 != 0).collect();
        for c in [[3.0, 17.0], [12.2, 8.1], [p.measurements().0[0][0] + 0.3, p.measurements().0[0][1]]] {
            let predicted = p.averaged_variance_after(c, Some(&mask)).unwrap();
            let mut q = p.clone();
            q.add(c, -40.0).unwrap();
            // beta and alpha held: scale the new maps back to the old alpha.
            let expect = q.averaged_variance(Some(&mask)) * p.alpha_db2() / q.alpha_db2();
            assert_relative_eq!(predicted, expect, max_relative = 1e-9);
            assert!(predicted <= p.averaged_variance(Some(&mask)) * (1.0 + 1e-12));
        }
        let many = p.averaged_variance_after_many(&[[3.0, 17.0], [12.2, 8.1]], None).unwrap();
        assert_eq!(many[1], p.averaged_variance_after([12.2, 8.1], None).unwrap());
    }
}

#[test]
fn candidate_at_a_measured_position_adds_nothing_without_nugget() {
    let mut p = fitted(config(Some([-12.0, 2.8]), Some(4.0), 7.0, 0.0), 7, 15);
    p.set_belief_grid(grid(6)).unwrap();
    let c = p.measurements().0[3];
    assert_relative_eq!(p.averaged_variance_after(c, None).unwrap(), p.averaged_variance(None), max_relative = 1e-9);
}

#[test]
fn duplicates_without_nugget_are_a_clear_error_and_leave_the_predictor_unchanged() {
    let (mut pts, mut y) = data(8, 10);
    pts.push(pts[2]);
    y.push(y[2] + 1.0);
    let mut p = ChannelPredictor::new(config(None, None, 7.0, 0.0)).unwrap();
    let err = p.fit(&pts, &y).unwrap_err();
    assert!(
        matches!(&err, CoreError::InvalidParameter { name, reason } if name == "X" && reason.contains("duplicate"))
    );
    assert!(!p.is_fitted());
    p.fit(&pts[..10], &y[..10]).unwrap();
    p.set_belief_grid(grid(5)).unwrap();
    let before = p.clone();
    let err = p.add(pts[2], 0.0).unwrap_err();
    assert!(matches!(&err, CoreError::InvalidParameter { name, .. } if name == "x"));
    assert_eq!(p, before);
    assert!(p.add(BS, 0.0).is_err());
    assert!(p.add([1.0, f64::NAN], 0.0).is_err());
    assert!(p.add([1.0, 1.0], f64::INFINITY).is_err());
    assert_eq!(p, before);
    // A nugget makes duplicates admissible.
    let mut p = ChannelPredictor::new(config(None, None, 7.0, 0.5)).unwrap();
    p.fit(&pts, &y).unwrap();
    assert!(p.alpha_db2().is_finite() && p.predict([1.0, 1.0]).unwrap().1.is_finite());
}

#[test]
fn too_few_measurements_are_clear_errors() {
    let mut p = ChannelPredictor::new(config(None, Some(4.0), 7.0, 0.0)).unwrap();
    let e = p.fit(&[[1.0, 1.0]], &[-40.0]).unwrap_err();
    assert!(e.to_string().contains("distinct distances"), "{e}");
    // Two positions at the same distance from the base station.
    let e = p.fit(&[[30.0, 20.0], [20.0, 30.0]], &[-40.0, -41.0]).unwrap_err();
    assert!(e.to_string().contains("distinct distances"), "{e}");
    let mut p = ChannelPredictor::new(config(None, None, 7.0, 0.0)).unwrap();
    let e = p.fit(&[[1.0, 1.0], [5.0, 1.0]], &[-40.0, -41.0]).unwrap_err();
    assert!(e.to_string().contains("alpha cannot be estimated"), "{e}");
    assert!(p.fit(&[], &[]).is_err());
    assert!(p.fit(&[[1.0, 1.0]], &[1.0, 2.0]).is_err());
    assert!(p.predict([1.0, 1.0]).is_err());
    assert!(p.refit().is_err());
    // k = 1 with theta given works (and add() before fit is a one-point fit).
    let mut p = ChannelPredictor::new(config(Some([-12.0, 2.8]), None, 7.0, 0.0)).unwrap();
    p.add([1.0, 1.0], -40.0).unwrap();
    let (m, v) = p.predict([2.0, 1.0]).unwrap();
    assert!(m.is_finite() && v > 0.0);
}

#[test]
fn extreme_beta_gives_finite_results() {
    for beta in [1e-3, 1e6] {
        for cfg in all_configs() {
            let cfg = PredictorConfig { beta_m: Some(beta), ..cfg };
            let (pts, y) = data(9, 30);
            let mut p = ChannelPredictor::new(cfg).unwrap();
            p.set_belief_grid(grid(6)).unwrap();
            p.fit(&pts, &y).unwrap();
            let (m, v) = p.predict_many(&grid(4)).unwrap();
            assert!(m.iter().chain(&v).all(|x| x.is_finite()));
            assert!(v.iter().all(|x| *x >= 0.0));
            assert!(p.belief_var().iter().all(|x| x.is_finite() && *x >= 0.0));
            assert!(p.averaged_variance_after([7.0, 7.0], None).unwrap().is_finite());
        }
    }
    // beta so large that R' is all ones in floating point: a clear error, not NaN.
    let (pts, y) = data(9, 5);
    let mut p = ChannelPredictor::new(config(Some([-12.0, 2.8]), Some(4.0), 1e300, 0.0)).unwrap();
    assert!(p.fit(&pts, &y).is_err());
}

#[test]
fn invalid_configurations_are_rejected() {
    let ok = config(None, None, 7.0, 0.0);
    for bad in [
        PredictorConfig { alpha_db2: Some(0.0), ..ok },
        PredictorConfig { alpha_db2: Some(f64::NAN), ..ok },
        PredictorConfig { beta_m: Some(-1.0), ..ok },
        PredictorConfig { noise_var_db2: -1e-3, ..ok },
        PredictorConfig { theta: Some([f64::INFINITY, 3.0]), ..ok },
        PredictorConfig { base_station: [f64::NAN, 0.0], ..ok },
    ] {
        assert!(ChannelPredictor::new(bad).is_err());
    }
    let mut p = ChannelPredictor::new(ok).unwrap();
    assert!(p.set_belief_grid(vec![]).is_err());
    assert!(p.set_belief_grid(vec![BS]).is_err());
    assert!(p.averaged_variance(None).is_nan());
}

#[test]
fn connection_probability_is_q_of_the_standardised_threshold() {
    let p = fitted(config(None, None, 7.0, 0.0), 10, 25);
    let q = [8.0, 9.0];
    let (m, v) = p.predict(q).unwrap();
    assert_relative_eq!(
        p.connection_probability(q, m - v.sqrt()).unwrap(),
        1.0 - gaussian_q(1.0),
        max_relative = 1e-12
    );
    assert_relative_eq!(p.connection_probability(q, m).unwrap(), 0.5, max_relative = 1e-12);
    // At a sample (no nugget) the variance is ~0: a step function of the threshold.
    let (pts, y) = p.measurements();
    let (s, yi) = (pts[0], y[0]);
    let (_, vs) = p.predict(s).unwrap();
    if vs == 0.0 {
        assert_eq!(p.connection_probability(s, yi - 1e-6).unwrap(), 1.0);
        assert_eq!(p.connection_probability(s, yi + 1e-6).unwrap(), 0.0);
    }
    assert_eq!(probability_above(-50.0, 0.0, -55.0), 1.0);
    assert_eq!(probability_above(-60.0, 0.0, -55.0), 0.0);
    assert!(p.connection_probability(q, f64::NAN).is_err());
}

#[test]
fn autotraits() {
    fn has<T: Send + Sync + Clone>() {}
    has::<ChannelPredictor>();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn incremental_equals_batch_and_variances_are_non_negative(
        seed in 0u64..1000, k0 in 3usize..10, extra in 1usize..15, beta in 0.5f64..50.0,
        noise in prop_oneof![Just(0.0), 0.01f64..2.0], given in any::<bool>(),
    ) {
        let cfg = PredictorConfig {
            base_station: BS,
            theta: given.then_some([-12.0, 2.8]),
            alpha_db2: Some(3.0),
            beta_m: Some(beta),
            noise_var_db2: noise,
        };
        let (pts, y) = data(seed, k0 + extra);
        let mut inc = ChannelPredictor::new(cfg).unwrap();
        inc.set_belief_grid(grid(5)).unwrap();
        inc.fit(&pts[..k0], &y[..k0]).unwrap();
        for i in k0..k0 + extra {
            inc.add(pts[i], y[i]).unwrap();
        }
        let mut batch = ChannelPredictor::new(cfg).unwrap();
        batch.set_belief_grid(grid(5)).unwrap();
        batch.fit(&pts, &y).unwrap();
        prop_assert_eq!(&inc, &batch);
        if noise == 0.0 {
            // Zero-nugget kriging interpolates its samples.
            let (m, v) = batch.predict_many(&pts).unwrap();
            for i in 0..pts.len() {
                prop_assert!((m[i] - y[i]).abs() <= 1e-8 * y[i].abs(), "mean {} vs sample {}", m[i], y[i]);
                prop_assert!(v[i] <= 1e-8 * 3.0, "variance {} at a sample", v[i]);
            }
        }
        let b = Brute::new(&batch);
        for (q, (m, v)) in grid(5).iter().zip(batch.belief_mean().into_iter().zip(batch.belief_var())) {
            prop_assert!(v >= 0.0);
            let (mb, vb) = b.predict(*q);
            prop_assert!((m - mb).abs() <= 1e-8 * mb.abs());
            prop_assert!((v - vb).abs() <= 1e-7 * 3.0 + 1e-8 * vb.abs(), "var {} vs {}", v, vb);
        }
    }
}

#[test]
fn estimated_beta_is_the_profile_likelihood_estimate_held_until_refit() {
    for noise in [0.0, 0.5] {
        let (pts, y) = data(13, 45);
        let cfg = PredictorConfig { beta_m: None, ..config(None, None, 1.0, noise) };
        let mut p = ChannelPredictor::new(cfg).unwrap();
        p.fit(&pts[..40], &y[..40]).unwrap();
        let b = estimate_beta_ml(&pts[..40], &y[..40], BS, noise).unwrap();
        assert_eq!(p.beta_m(), b);
        let mut same = ChannelPredictor::new(config(None, None, b, noise)).unwrap();
        same.fit(&pts[..40], &y[..40]).unwrap();
        assert_eq!(p.predict([5.0, 5.0]).unwrap(), same.predict([5.0, 5.0]).unwrap());
        for i in 40..45 {
            p.add(pts[i], y[i]).unwrap();
        }
        assert_eq!(p.beta_m(), b);
        p.refit().unwrap();
        assert_eq!(p.beta_m(), estimate_beta_ml(&pts, &y, BS, noise).unwrap());
    }
}

#[test]
fn variance_after_path_equals_adding_the_path_with_any_values() {
    // Kriging variances do not depend on the measured values: conditioning on a path by the
    // posterior covariances equals adding it (values drawn at random), theta given or
    // estimated, with and without a nugget; a measured point and a repeated one add nothing.
    let (pts, y) = data(5, 25);
    for (theta, noise) in [(None, 0.0), (Some([-12.89, 3.0]), 0.0), (None, 0.7), (Some([-12.89, 3.0]), 0.3)] {
        let mut p = ChannelPredictor::new(config(theta, Some(4.0), 6.0, noise)).unwrap();
        p.fit(&pts, &y).unwrap();
        let path = [[3.3, 4.1], [5.2, 4.9], pts[3], [7.7, 6.1], [5.2, 4.9]];
        let q = [6.4, 5.5];
        let beliefs = p.point_beliefs(&path).unwrap();
        let qb = &p.point_beliefs(&[q]).unwrap()[0];
        let (m0, v0) = p.predict(q).unwrap();
        assert_eq!((qb.mean_db, qb.var_db2), (m0, v0));
        let mut rng = crate::rng::stream(9, crate::rng::Stream::Sensing);
        let mut added = p.clone();
        for (i, x) in path.iter().enumerate() {
            let refs: Vec<&PointBelief> = beliefs[..=i].iter().collect();
            let after = p.variance_after_path(qb, &refs);
            // The env never re-adds a measured cell; a nugget makes a repeat informative.
            if noise > 0.0 || !added.measurements().0.contains(x) {
                added.add(*x, -60.0 + rng.random_range(-10.0..10.0)).unwrap();
            }
            let truth = added.predict(q).unwrap().1;
            assert_relative_eq!(after, truth, max_relative = 1e-9, epsilon = 1e-12);
        }
        // Cross-covariance is symmetric and its diagonal is the variance.
        assert_relative_eq!(p.posterior_cov(&beliefs[0], &beliefs[1]), p.posterior_cov(&beliefs[1], &beliefs[0]));
        assert_relative_eq!(p.posterior_cov(qb, qb), v0, max_relative = 1e-12);
    }
}

/// `variance_after_path` as first written (each point of the path conditioned from scratch),
/// the reference of the one built on `PathFactor`.
fn variance_after_path_as_first_written(p: &ChannelPredictor, q: &PointBelief, path: &[&PointBelief]) -> f64 {
    let m = p.model().unwrap();
    let noise = m.tau * m.alpha_db2;
    let mut kept: Vec<&PointBelief> = Vec::with_capacity(path.len());
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(path.len());
    let solve = |rows: &[Vec<f64>], c: &mut [f64]| {
        for (i, row) in rows.iter().enumerate() {
            let s: f64 = row[..i].iter().zip(&c[..i]).map(|(l, x)| l * x).sum();
            c[i] = (c[i] - s) / row[i];
        }
    };
    for pt in path {
        let mut c: Vec<f64> = kept.iter().map(|k| p.posterior_cov(k, pt)).collect();
        solve(&rows, &mut c);
        let d2 = pt.var_db2 + noise - c.iter().map(|x| x * x).sum::<f64>();
        if d2 > 1e-10 * m.alpha_db2 {
            c.push(d2.sqrt());
            rows.push(c);
            kept.push(pt);
        }
    }
    let mut c: Vec<f64> = kept.iter().map(|k| p.posterior_cov(k, q)).collect();
    solve(&rows, &mut c);
    (q.var_db2 - c.iter().map(|x| x * x).sum::<f64>()).max(0.0)
}

#[test]
fn variance_after_path_by_path_factors_is_the_first_version_bit_for_bit() {
    // Paths of 12 points with measured and repeated ones, every configuration (nugget or not):
    // extending one factor point by point gives the bits of conditioning on the whole path.
    let mut rng = crate::rng::stream(3, crate::rng::Stream::Sensing);
    for cfg in all_configs() {
        let p = fitted(cfg, 11, 30);
        let measured = p.measurements().0.to_vec();
        for _ in 0..5 {
            let path: Vec<Point> = (0..12)
                .map(|i| match i % 4 {
                    0 => measured[rng.random_range(0..measured.len())],
                    1 if i > 4 => [1.0 + f64::from(i), 2.0],
                    _ => [rng.random_range(0.5..9.5), rng.random_range(0.5..9.5)],
                })
                .collect();
            let beliefs = p.point_beliefs(&path).unwrap();
            let q = &p.point_beliefs(&[[rng.random_range(0.5..9.5), rng.random_range(0.5..9.5)]]).unwrap()[0];
            for n in 0..=path.len() {
                let refs: Vec<&PointBelief> = beliefs[..n].iter().collect();
                let want = variance_after_path_as_first_written(&p, q, &refs);
                assert_eq!(p.variance_after_path(q, &refs).to_bits(), want.to_bits(), "{cfg:?}, n = {n}");
            }
        }
    }
}
