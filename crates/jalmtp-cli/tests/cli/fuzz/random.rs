// The seeded random mutations of the fuzz campaign: every input kind mutated `per_kind` times,
// each mutation read by the library and (every `bin_every`-th round) run through the binary.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use jalmtp_data::VectorMap;

use crate::common::*;

use super::base::{Base, copy_dir, one_member};
use super::mutate::{mutate_bytes, mutate_text};
use super::{BinCase, Rng, Tally, file_name, run_bin, run_lib, ss};

/// The good inputs read once, and where the mutations go.
struct Inputs {
    scen_name: String,
    map_name: String,
    scenario_bytes: Vec<u8>,
    map_text: String,
    csv_text: String,
    xml_text: String,
    sub_bytes: Vec<u8>,
    jsonl_text: String,
    weights: Vec<u8>,
    ck_config: String,
    good_map: Arc<VectorMap>,
    good_xml: Arc<VectorMap>,
    work: PathBuf,
    o_jsonl: String,
}

/// `per_kind` seeded random mutations of every input kind, through the library readers and
/// (every `bin_every`-th) the binary. Each round draws from `rng` kind by kind in a fixed
/// order, so a seed gives the same campaign everywhere.
pub(super) fn random_cases(b: &Base, t: &mut Tally, per_kind: usize, bin_every: usize, seed: u64) {
    let mut rng = Rng::new(seed);
    let scen_name = file_name(&b.scenario);
    let map_name = file_name(&b.map);
    let scenario_bytes = fs::read(&b.scenario).unwrap();
    let map_text = fs::read_to_string(&b.map).unwrap();
    let csv_text = fs::read_to_string(&b.av1_csv).unwrap();
    let xml_text = fs::read_to_string(&b.av1_xml).unwrap();
    let sub_bytes = fs::read(&b.submission).unwrap();
    let jsonl_text = fs::read_to_string(&b.jsonl).unwrap();
    let weights = fs::read(b.checkpoint.join("model.safetensors")).unwrap();
    let ck_config = fs::read_to_string(b.checkpoint.join("config.json")).unwrap();
    let good_map = Arc::new(jalmtp_data::formats::av2_map::read_log_map(&b.map).unwrap());
    let good_xml =
        Arc::new(jalmtp_data::formats::av1_xml::read_vector_map_xml(&b.av1_xml).unwrap());
    let work = b.root.join("random");
    fs::create_dir_all(&work).unwrap();
    let o_jsonl = s(&b.root.join("o.jsonl")).to_string();
    let inp = Inputs {
        scen_name,
        map_name,
        scenario_bytes,
        map_text,
        csv_text,
        xml_text,
        sub_bytes,
        jsonl_text,
        weights,
        ck_config,
        good_map,
        good_xml,
        work,
        o_jsonl,
    };

    for i in 0..per_kind {
        let to_bin = i % bin_every == 0;
        random_scenario(b, t, &mut rng, &inp, i, to_bin);
        random_map(b, t, &mut rng, &inp, to_bin);
        random_av1(b, t, &mut rng, &inp, to_bin);
        random_submission(b, t, &mut rng, &inp, to_bin);
        random_jsonl(b, t, &mut rng, &inp, to_bin);
        if to_bin {
            random_checkpoint(b, t, &mut rng, &inp, i);
        }
    }
}

/// Scenario parquet: a byte-level mutation, read in process and (to the binary) through
/// inspect or predict by turns.
fn random_scenario(b: &Base, t: &mut Tally, rng: &mut Rng, inp: &Inputs, i: usize, to_bin: bool) {
    let (what, bytes) = mutate_bytes(rng, &inp.scenario_bytes);
    let p = inp.work.join(&inp.scen_name);
    fs::write(&p, &bytes).unwrap();
    run_lib(t, "scenario parquet", &what, &inp.scen_name, false, &|| {
        jalmtp_data::formats::av2_scenario::read_scenario(&p, inp.good_map.clone())
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    if to_bin {
        let (ds, m) = one_member(b, "rand-parquet");
        fs::write(m.join(&inp.scen_name), &bytes).unwrap();
        let args = if i.is_multiple_of(2) {
            ss(&["inspect", s(&ds)])
        } else {
            ss(&predict_args("cv", &ds, Path::new(&inp.o_jsonl)))
        };
        run_bin(
            t,
            BinCase {
                kind: "scenario parquet",
                what,
                args,
                inputs: vec![ds.clone()],
                name: inp.scen_name.clone(),
                must_fail: false,
                warn: None,
            },
        );
    }
}

/// Map JSON: a text mutation, read in process and through inspect.
fn random_map(b: &Base, t: &mut Tally, rng: &mut Rng, inp: &Inputs, to_bin: bool) {
    let (what, bytes) = mutate_text(rng, &inp.map_text);
    let p = inp.work.join(&inp.map_name);
    fs::write(&p, &bytes).unwrap();
    run_lib(t, "map JSON", &what, &inp.map_name, false, &|| {
        jalmtp_data::formats::av2_map::read_log_map(&p)
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    if to_bin {
        let (ds, m) = one_member(b, "rand-map");
        fs::write(m.join(&inp.map_name), &bytes).unwrap();
        run_bin(
            t,
            BinCase {
                kind: "map JSON",
                what,
                args: ss(&["inspect", s(&ds)]),
                inputs: vec![ds.clone()],
                name: inp.map_name.clone(),
                must_fail: false,
                warn: None,
            },
        );
    }
}

/// AV1 CSV and XML (in that order): a text mutation each, read in process and through inspect.
fn random_av1(b: &Base, t: &mut Tally, rng: &mut Rng, inp: &Inputs, to_bin: bool) {
    for (kind, text, name) in [
        ("AV1 CSV", &inp.csv_text, "fuzz.csv"),
        ("AV1 XML", &inp.xml_text, "fuzz.xml"),
    ] {
        let (what, bytes) = mutate_text(rng, text);
        let p = inp.work.join(name);
        fs::write(&p, &bytes).unwrap();
        run_lib(t, kind, &what, name, false, &|| {
            if name.ends_with(".csv") {
                jalmtp_data::formats::av1_csv::read_av1_csv(&p, 20, inp.good_xml.clone())
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            } else {
                jalmtp_data::formats::av1_xml::read_vector_map_xml(&p)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }
        });
        if to_bin {
            let args = if name.ends_with(".csv") {
                ss(&["inspect", s(&p), "--av1-map", s(&b.av1_xml)])
            } else {
                ss(&["inspect", s(&b.av1_csv), "--av1-map", s(&p)])
            };
            run_bin(
                t,
                BinCase {
                    kind,
                    what,
                    args,
                    inputs: vec![p.clone()],
                    name: name.into(),
                    must_fail: false,
                    warn: None,
                },
            );
        }
    }
}

/// Submission parquet: a byte-level mutation, read in process and through eval.
fn random_submission(b: &Base, t: &mut Tally, rng: &mut Rng, inp: &Inputs, to_bin: bool) {
    let (what, bytes) = mutate_bytes(rng, &inp.sub_bytes);
    let p = inp.work.join("fuzz.parquet");
    fs::write(&p, &bytes).unwrap();
    run_lib(
        t,
        "submission parquet",
        &what,
        "fuzz.parquet",
        false,
        &|| {
            jalmtp_eval::io::read_submission(&p)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
    if to_bin {
        run_bin(
            t,
            BinCase {
                kind: "submission parquet",
                what,
                args: ss(&["eval", "--data", s(&b.data), "--predictions", s(&p)]),
                inputs: vec![p.clone()],
                name: "fuzz.parquet".into(),
                must_fail: false,
                warn: None,
            },
        );
    }
}

/// JSON-lines predictions: a text mutation, read in process and through eval.
fn random_jsonl(b: &Base, t: &mut Tally, rng: &mut Rng, inp: &Inputs, to_bin: bool) {
    let (what, bytes) = mutate_text(rng, &inp.jsonl_text);
    let p = inp.work.join("fuzz.jsonl");
    fs::write(&p, &bytes).unwrap();
    run_lib(t, "predictions JSONL", &what, "fuzz.jsonl", false, &|| {
        let it = jalmtp_eval::io::read_jsonl(&p).map_err(|e| e.to_string())?;
        for r in it {
            r.map_err(|e| e.to_string())?;
        }
        Ok(())
    });
    if to_bin {
        run_bin(
            t,
            BinCase {
                kind: "predictions JSONL",
                what,
                args: ss(&["eval", "--data", s(&b.data), "--predictions", s(&p)]),
                inputs: vec![p.clone()],
                name: "fuzz.jsonl".into(),
                must_fail: false,
                warn: None,
            },
        );
    }
}

/// Checkpoints (binary rounds only): every change of a file the manifest lists must be
/// refused; weights and config by turns.
fn random_checkpoint(b: &Base, t: &mut Tally, rng: &mut Rng, inp: &Inputs, i: usize) {
    let ck = b.root.join("rand-ckpt");
    let _ = fs::remove_dir_all(&ck);
    copy_dir(&b.checkpoint, &ck);
    let (file, (what, bytes)) = if i.is_multiple_of(2) {
        ("model.safetensors", mutate_bytes(rng, &inp.weights))
    } else {
        ("config.json", mutate_text(rng, &inp.ck_config))
    };
    fs::write(ck.join(file), &bytes).unwrap();
    run_bin(
        t,
        BinCase {
            kind: "checkpoint",
            what,
            args: ss(&[
                "predict",
                "--model",
                s(&ck),
                "--data",
                s(&b.data),
                "--out",
                &inp.o_jsonl,
            ]),
            inputs: vec![ck.clone()],
            name: file.into(),
            must_fail: true,
            warn: None,
        },
    );
}
