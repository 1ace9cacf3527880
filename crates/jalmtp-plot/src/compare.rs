//! The paper's qualitative figure: for each scene, LaneGCN's six forecasts, JAL-MTP's N x K
//! candidates ("Ours_all": one trajectory per lane and mode, faint, the reachable lanes
//! dotted) and JAL-MTP's final six, side by side in one row, the three panels framed alike.

use jalmtp_data::Scenario;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Figure;
use crate::error::{PlotError, Result};
use jalmtp_eval::Prediction;

use crate::scene::{Panel, SceneConfig, ScenePlot, check_drawable, min_fde};

/// One scene of the comparison.
#[derive(Debug, Clone)]
pub struct CompareRow<'a> {
    /// What kind of scene it is (e.g. "turn"), for the titles.
    pub kind: String,
    /// The scenario.
    pub scenario: &'a Scenario,
    /// LaneGCN's forecasts.
    pub lanegcn: &'a Prediction,
    /// JAL-MTP's N x K candidates.
    pub candidates: &'a Prediction,
    /// JAL-MTP's final forecasts.
    pub ours: &'a Prediction,
    /// JAL-MTP's lane proposals (the reachable lanes), map frame.
    pub proposals: Vec<Vec<[f64; 2]>>,
}

/// The comparison figure: one row per scene, three panels per row.
#[derive(Debug, Clone)]
pub struct ComparePlot<'a> {
    rows: Vec<CompareRow<'a>>,
    panel: (u32, u32),
}

impl<'a> ComparePlot<'a> {
    /// The figure of `rows`, each panel `panel_size` pixels (width, height). Errors without a
    /// row or when a prediction set fails [`check_drawable`].
    pub fn new(rows: Vec<CompareRow<'a>>, panel_size: (u32, u32)) -> Result<Self> {
        if rows.is_empty() {
            return Err(PlotError::invalid("a comparison needs at least one scene"));
        }
        for r in &rows {
            for (what, p) in [
                ("LaneGCN", r.lanegcn),
                ("candidates", r.candidates),
                ("final", r.ours),
            ] {
                check_drawable(p).map_err(|e| {
                    PlotError::invalid(format!("scenario {} ({what}): {e}", r.scenario.id))
                })?;
            }
        }
        Ok(ComparePlot {
            rows,
            panel: panel_size,
        })
    }

    /// The three panels of row `r`, sharing the view of everything any of them shows; the
    /// legends on the first row only (`legend`).
    fn panels(&self, r: &CompareRow<'a>, legend: bool) -> [ScenePlot<'a>; 3] {
        let config = SceneConfig {
            width: self.panel.0,
            height: self.panel.1,
            ..SceneConfig::default()
        };
        let truth: Vec<[f64; 2]> = r
            .scenario
            .focal()
            .states
            .iter()
            .filter(|s| s.timestep >= r.scenario.num_observed)
            .map(|s| s.position)
            .collect();
        let fde = |p: &Prediction| match min_fde(p, &truth) {
            Some(v) => format!("minFDE {v:.2} m"),
            None => "minFDE n/a".to_string(),
        };
        let scene = |p: &'a Prediction| {
            ScenePlot::new(r.scenario)
                .config(config.clone())
                .predictions_unchecked(p)
        };
        let mut view: Vec<[f64; 2]> = Vec::new();
        for p in [r.lanegcn, r.candidates, r.ours] {
            view.extend(scene(p).focus_points());
        }
        let n = r.candidates.trajectories.len();
        let base = Panel {
            view_points: Some(view),
            title_px: Some(14),
            no_legend: !legend,
            ..Panel::default()
        };
        [
            scene(r.lanegcn).panel(Panel {
                title: Some(format!("{}: LaneGCN, {}", r.kind, fde(r.lanegcn))),
                ..base.clone()
            }),
            scene(r.candidates)
                .proposals(r.proposals.clone())
                .panel(Panel {
                    title: Some(format!("{}: Ours_all, {n} candidates", r.scenario.id)),
                    faint: true,
                    dotted: true,
                    ..base.clone()
                }),
            scene(r.ours).panel(Panel {
                title: Some(format!("{}: Ours, {}", r.kind, fde(r.ours))),
                ..base
            }),
        ]
    }
}

impl Figure for ComparePlot<'_> {
    fn size(&self) -> (u32, u32) {
        (
            self.panel.0.saturating_mul(3),
            self.panel.1.saturating_mul(self.rows.len() as u32),
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let cells = root.split_evenly((self.rows.len(), 3));
        for (i, r) in self.rows.iter().enumerate() {
            for (j, p) in self.panels(r, i == 0).iter().enumerate() {
                p.draw(&cells[i * 3 + j])?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render_rgb;
    use crate::scene::tests::straight_scenario;

    fn set(n: usize, dy: f64) -> Prediction {
        Prediction {
            scenario_id: "straight-0001".into(),
            track_id: "focal".into(),
            trajectories: (0..n)
                .map(|k| {
                    (1..=30)
                        .map(|t| [t as f64, dy * k as f64 * t as f64 / 30.0])
                        .collect()
                })
                .collect(),
            probabilities: vec![1.0 / n as f64; n],
        }
    }

    #[test]
    fn three_panels_per_scene_and_bad_sets_refused() {
        let s = straight_scenario();
        let (lane, all, six) = (set(6, 1.0), set(36, 0.3), set(6, 0.5));
        let row = CompareRow {
            kind: "turn".into(),
            scenario: &s,
            lanegcn: &lane,
            candidates: &all,
            ours: &six,
            proposals: vec![vec![[0.0, 0.0], [40.0, 0.0]]],
        };
        let plot = ComparePlot::new(vec![row.clone(), row.clone()], (300, 260)).unwrap();
        assert_eq!(plot.size(), (900, 520));
        let px = render_rgb(&plot).unwrap();
        // Every panel has the prediction colour somewhere, faint or not (orange: red above
        // green above blue; no other element of a scene is).
        for cell in 0..6 {
            let (cx, cy) = ((cell % 3) * 300, (cell / 3) * 260);
            let orange = (cy..cy + 260).any(|y| {
                (cx..cx + 300).any(|x| {
                    let i = (y * 900 + x) * 3;
                    let (r, g, b) = (px[i] as i32, px[i + 1] as i32, px[i + 2] as i32);
                    r > g + 30 && g > b + 10
                })
            });
            assert!(orange, "panel {cell} draws no forecast");
        }
        let bad = Prediction {
            trajectories: vec![vec![[f64::NAN, 0.0]]],
            probabilities: vec![1.0],
            ..six.clone()
        };
        let e = ComparePlot::new(vec![CompareRow { ours: &bad, ..row }], (300, 260))
            .unwrap_err()
            .to_string();
        assert!(e.contains("final") && e.contains("non-finite"), "{e}");
        assert!(ComparePlot::new(vec![], (300, 260)).is_err());
    }
}
