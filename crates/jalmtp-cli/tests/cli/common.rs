//! Helpers shared by the end-to-end CLI tests: run the built binary, find the shared data,
//! copy a few real scenarios into a temporary dataset, read outputs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `../shared/data` beside the repository (CI has it at the same relative path).
pub fn shared_data() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

/// A folder under the shared data, as a string for the command line.
pub fn data(rel: &str) -> String {
    shared_data().join(rel).to_string_lossy().into_owned()
}

/// The `jalmtp` binary under test, with no arguments yet.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jalmtp"))
}

/// Runs `jalmtp ARGS` to completion; logs above `warn` are silenced so stderr holds errors.
pub fn jalmtp(args: &[&str]) -> Output {
    bin()
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run jalmtp")
}

/// Runs `jalmtp ARGS` and returns (success, stdout, stderr).
pub fn outcome(args: &[&str]) -> (bool, String, String) {
    let o = jalmtp(args);
    (o.status.success(), stdout(&o), stderr(&o))
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts the run succeeded and returns its stdout.
pub fn ok(o: &Output) -> String {
    assert!(o.status.success(), "failed: {}", stderr(o));
    stdout(o)
}

/// Asserts the run failed and returns its stderr.
pub fn err(o: &Output) -> String {
    assert!(!o.status.success(), "should fail");
    stderr(o)
}

/// The words of `flags`, a command line written as one string (for flags and values without
/// spaces; paths go in with [`s`]).
pub fn words(flags: &str) -> Vec<&str> {
    flags.split_whitespace().collect()
}

pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Width and height from a PNG's IHDR chunk (bytes 16..24, big endian).
pub fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

/// Copies the first `n` scenario folders of av2-real-dev into a temporary dataset.
pub fn small_dataset(n: usize) -> tempfile::TempDir {
    let src = shared_data().join("av2-real-dev");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    let tmp = tempfile::tempdir().unwrap();
    for d in dirs.iter().take(n) {
        let dst = tmp.path().join(d.file_name().unwrap());
        std::fs::create_dir(&dst).unwrap();
        for f in std::fs::read_dir(d).unwrap() {
            let f = f.unwrap().path();
            std::fs::copy(&f, dst.join(f.file_name().unwrap())).unwrap();
        }
    }
    tmp
}

/// The arguments of `jalmtp predict --model MODEL --data DATA --out OUT` (extend for more).
pub fn predict_args<'a>(model: &'a str, data: &'a Path, out: &'a Path) -> Vec<&'a str> {
    vec![
        "predict",
        "--model",
        model,
        "--data",
        s(data),
        "--out",
        s(out),
    ]
}

/// `jalmtp predict --model MODEL --data DATA --out DIR/MODEL.jsonl`, asserted to succeed;
/// the predictions file.
pub fn predict_into(model: &str, data: &Path, dir: &Path) -> PathBuf {
    let f = dir.join(format!("{model}.jsonl"));
    ok(&jalmtp(&predict_args(model, data, &f)));
    f
}
