//! Criterion benches of the incremental channel predictor (ARCHITECTURE.md sec. 4):
//! one `add` (O(k^2 + kM)) at k = 100, 300, 1000 with M = 32 x 32 and 64 x 64 belief cells,
//! `predict` at arbitrary points (O(k^2) each), and a belief-map refresh (O(M)).

#![allow(missing_docs)] // criterion_group! generates an undocumented fn

use commaware_core::geometry::Point;
use commaware_core::prediction::{ChannelPredictor, PredictorConfig};
use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::RngExt;
use std::hint::black_box;

const BS: Point = [30.0, 30.0];

fn grid(n: usize) -> Vec<Point> {
    (0..n * n).map(|i| [((i % n) as f64 + 0.5) * 50.0 / n as f64, ((i / n) as f64 + 0.5) * 50.0 / n as f64]).collect()
}

fn measurements(k: usize) -> (Vec<Point>, Vec<f64>) {
    let mut rng = commaware_core::rng::stream(0, commaware_core::rng::Stream::Prior);
    let pts: Vec<Point> = (0..k).map(|_| [rng.random_range(0.0..50.0), rng.random_range(0.0..50.0)]).collect();
    let y = pts
        .iter()
        .map(|p| commaware_core::channel::path_loss_db(*p, BS, [-12.89, 3.0]) + rng.random_range(-3.0..3.0))
        .collect();
    (pts, y)
}

fn predictor(k: usize, side: usize) -> (ChannelPredictor, Point, f64) {
    let cfg =
        PredictorConfig { base_station: BS, theta: None, alpha_db2: None, beta_m: Some(10.0), noise_var_db2: 0.0 };
    let (pts, y) = measurements(k + 1);
    let mut p = ChannelPredictor::new(cfg).expect("valid config");
    p.set_belief_grid(grid(side)).expect("valid grid");
    p.fit(&pts[..k], &y[..k]).expect("fit");
    (p, pts[k], y[k])
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("prediction/add");
    g.sample_size(20);
    for side in [32, 64] {
        for k in [100, 300, 1000] {
            let (p, q, y) = predictor(k, side);
            g.bench_with_input(BenchmarkId::new(format!("M={}", side * side), k), &k, |b, _| {
                // A clone has no spare capacity: reserve (untimed) as a running episode has.
                let setup = || {
                    let mut c = p.clone();
                    c.reserve(1);
                    c
                };
                b.iter_batched_ref(setup, |p| p.add(q, y).expect("add"), BatchSize::LargeInput);
            });
        }
    }
    g.finish();

    let mut g = c.benchmark_group("prediction/predict_100_points");
    let qs = measurements(1100).0[1000..].to_vec();
    for k in [100, 300, 1000] {
        let (p, _, _) = predictor(k, 8);
        g.bench_with_input(BenchmarkId::from_parameter(k), &k, |b, _| {
            b.iter(|| black_box(p.predict_many(&qs).expect("predict")));
        });
    }
    g.finish();

    let mut g = c.benchmark_group("prediction/belief_maps");
    for side in [32, 64] {
        let (p, _, _) = predictor(300, side);
        g.bench_with_input(BenchmarkId::new("mean+var", side * side), &side, |b, _| {
            b.iter(|| black_box(p.belief_maps().expect("fitted, with a grid")));
        });
    }
    g.finish();

    let mut g = c.benchmark_group("prediction/averaged_variance_after");
    g.sample_size(20);
    for k in [100, 300] {
        let (p, q, _) = predictor(k, 32);
        g.bench_with_input(BenchmarkId::new("M=1024", k), &k, |b, _| {
            b.iter(|| black_box(p.averaged_variance_after(q, None).expect("candidate")));
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
