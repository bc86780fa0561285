//! Timing of the estimators (Eq. 4-6, profile likelihood, base station) on the learning
//! scenario's geometry: k distinct cells of the 0.5 m grid on [0, 50]^2, q_b = (30, 30).

#![allow(missing_docs)] // criterion_group! generates undocumented functions

use std::hint::black_box;

use commaware_core::channel::path_loss_db;
use commaware_core::estimation::{estimate_base_station, estimate_beta_empirical, estimate_beta_ml, gls, ols};
use commaware_core::geometry::Point;
use commaware_core::rng::{Stream, stream};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::RngExt;

const BS: Point = [30.0, 30.0];

/// k distinct grid cells and a smooth + noisy SNR over them [dB].
fn data(k: usize) -> (Vec<Point>, Vec<f64>) {
    let mut rng = stream(7, Stream::Prior);
    let mut pts: Vec<Point> = Vec::with_capacity(k);
    while pts.len() < k {
        let p = [
            0.25 + 0.5 * f64::from(rng.random_range(0..100_u32)),
            0.25 + 0.5 * f64::from(rng.random_range(0..100_u32)),
        ];
        if !pts.contains(&p) {
            pts.push(p);
        }
    }
    let y = pts
        .iter()
        .map(|p| {
            path_loss_db(*p, BS, [-12.89, 3.0])
                + 2.0 * (p[0] / 7.0).sin() * (p[1] / 9.0).cos()
                + rng.random_range(-1.0..1.0)
        })
        .collect();
    (pts, y)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("estimation");
    g.sample_size(10);
    for k in [100, 500] {
        let (pts, y) = data(k);
        g.bench_with_input(BenchmarkId::new("ols", k), &k, |b, _| b.iter(|| ols(black_box(&pts), &y, BS)));
        g.bench_with_input(BenchmarkId::new("gls", k), &k, |b, _| b.iter(|| gls(black_box(&pts), &y, BS, 10.0, 0.0)));
        g.bench_with_input(BenchmarkId::new("gls_nugget", k), &k, |b, _| {
            b.iter(|| gls(black_box(&pts), &y, BS, 10.0, 1.0));
        });
        let fit = ols(&pts, &y, BS).unwrap();
        g.bench_with_input(BenchmarkId::new("eq6_weighted", k), &k, |b, _| {
            b.iter(|| estimate_beta_empirical(black_box(&pts), &y, BS, fit.alpha_db2, fit.theta, true, None));
        });
        g.bench_with_input(BenchmarkId::new("beta_ml", k), &k, |b, _| {
            b.iter(|| estimate_beta_ml(black_box(&pts), &y, BS, 0.0));
        });
        g.bench_with_input(BenchmarkId::new("base_station_ols", k), &k, |b, _| {
            b.iter(|| estimate_base_station(black_box(&pts), &y, None, None, None));
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
