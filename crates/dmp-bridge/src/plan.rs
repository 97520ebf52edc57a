//! A joint plan ready to stream: resampled to the KRC's command cycle.
//!
//! The service plans at its own time step (100 Hz by default); the KRC wants a setpoint
//! every `desiredCmdSampleTime`. Resampling uses cubic Hermite interpolation with the plan's
//! own velocities where it has them (position and velocity continuous, so the per-cycle
//! steps are as smooth as the plan), linear interpolation otherwise. It runs on the HTTP
//! side, so the real-time loop only indexes a ready vector.

use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum PlanError {
    #[error("a plan needs at least 2 samples")]
    TooShort,
    #[error("plan rows must have 7 joint values")]
    Width,
    #[error("plan times must be finite and strictly increasing")]
    Times,
    #[error("plan values must be finite")]
    NotFinite,
    #[error("cycle {0} s is not in (0, 0.1]")]
    Cycle(f64),
}

/// Setpoints one command cycle apart, rad.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPlan {
    pub cycle_s: f64,
    pub setpoints: Vec<[f64; 7]>,
}

impl JointPlan {
    pub fn start(&self) -> [f64; 7] {
        self.setpoints[0]
    }
    pub fn end(&self) -> [f64; 7] {
        *self.setpoints.last().expect("never empty")
    }
    pub fn len(&self) -> usize {
        self.setpoints.len()
    }
    pub fn is_empty(&self) -> bool {
        self.setpoints.is_empty()
    }
    pub fn duration(&self) -> f64 {
        (self.len() - 1) as f64 * self.cycle_s
    }
}

/// Resamples `positions` (rows of 7) at `times` to one setpoint every `cycle_s`, ending
/// exactly on the last sample.
pub fn resample(
    times: &[f64],
    positions: &[Vec<f64>],
    velocities: Option<&[Vec<f64>]>,
    cycle_s: f64,
) -> Result<JointPlan, PlanError> {
    if !(cycle_s.is_finite() && cycle_s > 0.0 && cycle_s <= 0.1) {
        return Err(PlanError::Cycle(cycle_s));
    }
    let n = times.len();
    if n < 2 || positions.len() != n {
        return Err(PlanError::TooShort);
    }
    if positions.iter().any(|r| r.len() != 7)
        || velocities.is_some_and(|v| v.len() != n || v.iter().any(|r| r.len() != 7))
    {
        return Err(PlanError::Width);
    }
    if !times.iter().all(|t| t.is_finite()) || times.windows(2).any(|w| w[1] <= w[0]) {
        return Err(PlanError::Times);
    }
    let finite = |rows: &[Vec<f64>]| rows.iter().flatten().all(|v| v.is_finite());
    if !finite(positions) || velocities.is_some_and(|v| !finite(v)) {
        return Err(PlanError::NotFinite);
    }
    let t0 = times[0];
    let total = times[n - 1] - t0;
    let steps = (total / cycle_s).ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(steps + 1);
    let mut k = 1;
    for s in 0..=steps {
        let t = (t0 + s as f64 * cycle_s).min(times[n - 1]);
        while k < n - 1 && times[k] < t {
            k += 1;
        }
        let (ta, tb) = (times[k - 1], times[k]);
        let h = tb - ta;
        let u = ((t - ta) / h).clamp(0.0, 1.0);
        let (pa, pb) = (&positions[k - 1], &positions[k]);
        let row = std::array::from_fn(|j| match velocities {
            Some(v) => {
                let (u2, u3) = (u * u, u * u * u);
                let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
                let h10 = u3 - 2.0 * u2 + u;
                let h01 = -2.0 * u3 + 3.0 * u2;
                let h11 = u3 - u2;
                h00 * pa[j] + h10 * h * v[k - 1][j] + h01 * pb[j] + h11 * h * v[k][j]
            }
            None => pa[j] + u * (pb[j] - pa[j]),
        });
        out.push(row);
    }
    Ok(JointPlan {
        cycle_s,
        setpoints: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(n: usize, dt: f64) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let p = t.iter().map(|&t| vec![t.sin(); 7]).collect();
        let v = t.iter().map(|&t| vec![t.cos(); 7]).collect();
        (t, p, v)
    }

    #[test]
    fn hermite_matches_a_smooth_curve_between_samples() {
        let (t, p, v) = ramp(101, 0.01);
        let plan = resample(&t, &p, Some(&v), 0.001).unwrap();
        assert_eq!(plan.len(), 1001);
        for (i, q) in plan.setpoints.iter().enumerate() {
            let exact = (i as f64 * 0.001).sin();
            assert!((q[3] - exact).abs() < 1e-8, "{i}: {} vs {exact}", q[3]);
        }
        assert_eq!(plan.end(), [1f64.sin(); 7]);
        let lin = resample(&t, &p, None, 0.004).unwrap();
        assert!((lin.setpoints[1][0] - 0.004f64.sin()).abs() < 1e-5);
        assert_eq!(lin.end(), [1f64.sin(); 7]);
        assert!((lin.duration() - 1.0).abs() < 0.004 + 1e-12);
    }

    #[test]
    fn bad_plans_are_refused() {
        let (t, p, _) = ramp(5, 0.01);
        assert_eq!(
            resample(&t[..1], &p[..1], None, 0.001),
            Err(PlanError::TooShort)
        );
        assert_eq!(resample(&t, &p, None, 0.0), Err(PlanError::Cycle(0.0)));
        let mut bad = p.clone();
        bad[2][3] = f64::NAN;
        assert_eq!(resample(&t, &bad, None, 0.001), Err(PlanError::NotFinite));
        let mut tt = t.clone();
        tt[3] = tt[2];
        assert_eq!(resample(&tt, &p, None, 0.001), Err(PlanError::Times));
        let mut w = p.clone();
        w[0].pop();
        assert_eq!(resample(&t, &w, None, 0.001), Err(PlanError::Width));
    }
}
