//! `jalmtp inspect`: a readable summary of a scenario file or folder, an AV1 CSV, or a dataset.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};
use jalmtp_data::Dataset;
use jalmtp_data::features::{FeatureConfig, propose_for_focal};
use jalmtp_data::geometry::polyline_length;
use jalmtp_data::map::LaneGraph;
use jalmtp_data::map::proposals::STEP_S;
use jalmtp_data::scenario::Scenario;

/// Arguments of `jalmtp inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A scenario folder, a scenario parquet, a dataset folder, or an AV1 CSV (with --av1-map).
    pub path: PathBuf,
    /// Argoverse 1 city vector map (XML) for AV1 CSV input.
    #[arg(long)]
    pub av1_map: Option<PathBuf>,
    /// Refuse a dataset with a member that holds no scenario (default: warn and skip it).
    #[arg(long)]
    pub strict: bool,
}

/// Runs `jalmtp inspect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = FeatureConfig::default();
    let path = &args.path;
    if !path.exists() {
        bail!("{}: no such file or folder", path.display());
    }
    let ds = match &args.av1_map {
        Some(map) => Dataset::open_av1(path, map).with_context(|| {
            format!(
                "{}: cannot open AV1 data with map {}",
                path.display(),
                map.display()
            )
        })?,
        None => {
            if path.extension().is_some_and(|e| e == "csv") {
                bail!(
                    "{}: an AV1 CSV needs its city map: pass --av1-map XML",
                    path.display()
                );
            }
            Dataset::open(path).with_context(|| format!("{}: cannot open", path.display()))?
        }
    };
    let ds = super::safety::check_members(ds, path, args.strict)?;
    let load = |i: usize| {
        ds.load(i).with_context(|| {
            format!(
                "{}: cannot read scenario",
                ds.entries[i].scenario_path.display()
            )
        })
    };
    if ds.len() == 1 {
        print!("{}", summary(&load(0)?, &cfg));
        return Ok(());
    }
    let scenarios = (0..ds.len())
        .map(load)
        .collect::<anyhow::Result<Vec<_>>>()?;
    print!("{}", dataset_summary(path, &scenarios, &cfg));
    Ok(())
}

/// Speed of the focal agent at the last observed step, m/s: the velocity field where the
/// format has one, else the last observed displacement.
fn focal_speed(sc: &Scenario) -> Option<f64> {
    let t0 = sc.num_observed.checked_sub(1)?;
    let f = sc.focal();
    let s0 = f.state_at(t0)?;
    if let Some(v) = s0.velocity {
        return Some(v[0].hypot(v[1]));
    }
    let prev = f
        .states
        .iter()
        .rev()
        .find(|s| s.timestep < t0 && s.observed)?;
    let dt = (t0 - prev.timestep) as f64 * STEP_S;
    Some(jalmtp_data::geometry::dist(s0.position, prev.position) / dt)
}

/// Multi-line summary of one scenario.
pub fn summary(sc: &Scenario, cfg: &FeatureConfig) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(out, "scenario   {}", sc.id);
    let _ = writeln!(out, "city       {}", sc.city);
    let _ = writeln!(
        out,
        "steps      {} observed / {} total ({:?})",
        sc.num_observed, sc.num_timesteps, sc.source
    );
    let mut by_type: BTreeMap<&str, usize> = BTreeMap::new();
    let mut by_cat: BTreeMap<String, usize> = BTreeMap::new();
    for t in &sc.tracks {
        *by_type.entry(t.object_type.as_av2_str()).or_default() += 1;
        *by_cat
            .entry(format!("{:?}", t.category).to_lowercase())
            .or_default() += 1;
    }
    let join = |m: &dyn Fn() -> Vec<String>| m().join(", ");
    let _ = writeln!(
        out,
        "tracks     {}: {}",
        sc.tracks.len(),
        join(&|| by_type.iter().map(|(k, v)| format!("{k} {v}")).collect())
    );
    let _ = writeln!(
        out,
        "categories {}",
        join(&|| by_cat.iter().map(|(k, v)| format!("{k} {v}")).collect())
    );
    let speed = focal_speed(sc).map_or("unknown".to_string(), |v| format!("{v:.2} m/s"));
    let _ = writeln!(
        out,
        "focal      {} ({}), speed at t0 {speed}",
        sc.focal().id,
        sc.focal().object_type.as_av2_str()
    );
    let (links, neighbours) = sc.map.dangling_references();
    let _ = writeln!(
        out,
        "lanes      {} ({links} successor/predecessor and {neighbours} neighbour references \
         to lanes outside the map)",
        sc.map.lanes.len()
    );
    let graph = LaneGraph::new(Arc::clone(&sc.map));
    match propose_for_focal(sc, &graph, cfg) {
        Ok(p) => {
            let lens: Vec<String> = p
                .lanes
                .iter()
                .map(|l| format!("{:.1} m", polyline_length(&l.polyline)))
                .collect();
            let _ = writeln!(
                out,
                "proposals  {}{}: lengths {}",
                p.lanes.len(),
                if p.is_virtual { " (virtual)" } else { "" },
                lens.join(", ")
            );
        }
        Err(e) => {
            let _ = writeln!(out, "proposals  none: {e}");
        }
    }
    out
}

/// One line per scenario plus totals.
pub fn dataset_summary(path: &Path, scenarios: &[Scenario], cfg: &FeatureConfig) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "dataset {} ({} scenarios)",
        path.display(),
        scenarios.len()
    );
    let (mut tracks, mut virt, mut props, mut failed) = (0usize, 0usize, 0usize, 0usize);
    let mut cities: BTreeMap<&str, usize> = BTreeMap::new();
    for sc in scenarios {
        tracks += sc.tracks.len();
        *cities.entry(sc.city.as_str()).or_default() += 1;
        let graph = LaneGraph::new(Arc::clone(&sc.map));
        let p = propose_for_focal(sc, &graph, cfg);
        let prop = match &p {
            Ok(p) => {
                props += p.lanes.len();
                virt += usize::from(p.is_virtual);
                format!("{}{}", p.lanes.len(), if p.is_virtual { "v" } else { "" })
            }
            Err(_) => {
                failed += 1;
                "error".to_string()
            }
        };
        let speed = focal_speed(sc).map_or("?".to_string(), |v| format!("{v:.1}"));
        let _ = writeln!(
            out,
            "{}  {}  {}/{} steps  {} tracks  focal {} {} m/s  {} lanes  proposals {}",
            sc.id,
            sc.city,
            sc.num_observed,
            sc.num_timesteps,
            sc.tracks.len(),
            sc.focal().id,
            speed,
            sc.map.lanes.len(),
            prop
        );
    }
    let cities: Vec<String> = cities.iter().map(|(k, v)| format!("{k} {v}")).collect();
    let _ = writeln!(
        out,
        "total: {} scenarios, {} tracks, cities: {}, {} proposals ({} virtual sets, {} failed)",
        scenarios.len(),
        tracks,
        cities.join(", "),
        props,
        virt,
        failed
    );
    out
}
