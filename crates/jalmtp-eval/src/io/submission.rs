//! The official Argoverse 2 motion-forecasting submission parquet: one row per
//! (scenario, track, trajectory) with columns `scenario_id: string`, `track_id: string`,
//! `probability: double`, `predicted_trajectory_x: list<double>`,
//! `predicted_trajectory_y: list<double>` (as av2-api's `ChallengeSubmission.to_parquet`
//! writes through pandas).

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{Float64Builder, ListBuilder, StringBuilder};
use arrow_array::cast::AsArray;
use arrow_array::types::Float64Type;
use arrow_array::{Array, ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use jalmtp_data::atomic::AtomicFile;
use jalmtp_data::limits;

use crate::error::{EvalError, Result};
use crate::prediction::Prediction;

/// Column names of the submission file, in order.
pub const SUBMISSION_COLUMNS: [&str; 5] = [
    "scenario_id",
    "track_id",
    "probability",
    "predicted_trajectory_x",
    "predicted_trajectory_y",
];

fn schema() -> Arc<Schema> {
    let list = || DataType::List(Arc::new(Field::new("item", DataType::Float64, true)));
    Arc::new(Schema::new(vec![
        Field::new(SUBMISSION_COLUMNS[0], DataType::Utf8, false),
        Field::new(SUBMISSION_COLUMNS[1], DataType::Utf8, false),
        Field::new(SUBMISSION_COLUMNS[2], DataType::Float64, false),
        Field::new(SUBMISSION_COLUMNS[3], list(), false),
        Field::new(SUBMISSION_COLUMNS[4], list(), false),
    ]))
}

/// Writes a submission parquet, buffering rows into record batches.
pub struct SubmissionWriter {
    path: PathBuf,
    writer: ArrowWriter<AtomicFile>,
    schema: Arc<Schema>,
    buffered: Vec<Prediction>,
}

impl std::fmt::Debug for SubmissionWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SubmissionWriter")
            .field("path", &self.path)
            .field("buffered", &self.buffered.len())
            .finish()
    }
}

/// Predictions buffered before a record batch is written.
const BATCH_PREDICTIONS: usize = 1024;

impl SubmissionWriter {
    /// Starts writing `path`: rows go to a temporary file in its folder, renamed over `path`
    /// by [`SubmissionWriter::finish`] (an existing `path` is untouched until then).
    pub fn create(path: &Path) -> Result<Self> {
        let f = AtomicFile::create(path).map_err(|e| EvalError::io(path, e))?;
        let schema = schema();
        let writer = ArrowWriter::try_new(f, schema.clone(), None)
            .map_err(|e| EvalError::malformed(path, "parquet", e.to_string()))?;
        Ok(SubmissionWriter {
            path: path.to_path_buf(),
            writer,
            schema,
            buffered: Vec::new(),
        })
    }

    /// Appends one prediction (K rows).
    pub fn write(&mut self, p: &Prediction) -> Result<()> {
        if p.trajectories.len() != p.probabilities.len() {
            return Err(EvalError::invalid(
                &p.scenario_id,
                "trajectories and probabilities differ in number",
            ));
        }
        // Parquet would store NaN without complaint; nobody can score it.
        if !p.is_finite() {
            return Err(EvalError::invalid(
                &p.scenario_id,
                format!(
                    "track {}: non-finite coordinate or probability, not written to {}",
                    p.track_id,
                    self.path.display()
                ),
            ));
        }
        self.buffered.push(p.clone());
        if self.buffered.len() >= BATCH_PREDICTIONS {
            self.flush_batch()?;
        }
        Ok(())
    }

    fn flush_batch(&mut self) -> Result<()> {
        if self.buffered.is_empty() {
            return Ok(());
        }
        let mut sid = StringBuilder::new();
        let mut tid = StringBuilder::new();
        let mut prob = Float64Builder::new();
        let mut xs = ListBuilder::new(Float64Builder::new());
        let mut ys = ListBuilder::new(Float64Builder::new());
        for p in self.buffered.drain(..) {
            for (traj, &pr) in p.trajectories.iter().zip(&p.probabilities) {
                sid.append_value(&p.scenario_id);
                tid.append_value(&p.track_id);
                prob.append_value(pr);
                for pt in traj {
                    xs.values().append_value(pt[0]);
                    ys.values().append_value(pt[1]);
                }
                xs.append(true);
                ys.append(true);
            }
        }
        let cols: Vec<ArrayRef> = vec![
            Arc::new(sid.finish()),
            Arc::new(tid.finish()),
            Arc::new(prob.finish()),
            Arc::new(xs.finish()),
            Arc::new(ys.finish()),
        ];
        // The builders' list fields are nullable "item" like the schema's.
        let batch = RecordBatch::try_new(self.schema.clone(), cols)
            .map_err(|e| EvalError::malformed(&self.path, "parquet", e.to_string()))?;
        self.writer
            .write(&batch)
            .map_err(|e| EvalError::malformed(&self.path, "parquet", e.to_string()))
    }

    /// Writes the remaining rows and the footer.
    pub fn finish(mut self) -> Result<()> {
        self.flush_batch()?;
        self.writer
            .into_inner()
            .map_err(|e| EvalError::malformed(&self.path, "parquet", e.to_string()))?
            .commit()
            .map_err(|e| EvalError::io(&self.path, e))
    }
}

/// Reads a submission parquet whole (as the official checker does) and groups its rows into
/// one [`Prediction`] per (scenario, track), in order of first appearance; rows keep file
/// order within a group. String columns may be `string` or `large_string`, numbers any type
/// that casts to `double`, lists `list` or `large_list`. Null cells are errors.
pub fn read_submission(path: &Path) -> Result<Vec<Prediction>> {
    // The parquet decoder can panic on corrupt pages; that is a malformed file like any other.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read_submission_inner(path)))
        .unwrap_or_else(|payload| {
            Err(EvalError::malformed(
                path,
                "parquet",
                format!(
                    "the decoder failed on corrupt data: {}",
                    jalmtp_data::atomic::panic_text(&*payload)
                ),
            ))
        })
}

fn read_submission_inner(path: &Path) -> Result<Vec<Prediction>> {
    let mal = |m: String| EvalError::malformed(path, "parquet", m);
    let f = File::open(path).map_err(|e| EvalError::io(path, e))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(f)
        .map_err(|e| mal(e.to_string()))?
        .build()
        .map_err(|e| mal(e.to_string()))?;
    let mut out: Vec<Prediction> = Vec::new();
    let mut index: HashMap<(String, String), usize> = HashMap::new();
    let mut row0 = 0usize;
    for batch in reader {
        let batch = batch.map_err(|e| mal(e.to_string()))?;
        let col = |name: &str, to: &DataType| -> Result<ArrayRef> {
            let c = batch
                .column_by_name(name)
                .ok_or_else(|| EvalError::MissingColumn {
                    path: path.to_path_buf(),
                    column: name.to_string(),
                })?;
            if c.null_count() > 0 {
                return Err(mal(format!("column `{name}` has null values")));
            }
            // Not the default (safe) cast: that turns a probability "abc" into a null, which
            // then reads as 0.
            let options = arrow_cast::CastOptions {
                safe: false,
                ..Default::default()
            };
            arrow_cast::cast_with_options(c, to, &options)
                .map_err(|e| mal(format!("column `{name}`: {e}")))
        };
        let list_t = DataType::List(Arc::new(Field::new("item", DataType::Float64, true)));
        let sid = col(SUBMISSION_COLUMNS[0], &DataType::Utf8)?;
        let tid = col(SUBMISSION_COLUMNS[1], &DataType::Utf8)?;
        let prob = col(SUBMISSION_COLUMNS[2], &DataType::Float64)?;
        let xs = col(SUBMISSION_COLUMNS[3], &list_t)?;
        let ys = col(SUBMISSION_COLUMNS[4], &list_t)?;
        let (sid, tid) = (sid.as_string::<i32>(), tid.as_string::<i32>());
        let prob = prob.as_primitive::<Float64Type>();
        let (xs, ys) = (xs.as_list::<i32>(), ys.as_list::<i32>());
        for r in 0..batch.num_rows() {
            let (x, y) = (xs.value(r), ys.value(r));
            let (x, y) = (
                x.as_primitive::<Float64Type>(),
                y.as_primitive::<Float64Type>(),
            );
            if x.len() != y.len() {
                return Err(mal(format!(
                    "row {}: predicted_trajectory_x has {} values, predicted_trajectory_y {}",
                    row0 + r,
                    x.len(),
                    y.len()
                )));
            }
            if x.null_count() > 0 || y.null_count() > 0 {
                return Err(mal(format!("row {}: null coordinate", row0 + r)));
            }
            if x.len() > limits::MAX_TIMESTEPS {
                return Err(mal(format!(
                    "row {}: predicted_trajectory_x has {} values, more than the limit of {}",
                    row0 + r,
                    x.len(),
                    limits::MAX_TIMESTEPS
                )));
            }
            for (column, values) in [
                (SUBMISSION_COLUMNS[3], x.values()),
                (SUBMISSION_COLUMNS[4], y.values()),
            ] {
                if let Some((s, v)) = values
                    .iter()
                    .enumerate()
                    .find(|(_, v)| !limits::plausible_coord(**v))
                {
                    return Err(mal(format!(
                        "column `{column}`: row {} step {s}: {}",
                        row0 + r,
                        limits::check_coord(*v).err().unwrap_or_default()
                    )));
                }
            }
            let traj: Vec<[f64; 2]> = x
                .values()
                .iter()
                .zip(y.values())
                .map(|(&a, &b)| [a, b])
                .collect();
            let key = (sid.value(r).to_string(), tid.value(r).to_string());
            let i = *index.entry(key.clone()).or_insert_with(|| {
                out.push(Prediction {
                    scenario_id: key.0,
                    track_id: key.1,
                    trajectories: Vec::new(),
                    probabilities: Vec::new(),
                });
                out.len() - 1
            });
            out[i].trajectories.push(traj);
            out[i].probabilities.push(prob.value(r));
        }
        row0 += batch.num_rows();
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pred(id: &str, k: usize, t: usize) -> Prediction {
        Prediction {
            scenario_id: id.into(),
            track_id: format!("track-{id}"),
            trajectories: (0..k)
                .map(|j| (0..t).map(|i| [i as f64 + 0.25, j as f64 - 0.5]).collect())
                .collect(),
            probabilities: (0..k).map(|_| 1.0 / k as f64).collect(),
        }
    }

    #[test]
    fn round_trip_keeps_every_number() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub.parquet");
        let mut w = SubmissionWriter::create(&path).unwrap();
        let ps = vec![pred("a", 6, 60), pred("b", 1, 60), pred("c", 6, 30)];
        for p in &ps {
            w.write(p).unwrap();
        }
        w.finish().unwrap();
        let back = read_submission(&path).unwrap();
        assert_eq!(back, ps);
    }

    #[test]
    fn non_finite_predictions_are_not_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub.parquet");
        std::fs::write(&path, b"previous").unwrap();
        let mut w = SubmissionWriter::create(&path).unwrap();
        let mut p = pred("a", 2, 3);
        p.trajectories[1][2][0] = f64::NAN;
        let e = w.write(&p).unwrap_err().to_string();
        assert!(e.contains("non-finite"), "{e}");
        drop(w);
        // The writer never got to finish: the earlier file is untouched, no temp file left.
        assert_eq!(std::fs::read(&path).unwrap(), b"previous");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn non_numeric_probability_and_implausible_coordinates_name_the_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub.parquet");
        let list = |v: Vec<f64>| {
            let mut b = ListBuilder::new(Float64Builder::new());
            b.values().append_slice(&v);
            b.append(true);
            Arc::new(b.finish()) as ArrayRef
        };
        let write = |prob: ArrayRef, x: ArrayRef| {
            let cols: Vec<ArrayRef> = vec![
                Arc::new(arrow_array::StringArray::from(vec!["s"])),
                Arc::new(arrow_array::StringArray::from(vec!["t"])),
                prob,
                x,
                list(vec![0.0, 0.0]),
            ];
            let fields: Vec<Field> = SUBMISSION_COLUMNS
                .iter()
                .zip(&cols)
                .map(|(n, c)| Field::new(*n, c.data_type().clone(), false))
                .collect();
            let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols).unwrap();
            let mut w =
                ArrowWriter::try_new(File::create(&path).unwrap(), batch.schema(), None).unwrap();
            w.write(&batch).unwrap();
            w.close().unwrap();
        };
        write(
            Arc::new(arrow_array::StringArray::from(vec!["abc"])),
            list(vec![0.0, 1.0]),
        );
        let e = read_submission(&path).unwrap_err().to_string();
        assert!(e.contains("probability") && e.contains("abc"), "{e}");
        write(
            Arc::new(arrow_array::Float64Array::from(vec![1.0])),
            list(vec![0.0, 1e300]),
        );
        let e = read_submission(&path).unwrap_err().to_string();
        assert!(
            e.contains("predicted_trajectory_x") && e.contains("plausible"),
            "{e}"
        );
    }

    #[test]
    fn missing_column_and_garbage_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.parquet");
        std::fs::write(&path, b"not a parquet file").unwrap();
        assert!(matches!(
            read_submission(&path),
            Err(EvalError::Data(jalmtp_data::DataError::Malformed { .. }))
        ));
        // A parquet file without the trajectory columns.
        let schema = Arc::new(Schema::new(vec![Field::new(
            "scenario_id",
            DataType::Utf8,
            false,
        )]));
        let batch = RecordBatch::try_new(
            schema.clone(),
            vec![Arc::new(arrow_array::StringArray::from(vec!["a"]))],
        )
        .unwrap();
        let mut w = ArrowWriter::try_new(File::create(&path).unwrap(), schema, None).unwrap();
        w.write(&batch).unwrap();
        w.close().unwrap();
        let e = read_submission(&path).unwrap_err().to_string();
        assert!(e.contains("track_id"), "{e}");
    }
}
