//! Per-step costs of the tracking module (Sec. III-B): one Kalman step over the
//! packet-dropping link (Eq. 15 + the information form Eq. 16) and one sensing covariance.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::hint::black_box;

use commaware_core::tracking::{PacketDropKalman, SensingModel, expected_innovation};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench_tracking(c: &mut Criterion) {
    let sensing = SensingModel::DEFAULT;
    let a = [[0.98, 0.1], [-0.1, 0.98]];
    let theta = [[0.3, 0.1], [0.1, 0.2]];
    let kf0 = PacketDropKalman::new(a, theta, [1.0, 2.0], [[2.0, 0.0], [0.0, 2.0]]).expect("valid filter");
    let lam = sensing.noise_cov([4.0, 3.0], [1.0, 2.0]);

    c.bench_function("sensing_noise_cov", |b| {
        b.iter(|| sensing.noise_cov(black_box([4.0, 3.0]), black_box([1.0, 2.0])));
    });
    c.bench_function("kf_step_received", |b| {
        let mut kf = kf0.clone();
        b.iter(|| kf.step(black_box([1.1, 2.1]), black_box(lam), true).expect("valid step"));
    });
    // Started at x = 0 so that repeated predictions x <- A x stay exactly 0 instead of decaying
    // into (slow) subnormals; P converges to its stationary value.
    c.bench_function("kf_step_dropped", |b| {
        let mut kf = PacketDropKalman::new(a, theta, [0.0, 0.0], kf0.p()).expect("valid filter");
        b.iter(|| kf.step(black_box([1.1, 2.1]), black_box(lam), false).expect("valid step"));
    });
    c.bench_function("expected_information", |b| {
        b.iter(|| kf0.expected_information(black_box(lam), black_box(0.7)).expect("valid"));
    });
    c.bench_function("expected_innovation", |b| {
        b.iter(|| expected_innovation(black_box(lam), black_box(0.7)).expect("valid"));
    });
}

criterion_group!(benches, bench_tracking);
criterion_main!(benches);
