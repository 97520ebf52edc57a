//! Between the core's primitives and storage rows: every DMP's weights as f32 (4 bytes per
//! parameter, eq. 14) in its own blob, everything else as JSON metadata; and back, with a cache
//! so plans do not rebuild a primitive on every request.

use crate::error::PlanError;
use crate::model::{DimensionModel, LearnedModel, Space, SpaceModel, StoredModel};
use dmp_core::activities::ActivityBinding;
use dmp_core::dmp::cartesian::CartesianMemo;
use dmp_core::dmp::{CartesianPrimitive, DimensionReport, Primitive, RolloutMemo};
use serde::Serialize;
use serde_json::{json, Value};
use std::sync::Arc;

fn weights_f32(w: &[f64]) -> Vec<f32> {
    w.iter().map(|&v| v as f32).collect()
}

fn normaliser_name(r: &DimensionReport) -> String {
    serde_json::to_value(r.normaliser)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| r.normaliser.to_string())
}

fn finite(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        f64::MAX
    }
}

fn dimension_row(
    space: Space,
    index: usize,
    meta: Value,
    weights: Vec<f32>,
    r: &DimensionReport,
) -> DimensionModel {
    DimensionModel {
        space,
        index,
        name: r.name.clone(),
        kernels: r.kernels,
        weights,
        meta,
        nde_max: finite(r.nde_max),
        nde_rms: finite(r.nde_rms),
        msi: r.msi.is_finite().then_some(r.msi),
        normaliser: normaliser_name(r),
    }
}

fn to_value<T: Serialize>(v: &T) -> Value {
    serde_json::to_value(v).expect("core types serialise")
}

/// A primitive's DMPs as rows of `space`, one per dimension (weights as f32 in their own blob,
/// the rest as metadata), and the primitive's own metadata without them.
fn primitive_rows(
    space: Space,
    p: &Primitive,
    report: &[DimensionReport],
) -> (Value, Vec<DimensionModel>) {
    let mut shell = to_value(p);
    shell["dims"] = json!([]);
    let rows = p
        .dims
        .iter()
        .zip(report)
        .enumerate()
        .map(|(i, (d, r))| {
            let mut meta = to_value(d);
            meta["forcing"]["weights"] = json!([]);
            dimension_row(space, i, meta, weights_f32(&d.forcing.weights), r)
        })
        .collect();
    (shell, rows)
}

/// A joint primitive as storage rows: the shared part (dims removed) and one row per joint.
pub(super) fn split_joint(
    p: &Primitive,
    report: &[DimensionReport],
) -> (SpaceModel, Vec<DimensionModel>) {
    let (meta, rows) = primitive_rows(Space::Joint, p, report);
    (
        SpaceModel {
            space: Space::Joint,
            meta,
        },
        rows,
    )
}

/// A Cartesian primitive as rows: x, y, z like joints, and one `orientation` row holding the
/// three axes' weights one after the other.
pub(super) fn split_cartesian(
    p: &CartesianPrimitive,
    report: &[DimensionReport],
) -> (SpaceModel, Vec<DimensionModel>) {
    let mut shell = to_value(p);
    let (position, mut rows) = primitive_rows(Space::Cartesian, &p.position, report);
    shell["position"] = position;
    let mut weights = Vec::new();
    let mut lengths = Vec::new();
    for (i, axis) in p.orientation.axes.iter().enumerate() {
        weights.extend(weights_f32(&axis.weights));
        lengths.push(axis.weights.len());
        shell["orientation"]["axes"][i]["weights"] = json!([]);
    }
    if let Some(r) = report.get(3) {
        rows.push(dimension_row(
            Space::Cartesian,
            3,
            json!({ "axis_lengths": lengths }),
            weights,
            r,
        ));
    }
    (
        SpaceModel {
            space: Space::Cartesian,
            meta: shell,
        },
        rows,
    )
}

/// One subtask, rebuilt from storage for rolling out, with the caches of its rollouts beside
/// its primitives: a compiled model lives as long as it is cached, and every plan from it
/// reuses what earlier plans on the same time grid computed.
pub struct CompiledSubtask {
    pub t_start: f64,
    pub t_end: f64,
    pub joint: Option<Primitive>,
    pub cartesian: Option<CartesianPrimitive>,
    pub joint_memo: RolloutMemo,
    pub cartesian_memo: CartesianMemo,
}

/// A stored model rebuilt into the core's primitives (cached by primitive id).
pub struct Compiled {
    pub subtasks: Vec<CompiledSubtask>,
    /// What the demonstration says about its activity, if it was uploaded with object
    /// positions.
    pub binding: Option<ActivityBinding>,
    /// How a live execution of it slows and holds (the learning settings' `coupling`).
    pub coupling: crate::live::CouplingSettings,
}

fn corrupt(e: impl std::fmt::Display) -> PlanError {
    PlanError::Internal(format!("stored primitive cannot be rebuilt: {e}"))
}

fn with_weights(meta: &Value, pointer_weights: &[f32]) -> Value {
    let mut m = meta.clone();
    m["forcing"]["weights"] = json!(pointer_weights
        .iter()
        .map(|&w| w as f64)
        .collect::<Vec<f64>>());
    m
}

/// A learned model rebuilt into the core's primitives.
pub fn compile(model: &LearnedModel) -> Result<Compiled, PlanError> {
    let mut subtasks = Vec::new();
    for s in &model.subtasks {
        let mut joint = None;
        let mut cartesian = None;
        for sp in &s.spaces {
            let dims: Vec<&DimensionModel> = s
                .dimensions
                .iter()
                .filter(|d| d.space == sp.space)
                .collect();
            match sp.space {
                Space::Joint => {
                    let mut v = sp.meta.clone();
                    v["dims"] = Value::Array(
                        dims.iter()
                            .map(|d| with_weights(&d.meta, &d.weights))
                            .collect(),
                    );
                    joint = Some(serde_json::from_value::<Primitive>(v).map_err(corrupt)?);
                }
                Space::Cartesian => {
                    let mut v = sp.meta.clone();
                    v["position"]["dims"] = Value::Array(
                        dims.iter()
                            .filter(|d| d.index < 3)
                            .map(|d| with_weights(&d.meta, &d.weights))
                            .collect(),
                    );
                    let ori = dims
                        .iter()
                        .find(|d| d.index == 3)
                        .ok_or_else(|| corrupt("no orientation row"))?;
                    let lengths: Vec<usize> =
                        serde_json::from_value(ori.meta["axis_lengths"].clone())
                            .map_err(corrupt)?;
                    let mut at = 0;
                    for (i, n) in lengths.iter().enumerate() {
                        let w = ori
                            .weights
                            .get(at..at + n)
                            .ok_or_else(|| corrupt("orientation weights"))?;
                        v["orientation"]["axes"][i]["weights"] =
                            json!(w.iter().map(|&x| x as f64).collect::<Vec<f64>>());
                        at += n;
                    }
                    cartesian =
                        Some(serde_json::from_value::<CartesianPrimitive>(v).map_err(corrupt)?);
                }
            }
        }
        subtasks.push(CompiledSubtask {
            t_start: s.t_start,
            t_end: s.t_end,
            joint,
            cartesian,
            joint_memo: RolloutMemo::default(),
            cartesian_memo: CartesianMemo::default(),
        });
    }
    let binding = model
        .activity
        .as_ref()
        .map(|a| serde_json::from_value::<ActivityBinding>(a.clone()))
        .transpose()
        .map_err(corrupt)?;
    Ok(Compiled {
        subtasks,
        binding,
        coupling: crate::LearnSettings::coupling_of(&model.options),
    })
}

/// Rebuilds stored models, once each: what is rebuilt is kept with the stored model
/// ([`crate::model::Derived`]), in storage's one model cache, and dropped with it
/// when the task is written or its patient erased.
#[derive(Default)]
pub struct ModelCache;

impl ModelCache {
    pub fn get(&self, model: &StoredModel) -> Result<Arc<Compiled>, PlanError> {
        if let Some(c) = model.derived.get::<Compiled>() {
            return Ok(c);
        }
        let compiled = Arc::new(compile(&model.model)?);
        Ok(model.derived.get_or_set(compiled))
    }
}
