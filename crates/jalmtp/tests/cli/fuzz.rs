// The fuzz campaign of issue #15: seeded mutations of every input kind (byte flips,
// truncations, insertions, text edits, and the known-bad cases the issue lists) run against
// the library readers (in process) and the binary (as a child process under a 4 GiB address
// space cap), each run classified as a clean error, an accepted input, a crash, a hang, a
// silent success, a destroyed input or an error that does not name its file.
//
// `fuzz_campaign_short` (a few hundred runs) is part of the suite; the full campaign is
// `cargo test --release -p jalmtp --test cli fuzz_campaign_full -- --ignored --nocapture`
// (JALMTP_FUZZ_PER_KIND sets the random mutations per input kind, default 200). Both print
// the table BENCHMARKS.md reproduces and fail on any crash, hang, silent success, destroyed
// input or unnamed error.

use std::collections::BTreeMap;
use std::fs;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use arrow_array::{
    Array, ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray, cast::AsArray,
};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::common::*;

/// A run longer than this is a hang (the slowest clean run here takes well under 10 s).
const HANG: Duration = Duration::from_secs(60);
/// The address-space cap every binary run gets (`prlimit --as`).
const MEMORY_CAP: &str = "4294967296";

/// Seeded xorshift64*: the campaign must be the same on every machine and every rerun.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Outcome {
    CleanError,
    Accepted,
    Crash,
    Hang,
    SilentSuccess,
    Destroyed,
    Unnamed,
}

const OUTCOMES: [Outcome; 7] = [
    Outcome::CleanError,
    Outcome::Accepted,
    Outcome::Crash,
    Outcome::Hang,
    Outcome::SilentSuccess,
    Outcome::Destroyed,
    Outcome::Unnamed,
];

impl Outcome {
    fn bad(self) -> bool {
        !matches!(self, Outcome::CleanError | Outcome::Accepted)
    }
    fn label(self) -> &'static str {
        match self {
            Outcome::CleanError => "clean error",
            Outcome::Accepted => "accepted",
            Outcome::Crash => "crash",
            Outcome::Hang => "hang",
            Outcome::SilentSuccess => "silent success",
            Outcome::Destroyed => "destroyed input",
            Outcome::Unnamed => "error without file",
        }
    }
}

#[derive(Default)]
struct Tally {
    counts: BTreeMap<String, BTreeMap<Outcome, usize>>,
    failures: Vec<String>,
    runs: usize,
}

impl Tally {
    fn add(&mut self, kind: &str, what: &str, o: Outcome, detail: &str) {
        *self
            .counts
            .entry(kind.to_string())
            .or_default()
            .entry(o)
            .or_default() += 1;
        self.runs += 1;
        if o.bad() {
            self.failures
                .push(format!("[{kind}] {what}: {}: {detail}", o.label()));
        }
    }

    fn table(&self) -> String {
        let mut s = String::from("| input kind | runs |");
        for o in OUTCOMES {
            s.push_str(&format!(" {} |", o.label()));
        }
        s.push_str("\n|---|---|");
        for _ in OUTCOMES {
            s.push_str("---|");
        }
        s.push('\n');
        let mut total: BTreeMap<Outcome, usize> = BTreeMap::new();
        for (kind, c) in &self.counts {
            let n: usize = c.values().sum();
            s.push_str(&format!("| {kind} | {n} |"));
            for o in OUTCOMES {
                let v = c.get(&o).copied().unwrap_or(0);
                *total.entry(o).or_default() += v;
                s.push_str(&format!(" {v} |"));
            }
            s.push('\n');
        }
        s.push_str(&format!("| **all** | {} |", self.runs));
        for o in OUTCOMES {
            s.push_str(&format!(" {} |", total.get(&o).copied().unwrap_or(0)));
        }
        s.push('\n');
        s
    }

    fn assert_clean(&self) {
        assert!(
            self.failures.is_empty(),
            "{} bad runs:\n{}\n\n{}",
            self.failures.len(),
            self.failures.join("\n"),
            self.table()
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Mutations.

/// A named edit of a record batch (one mutation of a parquet input).
type BatchEdit = Box<dyn Fn(&RecordBatch) -> RecordBatch>;

/// A seeded byte-level mutation of `bytes`: flips, truncation, insertion, zeroing or
/// duplication of a range. Never returns the input unchanged.
fn mutate_bytes(rng: &mut Rng, bytes: &[u8]) -> (String, Vec<u8>) {
    let n = bytes.len().max(1);
    let mut out = bytes.to_vec();
    let desc = match rng.below(5) {
        0 => {
            let k = 1 + rng.below(8);
            for _ in 0..k {
                let i = rng.below(n).min(out.len().saturating_sub(1));
                out[i] ^= 1 + (rng.next() % 255) as u8;
            }
            format!("{k} byte flip(s)")
        }
        1 => {
            let len = rng.below(n);
            out.truncate(len);
            format!("truncated to {len} of {n} bytes")
        }
        2 => {
            let at = rng.below(n);
            let k = 1 + rng.below(64);
            let junk: Vec<u8> = (0..k).map(|_| rng.next() as u8).collect();
            out.splice(at..at, junk);
            format!("{k} random bytes inserted at {at}")
        }
        3 => {
            let at = rng.below(n);
            let k = (1 + rng.below(256)).min(out.len() - at);
            out[at..at + k].fill(0);
            // Zeroing zeros is no mutation: flip one byte as well.
            out[at] ^= 0x5a;
            format!("{k} bytes zeroed at {at}")
        }
        _ => {
            let at = rng.below(n);
            let k = (1 + rng.below(256)).min(out.len() - at);
            let chunk = out[at..at + k].to_vec();
            out.splice(at..at, chunk);
            format!("{k} bytes duplicated at {at}")
        }
    };
    (desc, out)
}

/// Replacement values for a number in a text format.
const BAD_NUMBERS: [&str; 10] = [
    "NaN",
    "1e300",
    "-1.7e308",
    "1000000000000",
    "-1",
    "abc",
    "\"\"",
    "null",
    "1e999",
    "0",
];

/// A seeded edit of a text format: a number replaced by a bad one, a character of a key
/// changed, a `<` dropped, or a byte-level mutation.
fn mutate_text(rng: &mut Rng, text: &str) -> (String, Vec<u8>) {
    let b = text.as_bytes();
    match rng.below(4) {
        0 => {
            // Find a number at a random place.
            let start = rng.below(b.len());
            if let Some(i) = (start..b.len()).find(|&i| b[i].is_ascii_digit()) {
                let mut j = i;
                while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e') {
                    j += 1;
                }
                let v = BAD_NUMBERS[rng.below(BAD_NUMBERS.len())];
                let mut out = b[..i].to_vec();
                out.extend_from_slice(v.as_bytes());
                out.extend_from_slice(&b[j..]);
                return (format!("number at {i} -> {v}"), out);
            }
            mutate_bytes(rng, b)
        }
        1 => {
            let start = rng.below(b.len());
            if let Some(i) = (start..b.len()).find(|&i| b[i].is_ascii_lowercase()) {
                let mut out = b.to_vec();
                out[i] = if out[i] == b'z' { b'a' } else { out[i] + 1 };
                return (format!("letter at {i} changed"), out);
            }
            mutate_bytes(rng, b)
        }
        2 => {
            let start = rng.below(b.len());
            if let Some(i) = (start..b.len()).find(|&i| b[i] == b'<' || b[i] == b'{') {
                let mut out = b.to_vec();
                out.remove(i);
                return (format!("`{}` at {i} removed", b[i] as char), out);
            }
            mutate_bytes(rng, b)
        }
        _ => mutate_bytes(rng, b),
    }
}

/// Rewrites a parquet file with `edit` applied to every record batch (columns by name).
fn rewrite_parquet(src: &Path, dst: &Path, edit: &dyn Fn(&RecordBatch) -> RecordBatch) {
    let bytes = bytes::Bytes::from(fs::read(src).unwrap());
    let reader = ParquetRecordBatchReaderBuilder::try_new(bytes)
        .unwrap()
        .build()
        .unwrap();
    let batches: Vec<RecordBatch> = reader.map(|b| edit(&b.unwrap())).collect();
    let mut w =
        ArrowWriter::try_new(fs::File::create(dst).unwrap(), batches[0].schema(), None).unwrap();
    for b in &batches {
        w.write(b).unwrap();
    }
    w.close().unwrap();
}

/// `batch` with column `name` replaced by `f(old column)`; the schema follows the new type.
fn with_column(batch: &RecordBatch, name: &str, f: &dyn Fn(&ArrayRef) -> ArrayRef) -> RecordBatch {
    let schema = batch.schema();
    let i = schema.index_of(name).unwrap();
    let mut cols: Vec<ArrayRef> = batch.columns().to_vec();
    cols[i] = f(&cols[i]);
    let mut fields: Vec<arrow_schema::Field> =
        schema.fields().iter().map(|f| f.as_ref().clone()).collect();
    fields[i] = arrow_schema::Field::new(name, cols[i].data_type().clone(), true);
    RecordBatch::try_new(Arc::new(arrow_schema::Schema::new(fields)), cols).unwrap()
}

fn set_f64(row: usize, v: f64) -> impl Fn(&ArrayRef) -> ArrayRef {
    move |a: &ArrayRef| {
        let a = arrow_cast::cast(a, &arrow_schema::DataType::Float64).unwrap();
        let mut vals: Vec<f64> = a
            .as_primitive::<arrow_array::types::Float64Type>()
            .values()
            .to_vec();
        let i = row.min(vals.len() - 1);
        vals[i] = v;
        Arc::new(Float64Array::from(vals)) as ArrayRef
    }
}

fn all_i64(v: i64) -> impl Fn(&ArrayRef) -> ArrayRef {
    move |a: &ArrayRef| Arc::new(Int64Array::from(vec![v; a.len()])) as ArrayRef
}

// ---------------------------------------------------------------------------------------------
// Running.

fn digest(path: &Path) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let mut files: Vec<PathBuf> = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(p) = stack.pop() {
        if p.is_dir() {
            for e in fs::read_dir(&p).unwrap() {
                stack.push(e.unwrap().path());
            }
        } else {
            files.push(p);
        }
    }
    files.sort();
    for f in files {
        f.hash(&mut h);
        fs::read(&f).unwrap_or_default().hash(&mut h);
    }
    h.finish()
}

/// One run of the binary.
struct BinCase<'a> {
    kind: &'a str,
    what: String,
    args: Vec<String>,
    /// Files or folders that must be byte-identical afterwards.
    inputs: Vec<PathBuf>,
    /// Text the one-line error must contain (the file's or flag's name).
    name: String,
    /// The input is known to be bad: exit 0 is a silent success.
    must_fail: bool,
    /// A run that exits 0 must print this on stderr (a warning), else it is a silent success.
    warn: Option<&'a str>,
}

fn run_bin(t: &mut Tally, c: BinCase) {
    let before: Vec<u64> = c.inputs.iter().map(|p| digest(p)).collect();
    let capped = Path::new("/usr/bin/prlimit").is_file();
    let mut cmd = if capped {
        let mut cmd = Command::new("/usr/bin/prlimit");
        cmd.arg(format!("--as={MEMORY_CAP}"))
            .arg(env!("CARGO_BIN_EXE_jalmtp"));
        cmd
    } else {
        bin()
    };
    let mut child = cmd
        .args(&c.args)
        .env("RUST_LOG", "warn")
        .env_remove("RUST_BACKTRACE")
        .env("RAYON_NUM_THREADS", "2")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn jalmtp");
    let start = Instant::now();
    // stderr is read on a thread so a chatty child cannot block on a full pipe.
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut pipe, &mut s);
        s
    });
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break Some(st);
        }
        if start.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let err = reader.join().unwrap_or_default();
    let after: Vec<u64> = c.inputs.iter().map(|p| digest(p)).collect();
    let first = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or("")
        .to_string();
    let outcome = match status {
        None => Outcome::Hang,
        _ if before != after => Outcome::Destroyed,
        Some(st)
            if st.code().is_none_or(|c| c == 101)
                || err.contains("panicked at")
                || err.contains("memory allocation of") =>
        {
            Outcome::Crash
        }
        Some(st) if st.success() => {
            if c.must_fail || c.warn.is_some_and(|w| !err.contains(w)) {
                Outcome::SilentSuccess
            } else {
                Outcome::Accepted
            }
        }
        Some(_) if first.contains(&c.name) => Outcome::CleanError,
        Some(_) => Outcome::Unnamed,
    };
    let detail = if first.is_empty() {
        err.lines().last().unwrap_or("").to_string()
    } else {
        first
    };
    t.add(c.kind, &c.what, outcome, &detail);
}

/// One in-process library call: Ok is accepted, an error must name `name`, a panic is a
/// crash.
fn run_lib(
    t: &mut Tally,
    kind: &str,
    what: &str,
    name: &str,
    must_fail: bool,
    f: &dyn Fn() -> Result<(), String>,
) {
    let start = Instant::now();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    let outcome = match &r {
        _ if start.elapsed() > HANG => Outcome::Hang,
        Err(_) => Outcome::Crash,
        Ok(Ok(())) if must_fail => Outcome::SilentSuccess,
        Ok(Ok(())) => Outcome::Accepted,
        Ok(Err(e)) if e.contains(name) && !e.contains('\n') => Outcome::CleanError,
        Ok(Err(_)) => Outcome::Unnamed,
    };
    let detail = match &r {
        Ok(Err(e)) => e.clone(),
        _ => String::new(),
    };
    t.add(kind, what, outcome, &detail);
}

fn ss(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn file_name(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}

// ---------------------------------------------------------------------------------------------
// The base inputs.

struct Base {
    _dir: tempfile::TempDir,
    root: PathBuf,
    /// A dataset of 3 real scenarios (never mutated).
    data: PathBuf,
    /// Its first member folder, scenario parquet and map.
    member: PathBuf,
    scenario: PathBuf,
    map: PathBuf,
    av1_csv: PathBuf,
    av1_xml: PathBuf,
    submission: PathBuf,
    jsonl: PathBuf,
    /// A trained checkpoint folder (tiny network, one step), or None when training failed.
    checkpoint: PathBuf,
    tiny_config: PathBuf,
}

const TINY: &str = r#"{
  "model": {"hidden": 8, "max_agents": 4, "max_lanes": 2, "modes": 2, "lane_nodes": 20},
  "features": {"obs_len": 20, "fut_len": 30, "max_agents": 4, "agent_radius": 50.0,
               "relation_radius": 7.5, "heading_steps": 5, "proposals": PROPOSALS},
  "training": {"batch_size": 2, "seed": 5, "prefetch": false}
}"#;

fn tiny_config_text(edit: &dyn Fn(&mut serde_json::Value)) -> String {
    let mut prop = serde_json::to_value(jalmtp_data::map::ProposalConfig::default()).unwrap();
    prop["max_proposals"] = 2.into();
    prop["nodes"] = 20.into();
    let mut v: serde_json::Value =
        serde_json::from_str(&TINY.replace("PROPOSALS", &prop.to_string())).unwrap();
    edit(&mut v);
    v.to_string()
}

fn base() -> Base {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let small = small_dataset(3);
    let data = root.join("data");
    copy_dir(small.path(), &data);
    let mut members: Vec<PathBuf> = fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    members.sort();
    let member = members[0].clone();
    let find = |pre: &str| {
        fs::read_dir(&member)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| file_name(p).starts_with(pre))
            .unwrap()
    };
    let scenario = find("scenario_");
    let map = find("log_map_archive_");
    // AV1: a 50-step sequence (the sample CSV has 2 steps, too few for the 20 observed
    // ones) on an XML written from the AV2 log map, the agent driving along its first lane.
    let av1_xml = root.join("map.xml");
    let vm = jalmtp_data::formats::av2_map::read_log_map(&map).unwrap();
    jalmtp_data::formats::av1_xml::write_vector_map_xml(&vm, &av1_xml).unwrap();
    let origin = vm.lanes[0].centerline[0];
    let mut csv = String::from("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n");
    for t in 0..50 {
        let ts = 315_969_629.0 + 0.1 * f64::from(t);
        for (id, role, dy) in [("a", "AGENT", 0.0), ("b", "OTHERS", 3.5), ("c", "AV", -3.5)] {
            csv.push_str(&format!(
                "{ts:.2},{id},{role},{:.3},{:.3},PIT\n",
                origin[0] + 0.8 * f64::from(t),
                origin[1] + dy
            ));
        }
    }
    let av1_csv = root.join("av1.csv");
    fs::write(&av1_csv, csv).unwrap();
    // The base inputs are good: every must-fail case then fails for its own defect.
    ok(&jalmtp(&["inspect", s(&av1_csv), "--av1-map", s(&av1_xml)]));
    ok(&jalmtp(&["inspect", s(&data)]));
    let submission = root.join("sub.parquet");
    let jsonl = root.join("pred.jsonl");
    for out in [&submission, &jsonl] {
        ok(&jalmtp(&predict_args("lane-cv", &data, out)));
    }
    let tiny_config = root.join("tiny.json");
    fs::write(&tiny_config, tiny_config_text(&|_| {})).unwrap();
    let run = root.join("run");
    ok(&jalmtp(&[
        "train",
        "--data",
        s(&data),
        "--val",
        s(&data),
        "--out",
        s(&run),
        "--config",
        s(&tiny_config),
        "--max-steps",
        "1",
        "--threads",
        "2",
    ]));
    let checkpoint = run.join("last");
    assert!(checkpoint.join("model.safetensors").is_file());
    Base {
        _dir: dir,
        root,
        data,
        member,
        scenario,
        map,
        av1_csv,
        av1_xml,
        submission,
        jsonl,
        checkpoint,
        tiny_config,
    }
}

fn copy_dir(src: &Path, dst: &Path) {
    fs::create_dir_all(dst).unwrap();
    for e in fs::read_dir(src).unwrap() {
        let p = e.unwrap().path();
        let to = dst.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &to);
        } else {
            fs::copy(&p, &to).unwrap();
        }
    }
}

/// A fresh one-scenario dataset under `root/name` (a copy of the base member); returns
/// (dataset folder, member folder).
fn one_member(b: &Base, name: &str) -> (PathBuf, PathBuf) {
    let ds = b.root.join(name);
    let _ = fs::remove_dir_all(&ds);
    let m = ds.join(file_name(&b.member));
    copy_dir(&b.member, &m);
    (ds, m)
}

// ---------------------------------------------------------------------------------------------
// The campaign.

/// The known-bad cases of the issue, each a must-fail run of the binary.
fn known_cases(b: &Base, t: &mut Tally) {
    let scen_name = file_name(&b.scenario);
    let map_name = file_name(&b.map);
    // Scenario parquet: sizes and values.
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
    // Focal track absent at the last observed step: cv and lane-cv refuse like the model.
    {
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
    // Map JSON: a corrupted neighbour key, implausible coordinates.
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
    // AV1 CSV: a timestamp far off, implausible coordinates.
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
    // AV1 XML: an <nd> turned into text, an implausible node.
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
    // Submission parquet: a non-numeric probability, implausible and NaN coordinates.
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
    // JSON-lines predictions: an implausible coordinate.
    {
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
    // Checkpoints: a flipped weight byte, an edited config, NaN weights, a huge hidden size.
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
        c["features"]["obs_len"] = 10.into();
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
    // Training configs that do not fit the data or the memory.
    let run_out = b.root.join("known-run");
    for (what, field, edit) in [
        (
            "hidden = 10^6",
            "hidden",
            Box::new(|v: &mut serde_json::Value| v["model"]["hidden"] = 1_000_000.into())
                as Box<dyn Fn(&mut serde_json::Value)>,
        ),
        (
            "obs_len 60 on 50 observed steps",
            "obs_len",
            Box::new(|v: &mut serde_json::Value| {
                v["model"]["obs_len"] = 60.into();
                v["features"]["obs_len"] = 60.into();
            }),
        ),
        (
            "fut_len 90 on 60 future steps",
            "fut_len",
            Box::new(|v: &mut serde_json::Value| {
                v["model"]["fut_len"] = 90.into();
                v["features"]["fut_len"] = 90.into();
            }),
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
    // Flags.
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
            ss(&[
                "predict",
                "--model",
                "cv",
                "--data",
                s(&b.data),
                "--out",
                s(&into_input),
            ]),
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
    // Datasets with a member that holds no scenario: a warning by default, an error with
    // --strict.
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
                    "predict" => ss(&[
                        "predict",
                        "--model",
                        "cv",
                        "--data",
                        s(&ds),
                        "--out",
                        s(&o_jsonl),
                    ]),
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

/// `per_kind` seeded random mutations of every input kind, through the library readers and
/// (every `bin_every`-th) the binary.
fn random_cases(b: &Base, t: &mut Tally, per_kind: usize, bin_every: usize, seed: u64) {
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

    for i in 0..per_kind {
        let to_bin = i % bin_every == 0;
        // Scenario parquet.
        let (what, bytes) = mutate_bytes(&mut rng, &scenario_bytes);
        let p = work.join(&scen_name);
        fs::write(&p, &bytes).unwrap();
        run_lib(t, "scenario parquet", &what, &scen_name, false, &|| {
            jalmtp_data::formats::av2_scenario::read_scenario(&p, good_map.clone())
                .map(|_| ())
                .map_err(|e| e.to_string())
        });
        if to_bin {
            let (ds, m) = one_member(b, "rand-parquet");
            fs::write(m.join(&scen_name), &bytes).unwrap();
            let args = if i % 2 == 0 {
                ss(&["inspect", s(&ds)])
            } else {
                ss(&[
                    "predict",
                    "--model",
                    "cv",
                    "--data",
                    s(&ds),
                    "--out",
                    &o_jsonl,
                ])
            };
            run_bin(
                t,
                BinCase {
                    kind: "scenario parquet",
                    what,
                    args,
                    inputs: vec![ds.clone()],
                    name: scen_name.clone(),
                    must_fail: false,
                    warn: None,
                },
            );
        }
        // Map JSON.
        let (what, bytes) = mutate_text(&mut rng, &map_text);
        let p = work.join(&map_name);
        fs::write(&p, &bytes).unwrap();
        run_lib(t, "map JSON", &what, &map_name, false, &|| {
            jalmtp_data::formats::av2_map::read_log_map(&p)
                .map(|_| ())
                .map_err(|e| e.to_string())
        });
        if to_bin {
            let (ds, m) = one_member(b, "rand-map");
            fs::write(m.join(&map_name), &bytes).unwrap();
            run_bin(
                t,
                BinCase {
                    kind: "map JSON",
                    what,
                    args: ss(&["inspect", s(&ds)]),
                    inputs: vec![ds.clone()],
                    name: map_name.clone(),
                    must_fail: false,
                    warn: None,
                },
            );
        }
        // AV1 CSV and XML.
        for (kind, text, name) in [
            ("AV1 CSV", &csv_text, "fuzz.csv"),
            ("AV1 XML", &xml_text, "fuzz.xml"),
        ] {
            let (what, bytes) = mutate_text(&mut rng, text);
            let p = work.join(name);
            fs::write(&p, &bytes).unwrap();
            run_lib(t, kind, &what, name, false, &|| {
                if name.ends_with(".csv") {
                    jalmtp_data::formats::av1_csv::read_av1_csv(&p, 20, good_xml.clone())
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
        // Prediction files.
        let (what, bytes) = mutate_bytes(&mut rng, &sub_bytes);
        let p = work.join("fuzz.parquet");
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
        let (what, bytes) = mutate_text(&mut rng, &jsonl_text);
        let p = work.join("fuzz.jsonl");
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
        // Checkpoints: every change of a file the manifest lists must be refused.
        if to_bin {
            let ck = b.root.join("rand-ckpt");
            let _ = fs::remove_dir_all(&ck);
            copy_dir(&b.checkpoint, &ck);
            let (file, (what, bytes)) = if i % 2 == 0 {
                ("model.safetensors", mutate_bytes(&mut rng, &weights))
            } else {
                ("config.json", mutate_text(&mut rng, &ck_config))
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
                        &o_jsonl,
                    ]),
                    inputs: vec![ck.clone()],
                    name: file.into(),
                    must_fail: true,
                    warn: None,
                },
            );
        }
    }
}

fn campaign(per_kind: usize, bin_every: usize) -> Tally {
    let b = base();
    let mut t = Tally::default();
    known_cases(&b, &mut t);
    random_cases(&b, &mut t, per_kind, bin_every, 15);
    println!("{}", t.table());
    t
}

#[test]
fn fuzz_campaign_short() {
    campaign(40, 4).assert_clean();
}

#[test]
#[ignore = "the full campaign (minutes): run with --ignored --nocapture"]
fn fuzz_campaign_full() {
    let per_kind = std::env::var("JALMTP_FUZZ_PER_KIND")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    campaign(per_kind, 1).assert_clean();
}
