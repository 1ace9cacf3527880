//! Prediction files: JSON lines (ours) and the official Argoverse 2 submission parquet, chosen
//! by file extension.

pub mod jsonl;
pub mod submission;

use std::path::Path;

pub use jsonl::{JsonlWriter, read_jsonl};
pub use submission::{SUBMISSION_COLUMNS, SubmissionWriter, read_submission};

use crate::error::{EvalError, Result};
use crate::prediction::Prediction;

/// On-disk layout of a prediction file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PredictionFormat {
    /// One JSON object per line (`.jsonl`, `.json`, `.ndjson`).
    JsonLines,
    /// AV2 submission parquet (`.parquet`).
    Av2Parquet,
}

impl PredictionFormat {
    /// The format of `path` by its extension; errors on anything else.
    pub fn from_path(path: &Path) -> Result<Self> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("jsonl" | "json" | "ndjson") => Ok(PredictionFormat::JsonLines),
            Some("parquet") => Ok(PredictionFormat::Av2Parquet),
            _ => Err(EvalError::malformed(
                path,
                "prediction file",
                "unknown extension: use .jsonl (JSON lines) or .parquet (AV2 submission)",
            )),
        }
    }
}

/// Reads predictions in the format of `path`'s extension. JSON lines stream one at a time;
/// the parquet file is read whole (its rows of one scenario may be anywhere in the file).
pub fn read_predictions(path: &Path) -> Result<Box<dyn Iterator<Item = Result<Prediction>>>> {
    Ok(match PredictionFormat::from_path(path)? {
        PredictionFormat::JsonLines => Box::new(read_jsonl(path)?),
        PredictionFormat::Av2Parquet => Box::new(read_submission(path)?.into_iter().map(Ok)),
    })
}

/// A writer for either format.
#[derive(Debug)]
pub enum PredictionWriter {
    /// JSON lines.
    Jsonl(JsonlWriter),
    /// AV2 submission parquet.
    Parquet(Box<SubmissionWriter>),
}

impl PredictionWriter {
    /// Creates `path` in the format of its extension.
    pub fn create(path: &Path) -> Result<Self> {
        Ok(match PredictionFormat::from_path(path)? {
            PredictionFormat::JsonLines => PredictionWriter::Jsonl(JsonlWriter::create(path)?),
            PredictionFormat::Av2Parquet => {
                PredictionWriter::Parquet(Box::new(SubmissionWriter::create(path)?))
            }
        })
    }

    /// Appends one prediction.
    pub fn write(&mut self, p: &Prediction) -> Result<()> {
        match self {
            PredictionWriter::Jsonl(w) => w.write(p),
            PredictionWriter::Parquet(w) => w.write(p),
        }
    }

    /// Flushes and closes the file.
    pub fn finish(self) -> Result<()> {
        match self {
            PredictionWriter::Jsonl(w) => w.finish(),
            PredictionWriter::Parquet(w) => w.finish(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_follows_the_extension() {
        let f = |p: &str| PredictionFormat::from_path(Path::new(p));
        assert_eq!(f("a.jsonl").unwrap(), PredictionFormat::JsonLines);
        assert_eq!(f("a/b.parquet").unwrap(), PredictionFormat::Av2Parquet);
        assert!(f("a.csv").is_err());
        assert!(f("noext").is_err());
    }
}
