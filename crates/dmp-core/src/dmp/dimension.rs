//! One learned dimension: start, goal, amplitude rule and forcing term; and the fitting of it to a
//! demonstration (paper eq. 10-12).

use std::cell::{OnceCell, RefCell};
use std::collections::HashMap;
use std::rc::Rc;

use serde::{Deserialize, Serialize};

use super::amplitude::Amplitude;
use super::basis::{BasisRows, Kernels};
use super::critical_points::{critical_points, CriticalPoint, CriticalPointOptions};
use super::derivatives::derivatives;
use super::forcing::ForcingTerm;
use super::layout::{kernels, LayoutKind, LayoutParams};
use super::metrics::{self, Nde};
use super::phase::PhaseSystem;
use super::regression::{self, LeastSquares, RegressionKind};
use super::transformation::{Boundary, TransformationSystem};
use super::DmpError;

/// A learned dimension of a primitive. Time-related parts (duration, phase, gains) are shared by
/// all dimensions and live in [`super::Primitive`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DimensionPrimitive {
    pub name: String,
    /// Demonstrated start `y0`.
    pub start: f64,
    /// Demonstrated goal `g`.
    pub goal: f64,
    /// Demonstrated initial velocity (units per second): a demonstration that starts moving
    /// cannot be followed by a system that starts at rest.
    pub start_velocity: f64,
    pub amplitude: Amplitude,
    pub layout: LayoutKind,
    /// The critical points the layout was built around (empty for equal layouts' purposes).
    pub critical_points: Vec<CriticalPoint>,
    pub forcing: ForcingTerm,
}

impl DimensionPrimitive {
    /// Number of learned weights.
    pub fn parameter_count(&self) -> usize {
        self.forcing.parameter_count()
    }

    /// Forcing-term values at normalised times `s` (phase `x`), for start `y0` and goal `g`.
    pub fn forcing_values(&self, s: &[f64], x: &[f64], y0: f64, goal: f64) -> Vec<f64> {
        self.forcing.values(s, x, self.amplitude.value(y0, goal))
    }

    /// The initial velocity that keeps the demonstrated shape for start `y0`, goal `g` and
    /// duration `tau` (demonstrated duration `tau_demo`): the system is linear, so scaling the
    /// forcing term and the initial state by the same factor scales the whole movement.
    pub fn scaled_start_velocity(&self, y0: f64, goal: f64, tau: f64, tau_demo: f64) -> f64 {
        let spatial = match self.amplitude {
            Amplitude::GoalOffset { demo_offset } => (goal - y0) / demo_offset,
            Amplitude::RangeOfMotion { .. } => 1.0,
        };
        self.start_velocity * spatial * tau_demo / tau
    }
}

/// How one fit is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    pub layout: LayoutKind,
    pub regression: RegressionKind,
    pub layout_params: LayoutParams,
    pub ridge: f64,
}

/// Reconstruction quality of a fit on its own demonstration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub nde: Nde,
    pub msi: f64,
}

/// Kernels of one count on one demonstration's grid, with their activations and, for least
/// squares, the factorised normal equations: everything a fit needs that does not depend on the
/// dimension's values.
pub struct Design {
    pub kernels: Kernels,
    pub rows: BasisRows,
    least_squares: OnceCell<Result<LeastSquares, DmpError>>,
}

/// Designs by kernel count for one grid and layout, built on first use. Dimensions whose layout
/// does not depend on their values (equal spacing) share one cache; an optimized layout has one
/// per dimension, around that dimension's critical points.
pub struct DesignCache<'a> {
    s: &'a [f64],
    x: &'a [f64],
    settings: FitSettings,
    phase: PhaseSystem,
    critical_s: Vec<f64>,
    designs: RefCell<HashMap<usize, Rc<Design>>>,
}

impl<'a> DesignCache<'a> {
    /// A cache for the grid `s` (phase `x`) and `critical_s` (used by the optimized layout).
    pub fn new(
        s: &'a [f64],
        x: &'a [f64],
        settings: FitSettings,
        phase: PhaseSystem,
        critical_s: Vec<f64>,
    ) -> Self {
        Self {
            s,
            x,
            settings,
            phase,
            critical_s,
            designs: RefCell::new(HashMap::new()),
        }
    }

    /// The design with `n` kernels.
    pub fn get(&self, n: usize) -> Result<Rc<Design>, DmpError> {
        if let Some(d) = self.designs.borrow().get(&n) {
            return Ok(d.clone());
        }
        let kernels = kernels(
            self.settings.layout,
            n,
            &self.critical_s,
            &self.settings.layout_params,
            &self.phase,
        )?;
        let rows = kernels.rows(self.s);
        let design = Rc::new(Design {
            kernels,
            rows,
            least_squares: OnceCell::new(),
        });
        self.designs.borrow_mut().insert(n, design.clone());
        Ok(design)
    }

    /// The factorised least-squares problem of `design`, built on first use.
    pub fn least_squares(
        &self,
        design: &'_ Design,
        samples: usize,
    ) -> Result<LeastSquares, DmpError> {
        design
            .least_squares
            .get_or_init(|| LeastSquares::new(&design.rows, self.x, samples, self.settings.ridge))
            .clone()
    }

    /// The settings the cache's designs are built for.
    pub fn settings(&self) -> &FitSettings {
        &self.settings
    }

    /// Weights for `target` (all but the last sample) with `amplitude`.
    fn weights(
        &self,
        design: &Design,
        amplitude: f64,
        target: &[f64],
    ) -> Result<Vec<f64>, DmpError> {
        match self.settings.regression {
            RegressionKind::Lwr => Ok(regression::lwr(&design.rows, self.x, amplitude, target)),
            RegressionKind::Ls => Ok(self.least_squares(design, target.len())?.solve(
                &design.rows,
                self.x,
                amplitude,
                target,
            )),
        }
    }
}

/// Everything about one demonstrated dimension that does not depend on the kernel count:
/// computed once, reused by every fit of the kernel-count search.
pub struct DimensionFit<'a> {
    name: &'a str,
    times: &'a [f64],
    s: &'a [f64],
    x: &'a [f64],
    y: &'a [f64],
    acceleration: Vec<f64>,
    target: Vec<f64>,
    amplitude: Amplitude,
    start_velocity: f64,
    critical_points: Vec<CriticalPoint>,
    tau: f64,
    system: TransformationSystem,
}

impl<'a> DimensionFit<'a> {
    /// Prepares the forcing-term target of eq. 10 for samples `y` at `times` (normalised times
    /// `s`, phase `x`), with derivatives from [`super::derivatives`]. Critical points are found
    /// only when `critical` is given (the optimized layout needs them, the others do not).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &'a str,
        times: &'a [f64],
        s: &'a [f64],
        x: &'a [f64],
        y: &'a [f64],
        system: TransformationSystem,
        critical: Option<&CriticalPointOptions>,
    ) -> Self {
        let n = y.len();
        let tau = times[n - 1] - times[0];
        let (v, a) = derivatives(times, y);
        let (y0, goal) = (y[0], y[n - 1]);
        let target: Vec<f64> = (0..n)
            .map(|k| tau * tau * a[k] - system.spring(goal, y[k], tau * v[k]))
            .collect();
        let amplitude = Amplitude::choose(y0, goal, metrics::range_of_motion(y));
        let critical_points = critical
            .map(|c| critical_points(s, y, c))
            .unwrap_or_default();
        Self {
            name,
            times,
            s,
            x,
            y,
            acceleration: a,
            target,
            amplitude,
            start_velocity: v[0],
            critical_points,
            tau,
            system,
        }
    }

    /// Critical points found in the demonstration.
    pub fn critical_points(&self) -> &[CriticalPoint] {
        &self.critical_points
    }

    /// Normalised times of this dimension's critical points.
    pub fn critical_times(&self) -> Vec<f64> {
        self.critical_points.iter().map(|p| p.s).collect()
    }

    /// A design cache of this dimension's own (needed by layouts that use critical points).
    pub fn own_cache(&self, settings: FitSettings, phase: PhaseSystem) -> DesignCache<'a> {
        DesignCache::new(self.s, self.x, settings, phase, self.critical_times())
    }

    /// Fits `n` kernels from `cache` and evaluates the reconstruction.
    pub fn fit(
        &self,
        n: usize,
        cache: &DesignCache,
    ) -> Result<(DimensionPrimitive, Evaluation), DmpError> {
        let (dim, design) = self.weights_only(n, cache)?;
        let amplitude = self.amplitude.value(dim.start, dim.goal);
        let forcing = dim.forcing.values_on(&design.rows, self.x, amplitude);
        let evaluation = self.evaluate(&dim, &forcing);
        Ok((dim, evaluation))
    }

    /// Fits `n` kernels from `cache` without reconstructing the demonstration: the weights
    /// alone, for callers that need no error report.
    pub fn weights_only(
        &self,
        n: usize,
        cache: &DesignCache,
    ) -> Result<(DimensionPrimitive, Rc<Design>), DmpError> {
        let design = cache.get(n)?;
        let weights = cache.weights(&design, self.amplitude_value(), self.target())?;
        Ok((
            self.primitive(weights, &design, cache.settings().layout),
            design,
        ))
    }

    /// The forcing-term target of eq. 10 at every sample but the last (which has no next step:
    /// its target would be an extrapolation, so learning leaves it out).
    pub fn target(&self) -> &[f64] {
        &self.target[..self.y.len() - 1]
    }

    /// The amplitude of the forcing term for the demonstration's own start and goal.
    pub fn amplitude_value(&self) -> f64 {
        self.amplitude.value(self.y[0], self.y[self.y.len() - 1])
    }

    /// The learned dimension with `weights` on `design`'s kernels.
    pub fn primitive(
        &self,
        weights: Vec<f64>,
        design: &Design,
        layout: LayoutKind,
    ) -> DimensionPrimitive {
        DimensionPrimitive {
            name: self.name.to_string(),
            start: self.y[0],
            goal: self.y[self.y.len() - 1],
            start_velocity: self.start_velocity,
            amplitude: self.amplitude,
            layout,
            critical_points: if layout == LayoutKind::Optimized {
                self.critical_points.clone()
            } else {
                Vec::new()
            },
            forcing: ForcingTerm {
                kernels: design.kernels.clone(),
                weights,
            },
        }
    }

    /// Rolls `dim` out on the demonstration's own sample times (with `forcing` there) and
    /// compares.
    pub fn evaluate(&self, dim: &DimensionPrimitive, forcing: &[f64]) -> Evaluation {
        let boundary = Boundary {
            start: dim.start,
            start_velocity: dim.start_velocity,
            goal: dim.goal,
        };
        // NDE (eq. 13) and MSI (eq. 16) accumulated during the integration.
        let m = self.y.len() - 1;
        let (mut k, mut max_error, mut sum_sq, mut style_sq) = (0usize, 0.0f64, 0.0, 0.0);
        self.system
            .euler_visit(self.tau, boundary, self.times, forcing, |y, _, a| {
                let e = (self.y[k] - y).abs();
                max_error = max_error.max(e);
                sum_sq += e * e;
                if k < m {
                    let d = self.acceleration[k] - a;
                    style_sq += d * d;
                }
                k += 1;
            });
        let (normaliser, scale) = metrics::normaliser(self.y);
        let scale = if scale > 0.0 { scale } else { 1.0 };
        Evaluation {
            nde: Nde {
                max: max_error / scale,
                rms: (sum_sq / self.y.len() as f64).sqrt() / scale,
                normaliser,
                scale,
            },
            msi: (style_sq / m as f64).sqrt(),
        }
    }
}
