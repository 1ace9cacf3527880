//! Sizes of LaneGCN's inputs over a dataset folder: actors, lane nodes and edges per scenario
//! at the paper's and the CPU preset's settings (BENCHMARKS.md, "LaneGCN").
//!
//! `cargo run --release -p jalmtp-model --example actor_map_stats -- DATASET [MAX_SCENARIOS]`

use std::path::PathBuf;

use jalmtp_data::Dataset;
use jalmtp_model::inference::featurize_actor_map;
use jalmtp_model::training::{LaneGcnRunConfig, NetworkRunConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().ok_or("usage: actor_map_stats DATASET [N]")?);
    let n: usize = args.next().map_or(Ok(200), |s| s.parse())?;
    let ds = Dataset::open(&dir)?;
    let n = n.min(ds.len());
    let presets = [
        ("paper", <LaneGcnRunConfig as NetworkRunConfig>::defaults()),
        ("cpu", LaneGcnRunConfig::cpu(Default::default())),
    ];
    for (name, cfg) in presets {
        let mut rows: Vec<[usize; 4]> = Vec::new();
        let t = std::time::Instant::now();
        for i in 0..n {
            let s = ds.load(i)?;
            let f = featurize_actor_map(&s, &cfg.feature_config())?;
            let nodes = &f.lane_nodes;
            let edges: usize = nodes.edges().map(Vec::len).sum();
            rows.push([
                f.num_actors(),
                f.num_nodes(),
                edges,
                nodes.left.len() + nodes.right.len(),
            ]);
        }
        let secs = t.elapsed().as_secs_f64();
        let stat = |j: usize| {
            let mut v: Vec<usize> = rows.iter().map(|r| r[j]).collect();
            v.sort_unstable();
            let mean = v.iter().sum::<usize>() as f64 / v.len().max(1) as f64;
            format!(
                "mean {mean:.0}, median {}, max {}",
                v.get(v.len() / 2).copied().unwrap_or(0),
                v.last().copied().unwrap_or(0)
            )
        };
        println!(
            "{name}: {n} scenarios of {} ({:.1} ms each)\n  actors {}\n  nodes {}\n  edges {}\n  left+right {}",
            dir.display(),
            1e3 * secs / n.max(1) as f64,
            stat(0),
            stat(1),
            stat(2),
            stat(3)
        );
    }
    Ok(())
}
