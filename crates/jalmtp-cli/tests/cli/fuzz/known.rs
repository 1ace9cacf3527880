// The known-bad cases of the fuzz campaign (hand-made malformed inputs, the ones the bad-input
// work set out to refuse), each a must-fail run of the binary, one function per input kind.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, Float64Array, StringArray, cast::AsArray};

use crate::common::*;

use super::base::{Base, copy_dir, one_member, tiny_config_text};
use super::mutate::{BatchEdit, all_i64, rewrite_parquet, set_f64, with_column};
use super::{BinCase, Tally, file_name, run_bin, ss};

/// The known-bad cases, each a must-fail run of the binary, section by section
/// in a fixed order (the order of the tally's failure list).
pub(super) fn known_cases(b: &Base, t: &mut Tally) {
    known_scenario_parquet(b, t);
    known_focal_absent(b, t);
    known_map_json(b, t);
    known_av1_csv(b, t);
    known_av1_xml(b, t);
    known_submission(b, t);
    known_jsonl(b, t);
    known_checkpoints(b, t);
    known_train_configs(b, t);
    known_flags(b, t);
    known_members(b, t);
}

/// Scenario parquet: implausible sizes and values, and a column of the wrong type, each through
/// inspect, predict, eval and proposals.
fn known_scenario_parquet(b: &Base, t: &mut Tally) {
    let scen_name = file_name(&b.scenario);
    let parquet_edits: Vec<(&str, BatchEdit)> = vec![
        (
            "num_timestamps = 10^12",
            Box::new(|bt| with_column(bt, "num_timestamps", &all_i64(1_000_000_000_000))),
        ),
        (
            "num_timestamps = -1",
            Box::new(|bt| with_column(bt, "num_timestamps", &all_i64(-1))),
        ),
        (
            "timestep = 10^12",
            Box::new(|bt| with_column(bt, "timestep", &all_i64(1_000_000_000_000))),
        ),
        (
            "position_x = NaN",
            Box::new(|bt| with_column(bt, "position_x", &set_f64(5, f64::NAN))),
        ),
        (
            "position_x = 1.7e308",
            Box::new(|bt| with_column(bt, "position_x", &set_f64(0, 1.7e308))),
        ),
        (
            "position_y = 1e143 (another track)",
            Box::new(|bt| with_column(bt, "position_y", &set_f64(bt.num_rows() - 1, 1e143))),
        ),
        (
            "heading = inf",
            Box::new(|bt| with_column(bt, "heading", &set_f64(3, f64::INFINITY))),
        ),
        (
            "velocity_x = 1e254",
            Box::new(|bt| with_column(bt, "velocity_x", &set_f64(7, 1e254))),
        ),
        (
            "position_x as strings",
            Box::new(|bt| {
                with_column(bt, "position_x", &|a| {
                    Arc::new(StringArray::from(vec!["1.0"; a.len()])) as ArrayRef
                })
            }),
        ),
    ];
    for (what, edit) in &parquet_edits {
        let (ds, m) = one_member(b, "known-parquet");
        let target = m.join(&scen_name);
        rewrite_parquet(&b.scenario, &target, edit.as_ref());
        for cmd in [
            ss(&["inspect", s(&ds)]),
            ss(&["predict", "--model", "cv", "--data", s(&ds), "--out"])
                .into_iter()
                .chain([s(&b.root.join("o.jsonl")).to_string()])
                .collect(),
            ss(&["eval", "--data", s(&ds), "--predictions", s(&b.jsonl)]),
            ss(&["proposals", "--data", s(&ds)]),
        ] {
            let what = format!("{what}: {}", cmd[0]);
            run_bin(
                t,
                BinCase {
                    kind: "scenario parquet (known)",
                    what,
                    args: cmd,
                    inputs: vec![ds.clone()],
                    name: scen_name.clone(),
                    must_fail: true,
                    warn: None,
                },
            );
        }
    }
}

/// Scenario parquet with the focal track absent at the last observed step: cv and lane-cv
/// refuse like the model.
fn known_focal_absent(b: &Base, t: &mut Tally) {
    let scen_name = file_name(&b.scenario);
    let (ds, m) = one_member(b, "known-focal-gap");
    let sc = jalmtp_data::formats::av2_scenario::read_scenario(
        &b.scenario,
        Arc::new(jalmtp_data::VectorMap::default()),
    )
    .unwrap();
    let focal = sc.focal().id.clone();
    let last = (sc.num_observed - 1) as i64;
    rewrite_parquet(&b.scenario, &m.join(&scen_name), &|bt| {
        let ids = bt.column_by_name("track_id").unwrap();
        let ids = arrow_cast::cast(ids, &arrow_schema::DataType::Utf8).unwrap();
        let ids = ids.as_string::<i32>();
        let ts = bt.column_by_name("timestep").unwrap();
        let ts = arrow_cast::cast(ts, &arrow_schema::DataType::Int64).unwrap();
        let ts = ts.as_primitive::<arrow_array::types::Int64Type>();
        let keep: arrow_array::BooleanArray = (0..bt.num_rows())
            .map(|r| Some(!(ids.value(r) == focal && ts.value(r) == last)))
            .collect();
        arrow_select::filter::filter_record_batch(bt, &keep).unwrap()
    });
    for model in ["cv", "lane-cv"] {
        run_bin(
            t,
            BinCase {
                kind: "scenario parquet (known)",
                what: format!("focal absent at the last observed step: predict {model}"),
                args: ss(&["predict", "--model", model, "--data", s(&ds), "--out"])
                    .into_iter()
                    .chain([s(&b.root.join("o.jsonl")).to_string()])
                    .collect(),
                inputs: vec![ds.clone()],
                name: scen_name.clone(),
                must_fail: true,
                warn: None,
            },
        );
    }
}

/// Map JSON: a corrupted neighbour key, implausible coordinates.
fn known_map_json(b: &Base, t: &mut Tally) {
    let map_name = file_name(&b.map);
    let map_text = fs::read_to_string(&b.map).unwrap();
    let map_edits: Vec<(&str, String)> = vec![
        (
            "right_neighbor_id key corrupted",
            map_text.replacen("\"right_neighbor_id\"", "\"right_neighbor_ie\"", 1),
        ),
        (
            "left_neighbor_id key missing",
            map_text.replacen("\"left_neighbor_id\"", "\"left_neighbor_id_x\"", 1),
        ),
        (
            "x = 1e300",
            map_text.replacen("\"x\": ", "\"x\": 1e300, \"x_\": ", 1),
        ),
        (
            "x = 1e300 (drivable area)",
            map_text.replacen(
                "\"area_boundary\": [{\"x\": ",
                "\"area_boundary\": [{\"x\": 1e300, \"x_\": ",
                1,
            ),
        ),
    ];
    for (what, text) in &map_edits {
        if text == &map_text {
            continue;
        }
        let (ds, m) = one_member(b, "known-map");
        fs::write(m.join(&map_name), text).unwrap();
        run_bin(
            t,
            BinCase {
                kind: "map JSON (known)",
                what: what.to_string(),
                args: ss(&["inspect", s(&ds)]),
                inputs: vec![ds.clone()],
                name: map_name.clone(),
                must_fail: true,
                warn: None,
            },
        );
    }
}

/// AV1 CSV: a timestamp far off, implausible coordinates.
fn known_av1_csv(b: &Base, t: &mut Tally) {
    let csv = fs::read_to_string(&b.av1_csv).unwrap();
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (ti, xi) = (col("TIMESTAMP"), col("X"));
    let edit_row = |lines: &mut Vec<String>, row: usize, c: usize, f: &dyn Fn(&str) -> String| {
        let mut cells: Vec<String> = lines[row].split(',').map(str::to_string).collect();
        cells[c] = f(&cells[c]);
        lines[row] = cells.join(",");
    };
    let mut csv_cases: Vec<(&str, String)> = Vec::new();
    {
        let mut l = lines.clone();
        let last = l.len() - 1;
        edit_row(&mut l, last, ti, &|v| {
            format!("{}", v.parse::<f64>().unwrap() + 30_000.0)
        });
        csv_cases.push(("TIMESTAMP 30,000 s off", l.join("\n")));
        let mut l = lines.clone();
        edit_row(&mut l, 3, xi, &|_| "1e300".into());
        csv_cases.push(("X = 1e300", l.join("\n")));
        edit_row(&mut lines, 3, xi, &|_| "NaN".into());
        csv_cases.push(("X = NaN", lines.join("\n")));
    }
    for (what, text) in &csv_cases {
        let p = b.root.join("known.csv");
        fs::write(&p, text).unwrap();
        run_bin(
            t,
            BinCase {
                kind: "AV1 CSV (known)",
                what: what.to_string(),
                args: ss(&["inspect", s(&p), "--av1-map", s(&b.av1_xml)]),
                inputs: vec![p.clone()],
                name: "known.csv".into(),
                must_fail: true,
                warn: None,
            },
        );
    }
}

/// AV1 XML: an `<nd>` turned into text, an implausible node.
fn known_av1_xml(b: &Base, t: &mut Tally) {
    let xml = fs::read_to_string(&b.av1_xml).unwrap();
    for (what, text) in [
        ("<nd> turned into text", xml.replacen("<nd ", "nd ", 1)),
        (
            "node x = 1e300",
            xml.replacen(" x=\"", " x=\"1e300\" _x=\"", 1),
        ),
    ] {
        let p = b.root.join("known.xml");
        fs::write(&p, text).unwrap();
        run_bin(
            t,
            BinCase {
                kind: "AV1 XML (known)",
                what: what.to_string(),
                args: ss(&["inspect", s(&b.av1_csv), "--av1-map", s(&p)]),
                inputs: vec![p.clone()],
                name: "known.xml".into(),
                must_fail: true,
                warn: None,
            },
        );
    }
}

/// Submission parquet: a non-numeric probability, an implausible coordinate.
fn known_submission(b: &Base, t: &mut Tally) {
    let sub_edits: Vec<(&str, BatchEdit)> = vec![
        (
            "probability \"abc\"",
            Box::new(|bt| {
                with_column(bt, "probability", &|a| {
                    let mut v = vec!["0.5"; a.len()];
                    v[0] = "abc";
                    Arc::new(StringArray::from(v)) as ArrayRef
                })
            }),
        ),
        (
            "trajectory x = 1e300",
            Box::new(|bt| {
                with_column(bt, "predicted_trajectory_x", &|a| {
                    let l = a.as_list::<i32>();
                    let mut vals = l
                        .values()
                        .as_primitive::<arrow_array::types::Float64Type>()
                        .values()
                        .to_vec();
                    vals[0] = 1e300;
                    Arc::new(arrow_array::ListArray::new(
                        Arc::new(arrow_schema::Field::new(
                            "item",
                            arrow_schema::DataType::Float64,
                            true,
                        )),
                        l.offsets().clone(),
                        Arc::new(Float64Array::from(vals)),
                        None,
                    )) as ArrayRef
                })
            }),
        ),
    ];
    for (what, edit) in &sub_edits {
        let p = b.root.join("known-sub.parquet");
        rewrite_parquet(&b.submission, &p, edit.as_ref());
        run_bin(
            t,
            BinCase {
                kind: "submission parquet (known)",
                what: what.to_string(),
                args: ss(&["eval", "--data", s(&b.data), "--predictions", s(&p)]),
                inputs: vec![p.clone()],
                name: "known-sub.parquet".into(),
                must_fail: true,
                warn: None,
            },
        );
    }
}

/// JSON-lines predictions: an implausible coordinate.
fn known_jsonl(b: &Base, t: &mut Tally) {
    let text = fs::read_to_string(&b.jsonl).unwrap();
    let p = b.root.join("known.jsonl");
    fs::write(&p, text.replacen("[[[", "[[[1e300,0.0],[", 1)).unwrap();
    run_bin(
        t,
        BinCase {
            kind: "predictions JSONL (known)",
            what: "coordinate 1e300".into(),
            args: ss(&["eval", "--data", s(&b.data), "--predictions", s(&p)]),
            inputs: vec![p.clone()],
            name: "known.jsonl".into(),
            must_fail: true,
            warn: None,
        },
    );
}

/// Checkpoints: a flipped weight byte, an edited config, NaN weights, a huge hidden size.
fn known_checkpoints(b: &Base, t: &mut Tally) {
    let weights = b.checkpoint.join("model.safetensors");
    let config = b.checkpoint.join("config.json");
    let wbytes = fs::read(&weights).unwrap();
    let ctext = fs::read_to_string(&config).unwrap();
    let cval: serde_json::Value = serde_json::from_str(&ctext).unwrap();
    let mut ck_cases: Vec<(&str, &str, Vec<u8>)> = Vec::new();
    {
        let mut w = wbytes.clone();
        let n = w.len();
        w[n - 3] ^= 0x10;
        ck_cases.push(("one flipped weight byte", "model.safetensors", w));
        let header = u64::from_le_bytes(wbytes[..8].try_into().unwrap()) as usize;
        let mut w = wbytes.clone();
        w[8 + header..12 + header].copy_from_slice(&f32::NAN.to_le_bytes());
        ck_cases.push(("NaN weight", "model.safetensors", w));
        let mut c = cval.clone();
        c["model"]["obs_len"] = 10.into();
        ck_cases.push((
            "config obs_len edited",
            "config.json",
            c.to_string().into_bytes(),
        ));
        let mut c = cval.clone();
        c["model"]["hidden"] = 1_000_000_000u64.into();
        ck_cases.push((
            "config hidden = 10^9",
            "config.json",
            c.to_string().into_bytes(),
        ));
    }
    for (what, file, bytes) in ck_cases {
        let ck = b.root.join("known-ckpt");
        let _ = fs::remove_dir_all(&ck);
        copy_dir(&b.checkpoint, &ck);
        fs::write(ck.join(file), bytes).unwrap();
        run_bin(
            t,
            BinCase {
                kind: "checkpoint (known)",
                what: what.into(),
                args: ss(&["predict", "--model", s(&ck), "--data", s(&b.data), "--out"])
                    .into_iter()
                    .chain([s(&b.root.join("o.parquet")).to_string()])
                    .collect(),
                inputs: vec![ck.clone()],
                name: file.into(),
                must_fail: true,
                warn: None,
            },
        );
    }
}

/// Training configs that do not fit the data or the memory.
fn known_train_configs(b: &Base, t: &mut Tally) {
    let run_out = b.root.join("known-run");
    for (what, field, edit) in [
        (
            "hidden = 10^6",
            "hidden",
            Box::new(|v: &mut serde_json::Value| v["model"]["hidden"] = 1_000_000.into())
                as Box<dyn Fn(&mut serde_json::Value)>,
        ),
        (
            "a length set by hand (model.obs_len 50)",
            "model.obs_len",
            Box::new(|v: &mut serde_json::Value| v["model"]["obs_len"] = 50.into()),
        ),
        (
            "a feature size set by hand (features.proposals.nodes 9)",
            "features.proposals.nodes",
            Box::new(|v: &mut serde_json::Value| {
                v["features"] = serde_json::json!({"proposals": {"nodes": 9}});
            }),
        ),
        (
            "protocol av2 on 20 + 30 step data",
            "av2 (50 observed + 60 future steps)",
            Box::new(|v: &mut serde_json::Value| v["protocol"] = "av2".into()),
        ),
    ] {
        let p = b.root.join("known-train.json");
        fs::write(&p, tiny_config_text(edit.as_ref())).unwrap();
        let _ = fs::remove_dir_all(&run_out);
        run_bin(
            t,
            BinCase {
                kind: "train config (known)",
                what: what.into(),
                args: ss(&[
                    "train",
                    "--data",
                    s(&b.data),
                    "--val",
                    s(&b.data),
                    "--out",
                    s(&run_out),
                    "--config",
                    s(&p),
                    "--max-steps",
                    "1",
                ]),
                inputs: vec![p.clone()],
                name: field.into(),
                must_fail: true,
                warn: None,
            },
        );
    }
    let _ = &b.tiny_config;
}

/// Flags: implausible values, an output onto an input, a non-empty output folder.
fn known_flags(b: &Base, t: &mut Tally) {
    let id = file_name(&b.member);
    let into_input = b.member.join(format!("scenario_{id}.parquet"));
    let sim_out = b.root.join("sim-nonempty");
    fs::create_dir_all(&sim_out).unwrap();
    fs::write(sim_out.join("keep.txt"), "mine").unwrap();
    let o_jsonl = b.root.join("o.jsonl");
    // `predict --model cv --data DATA EXTRA... --out o.jsonl`
    let predict_cv = |extra: &[&str]| {
        let mut a = ss(&["predict", "--model", "cv", "--data", s(&b.data)]);
        a.extend(ss(extra));
        a.extend(ss(&["--out", s(&o_jsonl)]));
        a
    };
    // `simulate --scenarios N --quiet --out DIR`
    let simulate =
        |n: &str, out: &Path| ss(&["simulate", "--scenarios", n, "--quiet", "--out", s(out)]);
    let flag_cases: Vec<(&str, Vec<String>, &str, Vec<PathBuf>)> = vec![
        (
            "predict --horizon 10^9",
            predict_cv(&["--horizon", "1000000000"]),
            "--horizon",
            vec![b.data.clone()],
        ),
        (
            "predict --horizon 0",
            predict_cv(&["--horizon", "0"]),
            "--horizon",
            vec![b.data.clone()],
        ),
        (
            "predict --out an input parquet",
            ss(&predict_args("cv", &b.data, &into_input)),
            "--out",
            vec![b.data.clone()],
        ),
        (
            "simulate --scenarios 10^12",
            simulate("1000000000000", &b.root.join("sim-huge")),
            "--scenarios",
            vec![],
        ),
        (
            "simulate --scenarios 0",
            simulate("0", &b.root.join("sim-zero")),
            "--scenarios",
            vec![],
        ),
        (
            "simulate into a non-empty folder",
            simulate("1", &sim_out),
            "--out",
            vec![sim_out.clone()],
        ),
        (
            "proposals --max-proposals 0",
            ss(&["proposals", "--data", s(&b.data), "--max-proposals", "0"]),
            "--max-proposals",
            vec![b.data.clone()],
        ),
        (
            "eval --miss-threshold NaN",
            ss(&[
                "eval",
                "--data",
                s(&b.data),
                "--predictions",
                s(&b.jsonl),
                "--miss-threshold",
                "NaN",
            ]),
            "--miss-threshold",
            vec![],
        ),
    ];
    for (what, args, name, inputs) in flag_cases {
        run_bin(
            t,
            BinCase {
                kind: "flags (known)",
                what: what.into(),
                args,
                inputs,
                name: name.into(),
                must_fail: true,
                warn: None,
            },
        );
    }
}

/// Datasets with a member that holds no scenario: a warning by default, an error with
/// --strict.
fn known_members(b: &Base, t: &mut Tally) {
    let o_jsonl = b.root.join("o.jsonl");
    for (what, make) in [
        (
            "member without parquet",
            Box::new(|ds: &Path| {
                let m = ds.join("zz-empty-member");
                fs::create_dir_all(&m).unwrap();
                fs::write(m.join("notes.txt"), "x").unwrap();
                "zz-empty-member".to_string()
            }) as Box<dyn Fn(&Path) -> String>,
        ),
        (
            "member nested one level deeper",
            Box::new(|ds: &Path| {
                let src = fs::read_dir(ds).unwrap().next().unwrap().unwrap().path();
                let m = ds.join("zz-nested");
                copy_dir(&src, &m.join("inner"));
                "zz-nested".to_string()
            }),
        ),
        (
            "stray CSV",
            Box::new(|ds: &Path| {
                fs::write(ds.join("zz-stray.csv"), "a,b\n1,2\n").unwrap();
                "zz-stray.csv".to_string()
            }),
        ),
    ] {
        let ds = b.root.join("known-members");
        let _ = fs::remove_dir_all(&ds);
        copy_dir(&b.data, &ds);
        let name = make(&ds);
        for strict in [false, true] {
            for cmd in ["predict", "eval", "proposals", "inspect"] {
                let mut args = match cmd {
                    "predict" => ss(&predict_args("cv", &ds, &o_jsonl)),
                    "eval" => ss(&["eval", "--data", s(&ds), "--predictions", s(&b.jsonl)]),
                    "proposals" => ss(&["proposals", "--data", s(&ds)]),
                    _ => ss(&["inspect", s(&ds)]),
                };
                if strict {
                    args.push("--strict".into());
                }
                run_bin(
                    t,
                    BinCase {
                        kind: "dataset members (known)",
                        what: format!("{what}: {cmd}{}", if strict { " --strict" } else { "" }),
                        args,
                        inputs: vec![ds.clone()],
                        name: name.clone(),
                        must_fail: strict,
                        warn: (!strict).then_some("skipped"),
                    },
                );
            }
        }
    }
}
