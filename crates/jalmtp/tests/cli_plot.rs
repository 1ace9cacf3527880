//! End-to-end tests of `jalmtp plot`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shared_data() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

fn jalmtp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jalmtp"))
        .args(args)
        .output()
        .expect("run jalmtp")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Width and height from a PNG's IHDR chunk (bytes 16..24, big endian).
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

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
    let o = jalmtp(&["plot", "--curves", s(&missing), "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("nope.csv"), "{}", stderr(&o));

    let empty = dir.path().join("metrics.csv");
    std::fs::write(&empty, "epoch,train_loss\n").unwrap();
    let o = jalmtp(&["plot", "--curves", s(&empty), "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no data rows"), "{}", stderr(&o));

    let o = jalmtp(&[
        "plot",
        "--curves",
        s(&empty),
        "--out",
        s(&out),
        "--format",
        "gif",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown image format"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn nothing_to_plot_and_horizon_not_ready() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plots");
    let o = jalmtp(&["plot", "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("nothing to plot"), "{}", stderr(&o));

    let f = dir.path().join("a.jsonl");
    std::fs::write(&f, "").unwrap();
    let o = jalmtp(&["plot", "--horizon", s(&f), "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("needs --data"), "{}", stderr(&o));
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
    assert!(!o.status.success());
    assert!(stderr(&o).contains("per-horizon metrics"), "{}", stderr(&o));
}
