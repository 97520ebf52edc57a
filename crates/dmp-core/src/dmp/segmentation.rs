//! Cutting a trial into a known number of subtasks when no boundaries are given (paper III.B),
//! and the landmarks that line the trials of one subtask up before they are averaged.
//!
//! [`super::preprocess::segment`] keeps only where the hand moves above 10 % of its peak speed:
//! the rests between subtasks and the slow end of every movement (the last millimetres of an
//! approach, below 10 %) are lost, so the learned subtasks end short of where the trial really
//! ended them and plans are shorter than the demonstration. [`segment_into`] instead tiles the
//! trial: every cut lies inside a rest, so each subtask keeps its whole movement and its slow
//! end; only the rest before the first movement (beyond [`SegmentationOptions::lead_s`]) and
//! after the last (beyond [`SegmentationOptions::tail_s`]) is trimmed: the time before the
//! therapist started to guide, or after the arm was put down.
//!
//! **Choice: the cut is the middle of the rest.** The hand is still there whichever side of it
//! the cut falls, so the subtask's end is the same; in the middle, each subtask keeps half of
//! the rest before it and half of the rest after it, and a plan holds still between subtasks for
//! as long as the patient did.
//!
//! **Choice: the rests to cut at are the longest ones.** Knowing the activity's subtask count
//! `K`, the `K - 1` longest quiet intervals between the first and the last movement are the
//! rests between subtasks: a person pauses between "reach the glass" and "reach the mouth",
//! while a dip of the speed inside one movement (a multi-peaked reach, a tight turn) is brief.
//! When the trial does not rest `K - 1` times at 10 % of its peak (subtasks flowing into each
//! other), the threshold is raised step by step up to [`SegmentationOptions::max_threshold`].
//! When a rest left out is nearly as long as one chosen, the trial shows more subtasks than
//! the activity has, and the segmentation is refused instead of silently merging two of them.

use std::ops::Range;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::trajectory::{Trajectory, MIN_SAMPLES};

/// Settings of [`segment_into`] and [`movement_landmarks`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SegmentationOptions {
    /// The hand moves where its speed is above this fraction of the trial's peak (the paper's
    /// 10 %); below it, it is quiet.
    pub threshold: f64,
    /// The highest threshold tried when a trial does not rest often enough at `threshold`.
    pub max_threshold: f64,
    /// The hand is at rest below this fraction of the trial's peak speed: where a movement's
    /// slow end is over.
    pub rest: f64,
    /// Half the interval the speed is differenced over, s: noise of a 1 kHz recording does not
    /// reach the thresholds.
    pub speed_half_window_s: f64,
    /// Rest kept before the first movement leaves rest, s.
    pub lead_s: f64,
    /// Rest kept after the last movement comes to rest, s.
    pub tail_s: f64,
    /// A burst of movement whose path is shorter than this fraction of the trial's longest
    /// burst is part of the rest around it (a hand adjusting its hold), not a subtask.
    pub min_burst: f64,
    /// A rest left out that is at least this fraction of the shortest rest chosen (and at
    /// least `min_pause_s` long) makes the segmentation ambiguous.
    pub ambiguity: f64,
    /// Quiet intervals shorter than this never count as a rest left out, s.
    pub min_pause_s: f64,
}

impl Default for SegmentationOptions {
    fn default() -> Self {
        Self {
            threshold: 0.1,
            max_threshold: 0.5,
            rest: 0.02,
            speed_half_window_s: 0.025,
            lead_s: 0.05,
            tail_s: 0.5,
            min_burst: 0.05,
            ambiguity: 0.5,
            min_pause_s: 0.15,
        }
    }
}

/// Why a trial could not be cut into its subtasks.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SegmentationError {
    #[error("the trial does not move")]
    NoMovement,
    #[error(
        "the trial rests {found} times between its movements, but {needed} rests are needed to \
         separate {} subtasks", needed + 1
    )]
    TooFewRests { found: usize, needed: usize },
    #[error(
        "the trial rests {found} times, more than the {needed} between {} subtasks: a rest of \
         {left_out_s:.2} s would be left out while one of {chosen_s:.2} s is cut at", needed + 1
    )]
    Ambiguous {
        found: usize,
        needed: usize,
        left_out_s: f64,
        chosen_s: f64,
    },
    #[error("subtask {subtask} would have {samples} samples; at least {MIN_SAMPLES} are needed")]
    TooShort { subtask: usize, samples: usize },
}

/// The speed of the trajectory (Euclidean norm over every dimension), differenced over
/// `half_window_s` either side of each sample (clamped at the ends).
pub fn smoothed_speed(traj: &Trajectory, half_window_s: f64) -> Vec<f64> {
    let n = traj.len();
    let t = &traj.times;
    let mut lo = 0;
    let mut hi = 0;
    (0..n)
        .map(|k| {
            while t[k] - t[lo] > half_window_s && lo < k {
                lo += 1;
            }
            while hi + 1 < n && t[hi + 1] - t[k] <= half_window_s {
                hi += 1;
            }
            let (a, b) = if lo == hi {
                (k.saturating_sub(1), (k + 1).min(n - 1))
            } else {
                (lo, hi)
            };
            let dt = t[b] - t[a];
            traj.columns
                .iter()
                .map(|c| ((c[b] - c[a]) / dt).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// A maximal run of samples below a threshold, `start..end`.
#[derive(Debug, Clone, Copy)]
struct Quiet {
    start: usize,
    end: usize,
}

/// Quiet runs strictly between the first and the last sample at or above `level`, runs
/// separated by a burst of less than `min_burst` of the longest burst's path joined.
fn interior_quiet(speed: &[f64], times: &[f64], level: f64, min_burst: f64) -> Vec<Quiet> {
    let Some(first) = speed.iter().position(|v| *v >= level) else {
        return Vec::new();
    };
    let last = speed
        .iter()
        .rposition(|v| *v >= level)
        .expect("first exists");
    let mut runs = Vec::new();
    let mut start = None;
    for (k, v) in speed.iter().enumerate().take(last + 1).skip(first) {
        match (start, *v < level) {
            (None, true) => start = Some(k),
            (Some(s), false) => {
                runs.push(Quiet { start: s, end: k });
                start = None;
            }
            _ => {}
        }
    }
    // Path length of each burst: before the first run, between runs, after the last.
    let path = |a: usize, b: usize| -> f64 {
        (a..b)
            .map(|k| 0.5 * (speed[k] + speed[k + 1]) * (times[k + 1] - times[k]))
            .sum()
    };
    let mut edges = vec![first];
    for r in &runs {
        edges.push(r.start);
        edges.push(r.end);
    }
    edges.push(last);
    let bursts: Vec<f64> = edges.chunks(2).map(|e| path(e[0], e[1])).collect();
    let longest = bursts.iter().cloned().fold(0.0, f64::max);
    let tiny = |b: f64| b < min_burst * longest;
    let mut joined: Vec<Quiet> = Vec::with_capacity(runs.len());
    for (i, r) in runs.into_iter().enumerate() {
        // Burst i lies before run i (between run i - 1 and run i).
        match joined.last_mut() {
            Some(prev) if tiny(bursts[i]) => prev.end = r.end,
            _ => joined.push(r),
        }
    }
    // A twitch before the first movement or after the last does not make the rest next to
    // it one between subtasks.
    if tiny(bursts[bursts.len() - 1]) {
        joined.pop();
    }
    if !joined.is_empty() && tiny(bursts[0]) {
        joined.remove(0);
    }
    joined
}

/// Where to cut inside a quiet run: the middle of its longest stretch at rest, or, if the hand
/// never comes to rest there, its slowest sample.
fn cut_in(q: Quiet, speed: &[f64], rest_level: f64) -> usize {
    let mut best: Option<(usize, usize)> = None;
    let mut start = None;
    for (k, v) in speed.iter().enumerate().take(q.end + 1).skip(q.start) {
        let still = k < q.end && *v < rest_level;
        match (start, still) {
            (None, true) => start = Some(k),
            (Some(s), false) => {
                if best.is_none_or(|(a, b)| k - s > b - a) {
                    best = Some((s, k));
                }
                start = None;
            }
            _ => {}
        }
    }
    match best {
        Some((a, b)) => (a + b - 1) / 2,
        None => (q.start..q.end)
            .min_by(|&a, &b| speed[a].total_cmp(&speed[b]))
            .unwrap_or(q.start),
    }
}

/// Cuts `traj` into `count` subtasks that tile it from shortly before its first movement to
/// shortly after its last (see the module's choice): sample ranges in order, adjacent ranges
/// sharing their boundary sample so the subtasks chain.
pub fn segment_into(
    traj: &Trajectory,
    count: usize,
    opts: &SegmentationOptions,
) -> Result<Vec<Range<usize>>, SegmentationError> {
    let n = traj.len();
    let times = &traj.times;
    let speed = smoothed_speed(traj, opts.speed_half_window_s);
    let peak = speed.iter().cloned().fold(0.0, f64::max);
    if peak <= 0.0 || count == 0 {
        return Err(SegmentationError::NoMovement);
    }
    let rest_level = opts.rest * peak;
    let moving = opts.threshold * peak;
    let first = speed.iter().position(|v| *v >= moving).expect("peak");
    let last = speed.iter().rposition(|v| *v >= moving).expect("peak");
    // The slow ends: back from the first movement and on from the last until the hand rests,
    // then the margin.
    let rest_before = (0..first)
        .rev()
        .find(|&k| speed[k] < rest_level)
        .unwrap_or(0);
    let rest_after = (last..n).find(|&k| speed[k] < rest_level).unwrap_or(n - 1);
    let start = times.partition_point(|&t| t < times[rest_before] - opts.lead_s);
    let end = times
        .partition_point(|&t| t <= times[rest_after] + opts.tail_s)
        .saturating_sub(1)
        .max(rest_after);
    let mut cuts = vec![start];
    if count > 1 {
        let needed = count - 1;
        let duration = |q: &Quiet| times[q.end] - times[q.start];
        let mut found = 0;
        let mut level = opts.threshold;
        let chosen = loop {
            let mut quiet = interior_quiet(&speed, times, level * peak, opts.min_burst);
            found = found.max(quiet.len());
            if quiet.len() >= needed {
                quiet.sort_by(|a, b| duration(b).total_cmp(&duration(a)));
                if let Some(left_out) = quiet.get(needed) {
                    let (left, chosen) = (duration(left_out), duration(&quiet[needed - 1]));
                    if left >= opts.min_pause_s && left >= opts.ambiguity * chosen {
                        return Err(SegmentationError::Ambiguous {
                            found: quiet.len(),
                            needed,
                            left_out_s: left,
                            chosen_s: chosen,
                        });
                    }
                }
                quiet.truncate(needed);
                break quiet;
            }
            if level >= opts.max_threshold {
                return Err(SegmentationError::TooFewRests { found, needed });
            }
            level = (level * 1.5).min(opts.max_threshold);
        };
        let mut inner: Vec<usize> = chosen
            .into_iter()
            .map(|q| cut_in(q, &speed, rest_level))
            .collect();
        inner.sort_unstable();
        cuts.extend(inner);
    }
    cuts.push(end);
    let ranges: Vec<Range<usize>> = cuts.windows(2).map(|w| w[0]..w[1] + 1).collect();
    if let Some((subtask, r)) = ranges
        .iter()
        .enumerate()
        .find(|(_, r)| r.len() < MIN_SAMPLES)
    {
        return Err(SegmentationError::TooShort {
            subtask,
            samples: r.len(),
        });
    }
    Ok(ranges)
}

/// Where the movement of one subtask's trial begins and ends, s from its first sample: the
/// first and the last sample at or above `threshold` of the subtask's own peak speed. The
/// trials of a subtask are lined up at these landmarks before they are averaged, so a trial
/// that rested longer before moving does not blur the mean's movement (see
/// [`super::preprocess::align_trials`]). A subtask that never moves has none.
pub fn movement_landmarks(subtask: &Trajectory, opts: &SegmentationOptions) -> Vec<f64> {
    let speed = smoothed_speed(subtask, opts.speed_half_window_s);
    let peak = speed.iter().cloned().fold(0.0, f64::max);
    if peak <= 0.0 {
        return Vec::new();
    }
    let level = opts.threshold * peak;
    let first = speed.iter().position(|v| *v >= level).expect("peak");
    let last = speed.iter().rposition(|v| *v >= level).expect("peak");
    let t0 = subtask.times[0];
    vec![subtask.times[first] - t0, subtask.times[last] - t0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn min_jerk(s: f64) -> f64 {
        let s = s.clamp(0.0, 1.0);
        s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    }

    /// Movements of `durations` (s), each to +1 from where the last ended, separated by
    /// `pauses` (s); `lead` s of rest before and after; sampled at `rate`.
    fn reaches(lead: f64, durations: &[f64], pauses: &[f64], rate: f64) -> Trajectory {
        let mut starts = Vec::new();
        let mut t = lead;
        for (i, d) in durations.iter().enumerate() {
            starts.push(t);
            t += d + pauses.get(i).copied().unwrap_or(0.0);
        }
        let total = t + lead;
        let n = (total * rate) as usize + 1;
        let times: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
        let y = times
            .iter()
            .map(|&t| {
                starts
                    .iter()
                    .zip(durations)
                    .map(|(s, d)| min_jerk((t - s) / d))
                    .sum()
            })
            .collect();
        Trajectory::new(vec!["q".into()], times, vec![y]).unwrap()
    }

    #[test]
    fn cuts_in_the_middle_of_each_rest_and_keeps_the_slow_ends() {
        let traj = reaches(0.2, &[1.0, 0.8, 1.2], &[0.5, 0.3], 1000.0);
        let r = segment_into(&traj, 3, &SegmentationOptions::default()).unwrap();
        assert_eq!(r.len(), 3);
        let t = |k: usize| traj.times[k];
        // The hand leaves rest (2 % of the peak speed) at 0.237 s: 0.05 s kept before.
        assert!((t(r[0].start) - 0.187).abs() < 0.01, "{}", t(r[0].start));
        // The trailing rest is shorter than the half second kept.
        assert_eq!(r[2].end, traj.len());
        // Adjacent subtasks share their cut, in the middle of the rest: at rest (2 % of the
        // peak speed) from 1.163 to 1.729 s and from 2.471 to 2.844 s.
        assert_eq!(r[0].end - 1, r[1].start);
        assert!((t(r[1].start) - 1.446).abs() < 0.01, "{}", t(r[1].start));
        assert!((t(r[2].start) - 2.657).abs() < 0.01, "{}", t(r[2].start));
        // Each subtask ends where its movement really ended.
        for (i, range) in r.iter().enumerate() {
            let end = traj.columns[0][range.end - 1];
            assert!((end - (i + 1) as f64).abs() < 1e-9, "{i}: {end}");
        }
    }

    #[test]
    fn a_long_rest_before_and_after_is_trimmed() {
        let traj = reaches(3.0, &[1.0, 1.0], &[0.6], 200.0);
        let opts = SegmentationOptions::default();
        let r = segment_into(&traj, 2, &opts).unwrap();
        let t = |k: usize| traj.times[k];
        // The hand leaves rest (2 % of the peak speed) a little after 3 s.
        assert!(
            t(r[0].start) > 2.9 && t(r[0].start) < 3.04,
            "{}",
            t(r[0].start)
        );
        let last_end = t(r[1].end - 1);
        assert!(last_end > 5.6 + 0.4 && last_end < 5.6 + 0.6, "{last_end}");
        assert!((traj.columns[0][r[1].end - 1] - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_brief_dip_inside_a_movement_is_not_a_rest() {
        // Three movements; the first is two strokes back to back (its speed dips to zero for an
        // instant), the rests are 0.5 s.
        let traj = reaches(0.1, &[0.5, 0.5, 1.0, 1.0], &[0.0, 0.5, 0.5], 500.0);
        let r = segment_into(&traj, 3, &SegmentationOptions::default()).unwrap();
        let ends: Vec<f64> = r.iter().map(|r| traj.columns[0][r.end - 1]).collect();
        assert!((ends[0] - 2.0).abs() < 1e-6, "{ends:?}");
        assert!((ends[1] - 3.0).abs() < 1e-6, "{ends:?}");
    }

    #[test]
    fn flowing_subtasks_are_cut_where_they_meet() {
        // No rest between two movements: the speed touches rest only for an instant.
        let traj = reaches(0.3, &[1.0, 1.0], &[0.0], 500.0);
        let r = segment_into(&traj, 2, &SegmentationOptions::default()).unwrap();
        let cut = traj.times[r[1].start];
        assert!((cut - 1.3).abs() < 0.01, "{cut}");
    }

    #[test]
    fn too_many_or_too_few_rests_are_refused() {
        let traj = reaches(0.2, &[1.0, 1.0, 1.0, 1.0], &[0.5, 0.5, 0.5], 500.0);
        let opts = SegmentationOptions::default();
        assert!(matches!(
            segment_into(&traj, 3, &opts),
            Err(SegmentationError::Ambiguous {
                found: 3,
                needed: 2,
                ..
            })
        ));
        assert!(matches!(
            segment_into(&traj, 6, &opts),
            Err(SegmentationError::TooFewRests {
                found: 3,
                needed: 5
            })
        ));
        assert_eq!(segment_into(&traj, 4, &opts).unwrap().len(), 4);
        let still = Trajectory::new(
            vec!["q".into()],
            traj.times.clone(),
            vec![vec![1.0; traj.len()]],
        )
        .unwrap();
        assert_eq!(
            segment_into(&still, 2, &opts),
            Err(SegmentationError::NoMovement)
        );
    }

    #[test]
    fn landmarks_are_where_the_movement_begins_and_ends() {
        let traj = reaches(0.4, &[1.0], &[], 1000.0);
        let l = movement_landmarks(&traj, &SegmentationOptions::default());
        // Minimum-jerk speed is 10 % of its peak at s ~ 0.0861 and s ~ 0.9139.
        assert!((l[0] - 0.4861).abs() < 0.01, "{l:?}");
        assert!((l[1] - 1.3139).abs() < 0.01, "{l:?}");
    }
}
