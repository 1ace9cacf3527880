//! `jalmtp bench`: built-in benchmarks, one subcommand per target, each printing a table.
//!
//! Targets: `preprocess` (read + lane graph + proposals + features). Add a target by adding a
//! variant to [`Target`] and a `run_*` function.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use jalmtp_data::Dataset;
use jalmtp_data::features::{FeatureConfig, extract, focal_final_position, propose_for_focal};
use jalmtp_data::map::LaneGraph;
use jalmtp_data::map::proposals::proposal_recall;
use rayon::prelude::*;

/// Arguments of `jalmtp bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to measure.
    #[command(subcommand)]
    pub target: Target,
}

/// Benchmark targets.
#[derive(Debug, clap::Subcommand)]
pub enum Target {
    /// Read + lane graph + proposals + features on a dataset, per scenario and in parallel.
    Preprocess(PreprocessArgs),
    /// The network: forward + top-6 at batch 1 and at `--batch`, training steps at `--batch`
    /// (JAL-MTP: synthetic inputs of the model's shapes; LaneGCN: scenarios' inputs; medians).
    Model(ModelArgs),
}

/// Arguments of `jalmtp bench model`.
#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    /// The network: `jalmtp` (default), `lanegcn` (the paper's sizes) or `lanegcn-cpu`.
    #[arg(long, value_enum, default_value = "jalmtp")]
    pub model: super::train::ModelArg,
    /// Hidden size d of JAL-MTP (default 64, docs/SPEC.md#sizes-and-defaults; the demo preset: 32).
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// LaneGCN: the dataset whose first `--batch` scenarios are timed (default: that many
    /// simulated with `jalmtp simulate`'s defaults, seed 0, into a temporary folder).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Batch size of the batched forward and of the training steps.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Forward passes at batch 1 (a third as many, at least 3, at `--batch`).
    #[arg(long, default_value_t = 30)]
    pub reps: usize,
    /// Training steps timed.
    #[arg(long, default_value_t = 5)]
    pub train_steps: usize,
    /// Threads (0: one per core). Above 1, the table is followed by the scaling: the same
    /// benchmark at 1, 2, 4, ... and this many threads, each in a process of its own (a
    /// process has one thread pool), with the speed-up over one thread.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Parts each training batch is split into (default: one per thread on the CPU, 1 on a
    /// GPU; in the scaling, the same number at every thread count when given).
    #[arg(long)]
    pub parts: Option<usize>,
    /// Print one JSON object (`forward_b1_ms`, `forward_b32_ms`, `train_step_b32_ms`,
    /// `train_scenarios_per_s`, `protocol`, `device`, `threads`, `parts`, ...; `b32` is the
    /// `--batch` given) for `--threads` alone (no scaling) instead of a table.
    #[arg(long)]
    pub json: bool,
    // The network's lengths: av1 (20 + 30 steps, default) or av2 (50 + 60).
    #[command(flatten)]
    pub protocol: super::ProtocolArg,
    /// The device.
    #[command(flatten)]
    pub device: super::device::DeviceArgs,
}

/// Arguments of `jalmtp bench preprocess`.
#[derive(Debug, clap::Args)]
pub struct PreprocessArgs {
    /// Dataset folder.
    #[arg(long)]
    pub data: PathBuf,
    /// Passes over the dataset per measurement (the best pass is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Threads for the parallel measurement (0: rayon's default, one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// Runs `jalmtp bench`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.target {
        Target::Preprocess(a) => run_preprocess(a),
        Target::Model(a) => run_model(a),
    }
}

fn best_of<T>(
    repeat: usize,
    mut f: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<(Duration, T)> {
    let mut best: Option<(Duration, T)> = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let out = f()?;
        let d = t.elapsed();
        if best.as_ref().is_none_or(|(b, _)| d < *b) {
            best = Some((d, out));
        }
    }
    // repeat.max(1) >= 1 passes ran, so `best` is set.
    best.context("no pass ran")
}

fn run_preprocess(a: PreprocessArgs) -> anyhow::Result<()> {
    let cfg = FeatureConfig::default();
    let ds = Dataset::open(&a.data)
        .with_context(|| format!("{}: cannot open dataset", a.data.display()))?;
    let ds = super::safety::check_members(ds, &a.data, false)?;
    if ds.is_empty() {
        bail!("{}: no scenarios", a.data.display());
    }
    let n = ds.len();
    let load = |i: usize| {
        ds.load(i).with_context(|| {
            format!(
                "{}: cannot read scenario",
                ds.entries[i].scenario_path.display()
            )
        })
    };
    // Sequential stages.
    let (t_read, scenarios) = best_of(a.repeat, || {
        (0..n).map(load).collect::<anyhow::Result<Vec<_>>>()
    })?;
    let (t_graph, graphs) = best_of(a.repeat, || {
        Ok(scenarios
            .iter()
            .map(|s| LaneGraph::new(Arc::clone(&s.map)))
            .collect::<Vec<_>>())
    })?;
    let (t_prop, props) = best_of(a.repeat, || {
        scenarios
            .iter()
            .zip(&graphs)
            .map(|(s, g)| {
                propose_for_focal(s, g, &cfg).with_context(|| format!("scenario {}", s.id))
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    let (t_feat, _) = best_of(a.repeat, || {
        scenarios
            .iter()
            .zip(&graphs)
            .map(|(s, g)| extract(s, g, &cfg).with_context(|| format!("scenario {}", s.id)))
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    // Parallel end to end: read + graph + features (features include the proposals).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()
        .context("cannot start the thread pool")?;
    let threads = pool.current_num_threads();
    let (t_par, _) = best_of(a.repeat, || {
        pool.install(|| {
            (0..n)
                .into_par_iter()
                .map(|i| {
                    let s = load(i)?;
                    let g = LaneGraph::new(Arc::clone(&s.map));
                    extract(&s, &g, &cfg).with_context(|| format!("scenario {}", s.id))
                })
                .collect::<anyhow::Result<Vec<_>>>()
        })
    })?;
    let recall = proposal_recall(
        props
            .iter()
            .zip(&scenarios)
            .filter_map(|(p, s)| focal_final_position(s).map(|t| (p, t))),
        2.0,
    );
    let per = |d: Duration| d.as_secs_f64() * 1e6 / n as f64;
    let rate = |d: Duration| n as f64 / d.as_secs_f64();
    println!(
        "preprocess benchmark: {} ({n} scenarios, best of {})",
        a.data.display(),
        a.repeat.max(1)
    );
    println!();
    println!("| stage | us / scenario | scenarios / s |");
    println!("| --- | ---: | ---: |");
    for (name, d) in [
        ("read (parquet + map JSON), 1 thread", t_read),
        ("lane graph, 1 thread", t_graph),
        ("proposals, 1 thread", t_prop),
        ("features (incl. proposals), 1 thread", t_feat),
        (
            "read + graph + features, 1 thread (sum)",
            t_read + t_graph + t_feat,
        ),
    ] {
        println!("| {name} | {:.1} | {:.0} |", per(d), rate(d));
    }
    println!(
        "| read + graph + features, {threads} threads | {:.1} | {:.0} |",
        per(t_par),
        rate(t_par)
    );
    println!();
    match recall {
        Some(r) => println!(
            "proposal recall (final ground-truth position within 2 m of a proposal, N <= {}): {:.3}",
            cfg.proposals.max_proposals, r
        ),
        None => println!("proposal recall: no scenario with a ground-truth final position"),
    }
    Ok(())
}

fn run_model(a: ModelArgs) -> anyhow::Result<()> {
    if a.batch == 0 || a.hidden == 0 {
        bail!("--batch and --hidden must be >= 1");
    }
    let protocol = a.protocol.protocol.unwrap_or_default();
    if a.parts == Some(0) {
        bail!("--parts must be >= 1");
    }
    let cfg = jalmtp_model::JalMtpConfig {
        hidden: a.hidden,
        ..Default::default()
    }
    .with_protocol(protocol);
    if a.model != super::train::ModelArg::Jalmtp {
        return run_lanegcn(&a, protocol);
    }
    if a.threads > 0 {
        // The global pool: the network splits its work only outside the rayon pool, by the
        // global pool's thread count.
        rayon::ThreadPoolBuilder::new()
            .num_threads(a.threads)
            .build_global()
            .context("--threads: setting up the thread pool")?;
    }
    let spec = a.device.device;
    let device = spec.device().context("--device")?;
    let sizes = jalmtp_model::bench::BenchSizes {
        batch: a.batch,
        reps_forward: a.reps,
        reps_train: a.train_steps,
        parts: a.parts,
    };
    let t = jalmtp_model::bench::measure_on(&device, &spec.to_string(), &cfg, sizes)
        .with_context(|| format!("benchmarking the network on {spec}"))?;
    let heading = format!(
        "network d = {}, {} parameters, protocol {}, {}, {} threads, {} parts (medians)",
        a.hidden,
        t.params,
        protocol.describe(),
        t.device,
        t.threads,
        t.parts
    );
    print_model_timings(&a, protocol, t, &heading)
}

/// `jalmtp bench model --model lanegcn[-cpu]`: LaneGCN at `protocol` on the first `--batch`
/// scenarios of `--data` (or of a folder simulated at the protocol), on `--device`.
fn run_lanegcn(a: &ModelArgs, protocol: jalmtp_data::Protocol) -> anyhow::Result<()> {
    use jalmtp_model::inference::featurize_actor_map;
    use jalmtp_model::training::LaneGcnRunConfig;
    if let Some(p) = a.parts {
        bail!(
            "--parts {p}: LaneGCN computes each batch's gradients in one graph (batch parts are JAL-MTP's)"
        );
    }
    let cfg = match a.model {
        super::train::ModelArg::LanegcnCpu => LaneGcnRunConfig::cpu(Default::default()),
        _ => LaneGcnRunConfig::for_model(Default::default(), Default::default()),
    }
    .with_protocol(protocol);
    if a.threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(a.threads)
            .build_global()
            .context("--threads: setting up the thread pool")?;
    }
    let tmp = std::env::temp_dir().join(format!("jalmtp-bench-{}", std::process::id()));
    let dir = match &a.data {
        Some(d) => d.clone(),
        None => {
            jalmtp_sim::write_dataset(
                &jalmtp_sim::SimConfig::default().with_protocol(protocol),
                &tmp,
                0,
                a.batch as u64,
                None,
                &|| {},
            )
            .with_context(|| format!("simulating {} scenarios into {}", a.batch, tmp.display()))?;
            tmp.clone()
        }
    };
    let ds = Dataset::open(&dir).with_context(|| format!("--data {}", dir.display()))?;
    let n = a.batch.min(ds.len());
    let items = (0..n)
        .into_par_iter()
        .map(|i| -> anyhow::Result<_> {
            let s = ds.load(i)?;
            protocol.check_scenario(&s)?;
            Ok(featurize_actor_map(&s, &cfg.feature_config())?)
        })
        .collect::<anyhow::Result<Vec<_>>>()
        .with_context(|| format!("LaneGCN's inputs of {}", dir.display()));
    if a.data.is_none() {
        // Best effort: a leftover temporary folder is harmless.
        let _ = std::fs::remove_dir_all(&tmp);
    }
    let items = items?;
    if n < a.batch {
        bail!(
            "--data {}: {n} scenarios, fewer than --batch {}",
            dir.display(),
            a.batch
        );
    }
    let spec = a.device.device;
    let device = spec.device().context("--device")?;
    let t = jalmtp_model::bench::measure_lanegcn(
        &device,
        &spec.to_string(),
        &cfg,
        &items,
        a.batch,
        a.reps,
        a.train_steps,
    )
    .with_context(|| format!("benchmarking LaneGCN on {spec}"))?;
    let nodes: usize = items.iter().map(|f| f.num_nodes()).sum();
    let actors: usize = items.iter().map(|f| f.num_actors()).sum();
    let heading = format!(
        "LaneGCN {} channels, {} parameters, protocol {}, {}, {} threads; {} scenarios of {} ({:.0} lane nodes, {:.0} actors each; medians)",
        cfg.model.map_channels,
        t.params,
        protocol.describe(),
        t.device,
        t.threads,
        n,
        dir.display(),
        nodes as f64 / n as f64,
        actors as f64 / n as f64
    );
    print_model_timings(a, protocol, t, &heading)
}

/// Prints the model benchmark `t` at `protocol`: under `--json` one JSON line (with the
/// protocol), else `heading` and the table of measurements, then, with `--threads` above 1,
/// the thread-scaling table. Both networks' benchmarks print through it, so their tables keep
/// one layout.
fn print_model_timings(
    a: &ModelArgs,
    protocol: jalmtp_data::Protocol,
    t: jalmtp_model::bench::ModelTimings,
    heading: &str,
) -> anyhow::Result<()> {
    if a.json {
        let mut v = serde_json::to_value(t)?;
        v["protocol"] = protocol.name().into();
        println!("{v}");
        return Ok(());
    }
    println!("{heading}");
    println!("| measurement | value |");
    println!("| --- | --: |");
    println!("| forward + top-6, B = 1 | {:.2} ms |", t.forward_b1_ms);
    println!(
        "| forward + top-6, B = {} | {:.1} ms ({:.0} scenarios/s) |",
        t.batch,
        t.forward_b32_ms,
        t.batch as f64 * 1e3 / t.forward_b32_ms
    );
    println!(
        "| training step, B = {} | {:.1} ms ({:.1} scenarios/s) |",
        t.batch, t.train_step_b32_ms, t.train_scenarios_per_s
    );
    if a.threads > 1 {
        println!();
        print_scaling(a, t)?;
    }
    Ok(())
}

/// Thread counts of the scaling table: 1, 2, 4, ... below `n`, then `n`.
fn thread_counts(n: usize) -> Vec<usize> {
    let mut out: Vec<usize> = std::iter::successors(Some(1usize), |t| t.checked_mul(2))
        .take_while(|&t| t < n)
        .collect();
    out.push(n);
    out
}

/// The benchmark at each of [`thread_counts`], each in a child process of this binary (the
/// `--threads n` run already measured is `at_n`), as a table with the speed-up of training
/// over one thread and its efficiency (speed-up / threads).
fn print_scaling(a: &ModelArgs, at_n: jalmtp_model::bench::ModelTimings) -> anyhow::Result<()> {
    let exe =
        std::env::current_exe().context("finding this binary to rerun it per thread count")?;
    let mut rows = Vec::new();
    for t in thread_counts(a.threads) {
        if t == a.threads {
            rows.push(at_n.clone());
            continue;
        }
        let mut cmd = std::process::Command::new(&exe);
        cmd.args(["bench", "model", "--json"])
            .args(["--model", a.model.name()])
            .args(["--threads", &t.to_string()])
            .args(["--hidden", &a.hidden.to_string()])
            .args(["--batch", &a.batch.to_string()])
            .args(["--reps", &a.reps.to_string()])
            .args(["--train-steps", &a.train_steps.to_string()])
            .args(["--device", &a.device.device.to_string()])
            .args(["--protocol", a.protocol.protocol.unwrap_or_default().name()]);
        if let Some(p) = a.parts {
            cmd.args(["--parts", &p.to_string()]);
        }
        if let Some(d) = &a.data {
            cmd.arg("--data").arg(d);
        }
        let out = cmd
            .output()
            .with_context(|| format!("running {} bench model --threads {t}", exe.display()))?;
        if !out.status.success() {
            bail!(
                "bench model --threads {t} failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let row: jalmtp_model::bench::ModelTimings = serde_json::from_slice(&out.stdout)
            .with_context(|| format!("reading the --threads {t} run's JSON"))?;
        rows.push(row);
    }
    let base = rows
        .first()
        .map(|r| r.train_scenarios_per_s)
        .context("no scaling row")?;
    println!("scaling (training step, B = {}):", a.batch);
    println!(
        "| threads | parts | train step ms | scenarios/s | speed-up | efficiency | forward B = 1 ms |"
    );
    println!("| --: | --: | --: | --: | --: | --: | --: |");
    for r in &rows {
        let speedup = r.train_scenarios_per_s / base;
        println!(
            "| {} | {} | {:.1} | {:.1} | {:.2}x | {:.2} | {:.2} |",
            r.threads,
            r.parts,
            r.train_step_b32_ms,
            r.train_scenarios_per_s,
            speedup,
            speedup / r.threads.max(1) as f64,
            r.forward_b1_ms
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::thread_counts;

    #[test]
    fn scaling_thread_counts() {
        assert_eq!(thread_counts(1), vec![1]);
        assert_eq!(thread_counts(2), vec![1, 2]);
        assert_eq!(thread_counts(6), vec![1, 2, 4, 6]);
        assert_eq!(thread_counts(16), vec![1, 2, 4, 8, 16]);
    }
}
