// `kill -9` at seeded random points of `jalmtp train` (some while a checkpoint is being
// written), each time followed by `--resume`: the run must end with the weights of an
// uninterrupted run, byte for byte (ARCHITECTURE.md, "Bad input").

use crate::common::*;
use crate::train::{last_state, simulated, train};
use std::fs;
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// splitmix64: the kill schedule's own seeded stream (the test needs no RNG crate).
struct Seeded(u64);

impl Seeded {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `lo..hi` (milliseconds).
    fn ms(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo).max(1)
    }
}

/// Whether a checkpoint write is in progress: its staging folder or the previous copy of a
/// swap exists beside `last/` or `best/`.
fn checkpoint_in_flight(run: &Path) -> bool {
    [".last.tmp", ".last.old", ".best.tmp", ".best.old"]
        .iter()
        .any(|n| run.join(n).exists())
}

/// Waits up to `ms` for `child` to exit by itself; kills it with SIGKILL otherwise. Returns
/// whether it was killed and whether a checkpoint write was under way at that instant.
fn kill_after(child: &mut Child, ms: u64, run: &Path) -> (bool, bool) {
    let end = Instant::now() + Duration::from_millis(ms);
    while Instant::now() < end {
        if child.try_wait().ok().flatten().is_some() {
            return (false, false);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let in_flight = checkpoint_in_flight(run);
    // `Child::kill` sends SIGKILL on Unix: no destructor, no flush, like `kill -9`.
    let _ = child.kill();
    let _ = child.wait();
    (true, in_flight)
}

/// Waits (up to 60 s) until a checkpoint write of `child` is under way, then `extra` ms more.
fn kill_in_checkpoint(child: &mut Child, extra: u64, run: &Path) -> (bool, bool) {
    let end = Instant::now() + Duration::from_secs(60);
    while Instant::now() < end && !checkpoint_in_flight(run) {
        if child.try_wait().ok().flatten().is_some() {
            return (false, false);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    kill_after(child, extra, run)
}

#[test]
fn killed_training_resumes_to_the_weights_of_an_uninterrupted_run() {
    let (d, data, cfg) = simulated("8", "11");
    // 8 scenarios in batches of 4: 2 steps per epoch, a checkpoint after each of 3 epochs.
    // The parts are fixed (the machine's would be 1 on one thread, 2 on two): the runs below
    // alternate between 1 and 2 threads and must still end on the same weights.
    let flags = ["--epochs", "3", "--parts", "2"];
    let reference = d.path().join("reference");
    let started = Instant::now();
    let o = train(
        &[&data],
        &reference,
        &cfg,
        &[&flags[..], &["--threads", "2"]].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Kill delays are fractions of the uninterrupted run's time (the killed runs also pause
    // in every checkpoint write, so they take longer): the kills land on any machine.
    let reference_ms = started.elapsed().as_millis() as u64;

    let run = d.path().join("killed");
    let mut rng = Seeded(20_261_217);
    let (mut kills, mut in_checkpoint) = (0, 0);
    let mut finished = false;
    for attempt in 0..10 {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_jalmtp"));
        cmd.args(["train", "--data", s(&data), "--val", s(&data)])
            .args(["--out", s(&run), "--config", s(&cfg)])
            .args(flags)
            .args(["--threads", if attempt % 2 == 0 { "1" } else { "2" }])
            .env("RUST_LOG", "error")
            // Each file and rename of a checkpoint write pauses 60 ms, so the kills below
            // land inside one (7 pauses: ~0.4 s per checkpoint).
            .env(jalmtp::model::training::CHECKPOINT_PAUSE_ENV, "60")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        // A run killed before it wrote its config starts anew; after that, --resume.
        if run.join("config.json").is_file() {
            cmd.arg("--resume");
        }
        let mut child = cmd.spawn().unwrap();
        let (killed, during) = if attempt % 2 == 0 {
            kill_after(&mut child, reference_ms * rng.ms(10, 90) / 100, &run)
        } else {
            kill_in_checkpoint(&mut child, rng.ms(0, 420), &run)
        };
        if !killed {
            finished = true;
            break;
        }
        kills += 1;
        in_checkpoint += usize::from(during);
    }
    eprintln!(
        "{kills} kills, {in_checkpoint} inside a checkpoint write, finished early: {finished}"
    );
    let args = [&flags[..], &["--resume", "--threads", "1"]].concat();
    let o = train(&[&data], &run, &cfg, &args);
    assert!(o.status.success(), "after {kills} kills: {}", stderr(&o));
    assert!(
        kills >= 3 && in_checkpoint >= 1,
        "the schedule should kill often and inside checkpoint writes: {kills} kills, \
         {in_checkpoint} during a checkpoint (finished early: {finished})"
    );
    for f in [
        "last/model.safetensors",
        "best/model.safetensors",
        "best/config.json",
    ] {
        assert!(
            fs::read(run.join(f)).unwrap() == fs::read(reference.join(f)).unwrap(),
            "{f} differs from the uninterrupted run's after {kills} kills ({in_checkpoint} during a checkpoint write)"
        );
    }
    let state = |r: &Path| {
        let v = last_state(r);
        (
            v["step"].clone(),
            v["epoch"].clone(),
            v["best_epoch"].clone(),
        )
    };
    assert_eq!(state(&run), state(&reference));
    let rows = |r: &Path| {
        fs::read_to_string(r.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .count()
    };
    assert_eq!(rows(&run), rows(&reference), "one metrics row per epoch");
    assert!(!checkpoint_in_flight(&run), "no staging folder left behind");
}
