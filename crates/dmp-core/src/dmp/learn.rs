//! Learning a primitive from a demonstration: per dimension, a fixed kernel count or the
//! kernel-count search, with the caller's layout and regression.

use serde::{Deserialize, Serialize};

use super::critical_points::CriticalPointOptions;
use super::dimension::{DesignCache, DimensionFit, DimensionPrimitive, Evaluation, FitSettings};
use super::forcing::phases;
use super::layout::{LayoutKind, LayoutParams};
use super::metrics::{NdeKind, Normaliser};
use super::phase::PhaseSystem;
use super::primitive::Primitive;
use super::regression::{RegressionKind, DEFAULT_RIDGE};
use super::search::{search, SearchOptions};
use super::trajectory::Trajectory;
use super::transformation::TransformationSystem;
use super::DmpError;

/// Fewest kernels a fit may use.
pub const MIN_KERNELS: usize = 2;

/// How many kernels each dimension gets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelCount {
    /// The same count for every dimension.
    Fixed(usize),
    /// The smallest count per dimension whose NDE is at most `max_nde` (a fraction).
    Search { max_nde: f64, max_kernels: usize },
}

impl Default for KernelCount {
    /// The paper's threshold, NDE < 5 %.
    fn default() -> Self {
        KernelCount::Search {
            max_nde: 0.05,
            max_kernels: 500,
        }
    }
}

/// Everything that decides how a primitive is learned. The defaults follow measurement (see the
/// README's LASA table): equal spacing in time with global least squares reproduces the LASA
/// shapes best and with the fewest kernels; the paper's optimized layout with LWR is available
/// and reported beside it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnOptions {
    pub layout: LayoutKind,
    pub regression: RegressionKind,
    pub kernels: KernelCount,
    /// The figure the kernel-count search holds below its threshold.
    pub criterion: NdeKind,
    pub ridge: f64,
    /// Constants of the layout; `None` takes [`LayoutParams::default_for`] the regression.
    pub layout_params: Option<LayoutParams>,
    pub critical_points: CriticalPointOptions,
    pub system: TransformationSystem,
    pub phase: PhaseSystem,
}

impl Default for LearnOptions {
    fn default() -> Self {
        Self {
            layout: LayoutKind::Equal,
            regression: RegressionKind::Ls,
            kernels: KernelCount::default(),
            criterion: NdeKind::Max,
            ridge: DEFAULT_RIDGE,
            layout_params: None,
            critical_points: CriticalPointOptions::default(),
            system: TransformationSystem::default(),
            phase: PhaseSystem::default(),
        }
    }
}

impl LearnOptions {
    /// The critical-point detector's options when the layout uses critical points.
    pub fn critical_point_options(&self) -> Option<&CriticalPointOptions> {
        (self.layout == LayoutKind::Optimized).then_some(&self.critical_points)
    }

    /// The layout constants in force.
    pub fn layout_params(&self) -> LayoutParams {
        self.layout_params
            .unwrap_or_else(|| LayoutParams::default_for(self.regression))
    }

    /// The settings of one fit.
    pub fn settings(&self) -> FitSettings {
        FitSettings {
            layout: self.layout,
            regression: self.regression,
            layout_params: self.layout_params(),
            ridge: self.ridge,
        }
    }
}

/// How one dimension was learned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DimensionReport {
    pub name: String,
    pub kernels: usize,
    /// Strict NDE (largest error), fraction.
    pub nde_max: f64,
    /// RMS NDE, fraction.
    pub nde_rms: f64,
    pub normaliser: Normaliser,
    /// The normaliser's value in the data's units (rad, m): `nde_max * scale` is the largest
    /// error itself.
    #[serde(default)]
    pub scale: f64,
    /// Motion style index (eq. 16), data units per second squared.
    pub msi: f64,
    /// Critical points found in the demonstration.
    pub critical_points: usize,
    /// Fits made (1 for a fixed count).
    pub fits: usize,
    /// False when the search hit `max_kernels` without reaching its threshold.
    pub met_threshold: bool,
}

/// A learned primitive and how well it reproduces its demonstration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Learned {
    pub primitive: Primitive,
    pub report: Vec<DimensionReport>,
}

/// Learns the weights of every dimension of `demo` with a fixed kernel count, without
/// reconstructing the demonstration for a report: the fastest path, for callers that need only
/// the primitive. A kernel-count search needs the reconstruction and goes through [`learn`].
pub fn fit_weights(demo: &Trajectory, opts: &LearnOptions) -> Result<Primitive, DmpError> {
    let KernelCount::Fixed(n) = opts.kernels else {
        return learn(demo, opts).map(|l| l.primitive);
    };
    let (s, x) = prepare(demo, opts)?;
    let shared = DesignCache::new(&s, &x, opts.settings(), opts.phase, Vec::new());
    let fits: Vec<DimensionFit> = dimension_fits(demo, &s, &x, opts).collect();
    let dims = if opts.layout != LayoutKind::Optimized && opts.regression == RegressionKind::Ls {
        // One design and one factorisation for every dimension: solve them together.
        let design = shared.get(n)?;
        let solver = shared.least_squares(&design, demo.len() - 1)?;
        let amplitudes: Vec<f64> = fits.iter().map(|f| f.amplitude_value()).collect();
        let targets: Vec<&[f64]> = fits.iter().map(|f| f.target()).collect();
        let weights = solver.solve_many(&design.rows, &x, &amplitudes, &targets);
        fits.iter()
            .zip(weights)
            .map(|(f, w)| f.primitive(w, &design, opts.layout))
            .collect()
    } else {
        let mut dims = Vec::with_capacity(fits.len());
        for fit in &fits {
            dims.push(with_cache(fit, &shared, opts, |cache| fit.weights_only(n, cache))?.0);
        }
        dims
    };
    Ok(Primitive {
        duration: demo.duration(),
        samples: demo.len(),
        system: opts.system,
        phase: opts.phase,
        dims,
    })
}

/// Learns every dimension of `demo`.
pub fn learn(demo: &Trajectory, opts: &LearnOptions) -> Result<Learned, DmpError> {
    learn_each(demo, opts, &mut |_| std::ops::ControlFlow::Continue(()))
}

/// [`learn`], calling `learned(i)` after dimension `i` is done: a kernel-count search over
/// many dimensions takes long enough that a caller wants to say how far it got, and to be able
/// to stop it between dimensions (`Break` ends the learn with [`DmpError::Stopped`]).
pub fn learn_each(
    demo: &Trajectory,
    opts: &LearnOptions,
    learned: &mut dyn FnMut(usize) -> std::ops::ControlFlow<()>,
) -> Result<Learned, DmpError> {
    let (s, x) = prepare(demo, opts)?;
    let mut dims = Vec::with_capacity(demo.dims());
    let mut report = Vec::with_capacity(demo.dims());
    // Equal layouts do not depend on the values: every dimension shares one cache of designs.
    let shared = DesignCache::new(&s, &x, opts.settings(), opts.phase, Vec::new());
    for (name, fit) in demo.names.iter().zip(dimension_fits(demo, &s, &x, opts)) {
        let (dim, eval, fits, met) = with_cache(&fit, &shared, opts, |cache| {
            learn_dimension(&fit, cache, demo.len(), opts)
        })?;
        report.push(DimensionReport {
            name: name.clone(),
            kernels: dim.parameter_count(),
            nde_max: eval.nde.max,
            nde_rms: eval.nde.rms,
            normaliser: eval.nde.normaliser,
            scale: eval.nde.scale,
            msi: eval.msi,
            critical_points: fit.critical_points().len(),
            fits,
            met_threshold: met,
        });
        dims.push(dim);
        if learned(dims.len() - 1).is_break() {
            return Err(DmpError::Stopped);
        }
    }
    Ok(Learned {
        primitive: Primitive {
            duration: demo.duration(),
            samples: demo.len(),
            system: opts.system,
            phase: opts.phase,
            dims,
        },
        report,
    })
}

/// Checks `demo` against `opts` and gives its normalised times and their phases: where every
/// dimension's fit starts.
fn prepare(demo: &Trajectory, opts: &LearnOptions) -> Result<(Vec<f64>, Vec<f64>), DmpError> {
    validate(demo, opts)?;
    let s = demo.normalised_times();
    let x = phases(&s, &opts.phase);
    Ok((s, x))
}

/// The forcing-term target of each dimension of `demo`, in order, at normalised times `s` and
/// phases `x`.
fn dimension_fits<'a>(
    demo: &'a Trajectory,
    s: &'a [f64],
    x: &'a [f64],
    opts: &'a LearnOptions,
) -> impl Iterator<Item = DimensionFit<'a>> + 'a {
    demo.names.iter().zip(&demo.columns).map(move |(name, y)| {
        DimensionFit::new(
            name,
            &demo.times,
            s,
            x,
            y,
            opts.system,
            opts.critical_point_options(),
        )
    })
}

/// Calls `f` with the design cache `fit` uses: the optimized layout places kernels at the
/// dimension's own critical points and so needs a cache of its own; the other layouts share
/// `shared`.
fn with_cache<T>(
    fit: &DimensionFit,
    shared: &DesignCache,
    opts: &LearnOptions,
    f: impl FnOnce(&DesignCache) -> T,
) -> T {
    if opts.layout == LayoutKind::Optimized {
        f(&fit.own_cache(opts.settings(), opts.phase))
    } else {
        f(shared)
    }
}

/// Fits one dimension with a fixed count or by searching the count.
pub fn learn_dimension(
    fit: &DimensionFit,
    cache: &DesignCache,
    samples: usize,
    opts: &LearnOptions,
) -> Result<(DimensionPrimitive, Evaluation, usize, bool), DmpError> {
    match opts.kernels {
        KernelCount::Fixed(n) => {
            let (dim, eval) = fit.fit(n, cache)?;
            let met = true;
            Ok((dim, eval, 1, met))
        }
        KernelCount::Search {
            max_nde,
            max_kernels,
        } => {
            let max = max_kernels.min(max_kernels_for(samples)).max(MIN_KERNELS);
            let search_opts = SearchOptions {
                min_kernels: MIN_KERNELS,
                max_kernels: max,
                threshold: max_nde,
                neighbourhood: 4,
            };
            let mut failure = None;
            let outcome = search(&search_opts, |n| match fit.fit(n, cache) {
                Ok((dim, eval)) => (eval.nde.get(opts.criterion), Some((dim, eval))),
                Err(e) => {
                    failure = Some(e);
                    (f64::INFINITY, None)
                }
            });
            match outcome.value {
                Some((dim, eval)) => Ok((dim, eval, outcome.fits, outcome.passed)),
                None => Err(failure.unwrap_or_else(|| {
                    DmpError::Singular("no kernel count could be fitted".into())
                })),
            }
        }
    }
}

/// The most kernels a demonstration of `samples` samples supports: two samples per kernel.
pub fn max_kernels_for(samples: usize) -> usize {
    (samples / 2).max(MIN_KERNELS)
}

fn validate(demo: &Trajectory, opts: &LearnOptions) -> Result<(), DmpError> {
    if let KernelCount::Fixed(n) = opts.kernels {
        if n < MIN_KERNELS {
            return Err(DmpError::InvalidParameter(format!(
                "at least {MIN_KERNELS} kernels are needed, got {n}"
            )));
        }
        if n > max_kernels_for(demo.len()) {
            return Err(DmpError::InvalidParameter(format!(
                "{n} kernels need at least {} samples, the demonstration has {}",
                2 * n,
                demo.len()
            )));
        }
    }
    if let KernelCount::Search { max_nde, .. } = opts.kernels {
        if !(max_nde.is_finite() && max_nde > 0.0) {
            return Err(DmpError::InvalidParameter(format!(
                "the NDE threshold must be a positive fraction, got {max_nde}"
            )));
        }
    }
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(DmpError::InvalidParameter(format!(
                "{what} must be positive, got {v}"
            )))
        }
    };
    positive("alpha_y", opts.system.alpha_y)?;
    positive("beta_y", opts.system.beta_y)?;
    positive("alpha_x", opts.phase.alpha_x)?;
    let lp = opts.layout_params();
    positive("gamma_z", lp.gamma_z)?;
    positive("v_min", lp.v_min)?;
    positive("beta_z", lp.beta_z)?;
    if lp.delta_z.is_nan() || lp.alpha_z.is_nan() || lp.delta_z < 0.0 || lp.alpha_z < 0.0 {
        return Err(DmpError::InvalidParameter(
            "alpha_z and delta_z must not be negative".into(),
        ));
    }
    if opts.ridge.is_nan() || opts.ridge < 0.0 {
        return Err(DmpError::InvalidParameter(
            "ridge must not be negative".into(),
        ));
    }
    Ok(())
}
