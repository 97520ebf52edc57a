//! The measure of "the shape stays the patient's": the hand's speed profile over a subtask,
//! compared with the demonstration's by correlation.
//!
//! **Choice: the hand's linear speed over normalised time.** A DMP moved to a new goal keeps
//! its timing (when the hand accelerates, peaks and slows down) while its path bends; per-joint
//! profiles change sign or vanish when the goal moves (a joint that barely moved in the
//! demonstration may move the other way), so they would call a faithful plan unfaithful. The
//! hand's speed profile is what makes a movement look like this patient's (Flash and Hogan's
//! bell, its skew, where it pauses), and it does not depend on the path's direction. Profiles
//! are resampled to [`PROFILE_SAMPLES`] points of normalised time and scaled to a peak of 1, so
//! a plan of another duration or length compares by shape alone; the comparison is Pearson's
//! correlation coefficient.

use nalgebra::Vector3;

/// Samples of a stored speed profile.
pub const PROFILE_SAMPLES: usize = 50;

/// The hand's speed along `positions` sampled at `times` (central differences), resampled to
/// [`PROFILE_SAMPLES`] points of normalised time and divided by its peak (all zeros for a hand
/// that does not move). Fewer than 3 samples give all zeros.
pub fn speed_profile(times: &[f64], positions: &[Vector3<f64>]) -> Vec<f64> {
    let n = times.len().min(positions.len());
    if n < 3 || times[n - 1] <= times[0] {
        return vec![0.0; PROFILE_SAMPLES];
    }
    let speed: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            (positions[b] - positions[a]).norm() / (times[b] - times[a])
        })
        .collect();
    let (t0, t1) = (times[0], times[n - 1]);
    let mut j = 0;
    let mut out: Vec<f64> = (0..PROFILE_SAMPLES)
        .map(|k| {
            let t = t0 + (t1 - t0) * k as f64 / (PROFILE_SAMPLES - 1) as f64;
            while j + 2 < n && times[j + 1] < t {
                j += 1;
            }
            let span = times[j + 1] - times[j];
            let f = ((t - times[j]) / span).clamp(0.0, 1.0);
            speed[j] + f * (speed[j + 1] - speed[j])
        })
        .collect();
    let peak = out.iter().cloned().fold(0.0, f64::max);
    if peak > 0.0 {
        out.iter_mut().for_each(|v| *v /= peak);
    }
    out
}

/// Pearson's correlation of two profiles of equal length; 0 if either is constant.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n < 2 {
        return 0.0;
    }
    let (a, b) = (&a[..n], &b[..n]);
    let ma = a.iter().sum::<f64>() / n as f64;
    let mb = b.iter().sum::<f64>() / n as f64;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return 0.0;
    }
    sab / (saa * sbb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activities::synthetic::path::min_jerk;

    fn line(length: f64, duration: f64, n: usize, warp: impl Fn(f64) -> f64) -> Vec<f64> {
        let times: Vec<f64> = (0..n)
            .map(|k| duration * k as f64 / (n - 1) as f64)
            .collect();
        let pos: Vec<Vector3<f64>> = times
            .iter()
            .map(|t| Vector3::new(length * warp(t / duration), 0.0, 0.0))
            .collect();
        speed_profile(&times, &pos)
    }

    #[test]
    fn a_bell_is_a_bell_whatever_its_length_and_duration() {
        let a = line(0.3, 1.5, 300, min_jerk);
        let b = line(0.6, 2.7, 1000, min_jerk);
        assert!(correlation(&a, &b) > 0.999);
        assert!((a.iter().cloned().fold(0.0, f64::max) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn another_timing_correlates_less() {
        let bell = line(0.3, 1.5, 300, min_jerk);
        // Constant speed: a trapezoid-free ramp, nothing like a bell.
        let flat = line(0.3, 1.5, 300, |u| u);
        // A bell whose peak comes early (a skewed reach).
        let early = line(0.3, 1.5, 300, |u| min_jerk(u.powf(0.6)));
        assert!(correlation(&bell, &flat).abs() < 0.5);
        let c = correlation(&bell, &early);
        assert!(c < 0.97 && c > 0.3, "{c}");
        assert_eq!(correlation(&[1.0; 5], &[0.0, 1.0, 2.0, 3.0, 4.0]), 0.0);
    }

    #[test]
    fn a_still_hand_has_a_zero_profile() {
        let times = [0.0, 0.1, 0.2, 0.3];
        let pos = [Vector3::zeros(); 4];
        assert!(speed_profile(&times, &pos).iter().all(|v| *v == 0.0));
        assert_eq!(speed_profile(&times[..2], &pos[..2]).len(), PROFILE_SAMPLES);
    }
}
