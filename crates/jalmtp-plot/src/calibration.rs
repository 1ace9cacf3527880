//! Reliability diagram of the top-1 probability: mean predicted probability against the observed
//! frequency of "the top-ranked forecast is the best one" in each bin, one line per model, the
//! diagonal of perfect calibration, and the scenario count of each bin as bars underneath.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{PlotError, Result};
use crate::lines::{draw_legend, draw_marked_line};
use crate::{FONT, Figure, PALETTE};

/// One bin of a model's reliability table.
#[derive(Debug, Clone, PartialEq)]
pub struct ReliabilityBin {
    /// Lower edge of the bin, in [0, 1].
    pub lo: f64,
    /// Upper edge of the bin, in [0, 1], above `lo`.
    pub hi: f64,
    /// Scenarios in the bin.
    pub count: usize,
    /// Mean predicted probability in the bin (`None` when empty).
    pub mean_p: Option<f64>,
    /// Observed frequency of the event in the bin (`None` when empty).
    pub observed: Option<f64>,
}

/// One model's reliability table.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSeries {
    /// Legend name (e.g. the prediction file's stem).
    pub name: String,
    /// Expected calibration error, shown in the legend when given.
    pub ece: Option<f64>,
    /// The bins, in increasing order.
    pub bins: Vec<ReliabilityBin>,
}

fn in_unit(v: f64) -> bool {
    (0.0..=1.0).contains(&v)
}

impl CalibrationSeries {
    /// Checks at least one non-empty bin, edges `0 <= lo < hi <= 1` in increasing order, and
    /// that a bin has a mean probability and a frequency in [0, 1] exactly when it is not empty.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(PlotError::invalid(format!("series {:?}: {m}", self.name)));
        if self.bins.iter().all(|b| b.count == 0) {
            return bad("no scenario in any bin".into());
        }
        for (i, b) in self.bins.iter().enumerate() {
            if !(in_unit(b.lo) && in_unit(b.hi) && b.lo < b.hi) {
                return bad(format!(
                    "bin {i}: edges {} .. {} not within 0..1",
                    b.lo, b.hi
                ));
            }
            let filled = match (b.mean_p, b.observed) {
                (Some(p), Some(o)) => in_unit(p) && in_unit(o),
                (None, None) => false,
                _ => return bad(format!("bin {i}: mean and frequency must both be given")),
            };
            if filled != (b.count > 0) {
                return bad(format!(
                    "bin {i}: {} scenarios but {}",
                    b.count,
                    if filled {
                        "a mean is given"
                    } else {
                        "no mean or frequency in [0, 1]"
                    }
                ));
            }
        }
        if self.bins.windows(2).any(|w| w[1].lo < w[0].hi) {
            return bad("bins overlap or are not increasing".into());
        }
        Ok(())
    }
}

/// The reliability diagram over the count bars.
#[derive(Debug, Clone)]
pub struct CalibrationPlot<'a> {
    series: &'a [CalibrationSeries],
    width: u32,
    height: u32,
}

impl<'a> CalibrationPlot<'a> {
    /// An 800 x 900 figure of `series`; errors on an empty list or an invalid series.
    pub fn new(series: &'a [CalibrationSeries]) -> Result<Self> {
        if series.is_empty() {
            return Err(PlotError::invalid("no series for the reliability diagram"));
        }
        for s in series {
            s.validate()?;
        }
        Ok(CalibrationPlot {
            series,
            width: 800,
            height: 900,
        })
    }

    /// Sets the image size in pixels.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }

    fn legend_name(s: &CalibrationSeries) -> String {
        match s.ece {
            Some(e) if e.is_finite() => format!("{} (ECE {e:.3})", s.name),
            _ => s.name.clone(),
        }
    }
}

impl Figure for CalibrationPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let area = root
            .titled("Top-1 reliability", (FONT, 20))
            .map_err(PlotError::draw)?;
        // Two thirds for the diagram, the rest for the counts.
        let (_, h) = area.dim_in_pixel();
        let (top, bottom) = area.split_vertically(h * 2 / 3);

        let mut chart = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..1f64, 0f64..1f64)
            .map_err(PlotError::draw)?;
        chart
            .configure_mesh()
            .x_desc("predicted top-1 probability (bin mean)")
            .y_desc("observed: top-ranked is the best")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(245, 245, 245))
            .draw()
            .map_err(PlotError::draw)?;
        let grey = RGBColor(150, 150, 150);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, 0.0), (1.0, 1.0)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(PlotError::draw)?
            .label("perfect calibration")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(1))
            });
        for (i, s) in self.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let points: Vec<(f64, f64)> = s
                .bins
                .iter()
                .filter_map(|b| Some((b.mean_p?, b.observed?)))
                .collect();
            draw_marked_line(&mut chart, points, colour, &Self::legend_name(s))?;
        }
        // Over-confident models sit below the diagonal: the upper left stays free.
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 13)?;

        let max_count = self
            .series
            .iter()
            .flat_map(|s| s.bins.iter().map(|b| b.count))
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        let mut bars = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..1f64, 0f64..max_count * 1.1)
            .map_err(PlotError::draw)?;
        bars.configure_mesh()
            .x_desc("predicted top-1 probability (bin)")
            .y_desc("scenarios")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(245, 245, 245))
            .draw()
            .map_err(PlotError::draw)?;
        // Side by side within each bin, one bar per model, a small gap at the bin's edges.
        let m = self.series.len() as f64;
        for (i, s) in self.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            bars.draw_series(s.bins.iter().filter(|b| b.count > 0).map(|b| {
                let w = b.hi - b.lo;
                let inner = w * 0.9;
                let x0 = b.lo + w * 0.05 + inner * i as f64 / m;
                let x1 = x0 + inner / m;
                Rectangle::new([(x0, 0.0), (x1, b.count as f64)], colour.filled())
            }))
            .map_err(PlotError::draw)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{render_rgb, render_svg};

    /// Ten bins; bins 2 and 7 filled.
    fn series(name: &str, shift: f64) -> CalibrationSeries {
        let bins = (0..10)
            .map(|i| {
                let filled = i == 2 || i == 7;
                ReliabilityBin {
                    lo: i as f64 / 10.0,
                    hi: (i + 1) as f64 / 10.0,
                    count: if filled { 10 + i } else { 0 },
                    mean_p: filled.then(|| i as f64 / 10.0 + 0.05),
                    observed: filled.then(|| (i as f64 / 10.0 - shift).clamp(0.0, 1.0)),
                }
            })
            .collect();
        CalibrationSeries {
            name: name.into(),
            ece: Some(shift),
            bins,
        }
    }

    #[test]
    fn draws_one_series_per_model_with_counts() {
        let s = [series("lane-cv", 0.1), series("jal-mtp", 0.3)];
        let plot = CalibrationPlot::new(&s).unwrap().size(600, 700);
        let img = render_rgb(&plot).unwrap();
        assert_eq!(img.len(), 600 * 700 * 3);
        for c in &PALETTE[..2] {
            let count = |rows: std::ops::Range<usize>| {
                crate::lines::pixels_of(&img[rows.start * 600 * 3..rows.end * 600 * 3], *c)
            };
            // In the diagram (top two thirds) and as bars (bottom third).
            assert!(count(0..450) > 50, "colour {c:?} missing in the diagram");
            assert!(count(480..700) > 200, "colour {c:?} missing in the bars");
        }
        let svg = render_svg(&plot).unwrap();
        assert!(svg.contains("jal-mtp (ECE 0.300)") && svg.contains("perfect calibration"));
    }

    #[test]
    fn bad_series_are_rejected() {
        assert!(CalibrationPlot::new(&[]).is_err());
        let mut s = series("a", 0.1);
        s.bins.iter_mut().for_each(|b| {
            b.count = 0;
            b.mean_p = None;
            b.observed = None;
        });
        let e = CalibrationPlot::new(&[s]).unwrap_err().to_string();
        assert!(e.contains("\"a\"") && e.contains("no scenario"), "{e}");
        let mut s = series("b", 0.1);
        s.bins[2].observed = Some(1.5);
        assert!(CalibrationPlot::new(&[s]).is_err());
        let mut s = series("c", 0.1);
        s.bins[3].count = 4;
        assert!(CalibrationPlot::new(&[s]).is_err());
        let mut s = series("d", 0.1);
        s.bins.swap(0, 1);
        assert!(CalibrationPlot::new(&[s]).is_err());
        let mut s = series("e", 0.1);
        s.bins[7].mean_p = Some(f64::NAN);
        assert!(CalibrationPlot::new(&[s]).is_err());
    }
}
