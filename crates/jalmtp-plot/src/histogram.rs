//! Overlaid histograms of one statistic, one outline per dataset (e.g. simulated vs real
//! traffic), normalised to the share of each dataset's sample per bin so datasets of
//! different sizes compare.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{PlotError, Result};
use crate::lines::draw_legend;
use crate::{FONT, Figure, PALETTE};

/// One dataset's sample.
#[derive(Debug, Clone, PartialEq)]
pub struct HistogramSeries {
    /// Legend name.
    pub name: String,
    /// Values (non-finite ones are skipped).
    pub values: Vec<f64>,
}

/// Overlaid histograms on shared bins.
#[derive(Debug, Clone)]
pub struct HistogramPlot<'a> {
    title: &'a str,
    x_desc: &'a str,
    series: &'a [HistogramSeries],
    bins: usize,
    width: u32,
    height: u32,
}

impl<'a> HistogramPlot<'a> {
    /// An 800 x 500 chart titled `title` with `x_desc` under the axis, 30 bins; errors when no
    /// series has a finite value.
    pub fn new(title: &'a str, x_desc: &'a str, series: &'a [HistogramSeries]) -> Result<Self> {
        if !series
            .iter()
            .any(|s| s.values.iter().any(|v| v.is_finite()))
        {
            return Err(PlotError::invalid(format!(
                "{title}: no finite value to plot"
            )));
        }
        Ok(HistogramPlot {
            title,
            x_desc,
            series,
            bins: 30,
            width: 800,
            height: 500,
        })
    }

    /// Sets the number of bins (at least 1).
    pub fn bins(mut self, bins: usize) -> Self {
        self.bins = bins.max(1);
        self
    }

    /// Sets the image size in pixels.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }

    /// Bin edges over the pooled values: from the smallest to the 99th percentile, so a few
    /// outliers do not squeeze the bulk into one bin (larger values fall into the last bin).
    fn range(&self) -> (f64, f64) {
        let mut all: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.values.iter().copied())
            .filter(|v| v.is_finite())
            .collect();
        all.sort_by(f64::total_cmp);
        let lo = all[0];
        let hi = all[((all.len() - 1) as f64 * 0.99).round() as usize];
        if hi - lo < 1e-9 {
            (lo - 0.5, lo + 0.5)
        } else {
            (lo, hi)
        }
    }

    /// Share of `values` per bin over `[lo, hi]`, values outside clamped to the edge bins.
    fn shares(&self, values: &[f64], lo: f64, hi: f64) -> Vec<f64> {
        let mut counts = vec![0.0; self.bins];
        let mut n = 0.0;
        let w = (hi - lo) / self.bins as f64;
        for v in values.iter().filter(|v| v.is_finite()) {
            let k = (((v - lo) / w).floor().max(0.0) as usize).min(self.bins - 1);
            counts[k] += 1.0;
            n += 1.0;
        }
        if n > 0.0 {
            counts.iter_mut().for_each(|c| *c /= n);
        }
        counts
    }
}

impl Figure for HistogramPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (lo, hi) = self.range();
        let w = (hi - lo) / self.bins as f64;
        let shares: Vec<Vec<f64>> = self
            .series
            .iter()
            .map(|s| self.shares(&s.values, lo, hi))
            .collect();
        let top = shares
            .iter()
            .flatten()
            .copied()
            .fold(0.0, f64::max)
            .max(1e-6)
            * 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, 0.0..top)
            .map_err(PlotError::draw)?;
        chart
            .configure_mesh()
            .x_desc(self.x_desc)
            .y_desc("share of scenarios")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(245, 245, 245))
            .draw()
            .map_err(PlotError::draw)?;
        for (i, (s, sh)) in self.series.iter().zip(&shares).enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let n = s.values.iter().filter(|v| v.is_finite()).count();
            chart
                .draw_series(sh.iter().enumerate().map(|(k, &h)| {
                    let x0 = lo + k as f64 * w;
                    Rectangle::new([(x0, 0.0), (x0 + w, h)], colour.mix(0.18).filled())
                }))
                .map_err(PlotError::draw)?;
            // The outline as a step line, so overlapping datasets stay readable.
            let mut pts = vec![(lo, 0.0)];
            for (k, &h) in sh.iter().enumerate() {
                let x0 = lo + k as f64 * w;
                pts.push((x0, h));
                pts.push((x0 + w, h));
            }
            pts.push((hi, 0.0));
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(PlotError::draw)?
                .label(format!("{} (n = {n})", s.name))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 13)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{render_rgb, render_svg};

    fn series(name: &str, values: Vec<f64>) -> HistogramSeries {
        HistogramSeries {
            name: name.into(),
            values,
        }
    }

    #[test]
    fn shares_sum_to_one_and_clamp_outliers() {
        let s = [series("a", vec![0.0, 1.0, 2.0, 3.0, 100.0])];
        let p = HistogramPlot::new("t", "x", &s).unwrap().bins(4);
        let sh = p.shares(&s[0].values, 0.0, 4.0);
        assert_eq!(sh, vec![0.2, 0.2, 0.2, 0.4]);
    }

    #[test]
    fn draws_one_colour_per_dataset() {
        let s = [
            series("sim", (0..200).map(|i| (i % 17) as f64).collect()),
            series("real", (0..100).map(|i| 5.0 + (i % 7) as f64).collect()),
        ];
        let plot = HistogramPlot::new("speed", "m/s", &s).unwrap();
        let img = render_rgb(&plot).unwrap();
        for c in &PALETTE[..2] {
            let n = crate::lines::pixels_of(&img, *c);
            assert!(n > 100, "colour {c:?}: {n} pixels");
        }
        let svg = render_svg(&plot).unwrap();
        assert!(svg.contains("real (n = 100)") && svg.contains("speed"));
    }

    #[test]
    fn nothing_finite_is_an_error() {
        let s = [series("a", vec![f64::NAN]), series("b", vec![])];
        assert!(HistogramPlot::new("t", "x", &s).is_err());
        // A constant sample still gets a non-empty axis.
        let s = [series("a", vec![2.0, 2.0])];
        let p = HistogramPlot::new("t", "x", &s).unwrap();
        assert_eq!(p.range(), (1.5, 2.5));
        assert!(render_rgb(&p).is_ok());
    }
}
