//! One curve against another, per dimension: the demonstration against the learned
//! reproduction (paper Fig. 5, 6), a plan against the recorded movement, the commanded joints
//! against the measured ones. The area between the two is shaded: that is the error, where it
//! happens, in the data's own units.

use super::figure::{Band, Colour, Figure, Key, LegendEntry, Line, Panel, Stroke, VLine};
use super::PlotError;

/// One dimension: both curves on the same times.
#[derive(Debug, Clone, PartialEq)]
pub struct Dimension {
    pub name: String,
    /// Unit of the values, for the axis title ("deg", "m").
    pub unit: String,
    /// Appended to the panel title (a figure of merit such as the NDE).
    pub note: Option<String>,
    pub t: Vec<f64>,
    pub reference: Vec<f64>,
    pub other: Vec<f64>,
    /// The smallest span of values the panel shows, in `unit` ([`Panel::min_y_span`]); the
    /// error band is not drawn where the two curves are closer than a thousandth of it.
    pub min_span: f64,
}

/// What to draw and how to name it.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub title: String,
    pub subtitle: Option<String>,
    /// Legend labels: "demonstration", "learned".
    pub reference_label: String,
    pub other_label: String,
    /// Legend label of the shaded error; `None` draws no band.
    pub band_label: Option<String>,
    pub x_label: String,
    pub dims: Vec<Dimension>,
    /// Times at which subtasks meet, drawn as dashed vertical lines.
    pub boundaries: Vec<f64>,
    /// What happened when, drawn as vertical lines in each mark's colour (a live execution's
    /// pauses and goal changes).
    pub events: Vec<(f64, EventMark)>,
}

/// An event of a movement worth seeing against its curves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventMark {
    /// The movement came to rest, held by the patient.
    Paused,
    /// It started again.
    Resumed,
    /// A moved object changed the goal.
    GoalChanged,
    /// It stopped before its end.
    Stopped,
}

impl EventMark {
    const ALL: [EventMark; 4] = [
        EventMark::Paused,
        EventMark::Resumed,
        EventMark::GoalChanged,
        EventMark::Stopped,
    ];

    /// How the mark is drawn, in the panels and the legend.
    pub fn stroke(self) -> Stroke {
        match self {
            EventMark::Paused => Stroke::solid(Colour::VERMILLION, 2),
            EventMark::Resumed => Stroke::solid(Colour::GREEN, 2),
            EventMark::GoalChanged => Stroke::dashed(Colour::PURPLE, 2),
            EventMark::Stopped => Stroke::solid(Colour::BLACK, 2),
        }
    }

    /// The legend's words.
    pub fn label(self) -> &'static str {
        match self {
            EventMark::Paused => "paused (held by the patient)",
            EventMark::Resumed => "resumed",
            EventMark::GoalChanged => "goal changed (object moved)",
            EventMark::Stopped => "stopped",
        }
    }
}

/// The reference is drawn black, the other curve blue over it, the error band orange.
pub const REFERENCE: Colour = Colour::BLACK;
pub const OTHER: Colour = Colour::BLUE;
pub const BAND: Colour = Colour::ORANGE;
const BAND_OPACITY: f64 = 0.45;

impl Comparison {
    pub fn figure(&self) -> Result<Figure, PlotError> {
        if self.dims.is_empty() {
            return Err(PlotError::Empty("no dimensions".into()));
        }
        let mut panels = Vec::with_capacity(self.dims.len());
        for d in &self.dims {
            let n = d.t.len();
            if n < 2 || d.reference.len() != n || d.other.len() != n {
                return Err(PlotError::Empty(format!(
                    "{}: {} times, {} and {} values",
                    d.name,
                    n,
                    d.reference.len(),
                    d.other.len()
                )));
            }
            let mut bands = Vec::new();
            if self.band_label.is_some() {
                // Gaps under this are rounding noise, not an error to shade.
                let noise = 1e-3 * d.min_span;
                let (lo, hi) = d
                    .reference
                    .iter()
                    .zip(&d.other)
                    .map(|(a, b)| {
                        if (a - b).abs() <= noise {
                            (*a, *a)
                        } else {
                            (a.min(*b), a.max(*b))
                        }
                    })
                    .unzip();
                bands.push(Band {
                    x: d.t.clone(),
                    lo,
                    hi,
                    colour: BAND,
                    opacity: BAND_OPACITY,
                });
            }
            panels.push(Panel {
                title: match &d.note {
                    Some(n) => format!("{}: {n}", d.name),
                    None => d.name.clone(),
                },
                x_label: self.x_label.clone(),
                y_label: format!("{} ({})", d.name, d.unit),
                bands,
                lines: vec![
                    Line {
                        x: d.t.clone(),
                        y: d.reference.clone(),
                        stroke: Stroke::solid(REFERENCE, 3),
                    },
                    Line {
                        x: d.t.clone(),
                        y: d.other.clone(),
                        stroke: Stroke::solid(OTHER, 2),
                    },
                ],
                vlines: VLine::boundaries(&self.boundaries)
                    .into_iter()
                    .chain(self.events.iter().map(|&(x, mark)| VLine {
                        x,
                        stroke: mark.stroke(),
                    }))
                    .collect(),
                min_y_span: d.min_span,
                ..Panel::default()
            });
        }
        let mut legend = vec![
            LegendEntry {
                label: self.reference_label.clone(),
                key: Key::Line(Stroke::solid(REFERENCE, 3)),
            },
            LegendEntry {
                label: self.other_label.clone(),
                key: Key::Line(Stroke::solid(OTHER, 2)),
            },
        ];
        if let Some(b) = &self.band_label {
            legend.push(LegendEntry {
                label: b.clone(),
                key: Key::Fill(BAND, BAND_OPACITY),
            });
        }
        if !self.boundaries.is_empty() {
            legend.push(LegendEntry {
                label: "subtask boundary".into(),
                key: Key::Line(VLine::BOUNDARY),
            });
        }
        for mark in EventMark::ALL {
            if self.events.iter().any(|(_, m)| *m == mark) {
                legend.push(LegendEntry {
                    label: mark.label().into(),
                    key: Key::Line(mark.stroke()),
                });
            }
        }
        Ok(Figure {
            title: self.title.clone(),
            subtitle: self.subtitle.clone(),
            legend,
            columns: if self.dims.len() == 1 { 1 } else { 2 },
            panel_height: 240,
            panels,
        })
    }

    pub fn render(&self) -> Result<String, PlotError> {
        self.figure()?.render()
    }
}
