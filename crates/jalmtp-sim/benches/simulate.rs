//! Scenarios per second for 20 + 30 windows (target: >= 200/s on 2 cores), one thread and
//! in parallel with rayon.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;

use jalmtp_sim::{SimConfig, simulate_scenario};

fn bench(c: &mut Criterion) {
    let cfg = SimConfig::default();
    let mut g = c.benchmark_group("simulate_av1_window");
    g.sample_size(10);
    let n = 64u64;
    g.throughput(Throughput::Elements(n));
    g.bench_function("one_thread_64", |b| {
        b.iter(|| {
            (0..n)
                .map(|i| simulate_scenario(&cfg, 1, i).unwrap().tracks.len())
                .sum::<usize>()
        })
    });
    g.bench_function("rayon_64", |b| {
        b.iter(|| {
            (0..n)
                .into_par_iter()
                .map(|i| simulate_scenario(&cfg, 1, i).unwrap().tracks.len())
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
