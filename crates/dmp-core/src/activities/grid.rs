//! The grid of object positions of the generalisation check (the paper's second session): a
//! square of `size x size` positions `spacing_m` apart on the table plane, centred on the
//! recorded position, which itself is left out (5 x 5 at 0.1 m: 24 displaced positions).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The grid's shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Grid {
    /// Positions per side; odd, so that the recorded position is the centre.
    pub size: usize,
    /// Distance between neighbouring positions, m.
    pub spacing_m: f64,
}

impl Default for Grid {
    fn default() -> Self {
        Self {
            size: 5,
            spacing_m: 0.1,
        }
    }
}

/// Largest grid side accepted (a check of 120 positions).
pub const MAX_GRID_SIZE: usize = 11;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum GridError {
    #[error("the grid size must be odd and between 3 and {MAX_GRID_SIZE}, not {0}")]
    Size(usize),
    #[error("the grid spacing must be between 0 and 0.5 m, not {0}")]
    Spacing(f64),
}

impl Grid {
    pub fn validate(&self) -> Result<(), GridError> {
        if self.size % 2 == 0 || !(3..=MAX_GRID_SIZE).contains(&self.size) {
            return Err(GridError::Size(self.size));
        }
        if !(self.spacing_m.is_finite() && self.spacing_m > 0.0 && self.spacing_m <= 0.5) {
            return Err(GridError::Spacing(self.spacing_m));
        }
        Ok(())
    }

    /// Every displacement of the grid except zero, row by row (x, then y), in the base frame.
    pub fn displacements(&self) -> Vec<Vector3<f64>> {
        let half = (self.size / 2) as i64;
        let mut out = Vec::with_capacity(self.size * self.size - 1);
        for i in -half..=half {
            for j in -half..=half {
                if i != 0 || j != 0 {
                    out.push(Vector3::new(
                        i as f64 * self.spacing_m,
                        j as f64 * self.spacing_m,
                        0.0,
                    ));
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_the_papers_24_positions() {
        let d = Grid::default().displacements();
        assert_eq!(d.len(), 24);
        assert!(d.iter().all(|v| v.norm() > 0.05 && v.z == 0.0));
        let max = d
            .iter()
            .map(|v| v.x.abs().max(v.y.abs()))
            .fold(0.0, f64::max);
        assert!((max - 0.2).abs() < 1e-12);
        for (k, a) in d.iter().enumerate() {
            assert!(d[k + 1..].iter().all(|b| (a - b).norm() > 0.09));
        }
    }

    #[test]
    fn bad_grids_are_refused() {
        assert!(Grid {
            size: 4,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(Grid {
            size: 13,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(Grid {
            spacing_m: 0.0,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(Grid {
            spacing_m: f64::NAN,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(Grid::default().validate().is_ok());
    }
}
