//! One panel of named line series (shared by the horizon and training-curve charts).

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{PlotError, Result};
use crate::{FONT, PALETTE};

/// Draws the series legend at `position` in the one style every figure uses (a translucent
/// white box, grey border), labels at `font_px`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_px: u32,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, font_px))
        .draw()
        .map_err(PlotError::draw)
}

/// Draws `points` as a line of `colour` with a dot at each point, named `label` in the legend.
pub(crate) fn draw_marked_line<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    label: &str,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
        .map_err(PlotError::draw)?;
    chart
        .draw_series(LineSeries::new(points, colour.stroke_width(2)))
        .map_err(PlotError::draw)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    Ok(())
}

/// Pixels of `img` (RGB, 3 bytes each) that are exactly `c`: how the figure tests check that
/// a series was drawn in its colour.
#[cfg(test)]
pub(crate) fn pixels_of(img: &[u8], c: RGBColor) -> usize {
    img.chunks(3)
        .filter(|p| p[0] == c.0 && p[1] == c.1 && p[2] == c.2)
        .count()
}

/// A named series; `None` values are gaps (the line breaks there).
pub(crate) struct Line<'a> {
    pub name: &'a str,
    pub x: &'a [f64],
    pub y: Vec<Option<f64>>,
}

/// Axis range covering `values` with 5% padding; a constant gets +-1 so the axis is not empty.
fn range(values: impl Iterator<Item = f64>, from_zero: bool) -> Option<(f64, f64)> {
    padded_range(values, from_zero, 0.05)
}

/// Axis range covering the finite `values`, widened by `pad` of their span each side (not
/// below zero when `from_zero` and every value is non-negative); a constant gets +-1.
pub(crate) fn padded_range(
    values: impl Iterator<Item = f64>,
    from_zero: bool,
    pad: f64,
) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    if from_zero && lo >= 0.0 {
        lo = 0.0;
    }
    if hi - lo < 1e-12 {
        return Some((lo - 1.0, hi + 1.0));
    }
    let pad = pad * (hi - lo);
    Some((
        if from_zero && lo == 0.0 {
            0.0
        } else {
            lo - pad
        },
        hi + pad,
    ))
}

/// Draws `lines` on `area` with a caption, axis names and the legend at `legend`; each line's
/// colour is the palette entry of its index (so a model keeps its colour on every panel).
pub(crate) fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    lines: &[(usize, Line<'_>)],
    y_from_zero: bool,
    legend: SeriesLabelPosition,
) -> Result<()> {
    let xr = range(lines.iter().flat_map(|(_, l)| l.x.iter().copied()), false);
    let yr = range(
        lines
            .iter()
            .flat_map(|(_, l)| l.y.iter().flatten().copied()),
        y_from_zero,
    );
    let (Some((x0, x1)), Some((y0, y1))) = (xr, yr) else {
        return Err(PlotError::invalid(format!("{caption}: nothing to plot")));
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(PlotError::draw)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(RGBColor(245, 245, 245))
        .draw()
        .map_err(PlotError::draw)?;
    for (colour_index, line) in lines {
        let colour = PALETTE[colour_index % PALETTE.len()];
        let style = colour.stroke_width(2);
        // Split at gaps so a missing value does not draw a false straight segment.
        let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (x, y) in line.x.iter().zip(&line.y) {
            match y {
                Some(y) if y.is_finite() => pieces.last_mut().into_iter().for_each(|p| {
                    p.push((*x, *y));
                }),
                _ => pieces.push(Vec::new()),
            }
        }
        let mut labelled = false;
        for piece in pieces.into_iter().filter(|p| !p.is_empty()) {
            chart
                .draw_series(piece.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                .map_err(PlotError::draw)?;
            let series = chart
                .draw_series(LineSeries::new(piece, style))
                .map_err(PlotError::draw)?;
            if !labelled {
                labelled = true;
                series.label(line.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            }
        }
    }
    draw_legend(&mut chart, legend, 13)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::range;

    #[test]
    fn ranges() {
        assert_eq!(range([1.0, 3.0].into_iter(), false), Some((0.9, 3.1)));
        assert_eq!(range([1.0, 3.0].into_iter(), true), Some((0.0, 3.15)));
        assert_eq!(range([2.0].into_iter(), false), Some((1.0, 3.0)));
        assert_eq!(range([f64::NAN].into_iter(), false), None);
    }
}
