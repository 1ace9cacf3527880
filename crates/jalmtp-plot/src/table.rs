//! Reading the CSV tables the charts draw (a run's `metrics.csv`, a sweep table).

use std::io::Read;
use std::path::Path;

use crate::error::{PlotError, Result};

/// The header (trimmed names) and the records of a CSV table; errors name `path`. A table
/// whose header is empty is an error, one with no record is left to the caller.
pub(crate) fn read_table(
    reader: impl Read,
    path: &Path,
) -> Result<(Vec<String>, Vec<csv::StringRecord>)> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(reader);
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| PlotError::log(path, e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    if headers.iter().all(|h| h.is_empty()) {
        return Err(PlotError::log(path, "no header row"));
    }
    let records = rdr
        .records()
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| PlotError::log(path, e.to_string()))?;
    Ok((headers, records))
}

/// A numeric cell: `Some(None)` for a gap (empty, `nan` or infinite), `None` for text.
pub(crate) fn numeric_cell(s: &str) -> Option<Option<f64>> {
    let t = s.trim();
    if t.is_empty() || t.eq_ignore_ascii_case("nan") {
        return Some(None);
    }
    t.parse::<f64>().ok().map(|v| v.is_finite().then_some(v))
}
