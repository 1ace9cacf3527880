//! Lane-following constant velocity (K = 6): one trajectory per lane proposal, driven along the
//! proposal's centerline at the agent's current speed, with probabilities from how well the
//! lane matches the history; padded with speed variations when there are fewer lanes than K.

use jalmtp_data::Scenario;
use jalmtp_data::geometry::{cumulative_lengths, heading_at, point_at, project, wrap_angle};
use jalmtp_data::map::proposals::propose;
use jalmtp_data::map::{LaneGraph, ProposalConfig, Proposals};

use crate::error::{EvalError, Result};
use crate::prediction::{Prediction, Trajectory};
use crate::predictor::{
    Predictor, focal_track, observed_history_to_last, prediction_horizon, velocity_per_step,
};

/// Knobs of [`LaneCv`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LaneCvConfig {
    /// Trajectories per prediction.
    pub k: usize,
    /// Speed is the mean over this many last observed steps.
    pub window: usize,
    /// Steps to forecast; `None`: see [`prediction_horizon`].
    pub horizon: Option<usize>,
    /// The agent's offset from the centerline fades out linearly over this many steps.
    pub offset_decay_steps: usize,
    /// Std-dev of the lateral distance in the alignment score, metres.
    pub sigma_lateral: f64,
    /// Std-dev of the heading difference in the alignment score, radians.
    pub sigma_heading: f64,
    /// Below this speed (m/s) the heading is unknown and only the distance counts.
    pub min_speed_for_heading: f64,
    /// Speed factors of the padding trajectories, used in order.
    pub speed_factors: Vec<f64>,
    /// A padding trajectory's weight is its lane's weight times this.
    pub padding_weight: f64,
    /// Lane proposal search.
    pub proposals: ProposalConfig,
}

impl Default for LaneCvConfig {
    fn default() -> Self {
        LaneCvConfig {
            k: 6,
            window: 5,
            horizon: None,
            offset_decay_steps: 10,
            sigma_lateral: 1.5,
            sigma_heading: 0.5,
            min_speed_for_heading: 1.0,
            speed_factors: vec![0.7, 1.3, 0.4, 1.6, 0.0, 2.0],
            padding_weight: 0.3,
            proposals: ProposalConfig::default(),
        }
    }
}

/// Lane-following constant velocity.
#[derive(Debug, Clone, Default)]
pub struct LaneCv {
    /// Configuration.
    pub config: LaneCvConfig,
}

/// Drives `polyline` from the projection of `p0` at `speed` metres per step for `horizon`
/// steps; the initial offset from the centerline fades out over `decay` steps (0: none).
/// `None` for polylines of fewer than 2 points.
pub fn follow_lane(
    polyline: &[[f64; 2]],
    p0: [f64; 2],
    speed: f64,
    horizon: usize,
    steps_ahead: usize,
    decay: usize,
) -> Option<Vec<[f64; 2]>> {
    let proj = project(polyline, p0)?;
    let cum = cumulative_lengths(polyline);
    let c0 = point_at(polyline, &cum, proj.s);
    let off = [p0[0] - c0[0], p0[1] - c0[1]];
    Some(
        (0..horizon)
            .map(|i| {
                let j = (steps_ahead + i) as f64;
                let c = point_at(polyline, &cum, proj.s + speed * j);
                let fade = if decay == 0 {
                    0.0
                } else {
                    (1.0 - j / decay as f64).max(0.0)
                };
                [c[0] + off[0] * fade, c[1] + off[1] * fade]
            })
            .collect(),
    )
}

/// Alignment weight of a lane: `exp(-d^2 / 2 sd^2 - dtheta^2 / 2 sh^2)` with `d` the distance
/// of `p0` to the lane and `dtheta` the difference between `heading` (when known) and the lane
/// direction at the projection.
pub fn alignment_weight(
    polyline: &[[f64; 2]],
    p0: [f64; 2],
    heading: Option<f64>,
    cfg: &LaneCvConfig,
) -> f64 {
    let Some(proj) = project(polyline, p0) else {
        return 0.0;
    };
    let mut e = 0.5 * (proj.distance / cfg.sigma_lateral).powi(2);
    if let Some(h) = heading {
        let cum = cumulative_lengths(polyline);
        let d = wrap_angle(h - heading_at(polyline, &cum, proj.s));
        e += 0.5 * (d / cfg.sigma_heading).powi(2);
    }
    (-e).exp()
}

/// The lane-CV forecast from given `proposals` (pure: the [`Predictor`] impl computes the
/// proposals, tests pass their own). `history` is `(timestep, position)` oldest first.
pub fn lane_cv_trajectories(
    history: &[(usize, [f64; 2])],
    num_observed: usize,
    horizon: usize,
    proposals: &Proposals,
    cfg: &LaneCvConfig,
) -> Result<(Vec<Trajectory>, Vec<f64>)> {
    if cfg.k == 0 {
        return Err(EvalError::Config("lane-cv needs k >= 1".into()));
    }
    let Some(&(t_last, p0)) = history.last() else {
        return Err(EvalError::Config("empty history".into()));
    };
    let v = velocity_per_step(history, cfg.window);
    let speed = v[0].hypot(v[1]);
    let heading = (jalmtp_data::time::per_second(speed) >= cfg.min_speed_for_heading)
        .then(|| v[1].atan2(v[0]));
    let ahead = num_observed.saturating_sub(t_last);
    let ahead = ahead.max(1);
    // (trajectory, weight, lane polyline) per usable lane, best first.
    let mut lanes: Vec<(Trajectory, f64, &[[f64; 2]])> = proposals
        .lanes
        .iter()
        .filter_map(|l| {
            let t = follow_lane(
                &l.polyline,
                p0,
                speed,
                horizon,
                ahead,
                cfg.offset_decay_steps,
            )?;
            // A small floor keeps every lane's probability positive and the sum non-zero.
            let w = alignment_weight(&l.polyline, p0, heading, cfg) + 1e-6;
            Some((t, w, l.polyline.as_slice()))
        })
        .collect();
    lanes.sort_by(|a, b| b.1.total_cmp(&a.1));
    lanes.truncate(cfg.k);
    let mut trajs: Vec<Vec<[f64; 2]>> = Vec::with_capacity(cfg.k);
    let mut weights: Vec<f64> = Vec::with_capacity(cfg.k);
    if lanes.is_empty() {
        // No usable lane: straight constant velocity, padded with speed variations below.
        let cv = crate::baselines::cv::extrapolate((t_last, p0), v, num_observed, horizon);
        trajs.push(cv);
        weights.push(1.0);
    }
    for (t, w, _) in &lanes {
        trajs.push(t.clone());
        weights.push(*w);
    }
    let mut f = 0;
    while trajs.len() < cfg.k && f < cfg.speed_factors.len() * lanes.len().max(1) {
        let factor = cfg.speed_factors[f % cfg.speed_factors.len()];
        let lane = f / cfg.speed_factors.len();
        f += 1;
        let (t, w) = match lanes.get(lane) {
            Some((_, w, poly)) => match follow_lane(
                poly,
                p0,
                speed * factor,
                horizon,
                ahead,
                cfg.offset_decay_steps,
            ) {
                Some(t) => (t, *w),
                None => continue,
            },
            None => {
                let vf = [v[0] * factor, v[1] * factor];
                (
                    crate::baselines::cv::extrapolate((t_last, p0), vf, num_observed, horizon),
                    1.0,
                )
            }
        };
        trajs.push(t);
        weights.push(w * cfg.padding_weight);
    }
    let sum: f64 = weights.iter().sum();
    let probs = weights.iter().map(|w| w / sum).collect();
    Ok((trajs, probs))
}

impl Predictor for LaneCv {
    fn name(&self) -> &str {
        "lane-cv"
    }

    fn predict(&self, scenario: &Scenario) -> Result<Prediction> {
        let history = observed_history_to_last(scenario)?;
        let horizon = prediction_horizon(scenario, self.config.horizon);
        let graph = LaneGraph::new(scenario.map.clone());
        let points: Vec<[f64; 2]> = history.iter().map(|h| h.1).collect();
        let mut pcfg = self.config.proposals.clone();
        pcfg.horizon_s = jalmtp_data::time::seconds(horizon);
        let proposals = propose(&graph, &points, &pcfg);
        let (trajectories, probabilities) = lane_cv_trajectories(
            &history,
            scenario.num_observed,
            horizon,
            &proposals,
            &self.config,
        )?;
        Ok(Prediction {
            scenario_id: scenario.id.clone(),
            track_id: focal_track(scenario)?.id.clone(),
            trajectories,
            probabilities,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use jalmtp_data::map::LaneProposal;

    fn lane(poly: Vec<[f64; 2]>) -> LaneProposal {
        LaneProposal {
            lane_ids: vec![],
            nodes: poly.clone(),
            polyline: poly,
            score: 0.0,
        }
    }

    fn hist() -> Vec<(usize, [f64; 2])> {
        // 1 m/step (10 m/s) along +x, 0.5 m left of the x axis.
        (0..20).map(|t| (t, [t as f64 - 19.0, 0.5])).collect()
    }

    #[test]
    fn follows_the_lane_and_prefers_the_aligned_one() {
        let straight = lane(vec![[-50.0, 0.0], [100.0, 0.0]]);
        // Turns left at x = 5.
        let left = lane(vec![[-50.0, 0.0], [5.0, 0.0], [5.0, 100.0]]);
        // Opposite direction, 3.5 m away.
        let opposite = lane(vec![[100.0, 4.0], [-50.0, 4.0]]);
        let props = Proposals {
            lanes: vec![opposite, left, straight],
            is_virtual: false,
        };
        let cfg = LaneCvConfig::default();
        let (t, p) = lane_cv_trajectories(&hist(), 20, 30, &props, &cfg).unwrap();
        assert_eq!(t.len(), 6, "3 lanes padded to K = 6");
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // The aligned lanes (left and straight tie) outrank the opposite one.
        let opp_idx = t
            .iter()
            .position(|tr| tr[29][1] > 3.0 && tr[29][0] < 0.0)
            .expect("opposite-lane trajectory present");
        assert!(p[opp_idx] < 0.01, "{p:?}");
        // The straight trajectory: 1 m/step along y = 0 after the offset fades.
        let s = t
            .iter()
            .position(|tr| (tr[29][0] - 30.0).abs() < 1e-9 && tr[29][1].abs() < 1e-9)
            .expect("straight trajectory at full speed");
        assert!((t[s][0][0] - 1.0).abs() < 1e-9 && (t[s][0][1] - 0.45).abs() < 1e-9);
        // The left-turn one ends on x = 5 at s = 30 (25 m up the second segment).
        assert!(
            t.iter()
                .any(|tr| (tr[29][0] - 5.0).abs() < 1e-9 && (tr[29][1] - 25.0).abs() < 1e-9)
        );
    }

    #[test]
    fn no_lane_falls_back_to_cv_with_speed_variations() {
        let props = Proposals {
            lanes: vec![],
            is_virtual: true,
        };
        let (t, p) =
            lane_cv_trajectories(&hist(), 20, 5, &props, &LaneCvConfig::default()).unwrap();
        assert_eq!(t.len(), 6);
        assert_eq!(t[0][0], [1.0, 0.5]);
        assert!(p[0] > p[1]);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let bad = LaneCvConfig {
            k: 0,
            ..LaneCvConfig::default()
        };
        assert!(lane_cv_trajectories(&hist(), 20, 5, &props, &bad).is_err());
        assert!(lane_cv_trajectories(&[], 20, 5, &props, &LaneCvConfig::default()).is_err());
    }

    #[test]
    fn focal_absent_at_the_last_observed_step_is_refused() {
        // States at 15..=18 of 20 observed: the learned model refuses such a scenario, and
        // so do the baselines (here, not in `cv.rs`, so that `cv` does not import `lane_cv`).
        use crate::baselines::cv::ConstantVelocity;
        use crate::baselines::test_util::scenario_from_positions;
        let mut s = scenario_from_positions(&[[0.0, 0.0]; 5], 20, 30);
        s.tracks[0].states.pop();
        let e = ConstantVelocity::default()
            .predict(&s)
            .unwrap_err()
            .to_string();
        assert!(e.contains("absent at the last observed timestep 19"), "{e}");
        let e = LaneCv::default().predict(&s).unwrap_err().to_string();
        assert!(e.contains("absent at the last observed timestep 19"), "{e}");
    }
}
