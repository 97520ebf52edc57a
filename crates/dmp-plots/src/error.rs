//! The reproduction error over normalised time, every dimension in one chart, in percent of
//! the normaliser the NDE uses (paper eq. 13), with the search's threshold: where along the
//! movement the primitive departs from the demonstration, and by how much against the target.

use super::figure::{Colour, Figure, Key, LegendEntry, Line, Panel, Stroke, VLine};
use super::PlotError;

/// One dimension's error: `percent[k]` at normalised time `s[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorCurve {
    pub name: String,
    pub s: Vec<f64>,
    pub percent: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ErrorOverTime {
    pub title: String,
    pub subtitle: Option<String>,
    pub curves: Vec<ErrorCurve>,
    /// The NDE threshold of the kernel-count search, percent.
    pub threshold_percent: Option<f64>,
    /// Normalised times at which subtasks meet.
    pub boundaries: Vec<f64>,
}

impl ErrorOverTime {
    pub fn figure(&self) -> Result<Figure, PlotError> {
        if self.curves.is_empty() {
            return Err(PlotError::Empty("no error curves".into()));
        }
        // Each curve's line and its legend entry, in one stroke.
        let (mut lines, mut legend): (Vec<Line>, Vec<LegendEntry>) = self
            .curves
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let stroke = Stroke::solid(Colour::nth(i), 2);
                let line = Line {
                    x: c.s.clone(),
                    y: c.percent.clone(),
                    stroke,
                };
                let entry = LegendEntry {
                    label: c.name.clone(),
                    key: Key::Line(stroke),
                };
                (line, entry)
            })
            .unzip();
        let peak = self
            .curves
            .iter()
            .flat_map(|c| c.percent.iter().copied())
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max);
        if let Some(th) = self.threshold_percent {
            // Drawn only when the errors come near it: a line at 5 % would flatten errors
            // of 0.1 % into the axis.
            if peak >= 0.2 * th {
                lines.push(Line {
                    x: vec![0.0, 1.0],
                    y: vec![th, th],
                    stroke: Stroke::dashed(Colour::VERMILLION, 3),
                });
                legend.push(LegendEntry {
                    label: format!("threshold {th} %"),
                    key: Key::Line(Stroke::dashed(Colour::VERMILLION, 3)),
                });
            }
        }
        let top = if peak > 0.0 { peak * 1.08 } else { 1.0 };
        let top = match self.threshold_percent {
            Some(th) if peak >= 0.2 * th => top.max(th * 1.08),
            _ => top,
        };
        Ok(Figure {
            title: self.title.clone(),
            subtitle: self.subtitle.clone(),
            legend,
            panels: vec![Panel {
                title: "error |demonstration - learned| / normaliser".into(),
                x_label: "normalised time s (1)".into(),
                y_label: "error (%)".into(),
                lines,
                vlines: VLine::boundaries(&self.boundaries),
                x_range: Some((0.0, 1.0)),
                y_range: Some((0.0, top)),
                ..Panel::default()
            }],
            columns: 1,
            panel_height: 400,
        })
    }

    pub fn render(&self) -> Result<String, PlotError> {
        self.figure()?.render()
    }
}
