//! Scene plot: one scenario with its lanes, agents, ground truth, predictions and lane
//! proposals, in the style of JAL-MTP's qualitative figure.

use jalmtp_data::Scenario;
use jalmtp_eval::Prediction;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::clip::{Rect, clip_polyline};
use crate::error::{PlotError, Result};
use crate::lines::draw_legend;
use crate::{FONT, Figure};

/// Checks what drawing a [`Prediction`] relies on: as many probabilities as trajectories, no
/// empty trajectory, finite coordinates, finite non-negative probabilities. The probabilities
/// need not sum to 1 (only their ratio is drawn), so a filtered set of candidates draws too.
pub fn check_drawable(prediction: &Prediction) -> Result<()> {
    let (trajectories, probabilities) = (&prediction.trajectories, &prediction.probabilities);
    if trajectories.len() != probabilities.len() {
        return Err(PlotError::invalid(format!(
            "{} trajectories but {} probabilities",
            trajectories.len(),
            probabilities.len()
        )));
    }
    for (k, t) in trajectories.iter().enumerate() {
        if t.is_empty() {
            return Err(PlotError::invalid(format!("trajectory {k} is empty")));
        }
        if !t.iter().flatten().all(|v| v.is_finite()) {
            return Err(PlotError::invalid(format!(
                "trajectory {k} has a non-finite coordinate"
            )));
        }
    }
    if let Some(p) = probabilities.iter().find(|p| !p.is_finite() || **p < 0.0) {
        return Err(PlotError::invalid(format!(
            "probability {p} is negative or not finite"
        )));
    }
    Ok(())
}

/// minFDE_K: the smallest distance between a trajectory's last point and the last ground-truth
/// point, metres. `None` (shown as "n/a") when there is no trajectory or ground truth, or when
/// a trajectory's length differs from the ground truth's: comparing endpoints at different
/// horizons would print a wrong number. The distance is the metrics' own
/// ([`jalmtp_eval::metrics::fde`]), so the title and `jalmtp eval` agree.
pub fn min_fde(predictions: &Prediction, ground_truth: &[[f64; 2]]) -> Option<f64> {
    ground_truth.last()?;
    if predictions
        .trajectories
        .iter()
        .any(|t| t.len() != ground_truth.len())
    {
        return None;
    }
    predictions
        .trajectories
        .iter()
        .map(|t| jalmtp_eval::metrics::fde(t, ground_truth))
        .min_by(f64::total_cmp)
}

/// Size and framing of a scene plot.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneConfig {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Metres added around the focal agent's history, future and predictions.
    pub margin_m: f64,
    /// Smallest visible extent along either axis, metres (a parked focal agent still shows its
    /// lanes).
    pub min_extent_m: f64,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            width: 900,
            height: 900,
            margin_m: 10.0,
            min_extent_m: 40.0,
        }
    }
}

/// One scenario's plot. Build with [`ScenePlot::new`], add predictions and proposals, then
/// [`crate::save`] or render it.
#[derive(Debug, Clone)]
pub struct ScenePlot<'a> {
    scenario: &'a Scenario,
    predictions: Option<&'a Prediction>,
    proposals: Vec<Vec<[f64; 2]>>,
    min_fde: Option<f64>,
    config: SceneConfig,
    /// Panel options of [`crate::compare::ComparePlot`].
    panel: Panel,
}

/// How a scene drawn as one panel of a comparison differs from a stand-alone scene.
#[derive(Debug, Clone, Default)]
pub(crate) struct Panel {
    /// Title instead of "scenario ID minFDE ...".
    pub title: Option<String>,
    /// Every prediction thin and faint, without its probability (many candidates).
    pub faint: bool,
    /// Proposals dotted instead of dashed.
    pub dotted: bool,
    /// Frame these points instead of the scene's own (panels of a row share one view).
    pub view_points: Option<Vec<[f64; 2]>>,
    /// Title font size instead of 20 px (small panels).
    pub title_px: Option<u32>,
    /// No legend (every panel but the first row's).
    pub no_legend: bool,
}

/// Colours of the figure's elements.
const CENTERLINE: RGBColor = RGBColor(190, 190, 190);
const BOUNDARY: RGBColor = RGBColor(225, 225, 225);
const SOCIAL: RGBColor = RGBColor(80, 80, 80);
const FOCAL: RGBColor = RGBColor(31, 90, 200);
const TRUTH: RGBColor = RGBColor(30, 160, 60);
const PREDICTION: RGBColor = RGBColor(235, 90, 20);
const PROPOSAL: RGBColor = RGBColor(150, 70, 190);

impl<'a> ScenePlot<'a> {
    /// A plot of `scenario` with the default [`SceneConfig`], no predictions, no proposals.
    pub fn new(scenario: &'a Scenario) -> Self {
        ScenePlot {
            scenario,
            predictions: None,
            proposals: Vec::new(),
            min_fde: None,
            config: SceneConfig::default(),
            panel: Panel::default(),
        }
    }

    /// As a panel of a comparison figure.
    pub(crate) fn panel(mut self, panel: Panel) -> Self {
        self.panel = panel;
        self
    }

    /// Adds the focal agent's predictions; errors when they fail [`check_drawable`].
    pub fn predictions(mut self, predictions: &'a Prediction) -> Result<Self> {
        check_drawable(predictions)
            .map_err(|e| PlotError::invalid(format!("scenario {}: {e}", self.scenario.id)))?;
        self.predictions = Some(predictions);
        Ok(self)
    }

    /// Adds lane proposals (polylines in the map frame); non-finite points are dropped.
    pub fn proposals(mut self, proposals: Vec<Vec<[f64; 2]>>) -> Self {
        self.proposals = proposals
            .into_iter()
            .map(|p| {
                p.into_iter()
                    .filter(|q| q.iter().all(|v| v.is_finite()))
                    .collect()
            })
            .collect();
        self
    }

    /// Adds predictions already checked by the caller ([`crate::compare::ComparePlot::new`]).
    pub(crate) fn predictions_unchecked(mut self, predictions: &'a Prediction) -> Self {
        self.predictions = Some(predictions);
        self
    }

    /// Uses this minFDE in the title instead of computing it from the predictions.
    pub fn min_fde(mut self, value: f64) -> Self {
        self.min_fde = Some(value);
        self
    }

    /// Replaces the size and framing.
    pub fn config(mut self, config: SceneConfig) -> Self {
        self.config = config;
        self
    }

    /// The focal agent's observed positions, oldest first.
    fn history(&self) -> Vec<[f64; 2]> {
        observed(self.scenario, self.scenario.focal_index)
    }

    /// The focal agent's ground-truth future positions.
    fn future(&self) -> Vec<[f64; 2]> {
        let s = self.scenario;
        s.focal()
            .states
            .iter()
            .filter(|st| st.timestep >= s.num_observed)
            .map(|st| st.position)
            .collect()
    }

    /// minFDE shown in the title: the given one, else computed (see [`min_fde`]).
    pub fn title_min_fde(&self) -> Option<f64> {
        self.min_fde
            .or_else(|| self.predictions.and_then(|p| min_fde(p, &self.future())))
    }

    /// The title: scenario id and minFDE.
    pub fn title(&self) -> String {
        if let Some(t) = &self.panel.title {
            return t.clone();
        }
        let fde = match self.title_min_fde() {
            Some(v) => format!("{v:.2} m"),
            None => "n/a".to_string(),
        };
        format!("scenario {}   minFDE {fde}", self.scenario.id)
    }

    /// The points the view must show: focal history, future and predictions.
    pub(crate) fn focus_points(&self) -> Vec<[f64; 2]> {
        if let Some(v) = &self.panel.view_points {
            return v.clone();
        }
        let mut pts = self.history();
        pts.extend(self.future());
        if let Some(p) = self.predictions {
            pts.extend(p.trajectories.iter().flatten().copied());
        }
        pts
    }
}

/// Observed positions of track `i`, oldest first.
fn observed(s: &Scenario, i: usize) -> Vec<[f64; 2]> {
    s.tracks[i]
        .states
        .iter()
        .filter(|st| st.timestep < s.num_observed)
        .map(|st| st.position)
        .collect()
}

/// The view rectangle: the bounding box of `points` grown by `margin` on every side and to at
/// least `min_extent` per axis, then widened along one axis so that metres per pixel are the
/// same horizontally and vertically on a `px_w` x `px_h` plotting area. `None` without points.
pub(crate) fn frame(
    points: &[[f64; 2]],
    margin: f64,
    min_extent: f64,
    (px_w, px_h): (u32, u32),
) -> Option<Rect> {
    let first = points.first()?;
    let (mut x0, mut x1, mut y0, mut y1) = (first[0], first[0], first[1], first[1]);
    for p in points {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut w = (x1 - x0 + 2.0 * margin).max(min_extent).max(1.0);
    let mut h = (y1 - y0 + 2.0 * margin).max(min_extent).max(1.0);
    let aspect = f64::from(px_w.max(1)) / f64::from(px_h.max(1));
    if w / h > aspect {
        h = w / aspect;
    } else {
        w = h * aspect;
    }
    Some(Rect {
        x0: cx - w / 2.0,
        x1: cx + w / 2.0,
        y0: cy - h / 2.0,
        y1: cy + h / 2.0,
    })
}

fn pts(poly: &[[f64; 2]]) -> impl Iterator<Item = (f64, f64)> + Clone + '_ {
    poly.iter().map(|p| (p[0], p[1]))
}

/// A thick polyline as separate two-point paths: plotters joins the segments of one wide
/// path with mitres, which spike far out of the chart where a track turns back on itself (a
/// jittery forecast, a standing vehicle's noisy track).
fn segments(poly: &[[f64; 2]], style: ShapeStyle) -> Vec<PathElement<(f64, f64)>> {
    poly.windows(2)
        .map(|w| PathElement::new(vec![(w[0][0], w[0][1]), (w[1][0], w[1][1])], style))
        .collect()
}

impl Figure for ScenePlot<'_> {
    fn size(&self) -> (u32, u32) {
        (self.config.width, self.config.height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let s = self.scenario;
        if s.focal_index >= s.tracks.len() {
            return Err(PlotError::invalid(format!(
                "scenario {}: focal track index out of range",
                s.id
            )));
        }
        let history = self.history();
        let future = self.future();
        let area = root
            .titled(&self.title(), (FONT, self.panel.title_px.unwrap_or(20)))
            .map_err(PlotError::draw)?;
        let build = |r: Rect| {
            ChartBuilder::on(&area)
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(r.x0..r.x1, r.y0..r.y1)
                .map_err(PlotError::draw)
        };
        // Build once on a unit box to learn the plotting area's pixel size, then frame the
        // view to that aspect so a metre is as long in x as in y.
        let px = build(Rect {
            x0: 0.0,
            x1: 1.0,
            y0: 0.0,
            y1: 1.0,
        })?
        .plotting_area()
        .dim_in_pixel();
        let focus = self.focus_points();
        let view =
            frame(&focus, self.config.margin_m, self.config.min_extent_m, px).ok_or_else(|| {
                PlotError::invalid(format!(
                    "scenario {}: the focal track {} has no position to frame",
                    s.id,
                    s.focal().id
                ))
            })?;
        let mut chart = build(view)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(245, 245, 245))
            .bold_line_style(RGBColor(232, 232, 232))
            .draw()
            .map_err(PlotError::draw)?;

        self.draw_map(&mut chart, view)?;

        self.draw_agents(&mut chart, view)?;

        let start = history.last().copied();
        self.draw_future(&mut chart, view, start, &future)?;

        draw_focal(&mut chart, view, &history)?;

        if !self.panel.no_legend {
            draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
        }
        Ok(())
    }
}

/// The chart every layer of a scene draws on (metres on both axes).
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

impl ScenePlot<'_> {
    /// Lane boundaries and centerlines, then the focal agent's lane proposals.
    fn draw_map<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        view: Rect,
    ) -> Result<()> {
        let s = self.scenario;
        // Lanes: boundaries first (lighter), centerlines over them.
        let mut labelled = false;
        for lane in &s.map.lanes {
            for b in [&lane.left_boundary, &lane.right_boundary] {
                let b: Vec<[f64; 2]> = b.iter().map(|p| p.xy()).collect();
                for piece in clip_polyline(&b, &view) {
                    chart
                        .draw_series(LineSeries::new(pts(&piece), BOUNDARY.stroke_width(1)))
                        .map_err(PlotError::draw)?;
                }
            }
        }
        for lane in &s.map.lanes {
            for piece in clip_polyline(&lane.centerline, &view) {
                let series = chart
                    .draw_series(LineSeries::new(pts(&piece), CENTERLINE.stroke_width(1)))
                    .map_err(PlotError::draw)?;
                if !labelled {
                    labelled = true;
                    series.label("lane centerline").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], CENTERLINE.stroke_width(2))
                    });
                }
            }
        }

        // Lane proposals of the focal agent: thin dashed.
        let mut labelled = false;
        for prop in &self.proposals {
            for piece in clip_polyline(prop, &view)
                .into_iter()
                .filter(|p| p.len() > 1)
            {
                let (dash, gap) = if self.panel.dotted { (2, 4) } else { (6, 4) };
                let series = chart
                    .draw_series(DashedLineSeries::new(
                        pts(&piece).collect::<Vec<_>>(),
                        dash,
                        gap,
                        PROPOSAL.mix(0.8).stroke_width(1),
                    ))
                    .map_err(PlotError::draw)?;
                if !labelled {
                    labelled = true;
                    let label = if self.panel.dotted {
                        "reachable lane"
                    } else {
                        "lane proposal"
                    };
                    series.label(label).legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], PROPOSAL.stroke_width(2))
                    });
                }
            }
        }
        Ok(())
    }

    /// Other agents' histories with a dot at t = 0 (the last observed step).
    fn draw_agents<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        view: Rect,
    ) -> Result<()> {
        let s = self.scenario;
        // Social agents: thin dark history, a dot at t = 0 (the last observed step).
        let t0 = s.num_observed.saturating_sub(1);
        let mut labelled = false;
        for (i, track) in s.tracks.iter().enumerate() {
            if i == s.focal_index {
                continue;
            }
            let hist = observed(s, i);
            for piece in clip_polyline(&hist, &view)
                .into_iter()
                .filter(|p| p.len() > 1)
            {
                chart
                    .draw_series(LineSeries::new(
                        pts(&piece),
                        SOCIAL.mix(0.8).stroke_width(1),
                    ))
                    .map_err(PlotError::draw)?;
            }
            if let Some(st) = track.state_at(t0)
                && view.contains(st.position)
            {
                let series = chart
                    .draw_series(std::iter::once(Circle::new(
                        (st.position[0], st.position[1]),
                        3,
                        SOCIAL.filled(),
                    )))
                    .map_err(PlotError::draw)?;
                if !labelled {
                    labelled = true;
                    series.label("other agents").legend(|(x, y)| {
                        EmptyElement::at((x + 10, y)) + Circle::new((0, 0), 3, SOCIAL.filled())
                    });
                }
            }
        }
        Ok(())
    }

    /// The ground-truth future and the predictions, each joined to the focal agent's current
    /// position `start`.
    fn draw_future<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        view: Rect,
        start: Option<[f64; 2]>,
        future: &[[f64; 2]],
    ) -> Result<()> {
        // Future lines start at the focal agent's current position so they join its history.
        let joined = |poly: &[[f64; 2]]| -> Vec<[f64; 2]> {
            start.into_iter().chain(poly.iter().copied()).collect()
        };

        // Ground-truth future: solid green with a marker each second (10 steps).
        if !future.is_empty() {
            let mut labelled = false;
            for piece in clip_polyline(&joined(future), &view) {
                let series = chart
                    .draw_series(segments(&piece, TRUTH.stroke_width(3)))
                    .map_err(PlotError::draw)?;
                if !labelled {
                    labelled = true;
                    series.label("ground truth").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], TRUTH.stroke_width(3))
                    });
                }
            }
            let n = future.len();
            let marks = future
                .iter()
                .enumerate()
                .filter(|(k, _)| (k + 1) % 10 == 0 || k + 1 == n)
                .map(|(_, p)| *p)
                .filter(|p| view.contains(*p));
            chart
                .draw_series(marks.map(|p| Circle::new((p[0], p[1]), 4, TRUTH.filled())))
                .map_err(PlotError::draw)?;
        }

        // Predictions: width and opacity grow with probability; the probability at the end.
        if let Some(pred) = self.predictions {
            let pmax = pred.probabilities.iter().copied().fold(0.0, f64::max);
            let mut order: Vec<usize> = (0..pred.trajectories.len()).collect();
            // Most likely last, so it is drawn on top.
            order.sort_by(|&a, &b| pred.probabilities[a].total_cmp(&pred.probabilities[b]));
            let mut labelled = false;
            for &k in &order {
                let rel = if pmax > 0.0 {
                    pred.probabilities[k] / pmax
                } else {
                    1.0
                };
                // Rounding to whole pixels: 1 px for the least likely up to 4 px; every one
                // thin and faint in a panel of many candidates.
                let style = if self.panel.faint {
                    PREDICTION.mix(0.3).stroke_width(1)
                } else {
                    let width = 1 + (3.0 * rel).round() as u32;
                    PREDICTION.mix(0.35 + 0.65 * rel).stroke_width(width)
                };
                let traj = &pred.trajectories[k];
                for piece in clip_polyline(&joined(traj), &view)
                    .into_iter()
                    .filter(|p| p.len() > 1)
                {
                    let series = chart
                        .draw_series(segments(&piece, style))
                        .map_err(PlotError::draw)?;
                    if !labelled {
                        labelled = true;
                        let label = if self.panel.faint {
                            "candidate (one per lane and mode)"
                        } else {
                            "prediction (width ~ probability)"
                        };
                        series.label(label).legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], PREDICTION.stroke_width(3))
                        });
                    }
                }
                // Invariant: check_drawable rejected empty trajectories.
                let end = traj[traj.len() - 1];
                if view.contains(end) && !self.panel.faint {
                    chart
                        .draw_series([Circle::new(
                            (end[0], end[1]),
                            3,
                            PREDICTION.mix(0.9).filled(),
                        )])
                        .map_err(PlotError::draw)?;
                    chart
                        .draw_series([Text::new(
                            format!("{:.2}", pred.probabilities[k]),
                            (end[0], end[1]),
                            (FONT, 13).into_font().color(&RGBColor(120, 40, 0)),
                        )])
                        .map_err(PlotError::draw)?;
                }
            }
        }
        Ok(())
    }
}

/// The focal agent's history on top of everything, with its t = 0 dot.
fn draw_focal<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    view: Rect,
    history: &[[f64; 2]],
) -> Result<()> {
    // Target history on top of everything, with its t = 0 dot.
    let mut labelled = false;
    for piece in clip_polyline(history, &view) {
        let series = chart
            .draw_series(segments(&piece, FOCAL.stroke_width(3)))
            .map_err(PlotError::draw)?;
        if !labelled {
            labelled = true;
            series.label("focal agent history").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], FOCAL.stroke_width(3))
            });
        }
    }
    if let Some(&p) = history.last()
        && view.contains(p)
    {
        chart
            .draw_series([Circle::new((p[0], p[1]), 5, FOCAL.filled())])
            .map_err(PlotError::draw)?;
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use std::sync::Arc;

    use jalmtp_data::map::{LaneSegment, Point3, VectorMap};
    use jalmtp_data::scenario::{ObjectState, ObjectType, Track, TrackCategory};

    use super::*;
    use crate::render_rgb;

    fn state(t: usize, x: f64, y: f64, n_obs: usize) -> ObjectState {
        ObjectState {
            timestep: t,
            observed: t < n_obs,
            position: [x, y],
            heading: Some(0.0),
            velocity: Some([10.0, 0.0]),
        }
    }

    fn lane(id: u64, y: f64) -> LaneSegment {
        let line = |dy: f64| {
            (0..=10)
                .map(|i| Point3 {
                    x: -100.0 + 30.0 * i as f64,
                    y: y + dy,
                    z: 0.0,
                })
                .collect::<Vec<_>>()
        };
        LaneSegment {
            left_boundary: line(1.75),
            right_boundary: line(-1.75),
            left_mark_type: String::new(),
            right_mark_type: String::new(),
            ..LaneSegment::vehicle(id, line(0.0).iter().map(|p| p.xy()).collect())
        }
    }

    /// A straight road along +x: the focal agent drives at 10 m/s on y = 0 (20 observed, 30 future
    /// steps), one social agent on y = 3.5 some metres ahead.
    pub(crate) fn straight_scenario() -> Scenario {
        let n_obs = 20;
        let n = 50;
        let focal = Track {
            id: "focal".into(),
            object_type: ObjectType::Vehicle,
            category: TrackCategory::Focal,
            states: (0..n)
                .map(|t| state(t, t as f64 - 19.0, 0.0, n_obs))
                .collect(),
        };
        let other = Track {
            id: "other".into(),
            object_type: ObjectType::Vehicle,
            category: TrackCategory::Unscored,
            states: (0..n)
                .map(|t| state(t, 10.0 + 0.8 * t as f64, 3.5, n_obs))
                .collect(),
        };
        let map = VectorMap::new(
            "test",
            vec![lane(1, 0.0), lane(2, 3.5)],
            vec![],
            vec![],
            "t",
        )
        .unwrap();
        let tracks = vec![other, focal];
        Scenario {
            end_timestamp_ns: 4.9e9,
            ..Scenario::in_memory(
                "straight-0001",
                "nowhere",
                tracks,
                1,
                (n_obs, n),
                Arc::new(map),
            )
        }
    }

    /// Two straight predictions of 30 steps ending at (30, -1) and (25, 1) (truth: (30, 0)).
    pub(crate) fn two_predictions() -> Prediction {
        Prediction {
            scenario_id: "straight-0001".into(),
            track_id: "focal".into(),
            trajectories: vec![
                (1..=30).map(|k| [k as f64, -1.0]).collect(),
                (1..=30).map(|k| [k as f64 * 25.0 / 30.0, 1.0]).collect(),
            ],
            probabilities: vec![0.7, 0.3],
        }
    }

    #[test]
    fn min_fde_hand_computed() {
        let s = straight_scenario();
        let plot = ScenePlot::new(&s);
        let gt = plot.future();
        assert_eq!(gt.len(), 30);
        assert_eq!(gt[29], [30.0, 0.0]);
        let p = two_predictions();
        assert_eq!(min_fde(&p, &gt), Some(1.0));
        let far = Prediction {
            trajectories: vec![p.trajectories[1].clone()],
            probabilities: vec![1.0],
            ..p.clone()
        };
        // Endpoint (25, 1) vs (30, 0): sqrt(26).
        assert!((min_fde(&far, &gt).unwrap() - 26f64.sqrt()).abs() < 1e-12);
        // Length mismatch and missing truth: no number rather than a wrong one.
        let short = Prediction {
            trajectories: vec![vec![[0.0, 0.0]; 10]],
            probabilities: vec![1.0],
            ..p.clone()
        };
        assert_eq!(min_fde(&short, &gt), None);
        assert_eq!(min_fde(&p, &[]), None);
    }

    #[test]
    fn title_has_id_and_min_fde() {
        let s = straight_scenario();
        let p = two_predictions();
        let plot = ScenePlot::new(&s).predictions(&p).unwrap();
        assert_eq!(plot.title(), "scenario straight-0001   minFDE 1.00 m");
        assert!(
            plot.clone()
                .min_fde(1.234)
                .title()
                .ends_with("minFDE 1.23 m")
        );
        assert!(ScenePlot::new(&s).title().ends_with("minFDE n/a"));
    }

    #[test]
    fn bad_predictions_are_rejected() {
        let s = straight_scenario();
        let mut p = two_predictions();
        p.probabilities.pop();
        assert!(ScenePlot::new(&s).predictions(&p).is_err());
        let mut p = two_predictions();
        p.trajectories[0][3] = [f64::NAN, 0.0];
        let e = ScenePlot::new(&s).predictions(&p).unwrap_err().to_string();
        assert!(
            e.contains("straight-0001") && e.contains("non-finite"),
            "{e}"
        );
        let mut p = two_predictions();
        p.probabilities[0] = -0.1;
        assert!(ScenePlot::new(&s).predictions(&p).is_err());
        let mut p = two_predictions();
        p.trajectories[1].clear();
        assert!(ScenePlot::new(&s).predictions(&p).is_err());
    }

    #[test]
    fn frame_has_equal_aspect_and_covers_points() {
        let pts = [[0.0, 0.0], [100.0, 10.0]];
        let r = frame(&pts, 5.0, 20.0, (800, 400)).unwrap();
        // 110 m wide needs 55 m tall at 2:1.
        assert!(((r.x1 - r.x0) - 110.0).abs() < 1e-9);
        assert!(((r.y1 - r.y0) - 55.0).abs() < 1e-9);
        assert!((r.x1 - r.x0) / 800.0 - (r.y1 - r.y0) / 400.0 < 1e-12);
        assert!(pts.iter().all(|p| r.contains(*p)));
        // A single point still gets the minimum extent, centred on it.
        let r = frame(&[[5.0, 5.0]], 0.0, 40.0, (500, 500)).unwrap();
        assert_eq!(
            r,
            Rect {
                x0: -15.0,
                x1: 25.0,
                y0: -15.0,
                y1: 25.0
            }
        );
        assert!(frame(&[], 1.0, 1.0, (10, 10)).is_none());
    }

    /// Pixel of `img` (RGB, width `w`) at column `x`, row `y`.
    fn pixel(img: &[u8], w: u32, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y as usize * w as usize + x as usize);
        [img[i], img[i + 1], img[i + 2]]
    }

    #[test]
    fn rendered_scene_shows_every_layer() {
        let s = straight_scenario();
        let p = two_predictions();
        let cfg = SceneConfig {
            width: 600,
            height: 500,
            ..SceneConfig::default()
        };
        let plot = ScenePlot::new(&s)
            .predictions(&p)
            .unwrap()
            .proposals(vec![vec![[-10.0, -1.0], [60.0, -1.0]]])
            .config(cfg);
        let img = render_rgb(&plot).unwrap();
        assert_eq!(img.len(), 600 * 500 * 3);
        let count = |f: &dyn Fn([u8; 3]) -> bool| {
            let mut n = 0;
            for y in 0..500 {
                for x in 0..600 {
                    if f(pixel(&img, 600, x, y)) {
                        n += 1;
                    }
                }
            }
            n
        };
        // Blue focal history, green truth, orange predictions, purple proposals: each layer
        // leaves pixels of its own hue (blended colours are allowed a tolerance).
        let near = |c: RGBColor, tol: i32| {
            move |p: [u8; 3]| {
                (p[0] as i32 - c.0 as i32).abs() <= tol
                    && (p[1] as i32 - c.1 as i32).abs() <= tol
                    && (p[2] as i32 - c.2 as i32).abs() <= tol
            }
        };
        assert!(count(&near(FOCAL, 10)) > 200, "focal history missing");
        assert!(count(&near(TRUTH, 10)) > 200, "ground truth missing");
        assert!(count(&near(PREDICTION, 10)) > 100, "predictions missing");
        assert!(count(&near(PROPOSAL, 40)) > 20, "proposals missing");
        assert!(count(&near(CENTERLINE, 5)) > 200, "lanes missing");
        // Something is drawn: many distinct colours, most pixels still white.
        let mut colours = std::collections::HashSet::new();
        for px in img.chunks(3) {
            colours.insert([px[0], px[1], px[2]]);
        }
        assert!(colours.len() > 30, "only {} colours", colours.len());
        let white = count(&|p| p == [255, 255, 255]);
        assert!(white > 600 * 500 / 2, "image mostly not white: {white}");
        // Nothing bleeds into the image's outer margin (lanes are clipped to the view).
        for y in 0..500 {
            for x in 0..4 {
                assert_eq!(
                    pixel(&img, 600, x, y),
                    [255, 255, 255],
                    "left edge at {x},{y}"
                );
            }
        }
    }

    #[test]
    fn focal_without_states_is_an_error() {
        let mut s = straight_scenario();
        s.tracks[1].states.clear();
        let e = render_rgb(&ScenePlot::new(&s)).err().unwrap().to_string();
        assert!(e.contains("no position to frame"), "{e}");
        // Without history but with a future, the scene is still framed and drawn.
        let mut s = straight_scenario();
        s.tracks[1].states.retain(|st| st.timestep >= 20);
        assert!(render_rgb(&ScenePlot::new(&s)).is_ok());
    }

    /// Writes the test scene to a file for a visual check (`cargo test -p jalmtp-plot --
    /// --ignored`), into $JALMTP_PLOT_OUT or the temp dir.
    #[test]
    #[ignore = "writes images for a visual check"]
    fn write_example_images() {
        let dir = std::env::var_os("JALMTP_PLOT_OUT")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(std::env::temp_dir);
        let s = straight_scenario();
        let p = two_predictions();
        let plot = ScenePlot::new(&s).predictions(&p).unwrap().proposals(vec![
            vec![[-10.0, -1.0], [60.0, -1.0]],
            vec![[-10.0, 3.5], [60.0, 3.5]],
        ]);
        crate::save(&plot, &dir.join("scene.png"), crate::ImageFormat::Png).unwrap();
        crate::save(&plot, &dir.join("scene.svg"), crate::ImageFormat::Svg).unwrap();
        let series = [
            crate::HorizonSeries {
                name: "constant velocity".into(),
                horizons_s: vec![1.0, 2.0, 3.0],
                min_ade: vec![0.5, 1.3, 2.4],
                min_fde: vec![1.0, 2.9, 5.6],
            },
            crate::HorizonSeries {
                name: "jal-mtp".into(),
                horizons_s: vec![1.0, 2.0, 3.0],
                min_ade: vec![0.3, 0.6, 0.9],
                min_fde: vec![0.5, 1.1, 1.7],
            },
        ];
        let h = crate::HorizonPlot::new(&series).unwrap();
        crate::save(&h, &dir.join("horizon.png"), crate::ImageFormat::Png).unwrap();
        let log = crate::TrainingLog::from_reader(
            "epoch,train_loss,val_min_ade6,val_min_fde6,val_mr6\n1,3,1.5,3.1,0.5\n2,2.2,1.2,2.5,0.4\n\
             3,1.8,,2.2,0.3\n4,1.6,1.0,2.0,0.25\n"
                .as_bytes(),
            std::path::Path::new("metrics.csv"),
        )
        .unwrap();
        let c = crate::CurvesPlot::new(&log, "training run demo");
        crate::save(&c, &dir.join("curves.png"), crate::ImageFormat::Png).unwrap();
    }
}
