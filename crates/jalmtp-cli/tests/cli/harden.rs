// Bad input end to end (ARCHITECTURE.md, "Bad input"): outputs never replace inputs, folders are
// not mixed into, dataset members that hold no scenario are named, and errors fit on one line.

use crate::common::*;
use std::fs;

#[test]
fn predict_refuses_to_write_over_its_input() {
    let data = small_dataset(1);
    let member = fs::read_dir(data.path())
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let id = member.file_name().unwrap().to_string_lossy().into_owned();
    let input = member.join(format!("scenario_{id}.parquet"));
    let before = fs::read(&input).unwrap();
    for out in [
        input.clone(),
        // The same file spelt another way.
        member.join(".").join(format!("scenario_{id}.parquet")),
    ] {
        let e = err(&jalmtp(&predict_args("cv", data.path(), &out)));
        assert!(e.contains("refusing to overwrite"), "{e}");
        assert_eq!(fs::read(&input).unwrap(), before, "the input was changed");
    }
}

#[test]
fn simulate_into_a_non_empty_folder_needs_force() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("thesis.tex"), "mine").unwrap();
    let args = [
        "simulate",
        "--scenarios",
        "1",
        "--quiet",
        "--out",
        s(dir.path()),
    ];
    let e = err(&jalmtp(&args));
    assert!(e.contains("not empty") && e.contains("--force"), "{e}");
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    let mut forced = args.to_vec();
    forced.push("--force");
    ok(&jalmtp(&forced));
    assert_eq!(
        fs::read_to_string(dir.path().join("thesis.tex")).unwrap(),
        "mine"
    );
    let e = err(&jalmtp(&[
        "simulate",
        "--scenarios",
        "0",
        "--out",
        s(&dir.path().join("z")),
    ]));
    assert!(e.contains("--scenarios"), "{e}");
}

#[test]
fn a_member_without_a_scenario_is_named_and_strict_refuses_it() {
    let data = small_dataset(2);
    fs::create_dir(data.path().join("broken-member")).unwrap();
    fs::write(data.path().join("broken-member/readme.txt"), "x").unwrap();
    let out = tempfile::tempdir().unwrap();
    let o = out.path().join("p.jsonl");
    let args = predict_args("cv", data.path(), &o);
    let (success, _, stderr) = outcome(&args);
    assert!(success, "{stderr}");
    assert!(
        stderr.contains("broken-member") && stderr.contains("1 member(s) skipped"),
        "{stderr}"
    );
    let mut strict = args.to_vec();
    strict.push("--strict");
    let e = err(&jalmtp(&strict));
    assert!(e.contains("broken-member") && e.contains("--strict"), "{e}");
}

#[test]
fn errors_are_one_line_naming_the_file_and_field() {
    let data = small_dataset(1);
    let out = tempfile::tempdir().unwrap();
    let p = out.path().join("p.jsonl");
    fs::write(&p, "{\"scenario_id\": 3}\n").unwrap();
    // Without RUST_BACKTRACE (which adds the chain and backtrace below the line).
    let o = bin()
        .args(["eval", "--data", s(data.path()), "--predictions", s(&p)])
        .env("RUST_LOG", "warn")
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap();
    let e = err(&o);
    let lines: Vec<&str> = e.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{e}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains("p.jsonl"),
        "{e}"
    );
}
