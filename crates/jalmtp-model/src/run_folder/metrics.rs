//! The per-epoch metrics log: `metrics.jsonl` (one JSON object per record, the source of
//! truth) and `metrics.csv` (the same records, the columns `jalmtp plot`'s training curves read).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::checkpoint::write_atomic;
use super::error::{Result, TrainError};

/// One row of the log: the end of an epoch (or of a run stopped by its time budget).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpochRecord {
    /// Epoch (1-based) the row belongs to.
    pub epoch: usize,
    /// Optimizer steps taken in total.
    pub step: u64,
    /// Mean training loss over the epoch's batches (of this session).
    pub train_loss: f64,
    /// Mean regression loss.
    pub train_loss_reg: Option<f64>,
    /// Mean lane-classification loss.
    pub train_loss_lane: Option<f64>,
    /// Mean trajectory-classification loss.
    pub train_loss_traj: Option<f64>,
    /// Mean waypoint loss.
    pub train_loss_wp: Option<f64>,
    /// Learning rate of the last step.
    pub lr: f64,
    /// Validation minADE at K = 1.
    pub val_min_ade1: Option<f64>,
    /// Validation minFDE at K = 1.
    pub val_min_fde1: Option<f64>,
    /// Validation minADE at K = 6.
    pub val_min_ade6: Option<f64>,
    /// Validation minFDE at K = 6.
    pub val_min_fde6: Option<f64>,
    /// Validation miss rate at K = 6.
    pub val_mr6: Option<f64>,
    /// Validation brier-minFDE at K = 6.
    pub val_brier_min_fde6: Option<f64>,
    /// Training seconds so far (all sessions, validation included).
    pub seconds: f64,
    /// Training scenarios per second in this epoch (JSON only).
    #[serde(default)]
    pub scenarios_per_s: Option<f64>,
    /// Training items skipped in this epoch because they failed to load (JSON only).
    #[serde(default)]
    pub skipped: usize,
    /// Whether the epoch was cut short by the time budget (JSON only).
    #[serde(default)]
    pub partial: bool,
}

/// One row of `metrics.csv`: the record's fields a curve can be drawn of, in column order. The
/// header is these field names (`jalmtp plot --curves` reads `epoch`, `train_loss`, `val_*`).
#[derive(serde::Serialize)]
struct CsvRow {
    epoch: usize,
    step: u64,
    train_loss: f64,
    train_loss_reg: Option<f64>,
    train_loss_lane: Option<f64>,
    train_loss_traj: Option<f64>,
    train_loss_wp: Option<f64>,
    lr: f64,
    val_min_ade1: Option<f64>,
    val_min_fde1: Option<f64>,
    val_min_ade6: Option<f64>,
    val_min_fde6: Option<f64>,
    val_mr6: Option<f64>,
    val_brier_min_fde6: Option<f64>,
    seconds: f64,
}

impl From<&EpochRecord> for CsvRow {
    fn from(r: &EpochRecord) -> Self {
        CsvRow {
            epoch: r.epoch,
            step: r.step,
            train_loss: r.train_loss,
            train_loss_reg: r.train_loss_reg,
            train_loss_lane: r.train_loss_lane,
            train_loss_traj: r.train_loss_traj,
            train_loss_wp: r.train_loss_wp,
            lr: r.lr,
            val_min_ade1: r.val_min_ade1,
            val_min_fde1: r.val_min_fde1,
            val_min_ade6: r.val_min_ade6,
            val_min_fde6: r.val_min_fde6,
            val_mr6: r.val_mr6,
            val_brier_min_fde6: r.val_brier_min_fde6,
            seconds: r.seconds,
        }
    }
}

/// The two log files of a run.
#[derive(Debug, Clone)]
pub struct MetricsLog {
    csv: PathBuf,
    jsonl: PathBuf,
}

impl MetricsLog {
    /// The log files in `dir`.
    pub fn new(dir: &Path) -> Self {
        MetricsLog {
            csv: dir.join("metrics.csv"),
            jsonl: dir.join("metrics.jsonl"),
        }
    }

    /// Path of `metrics.csv`.
    pub fn csv_path(&self) -> &Path {
        &self.csv
    }

    /// Path of `metrics.jsonl`.
    pub fn jsonl_path(&self) -> &Path {
        &self.jsonl
    }

    /// Reads every record of `metrics.jsonl` (none when the file does not exist).
    pub fn read(&self) -> Result<Vec<EpochRecord>> {
        let text = match fs::read_to_string(&self.jsonl) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(TrainError::io(&self.jsonl, e)),
        };
        // A process killed inside `append` can leave a last line without its newline: that
        // record was never complete (its checkpoint was not written either), so it is dropped.
        let complete = match text.rfind('\n') {
            Some(end) if !text.ends_with('\n') => &text[..=end],
            Some(_) => &text[..],
            None => "",
        };
        complete
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                serde_json::from_str(l).map_err(|e| TrainError::Metrics {
                    path: self.jsonl.clone(),
                    message: format!("line {}: {e}", i + 1),
                })
            })
            .collect()
    }

    /// Rewrites both files with `records` (atomically each).
    pub fn rewrite(&self, records: &[EpochRecord]) -> Result<()> {
        let csv = self.csv_rows(records, true)?;
        let mut jsonl = String::new();
        for r in records {
            jsonl.push_str(&self.json_line(r)?);
        }
        write_atomic(&self.csv, &csv)?;
        write_atomic(&self.jsonl, jsonl.as_bytes())
    }

    /// Keeps only records up to optimizer step `step` (a resume drops rows written after the
    /// checkpoint it continues from).
    pub fn truncate_after(&self, step: u64) -> Result<()> {
        let kept: Vec<EpochRecord> = self
            .read()?
            .into_iter()
            .filter(|r| r.step <= step)
            .collect();
        self.rewrite(&kept)
    }

    /// `records` as CSV (the header first when `header`; no record, no header: the file is
    /// then empty and the next append writes it).
    fn csv_rows(&self, records: &[EpochRecord], header: bool) -> Result<Vec<u8>> {
        let err = |e: csv::Error| TrainError::Metrics {
            path: self.csv.clone(),
            message: e.to_string(),
        };
        let mut w = csv::WriterBuilder::new()
            .has_headers(header)
            .from_writer(Vec::new());
        for r in records {
            w.serialize(CsvRow::from(r)).map_err(err)?;
        }
        w.into_inner().map_err(|e| err(e.into_error().into()))
    }

    fn json_line(&self, r: &EpochRecord) -> Result<String> {
        let mut s = serde_json::to_string(r).map_err(|e| TrainError::Metrics {
            path: self.jsonl.clone(),
            message: e.to_string(),
        })?;
        s.push('\n');
        Ok(s)
    }

    /// Appends one record to both files (creating them, with the CSV header, if needed).
    pub fn append(&self, r: &EpochRecord) -> Result<()> {
        let line = self.json_line(r)?;
        let new_csv = fs::metadata(&self.csv).map_or(true, |m| m.len() == 0);
        let row = self.csv_rows(std::slice::from_ref(r), new_csv)?;
        let mut csv = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.csv)
            .map_err(|e| TrainError::io(&self.csv, e))?;
        csv.write_all(&row)
            .and_then(|_| csv.sync_all())
            .map_err(|e| TrainError::io(&self.csv, e))?;
        let mut j = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.jsonl)
            .map_err(|e| TrainError::io(&self.jsonl, e))?;
        j.write_all(line.as_bytes())
            .and_then(|_| j.sync_all())
            .map_err(|e| TrainError::io(&self.jsonl, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(epoch: usize, step: u64) -> EpochRecord {
        EpochRecord {
            epoch,
            step,
            train_loss: 1.5,
            train_loss_reg: Some(1.0),
            train_loss_lane: None,
            train_loss_traj: Some(0.25),
            train_loss_wp: Some(0.25),
            lr: 1e-3,
            val_min_ade1: Some(2.0),
            val_min_fde1: Some(4.0),
            val_min_ade6: Some(1.0),
            val_min_fde6: Some(2.0),
            val_mr6: Some(0.5),
            val_brier_min_fde6: Some(2.5),
            seconds: 3.0,
            scenarios_per_s: Some(10.0),
            skipped: 0,
            partial: false,
        }
    }

    /// The columns `jalmtp plot --curves` and users' scripts read, in order.
    const HEADER: &str = "epoch,step,train_loss,train_loss_reg,train_loss_lane,train_loss_traj,\
        train_loss_wp,lr,val_min_ade1,val_min_fde1,val_min_ade6,val_min_fde6,val_mr6,\
        val_brier_min_fde6,seconds";

    #[test]
    fn csv_has_the_header_once_and_empty_cells_for_none() {
        let dir = tempfile::tempdir().unwrap();
        let log = MetricsLog::new(dir.path());
        log.append(&rec(1, 10)).unwrap();
        log.append(&rec(2, 20)).unwrap();
        let csv = fs::read_to_string(log.csv_path()).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], HEADER);
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[1],
            "1,10,1.5,1.0,,0.25,0.25,0.001,2.0,4.0,1.0,2.0,0.5,2.5,3.0"
        );
        assert!(lines[2].starts_with("2,20,"));
        assert_eq!(log.read().unwrap(), vec![rec(1, 10), rec(2, 20)]);
        // Rewritten, the same bytes; emptied, the next append starts with the header again.
        log.rewrite(&[rec(1, 10), rec(2, 20)]).unwrap();
        assert_eq!(fs::read_to_string(log.csv_path()).unwrap(), csv);
        log.truncate_after(0).unwrap();
        assert_eq!(fs::read_to_string(log.csv_path()).unwrap(), "");
        log.append(&rec(1, 10)).unwrap();
        let again = fs::read_to_string(log.csv_path()).unwrap();
        assert_eq!(again.lines().next(), Some(HEADER));
    }

    #[test]
    fn truncate_drops_rows_after_the_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let log = MetricsLog::new(dir.path());
        for (e, s) in [(1, 10), (2, 20), (3, 30)] {
            log.append(&rec(e, s)).unwrap();
        }
        log.truncate_after(20).unwrap();
        assert_eq!(log.read().unwrap().len(), 2);
        assert_eq!(
            fs::read_to_string(log.csv_path()).unwrap().lines().count(),
            3
        );
    }

    #[test]
    fn corrupt_jsonl_names_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let log = MetricsLog::new(dir.path());
        log.append(&rec(1, 10)).unwrap();
        let mut f = fs::OpenOptions::new()
            .append(true)
            .open(log.jsonl_path())
            .unwrap();
        writeln!(f, "{{broken").unwrap();
        let e = log.read().unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
