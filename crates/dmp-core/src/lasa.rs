//! The LASA handwriting benchmark: loading the shipped demonstrations and comparing kernel
//! layouts and regressions on them (the numbers behind the README's tables).
//!
//! Each demonstration is learned dimension by dimension, without filtering (the recordings are
//! already smooth and the comparison is of the learning, not of the preprocessing).

use std::path::{Path, PathBuf};

use crate::csv_table::{read_trajectory, CsvError};
use crate::dmp::learn::learn;
use crate::dmp::metrics::{memory_size, time_index};
use crate::dmp::{KernelCount, LayoutKind, LayoutParams, LearnOptions, RegressionKind, Trajectory};

/// A named demonstration of the set.
pub struct Demo {
    pub shape: String,
    pub index: usize,
    pub trajectory: Trajectory,
}

/// Loads every `SHAPE/demoK.csv` below `dir`, sorted by shape and demonstration.
pub fn load(dir: &Path) -> Result<Vec<Demo>, CsvError> {
    let entries = std::fs::read_dir(dir).map_err(|e| CsvError::Unreadable {
        path: dir.display().to_string(),
        reason: e.to_string(),
    })?;
    let mut shapes: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    shapes.sort();
    let mut out = Vec::new();
    for shape in shapes {
        let name = shape
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        for index in 1.. {
            let path = shape.join(format!("demo{index}.csv"));
            if !path.exists() {
                break;
            }
            out.push(Demo {
                shape: name.clone(),
                index,
                trajectory: read_trajectory(&path)?,
            });
        }
    }
    Ok(out)
}

/// Figures of one layout and regression over a set of demonstrations, per coordinate.
#[derive(Debug, Clone)]
pub struct PairResult {
    pub layout: LayoutKind,
    pub regression: RegressionKind,
    /// Per coordinate at the fixed kernel count.
    pub nde_max_fixed: Vec<f64>,
    pub nde_rms_fixed: Vec<f64>,
    pub msi_fixed: Vec<f64>,
    /// Per coordinate: kernels found by the search, and whether it met the threshold.
    pub kernels_needed: Vec<usize>,
    pub met: Vec<bool>,
    /// Per coordinate: NDE max at the searched count.
    pub nde_max_searched: Vec<f64>,
}

/// Settings of a comparison.
#[derive(Debug, Clone, Copy)]
pub struct Comparison {
    pub fixed_kernels: usize,
    pub max_nde: f64,
    pub max_kernels: usize,
}

impl Default for Comparison {
    /// The paper's protocol: 30 kernels for the accuracy comparison, NDE < 5 % for the search.
    fn default() -> Self {
        Self {
            fixed_kernels: 30,
            max_nde: 0.05,
            max_kernels: 500,
        }
    }
}

/// Every layout and regression the core offers, the paper's literal baseline first.
pub const PAIRS: [(LayoutKind, RegressionKind); 6] = [
    (LayoutKind::EqualPhase, RegressionKind::Lwr),
    (LayoutKind::Equal, RegressionKind::Lwr),
    (LayoutKind::Optimized, RegressionKind::Lwr),
    (LayoutKind::EqualPhase, RegressionKind::Ls),
    (LayoutKind::Equal, RegressionKind::Ls),
    (LayoutKind::Optimized, RegressionKind::Ls),
];

/// Learns every demonstration with one pair (and optional layout constants).
pub fn evaluate_pair(
    demos: &[&Demo],
    layout: LayoutKind,
    regression: RegressionKind,
    params: Option<LayoutParams>,
    cmp: &Comparison,
) -> Result<PairResult, crate::dmp::DmpError> {
    let mut r = PairResult {
        layout,
        regression,
        nde_max_fixed: Vec::new(),
        nde_rms_fixed: Vec::new(),
        msi_fixed: Vec::new(),
        kernels_needed: Vec::new(),
        met: Vec::new(),
        nde_max_searched: Vec::new(),
    };
    for demo in demos {
        let base = LearnOptions {
            layout,
            regression,
            layout_params: params,
            ..Default::default()
        };
        let learn_with = |kernels| learn(&demo.trajectory, &LearnOptions { kernels, ..base });
        let fixed = learn_with(KernelCount::Fixed(cmp.fixed_kernels))?;
        for d in &fixed.report {
            r.nde_max_fixed.push(d.nde_max);
            r.nde_rms_fixed.push(d.nde_rms);
            r.msi_fixed.push(d.msi);
        }
        let searched = learn_with(KernelCount::Search {
            max_nde: cmp.max_nde,
            max_kernels: cmp.max_kernels,
        })?;
        for d in &searched.report {
            r.kernels_needed.push(d.kernels);
            r.met.push(d.met_threshold);
            r.nde_max_searched.push(d.nde_max);
        }
    }
    Ok(r)
}

/// Median of a sample (upper median for an even count).
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Geometric mean of kernel counts: the tuning objective (a relative saving counts the same on
/// an easy and on a hard coordinate).
pub fn geometric_mean(counts: &[usize]) -> f64 {
    (counts.iter().map(|&n| (n as f64).ln()).sum::<f64>() / counts.len() as f64).exp()
}

/// The README table: one row per pair; `baseline` indexes the row that T_ind and "fewer
/// kernels" compare against.
pub fn table(results: &[PairResult], baseline: usize, cmp: &Comparison) -> String {
    let base = &results[baseline];
    let base_total: usize = base.kernels_needed.iter().sum();
    let mut out = String::new();
    out.push_str(&format!(
        "| layout | regression | NDE max, median at {n} | NDE rms, median at {n} | worst NDE max at {n} | MSI, median at {n} | total N for NDE < {t} % | median N | memory (eq. 14) | T_ind vs {bl}/{br} | coordinates with fewer kernels than {bl}/{br} | coordinates not reaching {t} % |\n",
        n = cmp.fixed_kernels,
        t = cmp.max_nde * 100.0,
        bl = base.layout,
        br = base.regression,
    ));
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in results {
        let total: usize = r.kernels_needed.iter().sum();
        let fewer = r
            .kernels_needed
            .iter()
            .zip(&base.kernels_needed)
            .filter(|(a, b)| a < b)
            .count();
        let missed = r.met.iter().filter(|m| !**m).count();
        let needed: Vec<f64> = r.kernels_needed.iter().map(|&n| n as f64).collect();
        out.push_str(&format!(
            "| {} | {} | {:.3} % | {:.4} % | {:.2} % | {:.1} | {} | {} | {} B | {:.3} | {} of {} | {} |\n",
            r.layout,
            r.regression,
            100.0 * median(&r.nde_max_fixed),
            100.0 * median(&r.nde_rms_fixed),
            100.0 * r.nde_max_fixed.iter().cloned().fold(0.0, f64::max),
            median(&r.msi_fixed),
            total,
            median(&needed),
            memory_size(r.kernels_needed.iter().cloned()),
            time_index(total, base_total),
            fewer,
            r.kernels_needed.len(),
            missed,
        ));
    }
    out
}
