//! Nearest-neighbour baseline (K = 6), as in the Argoverse paper: a training-set index of
//! agent-frame focal histories with their futures; a query's K nearest histories lend their
//! futures, turned into the query's frame.

use jalmtp_data::Scenario;
use jalmtp_data::features::AgentFrame;
use rayon::prelude::*;

use crate::error::{EvalError, Result};
use crate::ground_truth::ground_truth;
use crate::prediction::Prediction;
use crate::predictor::{Predictor, focal_track, observed_history, prediction_horizon};

/// Knobs of [`NearestNeighbor`] and its [`NnIndex`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NnConfig {
    /// Neighbours (trajectories) per prediction.
    pub k: usize,
    /// Last observed steps compared (shorter histories are padded with their first state).
    pub obs_steps: usize,
    /// The frame's heading is the direction of the mean of this many last displacements.
    pub heading_steps: usize,
    /// Steps to forecast; `None`: see [`prediction_horizon`].
    pub horizon: Option<usize>,
    /// Added to the distance in the inverse-distance probabilities, metres.
    pub distance_epsilon: f64,
    /// Never use an entry with the query's own scenario id (leave-one-out when the index was
    /// built on the evaluated set).
    pub exclude_same_scenario: bool,
    /// Also never use an entry of the query's focal track id: on sets cut from one log into
    /// overlapping windows (av2-real-dev) the same vehicle would otherwise be its own
    /// neighbour. Off by default: simulated sets may reuse track ids across scenarios.
    pub exclude_same_track: bool,
}

impl Default for NnConfig {
    fn default() -> Self {
        NnConfig {
            k: 6,
            obs_steps: 20,
            heading_steps: 5,
            horizon: None,
            distance_epsilon: 0.5,
            exclude_same_scenario: true,
            exclude_same_track: false,
        }
    }
}

/// One training example in its own agent frame.
#[derive(Debug, Clone, PartialEq)]
pub struct NnEntry {
    /// Scenario it came from.
    pub scenario_id: String,
    /// Focal track it came from.
    pub track_id: String,
    /// `[obs_steps, 2]` history, oldest first, last row (0, 0).
    pub history: Vec<[f64; 2]>,
    /// `[T_f, 2]` future.
    pub future: Vec<[f64; 2]>,
}

/// The training-set index (brute-force search: exact, and fast enough for tens of thousands
/// of entries with rayon).
#[derive(Debug, Clone, PartialEq)]
pub struct NnIndex {
    /// Entries.
    pub entries: Vec<NnEntry>,
    /// History steps of every entry.
    pub obs_steps: usize,
    /// Shortest future among the entries.
    pub future_steps: usize,
}

/// The agent frame of a history (`(timestep, position)` oldest first): origin at the last
/// position, heading along the mean of the last `heading_steps` displacements; when the agent
/// barely moved (< 0.1 m), along `fallback_heading` (the track's recorded heading) or +x.
pub fn history_frame(
    history: &[(usize, [f64; 2])],
    heading_steps: usize,
    fallback_heading: Option<f64>,
) -> AgentFrame {
    let n = history.len();
    let origin = history.last().map_or([0.0, 0.0], |h| h.1);
    let first = history[n.saturating_sub(heading_steps + 1)..]
        .first()
        .map_or(origin, |h| h.1);
    let d = [origin[0] - first[0], origin[1] - first[1]];
    let heading = if d[0].hypot(d[1]) >= 0.1 {
        d[1].atan2(d[0])
    } else {
        fallback_heading.unwrap_or(0.0)
    };
    AgentFrame { origin, heading }
}

/// `obs_steps` local positions at timesteps `t_last - obs_steps + 1 ..= t_last`, each missing
/// step filled with the nearest earlier state (the first state before the track starts).
fn local_history(
    history: &[(usize, [f64; 2])],
    frame: &AgentFrame,
    obs_steps: usize,
) -> Vec<[f64; 2]> {
    let t_last = history.last().map_or(0, |h| h.0) as i64;
    let mut j = 0;
    (0..obs_steps)
        .map(|i| {
            let t = t_last - (obs_steps - 1 - i) as i64;
            while j + 1 < history.len() && (history[j + 1].0 as i64) <= t {
                j += 1;
            }
            frame.to_local(history[j].1)
        })
        .collect()
}

fn recorded_heading(scenario: &Scenario) -> Option<f64> {
    let focal = scenario.tracks.get(scenario.focal_index)?;
    focal
        .states
        .iter()
        .rev()
        .find(|s| s.timestep < scenario.num_observed)
        .and_then(|s| s.heading)
}

impl NnIndex {
    /// An empty index comparing `obs_steps` steps.
    pub fn new(obs_steps: usize) -> Self {
        NnIndex {
            entries: Vec::new(),
            obs_steps,
            future_steps: usize::MAX,
        }
    }

    /// Adds a scenario's focal track. Returns `Ok(false)` (and adds nothing) when its future is
    /// missing or incomplete: a training scenario without ground truth teaches nothing.
    pub fn add(&mut self, scenario: &Scenario, cfg: &NnConfig) -> Result<bool> {
        let Ok(gt) = ground_truth(scenario) else {
            return Ok(false);
        };
        let history = observed_history(scenario)?;
        let frame = history_frame(&history, cfg.heading_steps, recorded_heading(scenario));
        self.future_steps = self.future_steps.min(gt.future.len());
        self.entries.push(NnEntry {
            scenario_id: scenario.id.clone(),
            track_id: gt.track_id.clone(),
            history: local_history(&history, &frame, self.obs_steps),
            future: gt.future.iter().map(|&p| frame.to_local(p)).collect(),
        });
        Ok(true)
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether it has no entry.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// Nearest neighbour on a training index.
#[derive(Debug, Clone)]
pub struct NearestNeighbor {
    /// The training index.
    pub index: NnIndex,
    /// Configuration.
    pub config: NnConfig,
}

impl NearestNeighbor {
    /// A predictor over `index`; errors when it is empty or `k = 0`.
    pub fn new(index: NnIndex, config: NnConfig) -> Result<Self> {
        if index.is_empty() {
            return Err(EvalError::Config(
                "nearest neighbour needs a non-empty training set".into(),
            ));
        }
        if config.k == 0 {
            return Err(EvalError::Config("nearest neighbour needs k >= 1".into()));
        }
        Ok(NearestNeighbor { index, config })
    }

    /// Indexes the focal tracks of `train` (comparing `config.obs_steps` steps) and returns
    /// the predictor with the number of scenarios skipped for want of a complete future (see
    /// [`NnIndex::add`]). The one way every caller (CLI, library, experiment) builds it.
    pub fn fit<'a>(
        train: impl IntoIterator<Item = &'a Scenario>,
        config: NnConfig,
    ) -> Result<(Self, usize)> {
        let mut index = NnIndex::new(config.obs_steps);
        let mut skipped = 0;
        for s in train {
            if !index.add(s, &config)? {
                skipped += 1;
            }
        }
        Ok((Self::new(index, config)?, skipped))
    }
}

/// Root of the summed squared distances between two equally long local histories, metres.
fn history_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
        .sum::<f64>()
        .sqrt()
}

impl Predictor for NearestNeighbor {
    fn name(&self) -> &str {
        "nn"
    }

    fn predict(&self, scenario: &Scenario) -> Result<Prediction> {
        let cfg = &self.config;
        let horizon = prediction_horizon(scenario, cfg.horizon);
        if horizon > self.index.future_steps {
            return Err(EvalError::scenario(
                &scenario.id,
                format!(
                    "nearest neighbour: training futures have {} steps, {horizon} asked",
                    self.index.future_steps
                ),
            ));
        }
        let history = observed_history(scenario)?;
        let frame = history_frame(&history, cfg.heading_steps, recorded_heading(scenario));
        let query = local_history(&history, &frame, self.index.obs_steps);
        let track = &focal_track(scenario)?.id;
        let mut dists: Vec<(f64, usize)> = self
            .index
            .entries
            .par_iter()
            .enumerate()
            .filter(|(_, e)| !(cfg.exclude_same_scenario && e.scenario_id == scenario.id))
            .filter(|(_, e)| !(cfg.exclude_same_track && &e.track_id == track))
            .map(|(i, e)| (history_distance(&query, &e.history), i))
            .collect();
        if dists.is_empty() {
            return Err(EvalError::scenario(
                &scenario.id,
                "nearest neighbour: no training entry other than the scenario itself",
            ));
        }
        let k = cfg.k.min(dists.len());
        if k < dists.len() {
            dists.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            dists.truncate(k);
        }
        dists.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let weights: Vec<f64> = dists
            .iter()
            .map(|(d, _)| 1.0 / (d + cfg.distance_epsilon.max(1e-9)))
            .collect();
        let sum: f64 = weights.iter().sum();
        let trajectories = dists
            .iter()
            .map(|&(_, i)| {
                self.index.entries[i].future[..horizon]
                    .iter()
                    .map(|&p| frame.to_global(p))
                    .collect()
            })
            .collect();
        Ok(Prediction {
            scenario_id: scenario.id.clone(),
            track_id: focal_track(scenario)?.id.clone(),
            trajectories,
            probabilities: weights.iter().map(|w| w / sum).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::test_util::scenario_from_positions;

    /// A 50-step track: 20 observed at `speed` m/step along `heading` from `start`, then a
    /// future that keeps going and drifts `drift` m/step to the left.
    fn track(start: [f64; 2], heading: f64, speed: f64, drift: f64, id: &str) -> Scenario {
        let (s, c) = heading.sin_cos();
        let pos: Vec<[f64; 2]> = (0..50)
            .map(|t| {
                let x = speed * t as f64;
                let y = if t >= 20 {
                    drift * (t - 19) as f64
                } else {
                    0.0
                };
                [start[0] + c * x - s * y, start[1] + s * x + c * y]
            })
            .collect();
        let mut sc = scenario_from_positions(&pos, 20, 50);
        sc.id = id.into();
        sc
    }

    #[test]
    fn finds_the_same_motion_in_another_place_and_heading() {
        let cfg = NnConfig {
            k: 2,
            ..NnConfig::default()
        };
        let mut index = NnIndex::new(cfg.obs_steps);
        // Slow & drifting left, fast & straight, and a stationary one.
        assert!(
            index
                .add(&track([0.0, 0.0], 0.0, 0.5, 0.2, "slow"), &cfg)
                .unwrap()
        );
        assert!(
            index
                .add(&track([9.0, 9.0], 1.0, 1.5, 0.0, "fast"), &cfg)
                .unwrap()
        );
        assert!(
            index
                .add(&track([0.0, 0.0], 0.0, 0.0, 0.0, "still"), &cfg)
                .unwrap()
        );
        let mut no_future = track([0.0, 0.0], 0.0, 1.0, 0.0, "nofuture");
        no_future.num_timesteps = 20;
        assert!(!index.add(&no_future, &cfg).unwrap());
        assert_eq!((index.len(), index.future_steps), (3, 30));
        let nn = NearestNeighbor::new(index, cfg).unwrap();
        // A slow query facing south elsewhere: the best neighbour is "slow", whose future in
        // the query's frame drifts to the query's left (east, for a southbound agent).
        let q = track([100.0, 50.0], -std::f64::consts::FRAC_PI_2, 0.5, 0.0, "q");
        let p = nn.predict(&q).unwrap();
        assert_eq!(p.k(), 2);
        assert!(p.probabilities[0] > p.probabilities[1]);
        let end = p.trajectories[0][29];
        let last = [100.0, 50.0 - 0.5 * 19.0];
        assert!((end[0] - (last[0] + 0.2 * 30.0)).abs() < 1e-6, "{end:?}");
        assert!((end[1] - (last[1] - 0.5 * 30.0)).abs() < 1e-6, "{end:?}");
        assert!((p.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn leave_one_out_and_errors() {
        let cfg = NnConfig::default();
        let mut index = NnIndex::new(cfg.obs_steps);
        let a = track([0.0, 0.0], 0.0, 1.0, 0.0, "a");
        index.add(&a, &cfg).unwrap();
        let nn = NearestNeighbor::new(index.clone(), cfg.clone()).unwrap();
        // Its own scenario is excluded, and nothing else is left.
        assert!(nn.predict(&a).is_err());
        let b = track([0.0, 0.0], 0.0, 1.0, 0.1, "b");
        let p = nn.predict(&b).unwrap();
        assert_eq!(p.k(), 1, "k is capped by the index size");
        // Both test tracks are "focal": excluding the same track leaves nothing.
        let same_track = NearestNeighbor::new(
            index.clone(),
            NnConfig {
                exclude_same_track: true,
                ..cfg.clone()
            },
        )
        .unwrap();
        assert!(same_track.predict(&b).is_err());
        // Horizon beyond the training futures.
        let long = NearestNeighbor::new(
            index,
            NnConfig {
                horizon: Some(31),
                ..cfg.clone()
            },
        )
        .unwrap();
        assert!(long.predict(&b).is_err());
        assert!(NearestNeighbor::new(NnIndex::new(20), cfg).is_err());
    }

    #[test]
    fn fit_indexes_what_has_a_future_and_counts_the_rest() {
        let a = track([0.0, 0.0], 0.0, 1.0, 0.0, "a");
        let b = track([5.0, 0.0], 0.3, 0.5, 0.1, "b");
        // Observed only: no future to learn from.
        let mut short = track([0.0, 0.0], 0.0, 1.0, 0.0, "short");
        short.tracks[0].states.truncate(20);
        let cfg = NnConfig {
            obs_steps: 10,
            ..NnConfig::default()
        };
        let (nn, skipped) = NearestNeighbor::fit([&a, &short, &b], cfg.clone()).unwrap();
        assert_eq!((nn.index.len(), skipped), (2, 1));
        assert_eq!(nn.index.obs_steps, 10);
        assert_eq!(nn.index.entries[1].scenario_id, "b");
        // Nothing usable is the constructor's error; a future with no history names its scenario.
        assert!(NearestNeighbor::fit([&short], cfg.clone()).is_err());
        let mut broken = track([0.0, 0.0], 0.0, 1.0, 0.0, "broken");
        broken.tracks[0].states.retain(|s| s.timestep >= 20);
        let e = NearestNeighbor::fit([&a, &broken], cfg).unwrap_err();
        assert!(e.to_string().contains("broken"), "{e}");
    }

    #[test]
    fn history_gaps_are_filled() {
        let frame = AgentFrame {
            origin: [0.0, 0.0],
            heading: 0.0,
        };
        let h = [(2, [2.0, 0.0]), (4, [4.0, 0.0])];
        let l = local_history(&h, &frame, 4);
        assert_eq!(l, vec![[2.0, 0.0], [2.0, 0.0], [2.0, 0.0], [4.0, 0.0]]);
        let f = history_frame(&[(0, [0.0, 0.0]), (1, [0.0, 0.01])], 5, Some(1.0));
        assert_eq!(f.heading, 1.0);
    }
}
