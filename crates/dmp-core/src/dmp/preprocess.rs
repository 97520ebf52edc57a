//! Preparing recordings for learning (paper III.B): low-pass filtering, segmentation into
//! sub-movements, and the mean of several trials.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::derivatives::central_neighbours;
use super::trajectory::{Trajectory, MIN_SAMPLES};
use super::DmpError;

/// Default cut-off of the low-pass filter, Hz (the paper's).
pub const DEFAULT_CUTOFF_HZ: f64 = 20.0;

/// First-order low-pass filter, run forward and then backward over the recording.
///
/// **Choice: zero phase.** A causal first-order filter delays the signal by about
/// `1 / (2 pi f_c)` (8 ms at 20 Hz), which would shift every critical point and the goal. Offline
/// the filter can run twice, once in each direction: no delay, and the attenuation of a
/// first-order filter squared. Each pass starts from the first sample it meets, so there is no
/// start-up transient. A cut-off at or above the Nyquist frequency leaves the data unchanged.
pub fn low_pass(traj: &Trajectory, cutoff_hz: f64) -> Trajectory {
    let mut out = traj.clone();
    if !(cutoff_hz.is_finite() && cutoff_hz > 0.0) {
        return out;
    }
    let rc = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    let t = &traj.times;
    let mean_dt = traj.duration() / (traj.len() - 1) as f64;
    if cutoff_hz >= 0.5 / mean_dt {
        return out;
    }
    for column in &mut out.columns {
        let n = column.len();
        let mut y = column[0];
        for k in 1..n {
            let a = (t[k] - t[k - 1]) / (rc + t[k] - t[k - 1]);
            y += a * (column[k] - y);
            column[k] = y;
        }
        let mut y = column[n - 1];
        for k in (0..n - 1).rev() {
            let a = (t[k + 1] - t[k]) / (rc + t[k + 1] - t[k]);
            y += a * (column[k] - y);
            column[k] = y;
        }
    }
    out
}

/// Settings of the segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SegmentOptions {
    /// A sub-movement is where the speed is above this fraction of its peak (the paper's 10 %).
    pub threshold: f64,
    /// Sub-movements shorter than this (seconds) are noise and are dropped.
    pub min_duration: f64,
    /// A pause is the speed below the threshold for at least this long (seconds): a shorter
    /// dip (a movement slowing through a tight turn) does not split it.
    pub min_pause: f64,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        Self {
            threshold: 0.1,
            min_duration: 0.05,
            min_pause: 0.15,
        }
    }
}

/// Splits a recording into sub-movements: the sample ranges over which the speed (Euclidean
/// norm of the velocity over all dimensions) stays above `threshold` times its peak. Each range
/// starts where the speed rises through the threshold and ends where it falls back through it.
/// A recording that never rests is one segment; ranges separated by less than `min_pause` are
/// one (the speed dipping under the threshold in a tight turn is not a rest); ranges shorter
/// than [`MIN_SAMPLES`] or `min_duration` are dropped.
pub fn segment(traj: &Trajectory, opts: &SegmentOptions) -> Vec<Range<usize>> {
    let n = traj.len();
    let speed: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = central_neighbours(k, n);
            let dt = traj.times[b] - traj.times[a];
            traj.columns
                .iter()
                .map(|c| ((c[b] - c[a]) / dt).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let peak = speed.iter().cloned().fold(0.0, f64::max);
    if peak <= 0.0 {
        return Vec::new();
    }
    let level = opts.threshold * peak;
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for (k, v) in speed.iter().enumerate() {
        match (start, *v >= level) {
            (None, true) => start = Some(k),
            (Some(s), false) => {
                out.push(s..k + 1);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..n);
    }
    // Rejoin sub-movements separated by less than a pause.
    let mut joined: Vec<Range<usize>> = Vec::with_capacity(out.len());
    for r in out {
        match joined.last_mut() {
            Some(prev) if traj.times[r.start] - traj.times[prev.end - 1] < opts.min_pause => {
                prev.end = r.end;
            }
            _ => joined.push(r),
        }
    }
    let mut out = joined;
    out.retain(|r| {
        r.len() >= MIN_SAMPLES && traj.times[r.end - 1] - traj.times[r.start] >= opts.min_duration
    });
    out
}

/// The mean of several trials of one movement after time normalisation: every trial is
/// resampled by linear interpolation onto `samples` equally spaced points of its own normalised
/// time, the positions are averaged point by point, and the mean trial lasts the mean duration.
/// `samples` defaults to the largest trial's sample count.
pub fn mean_of_trials(
    trials: &[Trajectory],
    samples: Option<usize>,
) -> Result<Trajectory, DmpError> {
    let none = vec![Vec::new(); trials.len()];
    Ok(align_trials(trials, &none, samples)?.mean)
}

/// Trials of one movement lined up on a common time axis, and their mean.
#[derive(Debug, Clone, PartialEq)]
pub struct Aligned {
    /// The point-by-point mean of `trials`.
    pub mean: Trajectory,
    /// Every trial resampled onto the mean's times: its first and last samples are the trial's
    /// own, and its landmarks fall on the mean landmarks.
    pub trials: Vec<Trajectory>,
}

/// Lines trials up at their landmarks and averages them. `landmarks[i]` are times of trial `i`
/// (s from its first sample, increasing, inside the trial) that mark the same event in every
/// trial, such as where its movement begins and ends (see
/// [`super::segmentation::movement_landmarks`]). The mean lasts the mean duration, each
/// landmark falls at the mean of its times, and between landmarks every trial is stretched
/// linearly (piecewise-linear time warping): a trial that rested longer before moving no
/// longer shifts its movement against the others, which plain time normalisation (no
/// landmarks) would blur. Trials with a different number of landmarks are aligned without any.
/// `samples` (the mean's sample count) defaults to the largest trial's.
pub fn align_trials(
    trials: &[Trajectory],
    landmarks: &[Vec<f64>],
    samples: Option<usize>,
) -> Result<Aligned, DmpError> {
    let first = trials
        .first()
        .ok_or_else(|| DmpError::Inconsistent("no trials to average".into()))?;
    for (i, t) in trials.iter().enumerate() {
        if t.names != first.names {
            return Err(DmpError::Inconsistent(format!(
                "trial {} has columns {:?}, trial 1 has {:?}",
                i + 1,
                t.names,
                first.names
            )));
        }
    }
    let m = samples.unwrap_or_else(|| trials.iter().map(|t| t.len()).max().unwrap_or(0));
    if m < MIN_SAMPLES {
        return Err(DmpError::TooFewSamples {
            got: m,
            needed: MIN_SAMPLES,
        });
    }
    // Knots of each trial: 0, its landmarks (clamped into the trial, non-decreasing), its end.
    let count = landmarks.first().map_or(0, Vec::len);
    let same = landmarks.len() == trials.len() && landmarks.iter().all(|l| l.len() == count);
    let knots: Vec<Vec<f64>> = trials
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let d = t.duration();
            let mut k = vec![0.0];
            if same {
                let mut prev = 0.0;
                for &x in &landmarks[i] {
                    prev = x.clamp(prev, d);
                    k.push(prev);
                }
            }
            k.push(d);
            k
        })
        .collect();
    let n = trials.len() as f64;
    let mean_knots: Vec<f64> = (0..knots[0].len())
        .map(|j| knots.iter().map(|k| k[j]).sum::<f64>() / n)
        .collect();
    let duration = mean_knots[mean_knots.len() - 1];
    let times: Vec<f64> = (0..m)
        .map(|k| duration * k as f64 / (m - 1) as f64)
        .collect();
    let aligned: Vec<Trajectory> = trials
        .iter()
        .zip(&knots)
        .map(|(trial, knots)| {
            let t0 = trial.times[0];
            // Where in the trial each of the mean's samples comes from: sample and fraction.
            let at: Vec<(usize, f64)> = times
                .iter()
                .map(|&tau| {
                    let j = mean_knots[1..]
                        .partition_point(|&x| x <= tau)
                        .min(mean_knots.len() - 2);
                    let span = mean_knots[j + 1] - mean_knots[j];
                    let f = if span > 0.0 {
                        ((tau - mean_knots[j]) / span).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    source_sample(&trial.times, t0 + knots[j] + f * (knots[j + 1] - knots[j]))
                })
                .collect();
            let columns = columns_at(&trial.columns, &at);
            Trajectory {
                names: trial.names.clone(),
                times: times.clone(),
                columns,
            }
        })
        .collect();
    let columns = (0..first.dims())
        .map(|dim| {
            (0..m)
                .map(|k| aligned.iter().map(|t| t.columns[dim][k]).sum::<f64>() / n)
                .collect()
        })
        .collect();
    Ok(Aligned {
        mean: Trajectory::new(first.names.clone(), times, columns)?,
        trials: aligned,
    })
}

/// The sample `k` and fraction `f` such that time `t` lies `f` of the way from sample `k` to
/// `k + 1` (clamped to the trial).
fn source_sample(times: &[f64], t: f64) -> (usize, f64) {
    let n = times.len();
    let k = times.partition_point(|&x| x <= t).clamp(1, n - 1);
    let (a, b) = (times[k - 1], times[k]);
    (k - 1, ((t - a) / (b - a)).clamp(0.0, 1.0))
}

/// Fraction of the trials' peak hand speed below which the hand is taken to be at rest when
/// a mean is retimed ([`speed_time_map`]): the segmentation's rest level
/// ([`super::segmentation::SegmentationOptions::rest`]).
pub const RETIME_REST_FRACTION: f64 = 0.02;

/// Shortest mean hand path (m) that is retimed ([`speed_time_map`]): below a centimetre a
/// subtask's hand path is mostly sensor noise and tremor (a few mm/s at the hand of a 1 kHz
/// kinesthetic recording), and a time map read off it would only shuffle the other columns.
pub const RETIME_MIN_TRAVEL_M: f64 = 0.01;

/// Cumulative path length of `traj` (all its columns as coordinates) after a moving average
/// over `half_window_s` either side of every sample: the average keeps sensor noise from
/// adding length where the hand rests.
fn smoothed_arc_length(traj: &Trajectory, half_window_s: f64) -> Vec<f64> {
    let n = traj.len();
    let dt = traj.duration() / (n - 1) as f64;
    let w = if dt > 0.0 {
        (half_window_s / dt).round() as usize
    } else {
        0
    };
    let smooth: Vec<Vec<f64>> = traj
        .columns
        .iter()
        .map(|c| {
            let mut prefix = vec![0.0; n + 1];
            for k in 0..n {
                prefix[k + 1] = prefix[k] + c[k];
            }
            (0..n)
                .map(|k| {
                    let (a, b) = (k.saturating_sub(w), (k + w).min(n - 1));
                    (prefix[b + 1] - prefix[a]) / (b - a + 1) as f64
                })
                .collect()
        })
        .collect();
    let mut arc = vec![0.0; n];
    for k in 1..n {
        let d2: f64 = smooth.iter().map(|c| (c[k] - c[k - 1]).powi(2)).sum();
        arc[k] = arc[k - 1] + d2.sqrt();
    }
    arc
}

/// A time map for the mean of trials lined up on one time axis: for every sample of `mean`,
/// the time (s from its first sample) of the mean that it should show instead, so that the
/// mean's hand moves along its own path at the pace of the trials. `mean` and `trials` are
/// hand paths (the coordinates as columns, m) on the same times, the mean the point-by-point
/// mean of the trials. `None` when there is nothing to retime (one trial, or a mean path
/// shorter than [`RETIME_MIN_TRAVEL_M`]).
///
/// **Choice: the mean keeps where the trials went and takes how fast they went.** Averaged
/// point by point, trials whose hands go different ways at the same moment (a bend taken on
/// one side in some trials and on the other in the rest; the same curve at different phases)
/// cancel each other's velocity: the mean's speed `|mean v|` falls below the trials' `mean |v|`
/// there, and the mean's speed profile, which an activity keeps, is no longer the one the
/// trials share. On the held-out generator's eating seed 7 (`averaging` in
/// `tests/generalisation.rs`), two trials bend their first reach one way and three the mirror
/// way; every trial lined up keeps its profile (correlation 0.99-1.00 with the mean of the
/// trials' own) but the mean only 0.69, every trial at 0.33 m/s where the mean moves at 0.11.
/// So the mean's path is kept and its clock is set by the trials: the mean's smoothed arc
/// length `A` at the source time equals its total length times the fraction of the trials' mean
/// arc length `C` covered by then, and the mean then moves at `mean |v|` scaled by
/// `A(T) / C(T)`. The duration, the first and the last sample do not change.
///
/// Only the movement is retimed: from the first to the last sample where the trials' mean
/// speed is above [`RETIME_REST_FRACTION`] of its peak, the map staying the identity over the
/// rests around it. There the speeds are sensor noise, which the mean has less of than each
/// trial (it averages it), so matching arc lengths there would shift the movement's start by
/// the difference (by 30-37 ms on the held-out generator's drinking seed 1, measured before
/// this was so). Both arc lengths are taken after a moving average over `half_window_s`, and
/// both grow by an extra rest-level speed, so that where the trials' velocities cancel
/// completely the map is steep but finite (no column jumps).
pub fn speed_time_map(
    mean: &Trajectory,
    trials: &[Trajectory],
    half_window_s: f64,
) -> Option<Vec<f64>> {
    let n = mean.len();
    if trials.len() < 2 || n < 3 || trials.iter().any(|t| t.len() != n) {
        return None;
    }
    let times: Vec<f64> = mean.times.iter().map(|t| t - mean.times[0]).collect();
    let duration = times[n - 1];
    if duration <= 0.0 {
        return None;
    }
    let mut arc = smoothed_arc_length(mean, half_window_s);
    if arc[n - 1] < RETIME_MIN_TRAVEL_M {
        return None;
    }
    let each: Vec<Vec<f64>> = trials
        .iter()
        .map(|t| smoothed_arc_length(t, half_window_s))
        .collect();
    let count = trials.len() as f64;
    let mut pace: Vec<f64> = (0..n)
        .map(|k| each.iter().map(|a| a[k]).sum::<f64>() / count)
        .collect();
    // The trials' mean speed, differenced over the smoothing's span.
    let dt = duration / (n - 1) as f64;
    let w = ((half_window_s / dt).round() as usize).max(1);
    let speed: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(w), (k + w).min(n - 1));
            (pace[b] - pace[a]) / (times[b] - times[a])
        })
        .collect();
    let peak = speed.iter().cloned().fold(0.0, f64::max);
    let level = RETIME_REST_FRACTION * peak;
    let (Some(first), Some(last)) = (
        speed.iter().position(|v| *v >= level),
        speed.iter().rposition(|v| *v >= level),
    ) else {
        return None;
    };
    if peak <= 0.0 || last <= first + 1 {
        return None;
    }
    for k in 0..n {
        arc[k] += level * times[k];
        pace[k] += level * times[k];
    }
    let (a0, a1) = (arc[first], arc[last]);
    let (c0, c1) = (pace[first], pace[last]);
    let mut j = first;
    let map = (0..n)
        .map(|k| {
            if k <= first || k >= last {
                return times[k];
            }
            let target = a0 + (a1 - a0) * (pace[k] - c0) / (c1 - c0);
            while j + 1 < last && arc[j + 1] < target {
                j += 1;
            }
            let f = ((target - arc[j]) / (arc[j + 1] - arc[j])).clamp(0.0, 1.0);
            times[j] + f * (times[j + 1] - times[j])
        })
        .collect::<Vec<f64>>();
    Some(map)
}

/// Every column read at the places `at` (a sample and the fraction of the way to the next, as
/// [`source_sample`] gives them), by linear interpolation.
fn columns_at(columns: &[Vec<f64>], at: &[(usize, f64)]) -> Vec<Vec<f64>> {
    columns
        .iter()
        .map(|y| {
            at.iter()
                .map(|&(k, f)| y[k] + f * (y[k + 1] - y[k]))
                .collect()
        })
        .collect()
}

/// `traj` shown at the times of `source` (s from its first sample, one per sample, as
/// [`speed_time_map`] gives them), by linear interpolation: the same times, every column
/// taken where the map says.
pub fn retimed(traj: &Trajectory, source: &[f64]) -> Trajectory {
    let t0 = traj.times[0];
    let at: Vec<(usize, f64)> = source
        .iter()
        .map(|&s| source_sample(&traj.times, t0 + s))
        .collect();
    let columns = columns_at(&traj.columns, &at);
    Trajectory {
        names: traj.names.clone(),
        times: traj.times.clone(),
        columns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activities::shape::{correlation, speed_profile};
    use nalgebra::Vector3;

    /// A reach from (0, 0) to (0.3, 0) over 2 s at 500 Hz, with 0.4 s of rest either side,
    /// its path bent `side` (+1 or -1) by `depth` m (out, along, back in), at the pace of
    /// a two-peaked profile.
    fn reach(side: f64, depth: f64) -> Trajectory {
        let rate = 500.0;
        let n = (2.8 * rate) as usize + 1;
        let times: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
        // Two-peaked speed, integrated numerically into the progress.
        let speed = |u: f64| {
            if u <= 0.0 || u >= 1.0 {
                0.0
            } else {
                let b = |u: f64, a: f64, b: f64| u.powf(a - 1.0) * (1.0 - u).powf(b - 1.0);
                0.5 * b(u, 3.5, 8.5) / b(2.5 / 10.0, 3.5, 8.5)
                    + 0.5 * b(u, 8.5, 3.5) / b(7.5 / 10.0, 8.5, 3.5)
            }
        };
        let mut s = vec![0.0; n];
        for k in 1..n {
            let u = |t: f64| (t - 0.4) / 2.0;
            s[k] = s[k - 1] + 0.5 * (speed(u(times[k - 1])) + speed(u(times[k]))) / rate;
        }
        let total = s[n - 1];
        // Out to one side, along, and back in: a bend taken on either side of the chord.
        let mj = |u: f64| {
            let u = u.clamp(0.0, 1.0);
            u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
        };
        let x: Vec<f64> = s
            .iter()
            .map(|v| 0.3 * mj((v / total - 0.3) / 0.4))
            .collect();
        let y: Vec<f64> = s
            .iter()
            .map(|v| side * depth * (mj(v / total / 0.3) - mj((v / total - 0.7) / 0.3)))
            .collect();
        let z = vec![0.0; n];
        Trajectory::new(
            vec!["x".into(), "y".into(), "z".into()],
            times,
            vec![x, y, z],
        )
        .unwrap()
    }

    fn profile(t: &Trajectory) -> Vec<f64> {
        let p: Vec<Vector3<f64>> = (0..t.len())
            .map(|k| Vector3::new(t.columns[0][k], t.columns[1][k], t.columns[2][k]))
            .collect();
        speed_profile(&t.times, &p)
    }

    #[test]
    fn a_mean_of_mirrored_bends_retimed_moves_at_the_trials_pace() {
        let trials = vec![reach(1.0, 0.1), reach(-1.0, 0.1)];
        let a = align_trials(&trials, &[], None).unwrap();
        let truth = profile(&trials[0]);
        let plain = correlation(&profile(&a.mean), &truth);
        let map = speed_time_map(&a.mean, &a.trials, 0.02).unwrap();
        let kept = retimed(&a.mean, &map);
        let r = correlation(&profile(&kept), &truth);
        assert!(plain < 0.9, "the point-by-point mean keeps {plain:.3}");
        assert!(
            r > 0.99,
            "the retimed mean keeps {r:.3} (point by point {plain:.3})"
        );
        // The path, the duration and both ends are the mean's.
        assert_eq!(kept.times, a.mean.times);
        for c in 0..3 {
            assert_eq!(kept.columns[c][0], a.mean.columns[c][0]);
            let n = kept.len();
            assert!((kept.columns[c][n - 1] - a.mean.columns[c][n - 1]).abs() < 1e-12);
        }
        // Trials that agree are left as they are.
        let same = vec![reach(1.0, 0.08), reach(1.0, 0.08)];
        let a = align_trials(&same, &[], None).unwrap();
        let map = speed_time_map(&a.mean, &a.trials, 0.02).unwrap();
        let drift = map
            .iter()
            .zip(&a.mean.times)
            .map(|(s, t)| (s - t).abs())
            .fold(0.0, f64::max);
        assert!(drift < 1e-9, "{drift}");
    }
}
