//! The one renderer: a titled figure of panels in a grid, sharing one legend strip under the
//! title (a legend per small panel would cover its curves), every panel a Cartesian chart with
//! axis titles and units. Concept modules ([`super::comparison`], [`super::kernels`]...) only
//! fill these plain structures.

use super::{decimate, PlotError, MAX_POINTS, WIDTH};
use plotters::coord::Shift;
use plotters::prelude::*;

/// An sRGB colour. The palette is Okabe and Ito's, distinguishable with the common colour
/// vision deficiencies, and dark enough against white for thin lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Colour(pub u8, pub u8, pub u8);

impl Colour {
    pub const BLACK: Colour = Colour(0, 0, 0);
    pub const BLUE: Colour = Colour(0, 114, 178);
    pub const VERMILLION: Colour = Colour(213, 94, 0);
    pub const ORANGE: Colour = Colour(230, 159, 0);
    pub const GREEN: Colour = Colour(0, 158, 115);
    pub const SKY: Colour = Colour(86, 180, 233);
    pub const PURPLE: Colour = Colour(204, 121, 167);
    pub const GREY: Colour = Colour(120, 120, 120);
    /// Colours for series that differ only by index (dimensions, goals).
    pub const PALETTE: [Colour; 7] = [
        Colour::BLUE,
        Colour::VERMILLION,
        Colour::GREEN,
        Colour::PURPLE,
        Colour::ORANGE,
        Colour::SKY,
        Colour::BLACK,
    ];

    pub fn nth(i: usize) -> Colour {
        Colour::PALETTE[i % Colour::PALETTE.len()]
    }

    /// As the SVG backend writes it (`#0072B2`), for tests that pick series by colour.
    pub fn hex(self) -> String {
        format!("#{:02X}{:02X}{:02X}", self.0, self.1, self.2)
    }

    fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stroke {
    pub colour: Colour,
    pub width: u32,
    pub dashed: bool,
}

impl Stroke {
    pub const fn solid(colour: Colour, width: u32) -> Stroke {
        Stroke {
            colour,
            width,
            dashed: false,
        }
    }

    pub const fn dashed(colour: Colour, width: u32) -> Stroke {
        Stroke {
            colour,
            width,
            dashed: true,
        }
    }

    fn style(self) -> ShapeStyle {
        ShapeStyle {
            color: self.colour.rgb().to_rgba(),
            filled: false,
            stroke_width: self.width,
        }
    }
}

/// A curve through `(x[k], y[k])`.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub stroke: Stroke,
}

/// The area between `lo` and `hi` over `x`.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub x: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub colour: Colour,
    pub opacity: f64,
}

/// A vertical line across the panel (a subtask boundary, a critical point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VLine {
    pub x: f64,
    pub stroke: Stroke,
}

impl VLine {
    /// How a subtask boundary is drawn, in the panels and in the legend.
    pub const BOUNDARY: Stroke = Stroke::dashed(Colour::GREY, 1);

    /// The lines at the times (or normalised times) `xs` where subtasks meet.
    pub fn boundaries(xs: &[f64]) -> Vec<VLine> {
        xs.iter()
            .map(|&x| VLine {
                x,
                stroke: Self::BOUNDARY,
            })
            .collect()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Circle,
    Triangle,
    Cross,
}

/// Points drawn as markers.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub colour: Colour,
    pub shape: Shape,
    pub size: u32,
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    /// Axis titles, with units: "time (s)".
    pub x_label: String,
    pub y_label: String,
    pub bands: Vec<Band>,
    pub lines: Vec<Line>,
    pub vlines: Vec<VLine>,
    pub markers: Vec<Marker>,
    /// Fixed ranges; `None` fits the data.
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// The smallest span of values a fitted y axis shows (0: none). Data that barely vary (a
    /// joint held still) are drawn as the flat line they are, not magnified until their
    /// rounding noise fills the panel and neighbouring ticks print the same label.
    pub min_y_span: f64,
}

/// What a legend entry shows beside its label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Key {
    Line(Stroke),
    Fill(Colour, f64),
    Marker(Colour, Shape),
}

#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    pub label: String,
    pub key: Key,
}

/// A titled grid of panels with one legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    /// One line under the title (what was plotted, figures of merit).
    pub subtitle: Option<String>,
    pub legend: Vec<LegendEntry>,
    pub panels: Vec<Panel>,
    pub columns: usize,
    /// Height of one panel, px.
    pub panel_height: u32,
}

const FONT: &str = "sans-serif";
/// Sizes as plotters takes them; its SVG backend writes `size / 1.24` px.
const TITLE_SIZE: f64 = 24.0;
const TEXT_SIZE: f64 = 17.0;
const LEGEND_ROW: i32 = 22;

fn drawing(e: impl std::fmt::Display) -> PlotError {
    PlotError::Drawing(e.to_string())
}

/// Rough width of a label in px (the SVG backend cannot measure text; see [`super`]).
fn text_width(s: &str) -> i32 {
    (s.chars().count() as f64 * 7.4).ceil() as i32
}

fn legend_layout(entries: &[LegendEntry]) -> Vec<(i32, i32)> {
    let mut at = Vec::with_capacity(entries.len());
    let (mut x, mut row) = (12, 0);
    for e in entries {
        let w = 34 + text_width(&e.label) + 18;
        if x + w > WIDTH as i32 - 8 && x > 12 {
            x = 12;
            row += 1;
        }
        at.push((x, row));
        x += w;
    }
    at
}

/// Decimals that tell neighbouring ticks apart over a span.
fn decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 2;
    }
    (1.0 - span.log10().floor()).clamp(0.0, 5.0) as usize
}

fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `(lo, hi)` widened about its middle to at least `min_span`, then padded by `fraction` of
/// its span on both sides.
fn padded((lo, hi): (f64, f64), fraction: f64, min_span: f64) -> (f64, f64) {
    let (lo, hi) = if hi - lo < min_span {
        let mid = 0.5 * (lo + hi);
        (mid - 0.5 * min_span, mid + 0.5 * min_span)
    } else {
        (lo, hi)
    };
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        let d = if hi == 0.0 { 1.0 } else { hi.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    (lo - fraction * span, hi + fraction * span)
}

impl Panel {
    fn x_extent(&self) -> Option<(f64, f64)> {
        let lines = self.lines.iter().flat_map(|l| l.x.iter().copied());
        let bands = self.bands.iter().flat_map(|b| b.x.iter().copied());
        let markers = self.markers.iter().flat_map(|m| m.x.iter().copied());
        let vlines = self.vlines.iter().map(|v| v.x);
        extent(lines.chain(bands).chain(markers).chain(vlines))
    }

    fn y_extent(&self) -> Option<(f64, f64)> {
        let lines = self.lines.iter().flat_map(|l| l.y.iter().copied());
        let bands = self
            .bands
            .iter()
            .flat_map(|b| b.lo.iter().chain(&b.hi).copied());
        let markers = self.markers.iter().flat_map(|m| m.y.iter().copied());
        extent(lines.chain(bands).chain(markers))
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let empty = || PlotError::Empty(format!("panel {:?} has no data", self.title));
        let (x0, x1) = match self.x_range {
            Some(r) => r,
            None => padded(self.x_extent().ok_or_else(empty)?, 0.0, 0.0),
        };
        let (y0, y1) = match self.y_range {
            Some(r) => r,
            None => padded(self.y_extent().ok_or_else(empty)?, 0.06, self.min_y_span),
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, TEXT_SIZE + 1.0))
            .margin(6)
            .margin_right(16)
            .x_label_area_size(44)
            .y_label_area_size(66)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(drawing)?;
        let (xd, yd) = (decimals(x1 - x0), decimals(y1 - y0));
        let xf = move |v: &f64| format!("{v:.xd$}");
        let yf = move |v: &f64| format!("{v:.yd$}");
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_labels(6)
            .y_labels(5)
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .label_style((FONT, TEXT_SIZE - 2.0))
            .axis_desc_style((FONT, TEXT_SIZE))
            .bold_line_style(RGBColor(215, 215, 215))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()
            .map_err(drawing)?;
        for b in &self.bands {
            let upper = decimate(&b.x, &b.hi, MAX_POINTS);
            let lower = decimate(&b.x, &b.lo, MAX_POINTS);
            let points: Vec<(f64, f64)> =
                upper.into_iter().chain(lower.into_iter().rev()).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    points,
                    b.colour.rgb().mix(b.opacity).filled(),
                )))
                .map_err(drawing)?;
        }
        for v in &self.vlines {
            let pts = vec![(v.x, y0), (v.x, y1)];
            draw_line(&mut chart, pts, v.stroke)?;
        }
        for l in &self.lines {
            draw_line(&mut chart, decimate(&l.x, &l.y, MAX_POINTS), l.stroke)?;
        }
        for m in &self.markers {
            let style = m.colour.rgb().filled();
            let stroke = m.colour.rgb().stroke_width(2);
            let points = m.x.iter().copied().zip(m.y.iter().copied());
            match m.shape {
                Shape::Circle => chart
                    .draw_series(points.map(|p| Circle::new(p, m.size, style)))
                    .map(|_| ()),
                Shape::Triangle => chart
                    .draw_series(points.map(|p| TriangleMarker::new(p, m.size, style)))
                    .map(|_| ()),
                Shape::Cross => chart
                    .draw_series(points.map(|p| Cross::new(p, m.size, stroke)))
                    .map(|_| ()),
            }
            .map_err(drawing)?;
        }
        Ok(())
    }
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_line<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: Vec<(f64, f64)>,
    stroke: Stroke,
) -> Result<(), PlotError> {
    if stroke.dashed {
        chart
            .draw_series(DashedLineSeries::new(points, 7, 5, stroke.style()))
            .map_err(drawing)?;
    } else {
        chart
            .draw_series(LineSeries::new(points, stroke.style()))
            .map_err(drawing)?;
    }
    Ok(())
}

fn draw_key<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    key: Key,
    (x, y): (i32, i32),
) -> Result<(), PlotError> {
    match key {
        Key::Line(s) if s.dashed => {
            for k in 0..3 {
                area.draw(&PathElement::new(
                    vec![(x + k * 10, y), (x + k * 10 + 6, y)],
                    s.style(),
                ))
                .map_err(drawing)?;
            }
        }
        Key::Line(s) => area
            .draw(&PathElement::new(vec![(x, y), (x + 26, y)], s.style()))
            .map_err(drawing)?,
        Key::Fill(c, opacity) => area
            .draw(&Rectangle::new(
                [(x, y - 7), (x + 26, y + 7)],
                c.rgb().mix(opacity).filled(),
            ))
            .map_err(drawing)?,
        Key::Marker(c, shape) => {
            let at = (x + 13, y);
            match shape {
                Shape::Circle => area.draw(&Circle::new(at, 5, c.rgb().filled())),
                Shape::Triangle => area.draw(&TriangleMarker::new(at, 6, c.rgb().filled())),
                Shape::Cross => area.draw(&Cross::new(at, 5, c.rgb().stroke_width(2))),
            }
            .map_err(drawing)?
        }
    }
    Ok(())
}

impl Figure {
    /// The figure as an SVG document, `WIDTH` px wide.
    pub fn render(&self) -> Result<String, PlotError> {
        if self.panels.is_empty() {
            return Err(PlotError::Empty("a figure needs a panel".into()));
        }
        let columns = self.columns.clamp(1, self.panels.len());
        let rows = self.panels.len().div_ceil(columns);
        let legend_at = legend_layout(&self.legend);
        let legend_rows = legend_at.last().map_or(0, |&(_, r)| r + 1);
        let subtitle = i32::from(self.subtitle.is_some()) * 22;
        let header = 40 + subtitle + legend_rows * LEGEND_ROW + 6;
        let height = header as u32 + rows as u32 * self.panel_height + 6;
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
            root.fill(&WHITE).map_err(drawing)?;
            let (head, body) = root.split_vertically(header as u32);
            let title_font = (FONT, TITLE_SIZE, FontStyle::Bold)
                .into_font()
                .color(&BLACK);
            head.draw(&Text::new(self.title.clone(), (12, 10), title_font))
                .map_err(drawing)?;
            if let Some(s) = &self.subtitle {
                let font = (FONT, TEXT_SIZE - 1.0)
                    .into_font()
                    .color(&RGBColor(60, 60, 60));
                head.draw(&Text::new(s.clone(), (12, 40), font))
                    .map_err(drawing)?;
            }
            for (e, &(x, row)) in self.legend.iter().zip(&legend_at) {
                let y = 40 + subtitle + row * LEGEND_ROW + LEGEND_ROW / 2;
                draw_key(&head, e.key, (x, y))?;
                let font = (FONT, TEXT_SIZE - 1.0).into_font().color(&BLACK);
                head.draw(&Text::new(e.label.clone(), (x + 34, y - 8), font))
                    .map_err(drawing)?;
            }
            let body = body.margin(0, 6, 4, 4);
            let cells = body.split_evenly((rows, columns));
            for (panel, cell) in self.panels.iter().zip(&cells) {
                panel.draw(cell)?;
            }
            root.present().map_err(drawing)?;
        }
        Ok(svg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel() -> Panel {
        Panel {
            title: "q1".into(),
            x_label: "time (s)".into(),
            y_label: "angle (deg)".into(),
            lines: vec![Line {
                x: vec![0.0, 1.0, 2.0],
                y: vec![0.0, 1.0, 0.5],
                stroke: Stroke::solid(Colour::BLUE, 2),
            }],
            ..Panel::default()
        }
    }

    #[test]
    fn renders_title_axis_titles_and_legend_as_text() {
        let svg = Figure {
            title: "A figure".into(),
            subtitle: Some("what it shows".into()),
            legend: vec![LegendEntry {
                label: "learned".into(),
                key: Key::Line(Stroke::solid(Colour::BLUE, 2)),
            }],
            panels: vec![panel(), panel()],
            columns: 2,
            panel_height: 200,
        }
        .render()
        .unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text().map(str::trim))
            .collect();
        for t in [
            "A figure",
            "what it shows",
            "learned",
            "time (s)",
            "angle (deg)",
        ] {
            assert!(texts.contains(&t), "{t} missing in {texts:?}");
        }
        assert_eq!(doc.root_element().attribute("width"), Some("800"));
    }

    /// A figure of `p` alone.
    fn alone(p: Panel) -> Figure {
        Figure {
            title: "t".into(),
            subtitle: None,
            legend: vec![],
            panels: vec![p],
            columns: 1,
            panel_height: 200,
        }
    }

    #[test]
    fn an_empty_panel_is_an_error_not_a_blank_figure() {
        let mut p = panel();
        p.lines.clear();
        assert!(matches!(alone(p).render(), Err(PlotError::Empty(_))));
    }

    /// The numbers printed as tick labels of a one-panel figure.
    fn tick_labels(svg: &str) -> Vec<String> {
        let doc = roxmltree::Document::parse(svg).unwrap();
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text().map(|t| t.trim().to_string()))
            .filter(|t| t.parse::<f64>().is_ok())
            .collect()
    }

    #[test]
    fn a_flat_line_is_drawn_flat_with_distinct_ticks() {
        let mut p = panel();
        // A joint held at -91.67325 deg, with the rounding noise of a learned reproduction.
        p.lines[0].y = vec![-91.67325, -91.67325 + 1e-13, -91.67325 - 1e-13];
        p.min_y_span = 1.0;
        let svg = alone(p).render().unwrap();
        let labels = tick_labels(&svg);
        let y: Vec<&String> = labels.iter().filter(|l| l.starts_with('-')).collect();
        assert!(y.len() >= 2, "{labels:?}");
        let mut distinct = y.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), y.len(), "repeated tick labels: {y:?}");
        assert!(y.iter().all(|l| l.len() <= "-92.0".len()), "{y:?}");
    }

    #[test]
    fn tick_decimals_follow_the_span() {
        assert_eq!(decimals(100.0), 0);
        assert_eq!(decimals(30.0), 0);
        assert_eq!(decimals(1.0), 1);
        assert_eq!(decimals(0.01), 3);
    }
}
