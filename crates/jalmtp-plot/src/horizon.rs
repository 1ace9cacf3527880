//! Metric-by-horizon chart: minADE and minFDE at each future second, one line per model.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{PlotError, Result};
use crate::lines::{Line, draw_panel};
use crate::{FONT, Figure};

/// One model's metrics by horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct HorizonSeries {
    /// Legend name (e.g. the prediction file's stem).
    pub name: String,
    /// Horizons, seconds, increasing.
    pub horizons_s: Vec<f64>,
    /// minADE at each horizon, metres.
    pub min_ade: Vec<f64>,
    /// minFDE at each horizon, metres.
    pub min_fde: Vec<f64>,
}

impl HorizonSeries {
    /// Checks equal lengths, at least one horizon, finite values, increasing horizons.
    pub fn validate(&self) -> Result<()> {
        let n = self.horizons_s.len();
        if n == 0 || self.min_ade.len() != n || self.min_fde.len() != n {
            return Err(PlotError::invalid(format!(
                "series {:?}: {} horizons, {} minADE and {} minFDE values (need the same, >= 1)",
                self.name,
                n,
                self.min_ade.len(),
                self.min_fde.len()
            )));
        }
        let all = self
            .horizons_s
            .iter()
            .chain(&self.min_ade)
            .chain(&self.min_fde);
        if !all.into_iter().all(|v| v.is_finite()) {
            return Err(PlotError::invalid(format!(
                "series {:?}: non-finite value",
                self.name
            )));
        }
        if self.horizons_s.windows(2).any(|w| w[1] <= w[0]) {
            return Err(PlotError::invalid(format!(
                "series {:?}: horizons are not increasing",
                self.name
            )));
        }
        Ok(())
    }
}

/// Two panels side by side, minADE and minFDE against the horizon.
#[derive(Debug, Clone)]
pub struct HorizonPlot<'a> {
    series: &'a [HorizonSeries],
    width: u32,
    height: u32,
}

impl<'a> HorizonPlot<'a> {
    /// A 1200 x 500 chart of `series`; errors on an empty list or an invalid series.
    pub fn new(series: &'a [HorizonSeries]) -> Result<Self> {
        if series.is_empty() {
            return Err(PlotError::invalid("no series to plot by horizon"));
        }
        for s in series {
            s.validate()?;
        }
        Ok(HorizonPlot {
            series,
            width: 1200,
            height: 500,
        })
    }

    /// Sets the image size in pixels.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }
}

impl Figure for HorizonPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let area = root
            .titled("Error by prediction horizon", (FONT, 20))
            .map_err(PlotError::draw)?;
        let panels = area.split_evenly((1, 2));
        let pick = |f: fn(&HorizonSeries) -> &Vec<f64>| -> Vec<(usize, Line<'_>)> {
            self.series
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    (
                        i,
                        Line {
                            name: &s.name,
                            x: &s.horizons_s,
                            y: f(s).iter().map(|v| Some(*v)).collect(),
                        },
                    )
                })
                .collect()
        };
        draw_panel(
            &panels[0],
            "minADE",
            "horizon (s)",
            "metres",
            &pick(|s| &s.min_ade),
            true,
            // Errors grow with the horizon: the upper left stays free.
            SeriesLabelPosition::UpperLeft,
        )?;
        draw_panel(
            &panels[1],
            "minFDE",
            "horizon (s)",
            "metres",
            &pick(|s| &s.min_fde),
            true,
            SeriesLabelPosition::UpperLeft,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{render_rgb, render_svg};

    fn series(name: &str, scale: f64) -> HorizonSeries {
        HorizonSeries {
            name: name.into(),
            horizons_s: vec![1.0, 2.0, 3.0],
            min_ade: vec![0.3 * scale, 0.6 * scale, 1.0 * scale],
            min_fde: vec![0.5 * scale, 1.2 * scale, 2.0 * scale],
        }
    }

    #[test]
    fn draws_one_line_per_model() {
        let s = [series("cv", 2.0), series("jal-mtp", 1.0)];
        let plot = HorizonPlot::new(&s).unwrap().size(800, 400);
        let img = render_rgb(&plot).unwrap();
        assert_eq!(img.len(), 800 * 400 * 3);
        // The first two palette colours appear (one per model).
        for c in &crate::PALETTE[..2] {
            let n = crate::lines::pixels_of(&img, *c);
            assert!(n > 100, "colour {c:?}: {n} pixels");
        }
        let svg = render_svg(&plot).unwrap();
        assert!(svg.contains("jal-mtp") && svg.contains("minFDE"));
    }

    #[test]
    fn bad_series_are_rejected() {
        assert!(HorizonPlot::new(&[]).is_err());
        let mut s = series("a", 1.0);
        s.min_fde.pop();
        assert!(
            HorizonPlot::new(&[s])
                .unwrap_err()
                .to_string()
                .contains("\"a\"")
        );
        let mut s = series("b", 1.0);
        s.min_ade[1] = f64::NAN;
        assert!(HorizonPlot::new(&[s]).is_err());
        let mut s = series("c", 1.0);
        s.horizons_s = vec![1.0, 1.0, 3.0];
        assert!(HorizonPlot::new(&[s]).is_err());
    }
}
