// The fuzz campaign (ARCHITECTURE.md, "Bad input"): seeded mutations of every input kind (byte
// flips, truncations, insertions, text edits, and the known-bad cases of `known.rs`) run against the
// library readers (in process) and the binary (as a child process under a 4 GiB address space
// cap), each run classified as a clean error, an accepted input, a crash, a hang, a silent
// success, a destroyed input or an error that does not name its file.
//
// `fuzz_campaign_short` (a few hundred runs) is part of the suite; the full campaign is
// `cargo test --release -p jalmtp-cli --test cli fuzz_campaign_full -- --ignored --nocapture`
// (JALMTP_FUZZ_PER_KIND sets the random mutations per input kind, default 200). Both print
// the table BENCHMARKS.md reproduces and fail on any crash, hang, silent success, destroyed
// input or unnamed error.

mod base;
mod known;
mod mutate;
mod random;

use std::collections::BTreeMap;
use std::fs;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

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
// The campaign.

/// The base inputs, the known-bad cases, then the seeded random mutations (seed 15); prints
/// the tally table.
fn campaign(per_kind: usize, bin_every: usize) -> Tally {
    let b = base::base();
    let mut t = Tally::default();
    known::known_cases(&b, &mut t);
    random::random_cases(&b, &mut t, per_kind, bin_every, 15);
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
