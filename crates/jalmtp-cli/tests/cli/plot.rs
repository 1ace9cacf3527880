// End-to-end tests of `jalmtp plot`.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::Output;

const METRICS: &str = "epoch,train_loss,val_loss,val_min_ade6,val_min_fde6,val_mr6,lr\n\
                       1,3.0,3.2,1.6,3.4,0.55,0.001\n\
                       2,2.2,2.5,1.2,2.6,0.42,0.001\n\
                       3,1.9,2.3,,2.2,0.35,0.0005\n";

#[test]
fn curves_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run-7");
    std::fs::create_dir(&run).unwrap();
    let log = run.join("metrics.csv");
    std::fs::write(&log, METRICS).unwrap();
    let out = dir.path().join("plots");

    let o = jalmtp(&["plot", "--curves", s(&log), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(out.join("curves.png")).unwrap();
    // Three panels (loss, validation metrics, other = lr), 600 px each.
    assert_eq!(png_size(&png), (1800, 450));

    let o = jalmtp(&[
        "plot",
        "--curves",
        s(&log),
        "--out",
        s(&out),
        "--format",
        "svg",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(out.join("curves.svg")).unwrap();
    assert!(svg.contains("training run run-7"));
    assert!(svg.contains("val_min_fde6") && svg.contains("train_loss"));
}

#[test]
fn curves_bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plots");
    let missing = dir.path().join("nope.csv");
    let e = err(&jalmtp(&[
        "plot",
        "--curves",
        s(&missing),
        "--out",
        s(&out),
    ]));
    assert!(e.contains("nope.csv"), "{e}");

    let empty = dir.path().join("metrics.csv");
    std::fs::write(&empty, "epoch,train_loss\n").unwrap();
    let e = err(&jalmtp(&["plot", "--curves", s(&empty), "--out", s(&out)]));
    assert!(e.contains("no data rows"), "{e}");

    let e = err(&jalmtp(&[
        "plot",
        "--curves",
        s(&empty),
        "--out",
        s(&out),
        "--format",
        "gif",
    ]));
    assert!(e.contains("unknown image format"), "{e}");
}

#[test]
fn sweep_png_named_after_the_table_and_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("budget_steps.csv");
    std::fs::write(
        &table,
        "series,pre-training steps,minFDE6,MR6,minFDE1,brier-minFDE6\n\
         seed 2,400,1.51,0.216,4.15,2.20\n\
         seed 2,1200,1.13,0.114,2.95,1.79\n\
         seed 1,1200,1.33,0.125,2.89,2.00\n",
    )
    .unwrap();
    let out = dir.path().join("plots");
    let o = jalmtp(&["plot", "--sweep", s(&table), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(out.join("budget_steps.png")).unwrap();
    // Four metrics: three panels to a row, two rows.
    assert_eq!(png_size(&png), (1440, 800));

    std::fs::write(&table, "series,steps,minFDE6\nseed 2,-5,1.2\n").unwrap();
    let o = jalmtp(&["plot", "--sweep", s(&table), "--out", s(&out)]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("budget_steps.csv") && e.contains("line 2"),
        "{e}"
    );
}

#[test]
fn nothing_to_plot_and_bad_horizon_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plots");
    let e = err(&jalmtp(&["plot", "--out", s(&out)]));
    assert!(e.contains("nothing to plot"), "{e}");

    let f = dir.path().join("a.jsonl");
    std::fs::write(&f, "").unwrap();
    let e = err(&jalmtp(&["plot", "--horizon", s(&f), "--out", s(&out)]));
    assert!(e.contains("needs --data"), "{e}");
    // An empty prediction file covers none of the dataset's scenarios: named, not plotted.
    let data = shared_data().join("av2-real-dev");
    let o = jalmtp(&[
        "plot",
        "--horizon",
        s(&f),
        "--data",
        s(&data),
        "--out",
        s(&out),
    ]);
    let e = err(&o);
    assert!(e.contains("a.jsonl") && e.contains("no prediction"), "{e}");
    assert!(!out.join("horizon.png").exists());
}

/// Predictions of cv and lane-cv on three real scenarios: the two files the multi-file plots
/// compare. The folders are returned so they live as long as the test.
fn cv_and_lane_cv() -> (tempfile::TempDir, tempfile::TempDir, Vec<PathBuf>) {
    let data = small_dataset(3);
    let dir = tempfile::tempdir().unwrap();
    let files = ["cv", "lane-cv"]
        .iter()
        .map(|m| predict_into(m, data.path(), dir.path()))
        .collect();
    (data, dir, files)
}

/// `jalmtp plot FLAG FILE... [--data DATA] --out OUT EXTRA...`: `FLAG` goes before the first
/// file; `EXTRA` may carry a second flag and its file.
fn plot(flag: &str, files: &[&Path], data: Option<&Path>, out: &Path, extra: &[&str]) -> Output {
    let mut a = vec!["plot", flag];
    a.extend(files.iter().map(|f| s(f)));
    if let Some(d) = data {
        a.extend(["--data", s(d)]);
    }
    a.extend(["--out", s(out)]);
    a.extend(extra);
    jalmtp(&a)
}

#[test]
fn horizon_chart_of_two_prediction_files() {
    let (data, dir, files) = cv_and_lane_cv();
    let both = [files[0].as_path(), files[1].as_path()];
    let out = dir.path().join("plots");
    let stdout = ok(&plot("--horizon", &both, Some(data.path()), &out, &[]));
    let png = out.join("horizon.png");
    assert!(stdout.contains("horizon.png"), "{stdout}");
    assert_eq!(png_size(&std::fs::read(&png).unwrap()), (1200, 500));
    // --k 0 is refused before anything is read.
    let e = err(&plot(
        "--horizon",
        &both[..1],
        Some(data.path()),
        &out,
        &["--k", "0"],
    ));
    assert!(e.contains("--k"), "{e}");
}

#[test]
fn reliability_diagram_of_two_prediction_files() {
    let (data, dir, files) = cv_and_lane_cv();
    let both = [files[0].as_path(), files[1].as_path()];
    let out = dir.path().join("plots");
    let stdout = ok(&plot("--calibration", &both, Some(data.path()), &out, &[]));
    let png = std::fs::read(out.join("calibration.png")).unwrap();
    assert_eq!(png_size(&png), (800, 900));
    assert!(png.len() > 10_000, "{} bytes", png.len());
    assert!(stdout.contains("calibration.png"), "{stdout}");
    // One summary line per file, named after its stem.
    assert!(
        stdout.contains("cv: top-1") && stdout.contains("lane-cv: top-1"),
        "{stdout}"
    );
    // The legend names the files (SVG keeps the text).
    ok(&plot(
        "--calibration",
        &both,
        Some(data.path()),
        &out,
        &["--format", "svg"],
    ));
    let svg = std::fs::read_to_string(out.join("calibration.svg")).unwrap();
    assert!(
        svg.contains("lane-cv (ECE") && svg.contains("cv (ECE"),
        "legend"
    );
    // Without --data it is a named error; --horizon and --calibration do not mix.
    let e = err(&plot("--calibration", &both[..1], None, &out, &[]));
    assert!(e.contains("--calibration needs --data"), "{e}");
    let e = err(&plot(
        "--calibration",
        &both[..1],
        Some(data.path()),
        &out,
        &["--horizon", s(&files[1])],
    ));
    assert!(e.contains("cannot be used with"), "{e}");
}
