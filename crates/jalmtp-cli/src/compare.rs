//! `jalmtp plot --compare`: the paper's qualitative figure. For one scene of each kind (turn,
//! fork, intersection, deceleration), picked from the data by rule (never by how the models
//! do), LaneGCN's six forecasts, JAL-MTP's N x K candidates ("Ours_all", faint, its reachable
//! lanes dotted) and JAL-MTP's final six, side by side.
//!
//! The rules, on the focal agent's observed and true future track (the first rule a scene
//! meets is its kind; per kind the first scenes in id order are drawn):
//! - deceleration: at least 4 m/s at t = 0 and at most half that over the last 0.5 s;
//! - turn: at least 10 m travelled and the heading turned by 45 degrees or more;
//! - intersection: at least 10 m travelled, the heading within 20 degrees, and the future
//!   passing within 1.5 m of the centerline of a lane marked as inside an intersection;
//! - fork: the heading within 45 degrees and two of JAL-MTP's lane proposals ending more than
//!   5 m apart (the road splits ahead).

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, bail};
use jalmtp_data::geometry;
use jalmtp_data::map::LaneGraph;
use jalmtp_data::{Dataset, Scenario};
use jalmtp_eval::Prediction;
use jalmtp_model::Selection;
use jalmtp_model::inference::ModelPredictor;
use jalmtp_model::training::Network;
use jalmtp_plot::{ComparePlot, CompareRow, ImageFormat, save};

/// The scene kinds of the paper's figure, in the order the rules are tried.
pub const KINDS: [&str; 4] = ["deceleration", "turn", "intersection", "fork"];

/// Speed over the `n` steps ending at step `last` of `pts` (10 Hz), m/s.
fn speed(pts: &[[f64; 2]], last: usize, n: usize) -> Option<f64> {
    let first = last.checked_sub(n)?;
    Some(geometry::dist(*pts.get(last)?, *pts.get(first)?) / jalmtp_data::time::seconds(n))
}

/// Heading of the displacement over the `n` steps ending at `last`, radians.
fn heading(pts: &[[f64; 2]], last: usize, n: usize) -> Option<f64> {
    let (a, b) = (*pts.get(last.checked_sub(n)?)?, *pts.get(last)?);
    (geometry::dist(a, b) > 0.5).then(|| (b[1] - a[1]).atan2(b[0] - a[0]))
}

/// The kind of `s` by the module's rules (`proposals`: JAL-MTP's, map frame), if any.
pub fn scene_kind(s: &Scenario, proposals: &[Vec<[f64; 2]>]) -> Option<&'static str> {
    let focal = s.focal();
    let t0 = s.num_observed.checked_sub(1)?;
    let end = s.num_timesteps.checked_sub(1)?;
    if end <= t0 {
        return None;
    }
    // Positions by timestep; a scene with a gap in the focal track is not classified.
    let pts: Vec<[f64; 2]> = (0..=end)
        .map(|t| focal.state_at(t).map(|st| st.position))
        .collect::<Option<_>>()?;
    let v0 = speed(&pts, t0, 5)?;
    let v_end = speed(&pts, end, 5)?;
    if v0 >= 4.0 && v_end <= 0.5 * v0 {
        return Some("deceleration");
    }
    let travelled = geometry::polyline_length(&pts[t0..]);
    let turn = match (heading(&pts, t0, 5), heading(&pts, end, 5)) {
        (Some(a), Some(b)) => geometry::wrap_angle(b - a).abs().to_degrees(),
        _ => return None,
    };
    if travelled >= 10.0 && turn >= 45.0 {
        return Some("turn");
    }
    if travelled >= 10.0 && turn < 20.0 {
        let graph = LaneGraph::new(Arc::clone(&s.map));
        let crosses = pts[t0..].iter().any(|p| {
            graph
                .lanes_near(*p, 1.5)
                .iter()
                .any(|&(i, _)| s.map.lanes[i].is_intersection)
        });
        if crosses {
            return Some("intersection");
        }
    }
    let ends: Vec<[f64; 2]> = proposals.iter().filter_map(|p| p.last().copied()).collect();
    let apart = ends
        .iter()
        .enumerate()
        .any(|(i, a)| ends[i + 1..].iter().any(|b| geometry::dist(*a, *b) > 5.0));
    (turn < 45.0 && apart).then_some("fork")
}

fn load(path: &Path, want: Network, flag: &str) -> anyhow::Result<ModelPredictor> {
    let m = ModelPredictor::load(path)
        .with_context(|| format!("{flag} {}: loading the model", path.display()))?;
    if m.network() != want {
        bail!(
            "{flag} {}: a {} run, not {}",
            path.display(),
            m.network().name(),
            want.name()
        );
    }
    Ok(m)
}

/// A scene chosen for the figure: its kind, the scenario, JAL-MTP's lane proposals.
struct Picked {
    kind: &'static str,
    scenario: Scenario,
    proposals: Vec<Vec<[f64; 2]>>,
}

/// What `jalmtp plot --compare` draws with.
pub struct CompareArgs<'a> {
    /// The dataset.
    pub data: &'a Path,
    /// LaneGCN's run.
    pub lanegcn: &'a Path,
    /// JAL-MTP's run.
    pub jalmtp: &'a Path,
    /// Scenes per kind.
    pub per_kind: usize,
    /// Output folder.
    pub out: &'a Path,
    /// Image format.
    pub format: ImageFormat,
    /// One panel's size, pixels.
    pub panel: (u32, u32),
}

/// Writes `OUT/compare.<ext>`; prints the scenes drawn and the kinds not found.
pub fn run(a: &CompareArgs<'_>) -> anyhow::Result<()> {
    if a.per_kind == 0 {
        bail!("--per-kind must be at least 1");
    }
    let lane = load(a.lanegcn, Network::LaneGcn, "--lanegcn")?;
    let jal = load(a.jalmtp, Network::JalMtp, "--jalmtp")?;
    let Some(features) = jal.feature_config().cloned() else {
        bail!("--jalmtp {}: not a JAL-MTP run", a.jalmtp.display());
    };
    let all = jal
        .clone()
        .with_selection(Selection::TopK)
        .and_then(|m| {
            let n = m.max_k();
            m.with_k(n)
        })
        .context("--jalmtp: every candidate")?;
    let most = jal.max_k();
    let six = jal.with_k(6.min(most)).context("--jalmtp: six forecasts")?;
    let ds =
        Dataset::open(a.data).with_context(|| format!("opening dataset {}", a.data.display()))?;
    let mut picked: Vec<Picked> = Vec::new();
    for i in 0..ds.len() {
        if KINDS
            .iter()
            .all(|k| picked.iter().filter(|p| p.kind == *k).count() >= a.per_kind)
        {
            break;
        }
        let Ok(s) = ds.load(i) else { continue };
        let proposals = crate::proposals::focal_proposals(&s, &features);
        let Some(kind) = scene_kind(&s, &proposals) else {
            continue;
        };
        if picked.iter().filter(|p| p.kind == kind).count() < a.per_kind {
            picked.push(Picked {
                kind,
                scenario: s,
                proposals,
            });
        }
    }
    picked.sort_by_key(|p| KINDS.iter().position(|k| *k == p.kind));
    if picked.is_empty() {
        bail!(
            "{}: no scene of any kind ({}) to draw",
            a.data.display(),
            KINDS.join(", ")
        );
    }
    let scenes: Vec<Scenario> = picked.iter().map(|p| p.scenario.clone()).collect();
    let predict = |m: &ModelPredictor, what: &str| -> anyhow::Result<Vec<Prediction>> {
        m.predict_many(&scenes)
            .into_iter()
            .zip(&scenes)
            .map(|(p, s)| p.with_context(|| format!("{what}: scenario {}", s.id)))
            .collect()
    };
    let lane_sets = predict(&lane, "LaneGCN")?;
    // Candidates on padded lanes have probability ~0: not drawn.
    let all_sets: Vec<Prediction> = predict(&all, "JAL-MTP candidates")?
        .into_iter()
        .map(|p| {
            let keep: Vec<usize> = (0..p.probabilities.len())
                .filter(|&k| p.probabilities[k] > 1e-6)
                .collect();
            Prediction {
                trajectories: keep.iter().map(|&k| p.trajectories[k].clone()).collect(),
                probabilities: keep.iter().map(|&k| p.probabilities[k]).collect(),
                ..p
            }
        })
        .collect();
    let six_sets = predict(&six, "JAL-MTP")?;
    let rows: Vec<CompareRow<'_>> = picked
        .iter()
        .zip(&scenes)
        .enumerate()
        .map(|(i, (p, s))| CompareRow {
            kind: p.kind.to_string(),
            scenario: s,
            lanegcn: &lane_sets[i],
            candidates: &all_sets[i],
            ours: &six_sets[i],
            proposals: p.proposals.clone(),
        })
        .collect();
    let plot = ComparePlot::new(rows, a.panel)?;
    let file = a.out.join(format!("compare.{}", a.format.extension()));
    save(&plot, &file, a.format).with_context(|| format!("writing {}", file.display()))?;
    for p in &picked {
        println!("{}: {}", p.kind, p.scenario.id);
    }
    for k in KINDS {
        if !picked.iter().any(|p| p.kind == k) {
            println!("{k}: no scene of this kind in {}", a.data.display());
        }
    }
    println!("{}", file.display());
    Ok(())
}
