//! JSON-lines prediction files: one [`Prediction`] object per line.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use jalmtp_data::atomic::AtomicFile;

use crate::error::{EvalError, Result};
use crate::prediction::Prediction;

/// Writes predictions one per line; call [`JsonlWriter::finish`] to flush.
#[derive(Debug)]
pub struct JsonlWriter {
    path: PathBuf,
    out: BufWriter<AtomicFile>,
}

impl JsonlWriter {
    /// Starts writing `path`: the lines go to a temporary file in its folder, renamed over
    /// `path` by [`JsonlWriter::finish`] (an existing `path` is untouched until then).
    pub fn create(path: &Path) -> Result<Self> {
        let f = AtomicFile::create(path).map_err(|e| EvalError::io(path, e))?;
        Ok(JsonlWriter {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
        })
    }

    /// Appends one prediction. Non-finite numbers are refused: JSON cannot hold them.
    pub fn write(&mut self, p: &Prediction) -> Result<()> {
        if !p.is_finite() {
            return Err(EvalError::invalid(
                &p.scenario_id,
                "non-finite number cannot be written to JSON",
            ));
        }
        serde_json::to_writer(&mut self.out, p)
            .map_err(|e| EvalError::malformed(&self.path, "JSON", e.to_string()))?;
        self.out
            .write_all(b"\n")
            .map_err(|e| EvalError::io(&self.path, e))
    }

    /// Flushes the file and renames it into place.
    pub fn finish(self) -> Result<()> {
        let path = self.path;
        self.out
            .into_inner()
            .map_err(|e| EvalError::io(&path, e.into_error()))?
            .commit()
            .map_err(|e| EvalError::io(&path, e))
    }
}

/// Streams predictions from a JSON-lines file, one line at a time (blank lines are skipped).
/// Errors name the file and the line number.
pub fn read_jsonl(path: &Path) -> Result<impl Iterator<Item = Result<Prediction>> + use<>> {
    let f = File::open(path).map_err(|e| EvalError::io(path, e))?;
    let path = path.to_path_buf();
    let lines = BufReader::new(f).lines().enumerate();
    Ok(lines.filter_map(move |(i, line)| match line {
        Err(e) => Some(Err(EvalError::io(&path, e))),
        Ok(l) if l.trim().is_empty() => None,
        Ok(l) => Some(serde_json::from_str::<Prediction>(&l).map_err(|e| {
            EvalError::malformed(&path, "JSON lines", format!("line {}: {e}", i + 1))
        })),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.jsonl");
        let p = Prediction {
            scenario_id: "a".into(),
            track_id: "7".into(),
            // Values whose shortest decimal form needs exact parsing to round-trip.
            trajectories: vec![vec![[0.1 + 0.2, -2.25], [4_316_122.738_561_123, 1e-300]]],
            probabilities: vec![1.0],
        };
        let mut w = JsonlWriter::create(&path).unwrap();
        w.write(&p).unwrap();
        w.write(&Prediction {
            scenario_id: "b".into(),
            ..p.clone()
        })
        .unwrap();
        let mut bad = p.clone();
        bad.probabilities[0] = f64::NAN;
        assert!(w.write(&bad).is_err());
        w.finish().unwrap();
        let back: Vec<_> = read_jsonl(&path).unwrap().collect::<Result<_>>().unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[0], p);
        assert_eq!(back[1].scenario_id, "b");

        std::fs::write(&path, "\n{\"scenario_id\": \"a\"}\n").unwrap();
        let e = read_jsonl(&path).unwrap().next().unwrap().unwrap_err();
        let m = e.to_string();
        assert!(m.contains("line 2") && m.contains("track_id"), "{m}");
        // null where a number belongs (how NaN would be spelled) is an error too.
        std::fs::write(
            &path,
            r#"{"scenario_id":"a","track_id":"1","trajectories":[[[null,1]]],"probabilities":[1]}"#,
        )
        .unwrap();
        assert!(read_jsonl(&path).unwrap().next().unwrap().is_err());
        assert!(read_jsonl(&dir.path().join("missing.jsonl")).is_err());
    }
}
