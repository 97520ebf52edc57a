//! Preparing recordings for learning (paper III.B): low-pass filtering, segmentation into
//! sub-movements, and the mean of several trials.

use std::ops::Range;

use serde::{Deserialize, Serialize};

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
            let (a, b) = if k == 0 {
                (0, 1)
            } else if k == n - 1 {
                (n - 2, n - 1)
            } else {
                (k - 1, k + 1)
            };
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
            let columns = trial
                .columns
                .iter()
                .map(|y| {
                    at.iter()
                        .map(|&(k, f)| y[k] + f * (y[k + 1] - y[k]))
                        .collect()
                })
                .collect();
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
