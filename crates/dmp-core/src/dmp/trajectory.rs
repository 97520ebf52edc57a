//! A sampled, multi-dimensional trajectory: the input of learning and preprocessing.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::DmpError;

/// The fewest samples a demonstration may have: the derivatives of the learning scheme need three,
/// and anything shorter than this cannot describe a movement.
pub const MIN_SAMPLES: usize = 10;

/// Positions sampled at strictly increasing times, stored column by column (one column per
/// dimension), because learning and preprocessing work on one dimension at a time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub names: Vec<String>,
    pub times: Vec<f64>,
    pub columns: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Builds a validated trajectory: at least [`MIN_SAMPLES`] samples, finite values, strictly
    /// increasing time, one name per column and columns as long as the time vector.
    pub fn new(
        names: Vec<String>,
        times: Vec<f64>,
        columns: Vec<Vec<f64>>,
    ) -> Result<Self, DmpError> {
        if names.len() != columns.len() {
            return Err(DmpError::Inconsistent(format!(
                "{} column names for {} columns",
                names.len(),
                columns.len()
            )));
        }
        if columns.is_empty() {
            return Err(DmpError::Inconsistent("no data columns".into()));
        }
        if times.len() < MIN_SAMPLES {
            return Err(DmpError::TooFewSamples {
                got: times.len(),
                needed: MIN_SAMPLES,
            });
        }
        for (name, column) in names.iter().zip(&columns) {
            if column.len() != times.len() {
                return Err(DmpError::Inconsistent(format!(
                    "column '{name}' has {} samples, time has {}",
                    column.len(),
                    times.len()
                )));
            }
            if let Some(sample) = column.iter().position(|v| !v.is_finite()) {
                return Err(DmpError::NotFinite {
                    column: name.clone(),
                    sample,
                });
            }
        }
        if let Some(sample) = times.iter().position(|v| !v.is_finite()) {
            return Err(DmpError::NotFinite {
                column: "t".into(),
                sample,
            });
        }
        if let Some(k) = (1..times.len()).find(|&k| times[k] <= times[k - 1]) {
            return Err(DmpError::TimeNotIncreasing {
                sample: k,
                previous: times[k - 1],
                current: times[k],
            });
        }
        Ok(Self {
            names,
            times,
            columns,
        })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True when there are no samples (never for a validated trajectory).
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Number of dimensions (columns).
    pub fn dims(&self) -> usize {
        self.columns.len()
    }

    /// Time from the first to the last sample, in seconds.
    pub fn duration(&self) -> f64 {
        self.times[self.times.len() - 1] - self.times[0]
    }

    /// One dimension's samples.
    pub fn column(&self, dim: usize) -> &[f64] {
        &self.columns[dim]
    }

    /// The samples in `range`, with time shifted so that the slice starts at zero.
    pub fn slice(&self, range: Range<usize>) -> Trajectory {
        let t0 = self.times[range.start];
        Trajectory {
            names: self.names.clone(),
            times: self.times[range.clone()].iter().map(|t| t - t0).collect(),
            columns: self
                .columns
                .iter()
                .map(|c| c[range.clone()].to_vec())
                .collect(),
        }
    }

    /// Normalised sample times `s_k = (t_k - t_0) / T` in [0, 1].
    pub fn normalised_times(&self) -> Vec<f64> {
        let t0 = self.times[0];
        let duration = self.duration();
        self.times.iter().map(|t| (t - t0) / duration).collect()
    }

    /// True when the sampling interval is constant to a relative 1e-6, so that the fast
    /// uniform-grid paths of the basis functions apply.
    pub fn is_uniform(&self) -> bool {
        is_uniform(&self.times)
    }
}

/// True when consecutive differences of `times` agree to a relative 1e-6.
pub fn is_uniform(times: &[f64]) -> bool {
    if times.len() < 3 {
        return true;
    }
    let mean = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
    times
        .windows(2)
        .all(|w| ((w[1] - w[0]) - mean).abs() <= 1e-6 * mean)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(n: usize) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let y = t.iter().map(|t| t * 2.0).collect();
        (t, y)
    }

    #[test]
    fn refuses_what_cannot_be_learned() {
        let (t, y) = ramp(5);
        assert!(matches!(
            Trajectory::new(vec!["a".into()], t, vec![y]),
            Err(DmpError::TooFewSamples { got: 5, .. })
        ));
        let (t, mut y) = ramp(20);
        y[7] = f64::NAN;
        assert!(matches!(
            Trajectory::new(vec!["a".into()], t, vec![y]),
            Err(DmpError::NotFinite { sample: 7, .. })
        ));
        let (mut t, y) = ramp(20);
        t[4] = t[3];
        assert!(matches!(
            Trajectory::new(vec!["a".into()], t, vec![y]),
            Err(DmpError::TimeNotIncreasing { sample: 4, .. })
        ));
        let (t, y) = ramp(20);
        assert!(matches!(
            Trajectory::new(vec!["a".into()], t, vec![y[..19].to_vec()]),
            Err(DmpError::Inconsistent(_))
        ));
    }

    #[test]
    fn slice_restarts_time_at_zero() {
        let (t, y) = ramp(20);
        let traj = Trajectory::new(vec!["a".into()], t, vec![y]).unwrap();
        let part = traj.slice(5..15);
        assert_eq!(part.len(), 10);
        assert_eq!(part.times[0], 0.0);
        assert!((part.columns[0][0] - 0.1).abs() < 1e-12);
        assert!(traj.is_uniform());
    }
}
