//! One receding-horizon planner decision (beam search, `plan_horizon`) at states of real
//! episodes: `paper_tracking` and `tracking_orbit` driven by the default planner (H 12, B 16),
//! four states per preset (steps 25, 75, 125, 175; k = 100 -> ~275 measurements). Each bench
//! times one decision at every state in turn, so `horizon/tgt_paper_tracking/H12_B256` over
//! `.../H12_B16` is the ratio of decision times over the same states, measured in one run.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::hint::black_box;

use commaware_core::planning::HorizonConfig;
use commaware_core::sim::{Scenario, Sim};
use criterion::{Criterion, criterion_group, criterion_main};

/// Steps of the states timed.
const STEPS: [usize; 4] = [25, 75, 125, 175];

/// A sim of `preset` (seed 10000) after `steps` steps of the default planner (`objective`).
fn sim_at(preset: &str, objective: &str, steps: usize) -> Sim {
    let mut sim = Sim::new(Scenario::preset(preset).expect("preset")).expect("valid sim");
    sim.reset(10000).expect("reset");
    for _ in 0..steps {
        let a = sim.planner_action_horizon(objective, None, &HorizonConfig::DEFAULT).expect("plan");
        sim.step(a).expect("step");
    }
    sim
}

fn bench_horizon(c: &mut Criterion) {
    for (objective, preset) in [("tgt", "paper_tracking"), ("tgt", "tracking_orbit"), ("tot", "paper_tracking")] {
        let sims: Vec<Sim> = STEPS.iter().map(|&s| sim_at(preset, objective, s)).collect();
        let mut group = c.benchmark_group(format!("horizon/{objective}_{preset}"));
        group.sample_size(10);
        for (horizon, beam_width) in [(12, 16), (12, 64), (12, 256)] {
            let hz = HorizonConfig { horizon, beam_width };
            group.bench_function(format!("H{horizon}_B{beam_width}"), |b| {
                b.iter(|| {
                    for sim in &sims {
                        black_box(sim.planner_action_horizon(objective, None, black_box(&hz)).expect("plan"));
                    }
                });
            });
        }
        group.finish();
    }
}

criterion_group!(benches, bench_horizon);
criterion_main!(benches);
