//! Proposal quality on real data: the fraction of av2-real-dev scenarios whose ground-truth
//! final position lies within 2 m of one of at most 6 proposals, with a floor so regressions
//! fail; and features extract on every scenario.

use std::path::PathBuf;
use std::sync::Arc;

use jalmtp_data::Dataset;
use jalmtp_data::features::{FeatureConfig, extract_many, focal_final_position, propose_for_focal};
use jalmtp_data::map::LaneGraph;
use jalmtp_data::map::proposals::proposal_recall;

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/av2-real-dev"))
}

#[test]
fn proposal_recall_on_av2_real_dev_has_a_floor() {
    let ds = Dataset::open(&data_dir()).unwrap();
    let scenarios: Vec<_> = (0..ds.len()).map(|i| ds.load(i).unwrap()).collect();
    assert_eq!(scenarios.len(), 88);
    let cfg = FeatureConfig::default();
    let mut items = Vec::new();
    for s in &scenarios {
        let g = LaneGraph::new(Arc::clone(&s.map));
        let p = propose_for_focal(s, &g, &cfg).unwrap();
        assert!(!p.lanes.is_empty() && p.lanes.len() <= 6);
        assert!(p.lanes.iter().all(|l| l.nodes.len() == 50));
        if let Some(t) = focal_final_position(s) {
            items.push((p, t));
        }
    }
    let recall = proposal_recall(items.iter().map(|(p, t)| (p, *t)), 2.0).unwrap();
    eprintln!("proposal recall@2m on av2-real-dev ({} scenarios): {recall:.3}", items.len());
    assert!(recall >= 0.90, "recall {recall:.3} fell below the 0.90 floor");

    let feats = extract_many(&scenarios, &cfg);
    for (s, f) in scenarios.iter().zip(&feats) {
        let f = f.as_ref().unwrap();
        assert_eq!(f.scenario_id, s.id);
        assert_eq!(f.history.len(), 40);
        // Last history row is the origin.
        assert_eq!(&f.history[38..], &[0.0, 0.0]);
    }
}
