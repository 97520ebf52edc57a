//! Figures a clinician reads: SVG rendered on the server with plotters' SVG backend, so a
//! browser or `curl` shows them without JavaScript. Fed by plain data (vectors of numbers and
//! names), never by the DMP core's types: the service's learning bridge turns a stored model
//! into these inputs, and the core stays free of any drawing code.
//!
//! | figure | file | paper |
//! |---|---|---|
//! | panels, lines, bands, markers, the shared legend | [`figure`] | |
//! | one curve against another per dimension, with the error between them shaded | [`comparison`] | Fig. 5, 6 |
//! | reproduction error over normalised time | [`error`] | |
//! | kernel centres and widths, critical points, two layouts side by side | [`kernels`] | Fig. 2 |
//! | plans to many goals from one primitive | [`fan`] | Fig. 7, 8 |
//!
//! Text is emitted as SVG `<text>` in a generic `sans-serif` family: plotters' built-in text
//! measure is used for layout, so no font file or system font library is needed to build or run.

pub mod comparison;
pub mod error;
pub mod fan;
pub mod figure;
pub mod kernels;

pub use figure::{
    Band, Colour, Figure, Key, LegendEntry, Line, Marker, Panel, Shape, Stroke, VLine,
};

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw (no samples, mismatched lengths).
    #[error("nothing to plot: {0}")]
    Empty(String),
    /// The drawing backend failed.
    #[error("drawing failed: {0}")]
    Drawing(String),
}

/// Width of every figure, px: readable on a laptop, and what the reviewers look at.
pub const WIDTH: u32 = 800;

/// At most this many points per drawn line: about one per horizontal pixel, which keeps a
/// 7-joint, 1 kHz recording's figure small without visible change.
pub const MAX_POINTS: usize = 800;

/// Every `k`-th point (and the last), so that at most `max` remain.
pub fn decimate(x: &[f64], y: &[f64], max: usize) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n == 0 {
        return Vec::new();
    }
    let step = n.div_ceil(max.max(2)).max(1);
    let mut out: Vec<(f64, f64)> = (0..n).step_by(step).map(|k| (x[k], y[k])).collect();
    if (n - 1) % step != 0 {
        out.push((x[n - 1], y[n - 1]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_both_ends_and_the_bound() {
        let x: Vec<f64> = (0..7001).map(|k| k as f64).collect();
        let d = decimate(&x, &x, MAX_POINTS);
        assert!(d.len() <= MAX_POINTS + 1, "{}", d.len());
        assert_eq!(d[0], (0.0, 0.0));
        assert_eq!(*d.last().unwrap(), (7000.0, 7000.0));
        assert_eq!(decimate(&x[..10], &x[..10], MAX_POINTS).len(), 10);
        assert!(decimate(&[], &[], 10).is_empty());
    }
}
