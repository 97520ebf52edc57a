//! Critical points of a demonstration (paper II.B): minima, maxima and inflection points, the
//! places where equally spaced kernels approximate worst.
//!
//! A human demonstration carries sensor jitter: the raw second difference of a LASA coordinate
//! changes sign dozens of times. Detection therefore works on a copy smoothed for detection only
//! (a Gaussian over [`CriticalPointOptions::smoothing_fraction`] of the samples) and keeps a turn
//! only when the signal has moved away from it by a hysteresis of
//! [`CriticalPointOptions::hysteresis_fraction`] of its range ("zig-zag" detection). The same
//! detector finds extrema on the position and inflections on the velocity: an inflection of `y`
//! is an extremum of `y'`.

use serde::{Deserialize, Serialize};

use super::derivatives::central_neighbours;

/// What kind of critical point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CriticalKind {
    Minimum,
    Maximum,
    Inflection,
}

/// A critical point at normalised time `s` in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CriticalPoint {
    pub s: f64,
    pub kind: CriticalKind,
}

/// Tuning of the detector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CriticalPointOptions {
    /// Standard deviation of the detection-only Gaussian smoothing, as a fraction of the samples.
    pub smoothing_fraction: f64,
    /// A turn counts once the signal has moved this fraction of its range away from it.
    pub hysteresis_fraction: f64,
    /// Turns closer than this (normalised time) to either end are edge effects, not critical points.
    pub edge_fraction: f64,
}

impl Default for CriticalPointOptions {
    fn default() -> Self {
        Self {
            smoothing_fraction: 0.01,
            hysteresis_fraction: 0.05,
            edge_fraction: 0.01,
        }
    }
}

/// Finds the minima, maxima and inflection points of `y` sampled at normalised times `s`,
/// sorted by time.
pub fn critical_points(s: &[f64], y: &[f64], opts: &CriticalPointOptions) -> Vec<CriticalPoint> {
    let n = y.len();
    if n < 5 {
        return Vec::new();
    }
    let sigma = (opts.smoothing_fraction * n as f64).max(1.0);
    let smooth = gaussian_smooth(y, sigma);
    let velocity = gradient(s, &smooth);
    let mut points: Vec<CriticalPoint> = Vec::new();
    for (k, is_max) in turns(&smooth, opts.hysteresis_fraction) {
        points.push(CriticalPoint {
            s: s[k],
            kind: if is_max {
                CriticalKind::Maximum
            } else {
                CriticalKind::Minimum
            },
        });
    }
    for (k, _) in turns(&velocity, opts.hysteresis_fraction) {
        points.push(CriticalPoint {
            s: s[k],
            kind: CriticalKind::Inflection,
        });
    }
    let (first, last) = (s[0], s[n - 1]);
    let edge = opts.edge_fraction * (last - first);
    points.retain(|p| p.s > first + edge && p.s < last - edge);
    points.sort_by(|a, b| a.s.total_cmp(&b.s));
    points
}

/// Indices of confirmed turns of `v` (true for a maximum), with a hysteresis of `fraction` of the
/// range of `v`. The first and last samples are never turns.
fn turns(v: &[f64], fraction: f64) -> Vec<(usize, bool)> {
    let (min, max) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    let delta = fraction * (max - min);
    // A constant signal (up to rounding) has no turns.
    if delta <= 1e-9 * max.abs().max(min.abs()) || delta <= 0.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    // Direction unknown until the signal leaves the start by delta.
    let mut rising: Option<bool> = None;
    let (mut ext_k, mut ext_v) = (0usize, v[0]);
    for (k, &x) in v.iter().enumerate().skip(1) {
        match rising {
            None => {
                if x - v[0] >= delta {
                    rising = Some(true);
                    (ext_k, ext_v) = (k, x);
                } else if v[0] - x >= delta {
                    rising = Some(false);
                    (ext_k, ext_v) = (k, x);
                }
            }
            Some(true) => {
                if x > ext_v {
                    (ext_k, ext_v) = (k, x);
                } else if ext_v - x >= delta {
                    out.push((ext_k, true));
                    rising = Some(false);
                    (ext_k, ext_v) = (k, x);
                }
            }
            Some(false) => {
                if x < ext_v {
                    (ext_k, ext_v) = (k, x);
                } else if x - ext_v >= delta {
                    out.push((ext_k, false));
                    rising = Some(true);
                    (ext_k, ext_v) = (k, x);
                }
            }
        }
    }
    out
}

/// Gaussian smoothing with standard deviation `sigma` samples. The signal is extended past its
/// ends by point reflection (`y[-j] = 2 y[0] - y[j]`), which keeps the slope at the ends: a plain
/// mirror would force the smoothed velocity to zero there and invent inflections near the ends.
fn gaussian_smooth(y: &[f64], sigma: f64) -> Vec<f64> {
    let n = y.len() as isize;
    let half = (3.0 * sigma).ceil() as isize;
    let weights: Vec<f64> = (-half..=half)
        .map(|j| (-0.5 * (j as f64 / sigma).powi(2)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    (0..n)
        .map(|k| {
            let mut acc = 0.0;
            for (w, j) in weights.iter().zip(-half..=half) {
                let idx = k + j;
                let value = if idx < 0 {
                    2.0 * y[0] - y[(-idx).min(n - 1) as usize]
                } else if idx >= n {
                    2.0 * y[n as usize - 1] - y[(2 * (n - 1) - idx).max(0) as usize]
                } else {
                    y[idx as usize]
                };
                acc += w * value;
            }
            acc / total
        })
        .collect()
}

/// Central-difference derivative of `y` over `s` (one-sided at the ends).
fn gradient(s: &[f64], y: &[f64]) -> Vec<f64> {
    let n = y.len();
    (0..n)
        .map(|k| {
            let (a, b) = central_neighbours(k, n);
            (y[b] - y[a]) / (s[b] - s[a])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curve with known turns: y = sin(3 pi s) on [0, 1] has maxima at 1/6 and 5/6, a minimum
    /// at 1/2 and inflections at 1/3 and 2/3.
    fn curve(noise: f64) -> (Vec<f64>, Vec<f64>) {
        let n = 1000;
        let s: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
        // Deterministic pseudo-random jitter (xorshift), uniform in [-noise, noise].
        let mut state: u64 = 0x9E3779B97F4A7C15;
        let y = s
            .iter()
            .map(|s| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                (3.0 * std::f64::consts::PI * s).sin() + noise * (2.0 * u - 1.0)
            })
            .collect();
        (s, y)
    }

    fn check(points: &[CriticalPoint], tolerance: f64) {
        let expected = [
            (1.0 / 6.0, CriticalKind::Maximum),
            (1.0 / 3.0, CriticalKind::Inflection),
            (0.5, CriticalKind::Minimum),
            (2.0 / 3.0, CriticalKind::Inflection),
            (5.0 / 6.0, CriticalKind::Maximum),
        ];
        assert_eq!(points.len(), expected.len(), "found {points:?}");
        for (p, (s, kind)) in points.iter().zip(expected) {
            assert_eq!(p.kind, kind);
            assert!((p.s - s).abs() < tolerance, "{p:?} expected at {s}");
        }
    }

    #[test]
    fn finds_known_extrema_and_inflections() {
        let (s, y) = curve(0.0);
        check(&critical_points(&s, &y, &Default::default()), 0.01);
    }

    #[test]
    fn is_robust_to_sensor_noise() {
        // 2 % of the amplitude: the raw second difference changes sign hundreds of times.
        let (s, y) = curve(0.02);
        let raw_sign_changes = y
            .windows(3)
            .map(|w| w[2] - 2.0 * w[1] + w[0])
            .collect::<Vec<_>>()
            .windows(2)
            .filter(|w| w[0] * w[1] < 0.0)
            .count();
        assert!(raw_sign_changes > 300, "{raw_sign_changes}");
        check(&critical_points(&s, &y, &Default::default()), 0.03);
    }

    #[test]
    fn a_straight_line_has_none() {
        let s: Vec<f64> = (0..100).map(|k| k as f64 / 99.0).collect();
        assert!(critical_points(&s, &s.clone(), &Default::default()).is_empty());
    }
}
