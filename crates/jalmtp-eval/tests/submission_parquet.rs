//! Reads a submission parquet written by pandas the way av2-api's
//! `ChallengeSubmission.to_parquet` writes it (large_string ids, `list<element: double>`).

use std::path::Path;

use jalmtp_eval::io::read_submission;

fn data_dir() -> &'static str {
    concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data")
}

#[test]
fn reads_the_pandas_layout() {
    let ps = read_submission(&Path::new(data_dir()).join("pandas_submission.parquet")).unwrap();
    assert_eq!(ps.len(), 2);
    let a = &ps[0];
    assert_eq!(
        (a.scenario_id.as_str(), a.track_id.as_str()),
        ("scen-a", "track-scen-a")
    );
    assert_eq!(a.probabilities, vec![0.5, 0.3, 0.2]);
    assert_eq!(a.trajectories.len(), 3);
    assert_eq!(a.trajectories[2].len(), 60);
    assert_eq!(a.trajectories[2][4], [2.0 + 2.0, -2.5]);
    assert_eq!(ps[1].probabilities, vec![1.0]);
}
