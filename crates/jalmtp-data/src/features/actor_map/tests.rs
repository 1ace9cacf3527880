//! Tests of LaneGCN's actor and lane-node inputs, on hand-built scenes whose nodes, relations
//! and actor features are worked out by hand.

use std::sync::Arc;

use super::*;
use crate::features::tests::track;
use crate::map::VectorMap;
use crate::map::graph::tests::{lane, map};
use crate::scenario::ObjectType;

/// Lane 1 along +x from -20 to 20 (two segments), its successor lane 2 to x = 40, lane 3
/// parallel 3.5 m to the left of lane 1 (its left neighbour; lane 1 is lane 3's right one).
fn lanes() -> Arc<VectorMap> {
    let mut l1 = lane(
        1,
        vec![[-20.0, 0.0], [0.0, 0.0], [20.0, 0.0]],
        vec![2],
        vec![],
    );
    l1.left_neighbor = Some(3);
    let mut l3 = lane(
        3,
        vec![[-20.0, 3.5], [0.0, 3.5], [20.0, 3.5]],
        vec![],
        vec![],
    );
    l3.right_neighbor = Some(1);
    l3.is_intersection = true;
    let l2 = lane(
        2,
        vec![[20.0, 0.0], [30.0, 0.0], [40.0, 0.0]],
        vec![],
        vec![1],
    );
    map(vec![l1, l2, l3])
}

/// The focal drives +x at 1 m per step through the origin at t = 19; a car 5 m ahead is seen
/// from step 15; another car is seen at 0..=10 and 16..=19 (a gap); a cone and a car 150 m away
/// are not actors.
fn scene() -> Scenario {
    let tracks = vec![
        track("focal", ObjectType::Vehicle, 0..50, 20, |t| {
            [t as f64 - 19.0, 0.0]
        }),
        track(
            "gap",
            ObjectType::Vehicle,
            (0..=10).chain(16..50),
            20,
            |t| [-10.0 + 0.5 * t as f64, 3.5],
        ),
        track("ahead", ObjectType::Vehicle, 15..40, 20, |t| {
            [t as f64 - 14.0, 0.0]
        }),
        track("cone", ObjectType::Static, 0..50, 20, |_| [1.0, 1.0]),
        track("far", ObjectType::Vehicle, 0..50, 20, |_| [150.0, 0.0]),
    ];
    Scenario::in_memory("s", "test", tracks, 0, (20, 50), lanes())
}

fn cfg() -> ActorMapConfig {
    ActorMapConfig {
        num_scales: 2,
        ..ActorMapConfig::default()
    }
}

fn extract(s: &Scenario, c: &ActorMapConfig) -> ActorMapFeatures {
    extract_actor_map(s, &LaneGraph::new(s.map.clone()), c).unwrap()
}

#[test]
fn actors_focal_first_nearest_next_with_their_contiguous_runs() {
    let f = extract(&scene(), &cfg());
    // "gap" ends 3.54 m away, "ahead" 5 m.
    assert_eq!(f.actor_ids, ["focal", "gap", "ahead"]);
    assert_eq!(f.actor_ctrs, vec![0.0, 0.0, -0.5, 3.5, 5.0, 0.0]);
    let tp = 20;
    let h = |a: usize, k: usize| &f.actors[(a * tp + k) * 3..(a * tp + k + 1) * 3];
    // Focal: observed 0..=19, the run starts at 0 with no displacement.
    assert_eq!(h(0, 0), [0.0, 0.0, 1.0]);
    assert_eq!(h(0, 19), [1.0, 0.0, 1.0]);
    // Gap: only the run 16..=19 counts; 0..=10 are zero.
    assert_eq!(h(1, 5), [0.0, 0.0, 0.0]);
    assert_eq!(h(1, 16), [0.0, 0.0, 1.0]);
    assert_eq!(h(1, 17), [0.5, 0.0, 1.0]);
    // Ahead: seen from 15.
    assert_eq!(h(2, 14), [0.0, 0.0, 0.0]);
    assert_eq!(h(2, 15), [0.0, 0.0, 1.0]);
    assert_eq!(h(2, 16), [1.0, 0.0, 1.0]);
    // Futures for every actor: ahead is seen until step 39, i.e. 20 future steps.
    let (fut, mask) = (f.actor_future.unwrap(), f.actor_future_mask.unwrap());
    assert_eq!(&fut[..2], [1.0, 0.0]);
    let tf = 30;
    assert_eq!(mask[2 * tf..3 * tf].iter().sum::<f32>(), 20.0);
    assert_eq!(&fut[(2 * tf + 19) * 2..(2 * tf + 20) * 2], [25.0, 0.0]);
}

#[test]
fn nodes_and_relations_by_hand() {
    let f = extract(&scene(), &cfg()).lane_nodes;
    assert_eq!(f.len(), 6);
    // Lanes in map order 1, 2, 3: nodes 0-1, 2-3, 4-5.
    assert_eq!(
        f.ctrs,
        vec![
            -10.0, 0.0, 10.0, 0.0, 25.0, 0.0, 35.0, 0.0, -10.0, 3.5, 10.0, 3.5
        ]
    );
    assert_eq!(&f.feats[..4], [20.0, 0.0, 20.0, 0.0]);
    assert_eq!(&f.feats[4..6], [10.0, 0.0]);
    assert_eq!(&f.meta[..4], [0.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        &f.meta[16..20],
        [0.0, 0.0, 0.0, 1.0],
        "lane 3 is in an intersection"
    );
    assert_eq!(f.suc[0], vec![[0, 1], [1, 2], [2, 3], [4, 5]]);
    assert_eq!(f.pre[0], vec![[1, 0], [2, 1], [3, 2], [5, 4]]);
    // Two hops: 0 -> 2 and 1 -> 3 (lane 3 has only one hop inside it).
    assert_eq!(f.suc[1], vec![[0, 2], [1, 3]]);
    assert_eq!(f.pre[1], vec![[2, 0], [3, 1]]);
    assert_eq!(f.left, vec![[0, 4], [1, 5]]);
    assert_eq!(f.right, vec![[4, 0], [5, 1]]);
}

#[test]
fn left_relations_need_the_distance_and_the_direction() {
    // Within 3 m only: 3.5 m is too far.
    let c = ActorMapConfig {
        cross_dist: 3.0,
        ..cfg()
    };
    assert!(extract(&scene(), &c).lane_nodes.left.is_empty());
    // A neighbour driving the other way is no relation.
    let mut s = scene();
    let mut m = (*s.map).clone();
    m.lanes[2].centerline.reverse();
    s.map = Arc::new(m);
    let f = extract(&s, &cfg()).lane_nodes;
    assert!(f.left.is_empty() && f.right.is_empty(), "{:?}", f.left);
}

#[test]
fn ranges_and_caps_keep_the_nearest() {
    // A 15 m box: lane 2 starts at x = 20, outside; the 100 m actor box keeps every actor.
    let c = ActorMapConfig {
        map_range: 15.0,
        ..cfg()
    };
    let f = extract(&scene(), &c);
    assert_eq!(f.num_nodes(), 4);
    assert_eq!(f.lane_nodes.suc[0], vec![[0, 1], [2, 3]]);
    // At most 3 nodes: lanes 1 and 3 are both 0 m / 3.5 m away with 2 nodes each; 1 first.
    let c = ActorMapConfig {
        max_nodes: 3,
        max_actors: 2,
        ..cfg()
    };
    let f = extract(&scene(), &c);
    assert_eq!(f.num_nodes(), 2);
    assert_eq!(f.actor_ids, ["focal", "gap"]);
    // A 4 m actor box holds "gap" at (-0.5, 3.5), not "ahead" at (5, 0); a 3 m one neither.
    let c = ActorMapConfig {
        actor_range: 4.0,
        ..cfg()
    };
    assert_eq!(extract(&scene(), &c).actor_ids, ["focal", "gap"]);
    let c = ActorMapConfig {
        actor_range: 3.0,
        ..cfg()
    };
    assert_eq!(extract(&scene(), &c).actor_ids, ["focal"]);
}

#[test]
fn no_future_no_lane_and_bad_configs() {
    let mut s = scene();
    s.num_timesteps = 20;
    for t in &mut s.tracks {
        t.states.retain(|st| st.timestep < 20);
    }
    s.map = map(vec![lane(
        9,
        vec![[500.0, 0.0], [600.0, 0.0]],
        vec![],
        vec![],
    )]);
    let f = extract(&s, &cfg());
    assert!(f.actor_future.is_none());
    assert_eq!(f.num_nodes(), 0);
    assert_eq!(f.lane_nodes, LaneNodes::empty(2));
    assert!(f.lane_nodes.is_empty());
    let g = LaneGraph::new(s.map.clone());
    for bad in [
        ActorMapConfig {
            max_actors: 0,
            ..cfg()
        },
        ActorMapConfig {
            num_scales: 0,
            ..cfg()
        },
        ActorMapConfig {
            map_range: f64::NAN,
            ..cfg()
        },
        ActorMapConfig {
            obs_len: 21,
            ..cfg()
        },
    ] {
        assert!(extract_actor_map(&s, &g, &bad).is_err(), "{bad:?}");
    }
}

#[test]
fn stacking_shifts_nodes_and_checks_shapes() {
    let c = cfg();
    let f = extract(&scene(), &c);
    let b = stack_actor_maps(&[f.clone(), f.clone()], &c).unwrap();
    assert_eq!(b.actor_offsets, vec![0, 3, 6]);
    assert_eq!(b.node_offsets, vec![0, 6, 12]);
    assert_eq!(b.lane_nodes.len(), 12);
    assert_eq!(b.lane_nodes.suc[0][4], [6, 7]);
    assert_eq!(b.lane_nodes.left[2], [6, 10]);
    let (fut, mask) = b.focal_future(30);
    assert_eq!((fut.len(), mask.len()), (120, 60));
    assert_eq!(&fut[60..62], [1.0, 0.0]);
    let mut bad = f.clone();
    bad.lane_nodes.left.push([0, 6]);
    let e = stack_actor_maps(&[bad], &c).unwrap_err().to_string();
    assert!(e.contains("`left`: edge [0, 6] past its 6 nodes"), "{e}");
    // The errors name the arrays by their flat names, as the fixture's JSON does.
    let mut bad = f.clone();
    bad.lane_nodes.pre[1].push([7, 0]);
    let e = stack_actor_maps(&[bad], &c).unwrap_err().to_string();
    assert!(e.contains("`pre`: edge [7, 0]"), "{e}");
    let mut bad = f.clone();
    bad.lane_nodes.meta.pop();
    let e = stack_actor_maps(&[bad], &c).unwrap_err().to_string();
    assert!(
        e.contains("`node_meta` has 23 values, the config needs 24"),
        "{e}"
    );
    let mut bad = f.clone();
    bad.lane_nodes.suc.pop();
    let e = stack_actor_maps(&[bad], &c).unwrap_err().to_string();
    assert!(e.contains("`suc` has 1 values"), "{e}");
    let mut bad = f;
    bad.actors.pop();
    let e = stack_actor_maps(&[bad], &c).unwrap_err().to_string();
    assert!(e.contains("`actors`"), "{e}");
}

#[test]
fn config_splits_into_sizes_and_settings() {
    let d = ActorMapConfig::default();
    assert_eq!(ActorMapConfig::new(&d.sizes(), &d.settings()), d);
    let sizes = ActorMapSizes {
        obs_len: 50,
        fut_len: 60,
        num_scales: 3,
    };
    let settings = ActorMapSettings {
        map_range: 50.0,
        ..ActorMapSettings::default()
    };
    let c = ActorMapConfig::new(&sizes, &settings);
    assert_eq!((c.obs_len, c.fut_len, c.num_scales), (50, 60, 3));
    assert_eq!((c.map_range, c.max_nodes), (50.0, d.max_nodes));
    assert_eq!((c.sizes(), c.settings()), (sizes, settings));
    // The settings section names no size: a saved size key is not one of its fields.
    let e = serde_json::from_str::<ActorMapSettings>(r#"{"obs_len": 20}"#).unwrap_err();
    assert!(e.to_string().contains("obs_len"), "{e}");
}
