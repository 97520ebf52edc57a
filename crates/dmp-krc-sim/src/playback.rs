//! Joint trajectories the simulated arm plays back in monitor mode, as a therapist guiding
//! the passive (gravity-compensated) arm would move it: from a CSV recording, or generated.

use dmp_core::csv_table::{read_trajectory, CsvError};
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PlaybackError {
    #[error(transparent)]
    Csv(#[from] CsvError),
    #[error("a playback needs exactly 7 joint columns after t, found {0}")]
    Columns(usize),
    #[error("a playback needs at least 2 samples")]
    TooShort,
}

/// A joint trajectory sampled at increasing times (s from its start), rad.
#[derive(Debug, Clone, PartialEq)]
pub struct Playback {
    pub times: Vec<f64>,
    pub joints: Vec<[f64; 7]>,
}

impl Playback {
    pub fn new(times: Vec<f64>, joints: Vec<[f64; 7]>) -> Result<Playback, PlaybackError> {
        if times.len() < 2 || times.len() != joints.len() {
            return Err(PlaybackError::TooShort);
        }
        let t0 = times[0];
        Ok(Playback {
            times: times.into_iter().map(|t| t - t0).collect(),
            joints,
        })
    }

    /// Reads `t,j1..j7` CSV (the format `dmp-planner rollout` writes and uploads take).
    pub fn from_csv(path: &Path) -> Result<Playback, PlaybackError> {
        let traj = read_trajectory(path)?;
        if traj.dims() != 7 {
            return Err(PlaybackError::Columns(traj.dims()));
        }
        let joints = (0..traj.len())
            .map(|k| std::array::from_fn(|j| traj.columns[j][k]))
            .collect();
        Playback::new(traj.times.clone(), joints)
    }

    pub fn duration(&self) -> f64 {
        *self.times.last().expect("at least two samples")
    }

    /// Joint angles at `t` seconds from the start, linearly interpolated, held at the ends.
    pub fn at(&self, t: f64) -> [f64; 7] {
        let n = self.times.len();
        if t <= 0.0 {
            return self.joints[0];
        }
        if t >= self.times[n - 1] {
            return self.joints[n - 1];
        }
        let k = self.times.partition_point(|&x| x <= t).clamp(1, n - 1);
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        std::array::from_fn(|j| {
            self.joints[k - 1][j] + s * (self.joints[k][j] - self.joints[k - 1][j])
        })
    }

    /// As `t,j1..j7` CSV.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("t,j1,j2,j3,j4,j5,j6,j7\n");
        for (t, q) in self.times.iter().zip(&self.joints) {
            s.push_str(&format!("{t:.6}"));
            for v in q {
                s.push_str(&format!(",{v:.9}"));
            }
            s.push('\n');
        }
        s
    }
}

/// A generated human-guided reach: a minimum-jerk movement from `start` to `goal` over
/// `duration` seconds, with what distinguishes a guided arm from a planned one: the
/// velocity peak slightly early (people accelerate faster than they decelerate), a small
/// path curvature on every joint, and a 9 Hz tremor of `tremor_rad` amplitude that fades in
/// and out with the movement. Held still for `hold_s` at both ends. Sampled every `dt`.
pub fn human_guided_reach(
    start: [f64; 7],
    goal: [f64; 7],
    duration: f64,
    hold_s: f64,
    tremor_rad: f64,
    dt: f64,
) -> Playback {
    let total = duration + 2.0 * hold_s;
    let n = (total / dt).round() as usize + 1;
    let mut times = Vec::with_capacity(n);
    let mut joints = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * dt;
        let s = ((t - hold_s) / duration).clamp(0.0, 1.0);
        // Skewed time: s^0.85 moves the velocity peak before the middle.
        let u = s.powf(0.85);
        let a = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
        let bell = (std::f64::consts::PI * s).sin();
        let q = std::array::from_fn(|j| {
            let curve = 0.04 * bell * ((j as f64) * 0.9).cos();
            let tremor =
                tremor_rad * bell * (2.0 * std::f64::consts::PI * 9.0 * t + j as f64).sin();
            start[j] + a * (goal[j] - start[j]) + curve + tremor
        });
        times.push(t);
        joints.push(q);
    }
    Playback { times, joints }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_holds_the_ends() {
        let p = Playback::new(vec![1.0, 2.0, 3.0], vec![[0.0; 7], [1.0; 7], [3.0; 7]]).unwrap();
        assert_eq!(p.duration(), 2.0);
        assert_eq!(p.at(-1.0), [0.0; 7]);
        assert_eq!(p.at(0.5), [0.5; 7]);
        assert_eq!(p.at(1.5), [2.0; 7]);
        assert_eq!(p.at(9.0), [3.0; 7]);
    }

    #[test]
    fn generated_reach_starts_and_ends_where_asked() {
        let start = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
        let goal = [0.4, 0.6, -0.2, -0.8, 0.3, 0.3, 0.4];
        let p = human_guided_reach(start, goal, 1.5, 0.2, 2e-4, 0.002);
        for j in 0..7 {
            assert!((p.joints[0][j] - start[j]).abs() < 1e-12);
            assert!((p.joints.last().unwrap()[j] - goal[j]).abs() < 1e-9);
        }
        // Smooth enough to guide: no step over 3 mrad per 2 ms sample.
        for w in p.joints.windows(2) {
            for (a, b) in w[0].iter().zip(&w[1]) {
                assert!((b - a).abs() < 3e-3);
            }
        }
        let csv = p.to_csv();
        assert!(csv.starts_with("t,j1,j2,j3,j4,j5,j6,j7\n0.000000,"));
    }
}
