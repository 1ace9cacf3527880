//! Tests of the feature extraction and batching.

use super::*;
use crate::map::graph::tests::{lane, map};
use crate::scenario::TrackCategory;

const TOL: f32 = 1e-4;

/// A track with one state per timestep in `steps`, `pos(t)` giving the position, the steps
/// before `num_observed` observed (also the actor-map tests' tracks).
pub(crate) fn track(
    id: &str,
    object_type: ObjectType,
    steps: impl IntoIterator<Item = usize>,
    num_observed: usize,
    pos: impl Fn(usize) -> [f64; 2],
) -> Track {
    Track {
        id: id.into(),
        object_type,
        category: TrackCategory::Scored,
        states: steps
            .into_iter()
            .map(|t| ObjectState {
                timestep: t,
                observed: t < num_observed,
                position: pos(t),
                heading: Some(0.0),
                velocity: None,
            })
            .collect(),
    }
}

fn scenario(
    tracks: Vec<Track>,
    num_observed: usize,
    num_timesteps: usize,
    m: Arc<VectorMap>,
) -> Scenario {
    Scenario::in_memory("s", "test", tracks, 0, (num_observed, num_timesteps), m)
}

/// Focal drives +x at 10 m/s (1 m per step) on a straight +x lane, at x = t - 19, so it is at
/// the origin at t = 19. A social car 5 m ahead accelerates at 2 m/s^2; a pedestrian stands
/// 20 m left; a static object and a car 80 m away are ignored.
fn straight_scene() -> Scenario {
    let m = map(vec![lane(
        1,
        vec![[-200.0, 0.0], [200.0, 0.0]],
        vec![],
        vec![],
    )]);
    // x(t0) = 5, v(t0) = 10 m/s, a = 2 m/s^2.
    let car = |t: usize| {
        let d = t as f64 * 0.1 - 1.9;
        [5.0 + 10.0 * d + d * d, 0.0]
    };
    scenario(
        vec![
            track("focal", ObjectType::Vehicle, 0..50, 20, |t| {
                [t as f64 - 19.0, 0.0]
            }),
            track("ped", ObjectType::Pedestrian, 10..20, 20, |_| [0.0, 20.0]),
            track("car", ObjectType::Vehicle, 0..50, 20, car),
            track("cone", ObjectType::Static, 0..50, 20, |_| [1.0, 1.0]),
            track("far", ObjectType::Vehicle, 0..50, 20, |_| [80.0, 0.0]),
        ],
        20,
        50,
        m,
    )
}

fn row(v: &[f32], i: usize) -> [f32; 2] {
    [v[2 * i], v[2 * i + 1]]
}

#[test]
fn straight_driving_on_a_straight_lane() {
    let sc = straight_scene();
    let cfg = FeatureConfig::default();
    let g = LaneGraph::new(Arc::clone(&sc.map));
    let f = extract(&sc, &g, &cfg).unwrap();
    assert_eq!(f.frame.origin, [0.0, 0.0]);
    assert!(f.frame.heading.abs() < 1e-12);
    // History on the x-axis, 1 m apart, ending at the origin.
    for k in 0..20 {
        let p = row(&f.history, k);
        assert!(
            (p[0] - (k as f32 - 19.0)).abs() < TOL && p[1].abs() < TOL,
            "{k}: {p:?}"
        );
    }
    assert!(f.history_mask.iter().all(|&m| m == 1.0));
    let fut = f.future.as_ref().unwrap();
    assert!((row(fut, 0)[0] - 1.0).abs() < TOL && (row(fut, 29)[0] - 30.0).abs() < TOL);
    assert!(f.future_mask.as_ref().unwrap().iter().all(|&m| m == 1.0));
    // Social agents: car (5 m) then pedestrian (20 m); cone and far car excluded.
    assert_eq!(&f.agents_mask[..20], &[1.0; 20]);
    assert_eq!(
        &f.agents_mask[20..30],
        &[0.0; 10],
        "pedestrian appears at t = 10"
    );
    assert_eq!(&f.agents_mask[30..40], &[1.0; 10]);
    assert!(f.agents_mask[40..].iter().all(|&m| m == 0.0));
    assert!((row(&f.agents, 19)[0] - 5.0).abs() < TOL);
    // Pedestrian's missing early steps take its first observed position.
    assert_eq!(row(&f.agents, 20), [0.0, 20.0]);
    // Car rollout: constant acceleration 2 m/s^2 from v(t0) = 10 m/s, exact for a parabola.
    let v0 = 10.0;
    for k in [0usize, 9, 29] {
        let t = (k + 1) as f64 * 0.1;
        let want = 5.0 + v0 * t + 0.5 * 2.0 * t * t;
        let got = row(&f.rollouts, k)[0];
        assert!((f64::from(got) - want).abs() < 1e-3, "{k}: {got} vs {want}");
    }
    // Pedestrian stands: rollout stays put.
    assert_eq!(row(&f.rollouts, 30), [0.0, 20.0]);
    // One lane along x from 10 m behind, 2 m spacing; the rest masked.
    assert_eq!(f.lanes_mask, vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(!f.lanes_virtual);
    for h in 0..50 {
        let p = row(&f.lanes, h);
        assert!((p[0] - (-10.0 + 2.0 * h as f32)).abs() < TOL && p[1].abs() < TOL);
    }
    // Relations: node at x = -10 is > 7.5 m from the car's rollout (starts at x > 6.3);
    // node at x = 10 is on it; the pedestrian (20 m left) is never related.
    let rel = |h: usize, m: usize| f.relation_mask[h * 16 + m];
    assert_eq!(rel(0, 0), 0.0);
    assert_eq!(rel(10, 0), 1.0);
    assert!((0..50).all(|h| rel(h, 1) == 0.0));
    let off = [
        f.relation_offset[(10 * 16) * 2],
        f.relation_offset[(10 * 16) * 2 + 1],
    ];
    assert!(off[0].abs() < 1.0 && off[1].abs() < TOL, "{off:?}");
    // Inverse transform.
    let g2 = f.frame.trajectory_to_global(fut);
    assert_eq!(g2.len(), 30);
    assert!((g2[29][0] - 30.0).abs() < 1e-4);
    assert_eq!(f.frame.trajectory_to_local(&g2).len(), 60);
}

#[test]
fn rotated_frame_and_short_history_padding() {
    // Focal drives +y, only observed from t = 15 (5 steps of 20), no map at all.
    let sc = scenario(
        vec![track("focal", ObjectType::Vehicle, 15..50, 20, |t| {
            [3.0, t as f64]
        })],
        20,
        50,
        Arc::new(VectorMap::default()),
    );
    let cfg = FeatureConfig::default();
    let f = extract(&sc, &LaneGraph::new(Arc::clone(&sc.map)), &cfg).unwrap();
    assert!((f.frame.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert_eq!(f.frame.origin, [3.0, 19.0]);
    assert_eq!(&f.history_mask[..15], &[0.0; 15]);
    assert_eq!(&f.history_mask[15..], &[1.0; 5]);
    // Padded with the earliest valid (4 m behind), then along local x.
    assert!((row(&f.history, 0)[0] + 4.0).abs() < TOL);
    assert!((row(&f.history, 16)[0] + 3.0).abs() < TOL && row(&f.history, 16)[1].abs() < TOL);
    assert!(f.lanes_virtual);
    assert_eq!(f.lanes_mask, vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!((row(&f.lanes, 0)[0] + 10.0).abs() < TOL && row(&f.lanes, 0)[1].abs() < TOL);
    assert!(f.agents_mask.iter().all(|&m| m == 0.0));
}

#[test]
fn test_split_scenario_has_no_future_and_stacks_with_zeros() {
    let mut sc = straight_scene();
    for t in &mut sc.tracks {
        t.states.retain(|s| s.timestep < 20);
    }
    sc.num_timesteps = 20;
    let cfg = FeatureConfig::default();
    let g = LaneGraph::new(Arc::clone(&sc.map));
    let f = extract(&sc, &g, &cfg).unwrap();
    assert!(f.future.is_none() && f.future_mask.is_none());
    let full = extract(&straight_scene(), &g, &cfg).unwrap();
    let b = stack(&[full.clone(), f.clone()], &cfg).unwrap();
    assert_eq!(b.batch_size, 2);
    assert_eq!(b.future.len(), 2 * 30 * 2);
    assert!(b.future_mask[30..].iter().all(|&m| m == 0.0));
    assert_eq!(&b.lanes[..600], &full.lanes[..]);
    assert_eq!(b.relation_offset.len(), 2 * 6 * 50 * 16 * 2);
    let mut bad = f;
    bad.lanes.pop();
    let err = stack(&[full, bad], &cfg).unwrap_err().to_string();
    assert!(err.contains("lanes"), "{err}");
    assert_eq!(stack(&[], &cfg).unwrap().batch_size, 0);
}

#[test]
fn extract_many_matches_extract_in_order() {
    let a = straight_scene();
    let mut b = straight_scene();
    b.id = "b".into();
    b.tracks.swap(0, 2);
    b.focal_index = 2;
    let cfg = FeatureConfig::default();
    let many = extract_many(&[a.clone(), b.clone()], &cfg);
    let g = LaneGraph::new(Arc::clone(&a.map));
    assert_eq!(many[0].as_ref().unwrap(), &extract(&a, &g, &cfg).unwrap());
    assert_eq!(many[1].as_ref().unwrap().scenario_id, "b");
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let cfg = FeatureConfig::default();
    let sc = straight_scene();
    let g = LaneGraph::new(Arc::clone(&sc.map));
    // Fewer observed steps than obs_len.
    let mut short = sc.clone();
    short.num_observed = 10;
    let e = extract(&short, &g, &cfg).unwrap_err().to_string();
    assert!(e.contains("obs_len = 20"), "{e}");
    // Focal not observed at t0.
    let mut gap = sc.clone();
    gap.tracks[0].states.retain(|s| s.timestep != 19);
    let e = extract(&gap, &g, &cfg).unwrap_err().to_string();
    assert!(
        e.contains("not observed at the last observed step 19"),
        "{e}"
    );
    // Focal with a single observed step, no map and no heading field: no heading.
    let mut one = scenario(
        vec![track("focal", ObjectType::Vehicle, [19], 20, |_| {
            [0.0, 0.0]
        })],
        20,
        20,
        Arc::new(VectorMap::default()),
    );
    one.tracks[0].states[0].heading = None;
    let e = extract(&one, &LaneGraph::new(Arc::clone(&one.map)), &cfg)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot determine its heading"), "{e}");
    // ... with a heading field it works (padded history, virtual lane along it).
    one.tracks[0].states[0].heading = Some(1.0);
    let f = extract(&one, &LaneGraph::new(Arc::clone(&one.map)), &cfg).unwrap();
    assert_eq!(f.frame.heading, 1.0);
    assert_eq!(f.history_mask.iter().sum::<f32>(), 1.0);
    // Invalid focal index and invalid config.
    let mut idx = sc.clone();
    idx.focal_index = 99;
    assert!(extract(&idx, &g, &cfg).is_err());
    let zero = FeatureConfig {
        obs_len: 0,
        ..FeatureConfig::default()
    };
    assert!(
        extract(&sc, &g, &zero)
            .unwrap_err()
            .to_string()
            .contains("obs_len")
    );
    // Non-finite position.
    let mut nan = sc;
    nan.tracks[2].states[3].position[0] = f64::NAN;
    assert!(
        extract(&nan, &g, &cfg)
            .unwrap_err()
            .to_string()
            .contains("non-finite")
    );
}

#[test]
fn sizes_and_settings_rebuild_the_config_and_the_horizon_follows_the_future() {
    let d = FeatureConfig::default();
    assert_eq!(FeatureConfig::new(&d.sizes(), &d.settings()), d);
    let sizes = FeatureSizes {
        obs_len: 50,
        fut_len: 60,
        ..d.sizes()
    };
    let c = FeatureConfig::new(&sizes, &FeatureSettings::default());
    assert_eq!((c.obs_len, c.fut_len, c.proposals.horizon_s), (50, 60, 6.0));
    // A partial settings object keeps the other defaults.
    let s: FeatureSettings =
        serde_json::from_str(r#"{"proposals": {"node_spacing": 1.5}}"#).unwrap();
    assert_eq!(s.proposals.node_spacing, 1.5);
    assert_eq!(s.proposals.start_behind, d.proposals.start_behind);
    assert_eq!(s.agent_radius, d.agent_radius);
    let e = serde_json::from_str::<FeatureSettings>(r#"{"obs_len": 20}"#).unwrap_err();
    assert!(e.to_string().contains("obs_len"), "{e}");
}
