//! Training curves from a run's metrics log (`RUN_DIR/metrics.csv`).
//!
//! The log is CSV with a header row: `epoch,train_loss,val_min_ade6,val_min_fde6,val_mr6,...`.
//! Every numeric column except `epoch` is plotted: columns whose name contains `loss` on one
//! panel, `val_*` metrics on a second, any other numeric column (learning rate, timings) on a
//! third. Missing or extra columns are tolerated: an empty cell or `nan` is a gap, a column with
//! any other non-numeric cell is skipped, and without an `epoch` column the row number (from 0)
//! is the x axis.

use std::io::Read;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{PlotError, Result};
use crate::lines::{Line, draw_panel};
use crate::table::{numeric_cell, read_table};
use crate::{FONT, Figure};

/// One numeric column of the log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogColumn {
    /// Header name.
    pub name: String,
    /// One value per row; `None` where the cell is empty or not a number.
    pub values: Vec<Option<f64>>,
}

/// A parsed metrics log.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingLog {
    /// Name of the x axis (`epoch`, or `row` without an epoch column).
    pub x_name: String,
    /// x value of each row.
    pub epochs: Vec<f64>,
    /// Numeric columns other than `epoch`, in file order.
    pub columns: Vec<LogColumn>,
    /// Columns skipped because they hold text.
    pub skipped: Vec<String>,
}

impl TrainingLog {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<TrainingLog> {
        let file = std::fs::File::open(path).map_err(|e| PlotError::log(path, e.to_string()))?;
        Self::from_reader(file, path)
    }

    /// Parses a log from `reader`; `path` only names it in errors.
    pub fn from_reader(reader: impl Read, path: &Path) -> Result<TrainingLog> {
        let (headers, records) = read_table(reader, path)?;
        let mut cells: Vec<Vec<Option<f64>>> = vec![Vec::new(); headers.len()];
        let mut numeric = vec![true; headers.len()];
        let mut rows = 0usize;
        for rec in &records {
            for (j, cell) in rec.iter().enumerate() {
                match numeric_cell(cell) {
                    Some(v) => cells[j].push(v),
                    None => {
                        numeric[j] = false;
                        cells[j].push(None);
                    }
                }
            }
            rows += 1;
        }
        if rows == 0 {
            return Err(PlotError::log(path, "no data rows under the header"));
        }
        let epoch_col = headers.iter().position(|h| h.eq_ignore_ascii_case("epoch"));
        let (x_name, epochs) = match epoch_col {
            Some(j) => {
                let mut xs = Vec::with_capacity(rows);
                for (i, v) in cells[j].iter().enumerate() {
                    // Line 1 is the header.
                    let v = v.ok_or_else(|| {
                        PlotError::log(path, format!("line {}: epoch is not a number", i + 2))
                    })?;
                    xs.push(v);
                }
                ("epoch".to_string(), xs)
            }
            None => ("row".to_string(), (0..rows).map(|i| i as f64).collect()),
        };
        let mut columns = Vec::new();
        let mut skipped = Vec::new();
        for (j, name) in headers.into_iter().enumerate() {
            if Some(j) == epoch_col {
                continue;
            }
            if numeric[j] && cells[j].iter().any(Option::is_some) {
                columns.push(LogColumn {
                    name,
                    values: std::mem::take(&mut cells[j]),
                });
            } else {
                skipped.push(name);
            }
        }
        if columns.is_empty() {
            return Err(PlotError::log(
                path,
                "no numeric column besides epoch to plot",
            ));
        }
        Ok(TrainingLog {
            x_name,
            epochs,
            columns,
            skipped,
        })
    }

    /// Columns grouped into panels: (title, column indices). Empty panels are left out.
    pub fn panels(&self) -> Vec<(&'static str, Vec<usize>)> {
        let mut loss = Vec::new();
        let mut val = Vec::new();
        let mut other = Vec::new();
        for (i, c) in self.columns.iter().enumerate() {
            let n = c.name.to_ascii_lowercase();
            if n.contains("loss") {
                loss.push(i);
            } else if n.starts_with("val") {
                val.push(i);
            } else {
                other.push(i);
            }
        }
        [
            ("loss", loss),
            ("validation metrics", val),
            ("other", other),
        ]
        .into_iter()
        .filter(|(_, v)| !v.is_empty())
        .collect()
    }
}

/// The training-curve figure: one panel per group of [`TrainingLog::panels`], side by side.
#[derive(Debug, Clone)]
pub struct CurvesPlot<'a> {
    log: &'a TrainingLog,
    title: String,
    width: u32,
    height: u32,
}

impl<'a> CurvesPlot<'a> {
    /// A chart of `log` titled `title` (e.g. the run directory), 600 px wide per panel.
    pub fn new(log: &'a TrainingLog, title: impl Into<String>) -> Self {
        let panels = log.panels().len().max(1) as u32;
        CurvesPlot {
            log,
            title: title.into(),
            width: 600 * panels,
            height: 450,
        }
    }
}

impl Figure for CurvesPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let area = root
            .titled(&self.title, (FONT, 20))
            .map_err(PlotError::draw)?;
        let panels = self.log.panels();
        let areas = area.split_evenly((1, panels.len().max(1)));
        for ((caption, cols), a) in panels.iter().zip(&areas) {
            let lines: Vec<(usize, Line<'_>)> = cols
                .iter()
                .map(|&i| {
                    let c = &self.log.columns[i];
                    (
                        i,
                        Line {
                            name: &c.name,
                            x: &self.log.epochs,
                            y: c.values.clone(),
                        },
                    )
                })
                .collect();
            draw_panel(
                a,
                caption,
                &self.log.x_name,
                "value",
                &lines,
                false,
                SeriesLabelPosition::UpperRight,
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render_svg;

    fn parse(s: &str) -> Result<TrainingLog> {
        TrainingLog::from_reader(s.as_bytes(), Path::new("metrics.csv"))
    }

    #[test]
    fn parses_and_groups_columns() {
        let log = parse(
            "epoch,train_loss,val_min_ade6,val_min_fde6,val_mr6,lr,note\n\
             1,3.2,1.5,3.0,0.5,0.001,warmup\n\
             2,2.1,,2.5,0.4,0.001,\n\
             3,1.7,1.1,2.1,nan,0.0005,x\n",
        )
        .unwrap();
        assert_eq!(log.x_name, "epoch");
        assert_eq!(log.epochs, vec![1.0, 2.0, 3.0]);
        let names: Vec<_> = log.columns.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "train_loss",
                "val_min_ade6",
                "val_min_fde6",
                "val_mr6",
                "lr"
            ]
        );
        assert_eq!(log.skipped, ["note"]);
        assert_eq!(log.columns[1].values, vec![Some(1.5), None, Some(1.1)]);
        assert_eq!(log.columns[3].values[2], None);
        let panels = log.panels();
        assert_eq!(
            panels,
            vec![
                ("loss", vec![0]),
                ("validation metrics", vec![1, 2, 3]),
                ("other", vec![4])
            ]
        );
        let plot = CurvesPlot::new(&log, "run-1");
        assert_eq!(plot.size(), (1800, 450));
        let svg = render_svg(&plot).unwrap();
        assert!(svg.contains("run-1") && svg.contains("val_min_fde6"));
    }

    #[test]
    fn tolerates_missing_epoch() {
        let log = parse("train_loss\n2.0\n1.0\n").unwrap();
        assert_eq!(log.x_name, "row");
        assert_eq!(log.epochs, vec![0.0, 1.0]);
        assert_eq!(log.panels(), vec![("loss", vec![0])]);
    }

    #[test]
    fn bad_logs_are_clear_errors() {
        let e = parse("epoch,train_loss\n").unwrap_err().to_string();
        assert!(
            e.contains("metrics.csv") && e.contains("no data rows"),
            "{e}"
        );
        let e = parse("epoch,name\n1,a\n").unwrap_err().to_string();
        assert!(e.contains("no numeric column"), "{e}");
        let e = parse("epoch,train_loss\none,1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("epoch"), "{e}");
        // A ragged row is reported by the CSV reader with its position.
        assert!(parse("epoch,train_loss\n1,2.0,3.0\n").is_err());
        assert!(parse("").is_err());
    }
}
