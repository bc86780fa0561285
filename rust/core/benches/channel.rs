//! Ground-truth sampling cost (Eq. 1-2): `simulate` (set-up + one map), `ChannelSimulator::sample`
//! (one map once set up: the per-reset cost), the shadowing field alone and its set-up, for
//! the paper's 50 m x 50 m workspace with beta = 10 m at 100 x 100 and 200 x 200 cells.

// criterion_group! generates an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;

use commaware_core::channel::{ChannelParams, ChannelSimulator, ShadowingSampler, simulate};
use commaware_core::geometry::Workspace;
use commaware_core::rng::{self, Stream};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

fn bench_channel(c: &mut Criterion) {
    let p = ChannelParams::DEFAULT;
    let mut g = c.benchmark_group("channel");
    g.sample_size(20);
    for n in [100usize, 200] {
        let ws = Workspace::with_cells((0.0, 50.0), (0.0, 50.0), n, n, &[]).unwrap();
        g.bench_with_input(BenchmarkId::new("simulate", format!("{n}x{n}")), &ws, |b, ws| {
            let mut seed = 0;
            b.iter(|| {
                seed += 1;
                black_box(simulate(ws, [30.0, 30.0], &p, seed).unwrap())
            });
        });
        let sim = ChannelSimulator::new(&ws, [30.0, 30.0], &p).unwrap();
        g.bench_function(BenchmarkId::new("simulator_sample", format!("{n}x{n}")), |b| {
            let mut seed = 0;
            b.iter(|| {
                seed += 1;
                black_box(sim.sample(seed))
            });
        });
        let sampler = ShadowingSampler::new(&ws, p.alpha_db2, p.beta_m).unwrap();
        let mut rng = rng::stream(0, Stream::Field);
        g.bench_function(BenchmarkId::new("shadowing_sample", format!("{n}x{n}")), |b| {
            b.iter(|| black_box(sampler.sample(&mut rng)));
        });
        g.bench_with_input(BenchmarkId::new("shadowing_setup", format!("{n}x{n}")), &ws, |b, ws| {
            b.iter(|| black_box(ShadowingSampler::new(ws, p.alpha_db2, p.beta_m).unwrap()));
        });
    }
    g.finish();
}

criterion_group!(benches, bench_channel);
criterion_main!(benches);
