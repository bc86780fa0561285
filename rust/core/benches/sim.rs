//! Environment transition costs (Sec. III): one `Sim::step` at k = 100, 300, 500 measurements
//! on the paper's workspace with 32 x 32 belief maps, a reset, and a `BatchSim` step over 1
//! and 2 threads.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::hint::black_box;
use std::time::{Duration, Instant};

use commaware_core::sim::{Action, BatchSim, Scenario, Sim, Value};
use criterion::{Criterion, criterion_group, criterion_main};

fn scenario() -> Scenario {
    Scenario::preset("paper_tracking")
        .and_then(|s| s.with_overrides([("max_episode_steps", Value::Int(1000))]))
        .expect("valid scenario")
}

/// A boustrophedon sweep at full speed from (0.25, 0.25): every step lands in a new cell.
fn sweep(n: usize) -> Vec<Action> {
    let (mut x, mut dir) = (0.25, 1.0);
    (0..n)
        .map(|_| {
            if 0.0 < x + dir && x + dir < 50.0 {
                x += dir;
                Action::Continuous([dir, 0.0])
            } else {
                dir = -dir;
                Action::Continuous([0.0, 1.0])
            }
        })
        .collect()
}

/// A sim after `steps` sweep steps (k = 100 + steps, up to revisits of prior cells).
fn sim_at(steps: usize) -> (Sim, Action) {
    let s = scenario()
        .with_overrides([("robot_start", Value::List(vec![Value::Float(0.25), Value::Float(0.25)]))])
        .expect("valid scenario");
    let mut sim = Sim::new(s).expect("valid sim");
    sim.reset(0).expect("reset");
    let actions = sweep(steps + 1);
    for a in &actions[..steps] {
        sim.step(*a).expect("step");
    }
    (sim, actions[steps])
}

/// Steps taken from one state before it is rebuilt (untimed): k stays within [K, K + WINDOW].
const WINDOW: usize = 10;

fn bench_sim(c: &mut Criterion) {
    for steps in [0, 200, 400] {
        let k = sim_at(steps).0.predictor().expect("reset").n_measurements();
        let actions = sweep(steps + WINDOW);
        c.bench_function(&format!("sim_step_k{k}"), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                let mut done = 0;
                while done < iters {
                    let (mut sim, _) = sim_at(steps);
                    for a in &actions[steps..steps + WINDOW.min((iters - done) as usize)] {
                        let t = Instant::now();
                        black_box(sim.step(*a).expect("step"));
                        total += t.elapsed();
                        done += 1;
                    }
                }
                total
            });
        });
    }
    let mut sim = Sim::new(scenario()).expect("valid sim");
    c.bench_function("sim_reset", |b| b.iter(|| black_box(sim.reset(black_box(7)).expect("reset"))));
    for threads in [1, 2] {
        let mut batch = BatchSim::new(scenario(), 4, Some(threads)).expect("valid batch");
        batch.reset(&[1, 2, 3, 4]).expect("reset");
        let a = [Action::Continuous([0.7, 0.7]); 4];
        c.bench_function(&format!("batch4_step_threads{threads}"), |b| {
            b.iter(|| black_box(batch.step(&a, &[9; 4]).expect("step")));
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = bench_sim
}
criterion_main!(benches);
