//! Read throughput of the AV2 scenario parquet reader on the 88 real scenarios of
//! shared/data/av2-real-dev (scenarios/s = 88 / time per iteration).

use std::path::PathBuf;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use jalmtp_data::VectorMap;
use jalmtp_data::formats::av2_scenario::read_scenario;
use rayon::prelude::*;

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

fn real_dev_files() -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(data_dir().join("av2-real-dev"))
        .unwrap()
        .map(|d| {
            let d = d.unwrap().path();
            let id = d.file_name().unwrap().to_string_lossy().into_owned();
            d.join(format!("scenario_{id}.parquet"))
        })
        .collect();
    out.sort();
    out
}

fn bench(c: &mut Criterion) {
    let files = real_dev_files();
    let map = Arc::new(VectorMap::default());
    let mut g = c.benchmark_group("read_scenario_88_real_dev");
    g.sample_size(20);
    g.bench_function("serial", |b| {
        b.iter(|| {
            for f in &files {
                std::hint::black_box(read_scenario(f, Arc::clone(&map)).unwrap());
            }
        })
    });
    g.bench_function("rayon", |b| {
        b.iter(|| {
            files.par_iter().for_each(|f| {
                std::hint::black_box(read_scenario(f, Arc::clone(&map)).unwrap());
            })
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
