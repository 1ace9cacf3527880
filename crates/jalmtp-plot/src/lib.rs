//! Plots for jalmtp, drawn with `plotters` into PNG or SVG files (or in-memory buffers):
//!
//! - [`scene::ScenePlot`]: one scenario in the style of JAL-MTP's qualitative figure (lanes,
//!   agents' histories, ground truth, the K predictions with their probabilities, the lane
//!   proposals), framed on the focal agent with an equal aspect ratio;
//! - [`horizon::HorizonPlot`]: minADE / minFDE by prediction horizon, one line per model;
//! - [`curves::CurvesPlot`]: training curves from a run's `metrics.csv`;
//! - [`compare::ComparePlot`]: the paper's qualitative figure, LaneGCN beside JAL-MTP's N x K
//!   candidates and its final six, one row per scene;
//! - [`calibration::CalibrationPlot`]: reliability diagram of the top-1 probability, one line per
//!   model, with the scenario count of each bin;
//! - [`histogram::HistogramPlot`]: overlaid histograms of one statistic, one per dataset;
//! - [`sweep::SweepPlot`]: metrics against a budget (steps, scenes) on a log axis, one line per
//!   series (the pre-training budget curves).
//!
//! Every figure implements [`Figure`]; [`save`] writes it, [`render_rgb`] and [`render_svg`]
//! draw it in memory (tests inspect the pixels). Text uses DejaVu Sans, embedded in the binary,
//! so nothing depends on the fonts installed on the machine.
#![warn(missing_docs)]

pub mod calibration;
mod clip;
pub mod compare;
pub mod curves;
pub mod error;
mod font;
pub mod histogram;
pub mod horizon;
mod lines;
pub mod scene;
pub mod sweep;
mod table;

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

pub use calibration::{CalibrationPlot, CalibrationSeries, ReliabilityBin};
pub use compare::{ComparePlot, CompareRow};
pub use curves::{CurvesPlot, TrainingLog};
pub use error::{PlotError, Result};
pub use histogram::{HistogramPlot, HistogramSeries};
pub use horizon::{HorizonPlot, HorizonSeries};
pub use scene::{SceneConfig, ScenePlot, check_drawable};
pub use sweep::{SweepPlot, SweepTable};

/// Image file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ImageFormat {
    /// Raster PNG (RGB).
    Png,
    /// Vector SVG (text stays text).
    Svg,
}

impl ImageFormat {
    /// File extension without the dot (`png`, `svg`).
    pub fn extension(self) -> &'static str {
        match self {
            ImageFormat::Png => "png",
            ImageFormat::Svg => "svg",
        }
    }

    /// Format from a path's extension (case-insensitive); `None` for anything else.
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "png" => Some(ImageFormat::Png),
            "svg" => Some(ImageFormat::Svg),
            _ => None,
        }
    }
}

impl std::str::FromStr for ImageFormat {
    type Err = PlotError;

    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "png" => Ok(ImageFormat::Png),
            "svg" => Ok(ImageFormat::Svg),
            other => Err(PlotError::invalid(format!(
                "unknown image format {other:?} (expected png or svg)"
            ))),
        }
    }
}

/// Something that can be drawn onto any plotters backend.
pub trait Figure {
    /// Image size in pixels (width, height).
    fn size(&self) -> (u32, u32);

    /// Draws the figure onto `root`, which covers the whole image and is already cleared to
    /// white.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Writes `figure` to `path` in `format`. The path's extension must match the format (the PNG
/// encoder picks its format from the extension).
pub fn save(figure: &impl Figure, path: &Path, format: ImageFormat) -> Result<()> {
    if ImageFormat::from_path(path) != Some(format) {
        return Err(PlotError::invalid(format!(
            "{}: file extension does not match the image format {}",
            path.display(),
            format.extension()
        )));
    }
    check_size(figure.size())?;
    font::ensure_registered()?;
    // Drawn to a temporary file beside `path` and renamed into place: a failed draw never
    // leaves a truncated image where a good one (or an input) was.
    let tmp = jalmtp_data::atomic::temp_path(path);
    let drawn = (|| -> Result<()> {
        match format {
            ImageFormat::Png => {
                let root = BitMapBackend::new(&tmp, figure.size()).into_drawing_area();
                draw_root(figure, &root)?;
                root.present().map_err(|e| PlotError::write(path, e))?;
            }
            ImageFormat::Svg => {
                let root = SVGBackend::new(&tmp, figure.size()).into_drawing_area();
                draw_root(figure, &root)?;
                root.present().map_err(|e| PlotError::write(path, e))?;
            }
        }
        Ok(())
    })();
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| PlotError::write(path, e))
}

/// Draws `figure` into an RGB buffer (3 bytes per pixel, row-major, top row first) of
/// `figure.size()`.
pub fn render_rgb(figure: &impl Figure) -> Result<Vec<u8>> {
    let (w, h) = figure.size();
    check_size((w, h))?;
    font::ensure_registered()?;
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_root(figure, &root)?;
        root.present().map_err(PlotError::draw)?;
    }
    Ok(buf)
}

/// Draws `figure` as an SVG document.
pub fn render_svg(figure: &impl Figure) -> Result<String> {
    check_size(figure.size())?;
    font::ensure_registered()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, figure.size()).into_drawing_area();
        draw_root(figure, &root)?;
        root.present().map_err(PlotError::draw)?;
    }
    Ok(svg)
}

fn draw_root<DB: DrawingBackend>(
    figure: &impl Figure,
    root: &DrawingArea<DB, Shift>,
) -> Result<()> {
    root.fill(&WHITE).map_err(PlotError::draw)?;
    figure.draw(root)
}

/// Smallest and largest image side we accept: below, the axes and legend do not fit; above, a
/// typo (an extra zero) would allocate gigabytes.
const MIN_SIDE: u32 = 200;
const MAX_SIDE: u32 = 8000;

fn check_size((w, h): (u32, u32)) -> Result<()> {
    if !(MIN_SIDE..=MAX_SIDE).contains(&w) || !(MIN_SIDE..=MAX_SIDE).contains(&h) {
        return Err(PlotError::invalid(format!(
            "image size {w}x{h} outside {MIN_SIDE}..={MAX_SIDE} pixels per side"
        )));
    }
    Ok(())
}

/// Font family every figure uses (registered from the embedded DejaVu Sans).
pub(crate) const FONT: &str = "sans-serif";

/// A qualitative palette for one line per model or per metric: Tableau 10, then ten darker
/// colours of other hues, so that a figure of up to 20 lines (the paper experiment's ten
/// configurations and three baselines) never draws two of them alike.
pub(crate) const PALETTE: [RGBColor; 20] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 0),
    RGBColor(0, 0, 128),
    RGBColor(128, 0, 0),
    RGBColor(0, 128, 128),
    RGBColor(128, 128, 0),
    RGBColor(170, 85, 0),
    RGBColor(100, 0, 160),
    RGBColor(0, 90, 40),
    RGBColor(200, 0, 120),
    RGBColor(70, 70, 200),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_parsing() {
        assert_eq!("PNG".parse::<ImageFormat>().unwrap(), ImageFormat::Png);
        assert_eq!("svg".parse::<ImageFormat>().unwrap(), ImageFormat::Svg);
        assert!("jpg".parse::<ImageFormat>().is_err());
        assert_eq!(
            ImageFormat::from_path(Path::new("a/b.SVG")),
            Some(ImageFormat::Svg)
        );
        assert_eq!(ImageFormat::from_path(Path::new("a/b")), None);
    }

    #[test]
    fn palette_colours_differ() {
        // 13 lines (the paper experiment's figure) must not share a colour: every pair of the
        // palette differs by more than a barely visible step.
        for (i, a) in PALETTE.iter().enumerate() {
            for b in &PALETTE[i + 1..] {
                let d = (i32::from(a.0) - i32::from(b.0)).abs()
                    + (i32::from(a.1) - i32::from(b.1)).abs()
                    + (i32::from(a.2) - i32::from(b.2)).abs();
                assert!(d > 60, "{a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn size_limits() {
        assert!(check_size((800, 600)).is_ok());
        assert!(check_size((10, 600)).is_err());
        assert!(check_size((800, 100_000)).is_err());
    }
}
