//! Preprocessing throughput on the real Argoverse 2 scenarios of `shared/data/av2-real-dev`:
//! read (parquet + log-map JSON), lane graph, proposals, features; per scenario on one thread
//! and for the whole folder in parallel.
//!
//! `cargo bench -p jalmtp-data --bench preprocess`

use std::path::PathBuf;
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use jalmtp_data::Dataset;
use jalmtp_data::features::{FeatureConfig, extract, propose_for_focal};
use jalmtp_data::map::LaneGraph;
use rayon::prelude::*;

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/av2-real-dev"
    ))
}

fn bench(c: &mut Criterion) {
    let ds = Dataset::open(&data_dir()).expect("av2-real-dev must be readable");
    let n = ds.len();
    let scenarios: Vec<_> = (0..n)
        .map(|i| ds.load(i).expect("readable scenario"))
        .collect();
    let graphs: Vec<_> = scenarios
        .iter()
        .map(|s| LaneGraph::new(Arc::clone(&s.map)))
        .collect();
    let cfg = FeatureConfig::default();

    let mut g = c.benchmark_group("per_scenario");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(10);
    g.bench_function("read", |b| {
        b.iter(|| (0..n).map(|i| ds.load(i).unwrap()).collect::<Vec<_>>())
    });
    g.bench_function("lane_graph", |b| {
        b.iter(|| {
            scenarios
                .iter()
                .map(|s| LaneGraph::new(Arc::clone(&s.map)))
                .collect::<Vec<_>>()
        })
    });
    g.bench_function("proposals", |b| {
        b.iter(|| {
            scenarios
                .iter()
                .zip(&graphs)
                .map(|(s, gr)| propose_for_focal(s, gr, &cfg).unwrap())
                .collect::<Vec<_>>()
        })
    });
    g.bench_function("features", |b| {
        b.iter(|| {
            scenarios
                .iter()
                .zip(&graphs)
                .map(|(s, gr)| extract(s, gr, &cfg).unwrap())
                .collect::<Vec<_>>()
        })
    });
    g.finish();

    let mut g = c.benchmark_group("parallel");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(10);
    g.bench_function("read_graph_features", |b| {
        b.iter(|| {
            (0..n)
                .into_par_iter()
                .map(|i| {
                    let s = ds.load(i).unwrap();
                    let gr = LaneGraph::new(Arc::clone(&s.map));
                    extract(&s, &gr, &cfg).unwrap()
                })
                .collect::<Vec<_>>()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
