//! One greedy planner decision (Sec. III, Eq. 13, 20, 21 and the optimal channel-learning
//! step) at k = 100, 300, 1000 measurements, belief grid 32 x 32, the default 65 candidates
//! with refinement.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::hint::black_box;

use commaware_core::geometry::Workspace;
use commaware_core::planning::{Objective, PlanContext, PlannerConfig, plan};
use commaware_core::prediction::{ChannelPredictor, PredictorConfig};
use commaware_core::rng::{Stream, stream};
use commaware_core::tracking::SensingModel;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::RngExt;

const BS: [f64; 2] = [30.0, 30.0];

fn predictor(ws: &Workspace, k: usize) -> ChannelPredictor {
    let mut rng = stream(7, Stream::Prior);
    let (mut pts, mut y) = (Vec::with_capacity(k), Vec::with_capacity(k));
    while pts.len() < k {
        let p = [rng.random_range(0.0..50.0), rng.random_range(0.0..50.0)];
        let d: f64 = ((p[0] - BS[0]) as f64).hypot(p[1] - BS[1]);
        if d > 1.0 {
            y.push(-12.89 - 30.0 * d.log10() + rng.random_range(-2.0..2.0));
            pts.push(p);
        }
    }
    let cfg =
        PredictorConfig { base_station: BS, theta: None, alpha_db2: None, beta_m: Some(10.0), noise_var_db2: 0.0 };
    let mut pred = ChannelPredictor::new(cfg).expect("valid config");
    pred.fit(&pts, &y).expect("fit");
    pred.set_belief_grid(ws.regrid(32, 32).expect("grid").grid_points()).expect("belief grid");
    pred
}

fn bench_planning(c: &mut Criterion) {
    let ws = Workspace::new((0.0, 50.0), (0.0, 50.0), 0.5, &[[10.0, 10.0, 20.0, 14.0]]).expect("workspace");
    let sensing = SensingModel::DEFAULT;
    let cfg = PlannerConfig::with_u_max(2.0).expect("config");
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    for k in [100usize, 300, 1000] {
        let pred = predictor(&ws, k);
        let ctx = PlanContext {
            workspace: &ws,
            predictor: &pred,
            robot: [22.0, 24.0],
            target_pred: Some([25.0, 27.0]),
            sensing: &sensing,
            threshold_db: -55.0,
            cells: None,
            target_a: None,
        };
        for objective in [Objective::Chnl, Objective::Tgt, Objective::Tot { gamma: 0.5 }, Objective::ChnlOptimal] {
            group.bench_with_input(BenchmarkId::new(objective.name(), k), &k, |b, _| {
                b.iter(|| plan(black_box(&ctx), objective, &cfg).expect("plan"));
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_planning);
criterion_main!(benches);
