//! Generalisation (paper Fig. 7, 8): the recorded movement and the plans the same primitive
//! makes for other goals, in one or more views (a top and a side view of the hand's path, or
//! one joint over time), each goal marked where its plan should end.

use super::figure::{Colour, Figure, Key, LegendEntry, Line, Marker, Panel, Shape, Stroke};
use super::PlotError;

/// A curve of one view.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

/// One view: the recorded path, the planned ones, and the goals they were asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub recorded: Path,
    pub plans: Vec<Path>,
    pub goals: Path,
    /// Keep one unit the same length on both axes (paths in space), not for time plots.
    pub equal_aspect: bool,
    /// The smallest span of values the y axis shows ([`super::figure::Panel::min_y_span`]).
    pub min_y_span: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Fan {
    pub title: String,
    pub subtitle: Option<String>,
    /// Legend label of the goal marks ("object position", "goal asked for").
    pub goal_label: String,
    pub views: Vec<View>,
}

pub const RECORDED: Colour = Colour::BLACK;
pub const PLANNED: Colour = Colour::BLUE;
pub const GOAL: Colour = Colour::VERMILLION;

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        })
}

impl View {
    fn all(&self, pick: impl Fn(&Path) -> &Vec<f64>) -> Vec<f64> {
        std::iter::once(&self.recorded)
            .chain(&self.plans)
            .chain(std::iter::once(&self.goals))
            .flat_map(|p| pick(p).iter().copied())
            .collect()
    }

    /// Ranges with equal units per pixel on both axes for a panel of about `w` by `h` plot px.
    fn ranges(&self, w: f64, h: f64) -> Option<((f64, f64), (f64, f64))> {
        if !self.equal_aspect {
            return None;
        }
        let (x0, x1) = span(self.all(|p| &p.x).into_iter());
        let (y0, y1) = span(self.all(|p| &p.y).into_iter());
        if !(x1 > x0 || y1 > y0) {
            return None;
        }
        let per_px = ((x1 - x0) / w).max((y1 - y0) / h) * 1.1;
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        Some((
            (cx - per_px * w / 2.0, cx + per_px * w / 2.0),
            (cy - per_px * h / 2.0, cy + per_px * h / 2.0),
        ))
    }
}

impl Fan {
    pub fn figure(&self) -> Result<Figure, PlotError> {
        if self.views.is_empty() {
            return Err(PlotError::Empty("no view".into()));
        }
        let columns = self.views.len().min(2);
        let panel_height = if self.views.len() > 2 { 230 } else { 380 };
        // The plot area of one panel, without its axis label areas and caption.
        let (w, h) = (800.0 / columns as f64 - 90.0, panel_height as f64 - 80.0);
        let plans = self.views[0].plans.len();
        let plan_width = if plans == 1 { 2 } else { 1 };
        let panels = self
            .views
            .iter()
            .map(|v| {
                let planned = v.plans.iter().map(|p| Line {
                    x: p.x.clone(),
                    y: p.y.clone(),
                    stroke: Stroke::solid(PLANNED, plan_width),
                });
                let recorded = Line {
                    x: v.recorded.x.clone(),
                    y: v.recorded.y.clone(),
                    stroke: Stroke::solid(RECORDED, 3),
                };
                // One plan is drawn over the recording, a fan under it.
                let lines: Vec<Line> = if plans == 1 {
                    std::iter::once(recorded).chain(planned).collect()
                } else {
                    planned.chain(std::iter::once(recorded)).collect()
                };
                let ranges = v.ranges(w, h);
                Panel {
                    title: v.title.clone(),
                    x_label: v.x_label.clone(),
                    y_label: v.y_label.clone(),
                    lines,
                    markers: vec![Marker {
                        x: v.goals.x.clone(),
                        y: v.goals.y.clone(),
                        colour: GOAL,
                        shape: Shape::Cross,
                        size: 5,
                    }],
                    x_range: ranges.map(|r| r.0),
                    y_range: ranges.map(|r| r.1),
                    min_y_span: v.min_y_span,
                    ..Panel::default()
                }
            })
            .collect();
        Ok(Figure {
            title: self.title.clone(),
            subtitle: self.subtitle.clone(),
            legend: vec![
                LegendEntry {
                    label: "recorded".into(),
                    key: Key::Line(Stroke::solid(RECORDED, 3)),
                },
                LegendEntry {
                    label: format!("planned ({plans})"),
                    key: Key::Line(Stroke::solid(PLANNED, plan_width)),
                },
                LegendEntry {
                    label: self.goal_label.clone(),
                    key: Key::Marker(GOAL, Shape::Cross),
                },
            ],
            panels,
            columns,
            panel_height,
        })
    }

    pub fn render(&self) -> Result<String, PlotError> {
        self.figure()?.render()
    }
}
