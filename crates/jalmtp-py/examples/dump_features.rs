//! The Rust side of the Python bindings' bit-for-bit features test: the model's own training
//! loader (`BatchLoader` over `ScenarioFeatureSource`, collated by `collate_features`) run on
//! a dataset in index order, every batch field written as a `.npy` file.
//!
//! `cargo run -p jalmtp-py --example dump_features -- DATA OUT [FEATURE_CONFIG_JSON]`

use std::io::Write;
use std::path::{Path, PathBuf};

use jalmtp_data::Dataset;
use jalmtp_data::features::FeatureBatch;
use jalmtp_model::training::{BatchLoader, ScenarioFeatureSource, collate_features};

/// Writes `values` as a little-endian numpy array of `shape` (format version 1.0).
fn write_npy(path: &Path, descr: &str, shape: &[usize], bytes: &[u8]) -> std::io::Result<()> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header + '\n', padded to a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(b"\x93NUMPY\x01\x00")?;
    f.write_all(&(header.len() as u16).to_le_bytes())?;
    f.write_all(header.as_bytes())?;
    f.write_all(bytes)?;
    f.flush()
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (data, out) = match args.as_slice() {
        [d, o, ..] => (PathBuf::from(d), PathBuf::from(o)),
        _ => return Err("usage: dump_features DATA OUT [FEATURE_CONFIG_JSON]".into()),
    };
    let cfg = jalmtp_py::core::feature_config(args.get(2).map(String::as_str))?;
    let ds = Dataset::open(&data)?;
    let n = ds.len();
    // One batch of the whole dataset, in index order, without prefetching.
    let loader = BatchLoader::new(
        ScenarioFeatureSource::new(ds, cfg.clone()),
        n,
        collate_features(cfg.clone()),
    );
    let loaded = loader
        .sequential(false)
        .next()
        .ok_or("the loader yielded no batch")?;
    if let Some((i, why)) = loaded.skipped.first() {
        return Err(format!("item {i} skipped: {why}").into());
    }
    let b: FeatureBatch = loaded.batch.ok_or("no item could be loaded")?;
    std::fs::create_dir_all(&out)?;
    let (tp, tf, m) = (cfg.obs_len, cfg.fut_len, cfg.max_agents);
    let (l, h) = (cfg.proposals.max_proposals, cfg.proposals.nodes);
    let fields: [(&str, &[f32], Vec<usize>); 11] = [
        ("history", &b.history, vec![n, tp, 2]),
        ("history_mask", &b.history_mask, vec![n, tp]),
        ("future", &b.future, vec![n, tf, 2]),
        ("future_mask", &b.future_mask, vec![n, tf]),
        ("agents", &b.agents, vec![n, m, tp, 2]),
        ("agents_mask", &b.agents_mask, vec![n, m, tp]),
        ("rollouts", &b.rollouts, vec![n, m, tf, 2]),
        ("lanes", &b.lanes, vec![n, l, h, 2]),
        ("lanes_mask", &b.lanes_mask, vec![n, l]),
        ("relation_mask", &b.relation_mask, vec![n, l, h, m]),
        ("relation_offset", &b.relation_offset, vec![n, l, h, m, 2]),
    ];
    for (name, v, shape) in fields {
        write_npy(
            &out.join(format!("{name}.npy")),
            "<f4",
            &shape,
            &f32_bytes(v),
        )?;
    }
    let origin: Vec<u8> = b
        .frames
        .iter()
        .flat_map(|f| f.origin)
        .flat_map(|x| x.to_le_bytes())
        .collect();
    write_npy(&out.join("origin.npy"), "<f8", &[n, 2], &origin)?;
    let heading: Vec<u8> = b
        .frames
        .iter()
        .flat_map(|f| f.heading.to_le_bytes())
        .collect();
    write_npy(&out.join("heading.npy"), "<f8", &[n], &heading)?;
    std::fs::write(out.join("scenario_ids.txt"), b.scenario_ids.join("\n"))?;
    println!("wrote {n} scenarios' features to {}", out.display());
    Ok(())
}
