//! Where the kernels are (paper Fig. 2): every Gaussian of one dimension's forcing term over
//! normalised time, its centre marked, the demonstration's critical points as dashed lines and
//! marks on the demonstration (scaled to the panel). Two layouts with the same kernel count side
//! by side show what concentrating kernels at the critical points changes.

use super::figure::{Colour, Figure, Key, LegendEntry, Line, Marker, Panel, Shape, Stroke, VLine};
use super::PlotError;

/// One layout of `centres.len()` kernels.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// "equal", "optimized"...
    pub name: String,
    /// The layout the stored primitive uses (the other one is computed for comparison).
    pub in_use: bool,
    pub centres: Vec<f64>,
    pub widths: Vec<f64>,
}

/// A critical point of the demonstration at normalised time `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Critical {
    pub s: f64,
    /// "minimum", "maximum", "inflection".
    pub kind: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct KernelLayouts {
    pub title: String,
    pub subtitle: Option<String>,
    pub layouts: Vec<Layout>,
    pub critical: Vec<Critical>,
    /// The demonstration of this dimension over normalised time (any units: it is scaled).
    pub demo_s: Vec<f64>,
    pub demo_y: Vec<f64>,
}

pub const KERNEL: Colour = Colour::BLUE;
pub const CRITICAL: Colour = Colour::VERMILLION;
const GRID: usize = 400;
/// Parts of a Gaussian below this are not drawn (they would only thicken the axis).
const CUT: f64 = 1e-3;

fn gaussian(s: f64, c: f64, w: f64) -> f64 {
    let d = (s - c) / w;
    (-0.5 * d * d).exp()
}

impl KernelLayouts {
    fn scaled_demo(&self) -> (Vec<f64>, Vec<f64>) {
        let lo = self.demo_y.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self
            .demo_y
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let span = if hi - lo > 0.0 { hi - lo } else { 1.0 };
        (
            self.demo_s.clone(),
            self.demo_y.iter().map(|y| (y - lo) / span).collect(),
        )
    }

    fn at(s: &[f64], y: &[f64], x: f64) -> f64 {
        let k = s.partition_point(|&v| v < x).min(s.len().saturating_sub(1));
        y.get(k).copied().unwrap_or(0.0)
    }

    pub fn figure(&self) -> Result<Figure, PlotError> {
        if self.layouts.is_empty() {
            return Err(PlotError::Empty("no layout".into()));
        }
        let (ds, dy) = self.scaled_demo();
        let grid: Vec<f64> = (0..=GRID).map(|k| k as f64 / GRID as f64).collect();
        let mut panels = Vec::new();
        for layout in &self.layouts {
            if layout.centres.len() != layout.widths.len() || layout.centres.is_empty() {
                return Err(PlotError::Empty(format!(
                    "layout {} has no kernels",
                    layout.name
                )));
            }
            let mut lines = Vec::new();
            if !ds.is_empty() {
                lines.push(Line {
                    x: ds.clone(),
                    y: dy.clone(),
                    stroke: Stroke::solid(Colour::GREY, 2),
                });
            }
            for (&c, &w) in layout.centres.iter().zip(&layout.widths) {
                let (x, y): (Vec<f64>, Vec<f64>) = grid
                    .iter()
                    .map(|&s| (s, gaussian(s, c, w)))
                    .filter(|&(_, g)| g >= CUT)
                    .unzip();
                if x.len() >= 2 {
                    lines.push(Line {
                        x,
                        y,
                        stroke: Stroke::solid(KERNEL, 1),
                    });
                }
            }
            let mut markers = vec![Marker {
                x: layout.centres.clone(),
                y: vec![1.0; layout.centres.len()],
                colour: KERNEL,
                shape: Shape::Triangle,
                size: 4,
            }];
            if !ds.is_empty() && !self.critical.is_empty() {
                markers.push(Marker {
                    x: self.critical.iter().map(|c| c.s).collect(),
                    y: self
                        .critical
                        .iter()
                        .map(|c| Self::at(&ds, &dy, c.s))
                        .collect(),
                    colour: CRITICAL,
                    shape: Shape::Circle,
                    size: 5,
                });
            }
            panels.push(Panel {
                title: format!(
                    "{}{}: {} kernels",
                    layout.name,
                    if layout.in_use { " (in use)" } else { "" },
                    layout.centres.len()
                ),
                x_label: "normalised time s (1)".into(),
                y_label: "kernel activation (1)".into(),
                lines,
                vlines: self
                    .critical
                    .iter()
                    .map(|c| VLine {
                        x: c.s,
                        stroke: Stroke::dashed(CRITICAL, 1),
                    })
                    .collect(),
                markers,
                x_range: Some((0.0, 1.0)),
                y_range: Some((0.0, 1.08)),
                ..Panel::default()
            });
        }
        let mut legend = vec![
            LegendEntry {
                label: "kernel (Gaussian, centre and width)".into(),
                key: Key::Line(Stroke::solid(KERNEL, 1)),
            },
            LegendEntry {
                label: "kernel centre".into(),
                key: Key::Marker(KERNEL, Shape::Triangle),
            },
        ];
        if !ds.is_empty() {
            legend.push(LegendEntry {
                label: "demonstration (scaled to 0-1)".into(),
                key: Key::Line(Stroke::solid(Colour::GREY, 2)),
            });
        }
        if !self.critical.is_empty() {
            legend.push(LegendEntry {
                label: format!("critical point ({})", self.critical.len()),
                key: Key::Marker(CRITICAL, Shape::Circle),
            });
        }
        Ok(Figure {
            title: self.title.clone(),
            subtitle: self.subtitle.clone(),
            legend,
            columns: self.layouts.len().min(2),
            panel_height: 380,
            panels,
        })
    }

    pub fn render(&self) -> Result<String, PlotError> {
        self.figure()?.render()
    }
}
