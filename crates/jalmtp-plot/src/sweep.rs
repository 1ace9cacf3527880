//! Sweep curves: metrics against a budget (training steps, dataset size), one line per series.
//!
//! The table is CSV with a header row `series,<x name>,<metric>,...`: the first column names the
//! line a row belongs to (a seed, a recipe), the second is the budget (the x axis, drawn on a
//! log scale because budgets grow geometrically: 400, 1,200, 3,600, 10,000 steps), and every
//! further numeric column is one panel. An empty cell or `nan` leaves the point out; a
//! non-numeric metric column is skipped; a non-positive or non-numeric budget is an error (it
//! has no place on a log axis). Rows of one series are drawn in budget order, whatever their
//! order in the file.

use std::io::Read;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{PlotError, Result};
use crate::lines::{draw_legend, draw_marked_line, padded_range};
use crate::table::{numeric_cell, read_table};
use crate::{FONT, Figure, PALETTE};

/// One line of a sweep: its name and, per metric, the points `(budget, value)` sorted by budget.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSeries {
    /// The `series` cell of its rows.
    pub name: String,
    /// Budgets of its rows, ascending.
    pub x: Vec<f64>,
    /// Per metric (in [`SweepTable::metrics`] order), one value per budget; `None` is a gap.
    pub values: Vec<Vec<Option<f64>>>,
}

/// A parsed sweep table.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTable {
    /// Header of the budget column (the x axis title).
    pub x_name: String,
    /// Names of the numeric metric columns, in file order.
    pub metrics: Vec<String>,
    /// Series in order of first appearance.
    pub series: Vec<SweepSeries>,
    /// Metric columns skipped because they hold text.
    pub skipped: Vec<String>,
}

/// One row of the table: its budget and its metric cells.
type Row = (f64, Vec<Option<f64>>);

impl SweepTable {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<SweepTable> {
        let file = std::fs::File::open(path).map_err(|e| PlotError::log(path, e.to_string()))?;
        Self::from_reader(file, path)
    }

    /// Parses a table from `reader`; `path` only names it in errors.
    pub fn from_reader(reader: impl Read, path: &Path) -> Result<SweepTable> {
        let (headers, records) = read_table(reader, path)?;
        if headers.len() < 3 || !headers[0].eq_ignore_ascii_case("series") {
            return Err(PlotError::log(
                path,
                "the header must be `series,<budget>,<metric>,...` (at least one metric)",
            ));
        }
        let n_metrics = headers.len() - 2;
        // Rows per series, in first-appearance order of the series.
        let mut rows: Vec<(String, Vec<Row>)> = Vec::new();
        let mut numeric = vec![true; n_metrics];
        for (i, rec) in records.iter().enumerate() {
            let line = i + 2;
            let name = rec.get(0).unwrap_or_default().to_string();
            if name.is_empty() {
                return Err(PlotError::log(path, format!("line {line}: empty series")));
            }
            let x = match rec.get(1).and_then(numeric_cell) {
                Some(Some(x)) if x > 0.0 => x,
                _ => {
                    return Err(PlotError::log(
                        path,
                        format!(
                            "line {line}: {} must be a positive number (it is drawn on a log axis)",
                            headers[1]
                        ),
                    ));
                }
            };
            let mut cells = Vec::with_capacity(n_metrics);
            for (j, is_numeric) in numeric.iter_mut().enumerate() {
                match numeric_cell(rec.get(j + 2).unwrap_or_default()) {
                    Some(v) => cells.push(v),
                    None => {
                        *is_numeric = false;
                        cells.push(None);
                    }
                }
            }
            match rows.iter_mut().find(|(n, _)| *n == name) {
                Some((_, r)) => r.push((x, cells)),
                None => rows.push((name, vec![(x, cells)])),
            }
        }
        if rows.is_empty() {
            return Err(PlotError::log(path, "no data rows under the header"));
        }
        let keep: Vec<usize> = (0..n_metrics)
            .filter(|&j| numeric[j] && rows.iter().any(|(_, r)| r.iter().any(|c| c.1[j].is_some())))
            .collect();
        if keep.is_empty() {
            return Err(PlotError::log(path, "no numeric metric column to plot"));
        }
        let skipped = (0..n_metrics)
            .filter(|j| !keep.contains(j))
            .map(|j| headers[j + 2].clone())
            .collect();
        let series = rows
            .into_iter()
            .map(|(name, mut r)| {
                r.sort_by(|a, b| a.0.total_cmp(&b.0));
                SweepSeries {
                    name,
                    x: r.iter().map(|c| c.0).collect(),
                    values: keep
                        .iter()
                        .map(|&j| r.iter().map(|c| c.1[j]).collect())
                        .collect(),
                }
            })
            .collect();
        Ok(SweepTable {
            x_name: headers[1].clone(),
            metrics: keep.iter().map(|&j| headers[j + 2].clone()).collect(),
            series,
            skipped,
        })
    }
}

/// The sweep figure: one panel per metric, three to a row, every series on each.
#[derive(Debug, Clone)]
pub struct SweepPlot<'a> {
    table: &'a SweepTable,
    title: String,
}

const PANELS_PER_ROW: usize = 3;

impl<'a> SweepPlot<'a> {
    /// A chart of `table` titled `title`.
    pub fn new(table: &'a SweepTable, title: impl Into<String>) -> Self {
        SweepPlot {
            table,
            title: title.into(),
        }
    }

    fn grid(&self) -> (usize, usize) {
        let n = self.table.metrics.len().max(1);
        let cols = n.min(PANELS_PER_ROW);
        (n.div_ceil(cols), cols)
    }
}

impl Figure for SweepPlot<'_> {
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = self.grid();
        (480 * cols as u32, 40 + 380 * rows as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let area = root
            .titled(&self.title, (FONT, 20))
            .map_err(PlotError::draw)?;
        let areas = area.split_evenly(self.grid());
        for (m, a) in areas.iter().enumerate().take(self.table.metrics.len()) {
            draw_metric(a, self.table, m)?;
        }
        Ok(())
    }
}

/// A budget as a short tick label: 400, 1.2k, 10k.
fn budget_label(x: f64) -> String {
    if x >= 1000.0 {
        let k = x / 1000.0;
        if (k - k.round()).abs() < 1e-9 {
            format!("{k:.0}k")
        } else {
            format!("{k:.1}k")
        }
    } else {
        format!("{}", (x * 100.0).round() / 100.0)
    }
}

/// A log axis's tick label: only at 1, 2 and 5 times a power of ten, so the ticks between
/// them (3k, 4k, ... 9k) do not run into each other.
fn tick_label(x: f64) -> String {
    let mantissa = x / 10f64.powf(x.log10().floor());
    if [1.0, 2.0, 5.0, 10.0]
        .iter()
        .any(|m| (mantissa - m).abs() < 1e-6)
    {
        budget_label(x)
    } else {
        String::new()
    }
}

/// The 1-2-5 ticks of a log axis over `lo..hi`, as the axis's only key points: plotters' own
/// log key points skip some of them (no 500 on a 300..13,000 axis) and crowd the grid with
/// lines near each power of ten.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    (first..=last)
        .flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e)))
        .filter(|v| (lo..=hi).contains(v))
        .collect()
}

fn draw_metric<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    table: &SweepTable,
    m: usize,
) -> Result<()> {
    let name = &table.metrics[m];
    let xs = table.series.iter().flat_map(|s| s.x.iter().copied());
    let (x0, x1) = xs.fold((f64::INFINITY, 0.0f64), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    // A log axis needs room either side of the outermost budgets.
    let (x0, x1) = if x1 > x0 {
        (x0 / 1.3, x1 * 1.3)
    } else {
        (x0 / 2.0, x1 * 2.0)
    };
    let ys = table
        .series
        .iter()
        .flat_map(|s| s.values[m].iter().flatten().copied());
    // 8% rather than the line charts' 5%: room for the dots at the extremes.
    let Some((y0, y1)) = padded_range(ys, false, 0.08) else {
        return Err(PlotError::invalid(format!("{name}: nothing to plot")));
    };
    let mut chart = ChartBuilder::on(area)
        .caption(name, (FONT, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
            y0..y1,
        )
        .map_err(PlotError::draw)?;
    chart
        .configure_mesh()
        .x_desc(&table.x_name)
        .x_label_formatter(&|x| tick_label(*x))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(RGBColor(245, 245, 245))
        .draw()
        .map_err(PlotError::draw)?;
    for (i, s) in table.series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let points: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.values[m])
                .filter_map(|(&x, y)| y.map(|y| (x, y)))
                .collect();
        if points.is_empty() {
            continue;
        }
        // A gap joins its neighbours: a sweep's points are separate runs, not a time series.
        draw_marked_line(&mut chart, points, colour, &s.name)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 12)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::pixels_of;
    use crate::render_rgb;

    fn parse(s: &str) -> Result<SweepTable> {
        SweepTable::from_reader(s.as_bytes(), Path::new("sweep.csv"))
    }

    const TABLE: &str = "series,pre-training steps,minFDE6,MR6,note\n\
        seed 2,1200,1.13,0.114,shipped\n\
        seed 2,400,1.51,0.216,\n\
        seed 1,1200,1.33,,x\n\
        seed 2,3600,1.16,0.114,\n\
        seed 1,400,nan,0.2,\n";

    #[test]
    fn groups_rows_by_series_in_budget_order() {
        let t = parse(TABLE).unwrap();
        assert_eq!(t.x_name, "pre-training steps");
        assert_eq!(t.metrics, ["minFDE6", "MR6"]);
        assert_eq!(t.skipped, ["note"]);
        let names: Vec<_> = t.series.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["seed 2", "seed 1"]);
        assert_eq!(t.series[0].x, [400.0, 1200.0, 3600.0]);
        assert_eq!(t.series[0].values[0], [Some(1.51), Some(1.13), Some(1.16)]);
        assert_eq!(t.series[1].x, [400.0, 1200.0]);
        assert_eq!(t.series[1].values[0], [None, Some(1.33)]);
        assert_eq!(t.series[1].values[1], [Some(0.2), None]);
    }

    #[test]
    fn rejects_what_has_no_place_on_the_axes() {
        for (csv, what) in [
            ("run,steps,minFDE6\na,1,2\n", "header"),
            ("series,steps\na,1\n", "header"),
            ("series,steps,minFDE6\n", "no data rows"),
            (
                "series,steps,minFDE6\na,0,1\n",
                "line 2: steps must be a positive",
            ),
            ("series,steps,minFDE6\na,1,1\nb,ten,1\n", "line 3: steps"),
            ("series,steps,minFDE6\n,1,1\n", "line 2: empty series"),
            ("series,steps,minFDE6\na,1,x\n", "no numeric metric"),
            ("series,steps,minFDE6\na,1,\n", "no numeric metric"),
        ] {
            let e = parse(csv).unwrap_err().to_string();
            assert!(e.contains(what), "{csv:?}: {e}");
        }
    }

    #[test]
    fn budget_labels_are_short() {
        assert_eq!(budget_label(400.0), "400");
        assert_eq!(budget_label(1200.0), "1.2k");
        assert_eq!(budget_label(10000.0), "10k");
        assert_eq!(budget_label(0.5), "0.5");
        assert_eq!(tick_label(2000.0), "2k");
        assert_eq!(tick_label(500.0), "500");
        assert_eq!(tick_label(7000.0), "");
        assert_eq!(
            log_ticks(300.0, 13_000.0),
            [500.0, 1000.0, 2000.0, 5000.0, 10_000.0]
        );
        assert_eq!(log_ticks(1000.0, 1000.0), [1000.0]);
    }

    #[test]
    fn draws_each_series_in_its_colour_on_every_panel() {
        let t = parse(TABLE).unwrap();
        let plot = SweepPlot::new(&t, "budget");
        assert_eq!(plot.size(), (960, 420));
        let img = render_rgb(&plot).unwrap();
        for c in &PALETTE[..2] {
            assert!(pixels_of(&img, *c) > 100, "series colour {c:?} missing");
        }
        assert_eq!(pixels_of(&img, PALETTE[2]), 0);
        // Four metrics wrap onto a second row.
        let t = parse("series,n,a,b,c,d\ns,1,1,2,3,4\ns,10,2,3,4,5\n").unwrap();
        assert_eq!(SweepPlot::new(&t, "x").size(), (1440, 800));
    }
}
