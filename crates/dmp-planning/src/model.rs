//! The learned model as the service stores it, and what it is learned from: the trials of a
//! demonstration, where its subtasks meet, and per subtask and space the DMP parameters with
//! the metadata the core needs to roll them out. Plain data shared by the planner (which
//! makes and reads it) and storage (which keeps it).

use serde::{Deserialize, Serialize};
use std::any::Any;
use std::sync::{Arc, OnceLock};
use uuid::Uuid;

/// One recorded trial as uploaded (after validation), kept for relearning.
#[derive(Debug, Clone, PartialEq)]
pub struct RawTrial {
    pub joint_names: Vec<String>,
    /// Seconds, strictly increasing.
    pub times: Vec<f64>,
    /// One row of 7 joint angles (rad) per sample.
    pub joints: Vec<[f64; 7]>,
    /// Optional recorded flange pose per sample: x y z (m), qw qx qy qz.
    pub pose: Option<Vec<[f64; 7]>>,
}

/// Where the subtasks of a demonstration's trials meet, seconds from each trial's first
/// sample: one list for every trial (the first form of the contract, right when the trials
/// keep the same timing), or one list per trial, in the order of the trials. Stored as the
/// JSON it is written as, so rows from before per-trial lists read back unchanged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Boundaries {
    Shared(Vec<f64>),
    PerTrial(Vec<Vec<f64>>),
}

impl Boundaries {
    /// The boundaries of trial `i`.
    pub fn of_trial(&self, i: usize) -> &[f64] {
        match self {
            Boundaries::Shared(b) => b,
            Boundaries::PerTrial(lists) => lists.get(i).map_or(&[], Vec::as_slice),
        }
    }
}

/// A demonstration: the trials of one task, as they are stored.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    pub id: Uuid,
    pub task: String,
    pub created_at: String,
    /// Subtask boundaries, or `None` for automatic segmentation.
    pub boundaries: Option<Boundaries>,
    pub objects: Option<serde_json::Value>,
    pub trials: Vec<RawTrial>,
}

/// The space a DMP lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    Joint,
    Cartesian,
}

impl Space {
    pub fn as_str(self) -> &'static str {
        match self {
            Space::Joint => "joint",
            Space::Cartesian => "cartesian",
        }
    }
    pub fn parse(s: &str) -> Option<Space> {
        match s {
            "joint" => Some(Space::Joint),
            "cartesian" => Some(Space::Cartesian),
            _ => None,
        }
    }
}

/// One learned DMP of one subtask: its weights (stored as little-endian f32, 4 bytes per
/// parameter as in the paper's eq. 14) and whatever else the core needs to roll it out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DimensionModel {
    pub space: Space,
    pub index: usize,
    pub name: String,
    pub kernels: usize,
    pub weights: Vec<f32>,
    /// Kernel layout, start, goal, duration... as the core describes them (JSON).
    pub meta: serde_json::Value,
    pub nde_max: f64,
    pub nde_rms: f64,
    pub msi: Option<f64>,
    pub normaliser: String,
}

/// What the dimensions of one subtask in one space share (phase, gains, duration...), as the
/// core describes it, weights removed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpaceModel {
    pub space: Space,
    pub meta: serde_json::Value,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubtaskModel {
    /// Seconds from the first sample of the (mean) demonstration.
    pub t_start: f64,
    pub t_end: f64,
    pub spaces: Vec<SpaceModel>,
    pub dimensions: Vec<DimensionModel>,
}

/// What learning produced for a task, ready to be stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedModel {
    pub options: serde_json::Value,
    pub subtasks: Vec<SubtaskModel>,
    /// What the demonstration says about its activity (goals, hand-object offsets, object
    /// positions at recording time), as the service describes it (JSON); `None` for a plain
    /// task, uploaded without object positions.
    #[serde(default)]
    pub activity: Option<serde_json::Value>,
}

impl LearnedModel {
    /// Bytes of DMP parameters: eq. 14, 4 bytes per stored weight.
    pub fn parameter_bytes(&self) -> u64 {
        self.subtasks
            .iter()
            .flat_map(|s| &s.dimensions)
            .map(|d| 4 * d.weights.len() as u64)
            .sum()
    }
}

/// The current learned model of a task as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredModel {
    pub primitive_id: Uuid,
    pub demonstration_id: Uuid,
    pub task: String,
    pub created_at: String,
    pub model: LearnedModel,
    /// What the service rebuilt from `model`, kept while the model is cached.
    pub derived: Derived,
}

/// What the service derives from a stored model (its primitives rebuilt for the core), kept
/// with the model, so that it lives exactly as long as the model stays cached. Storage never
/// looks inside: the type is the service's. Not part of what a model is: two models compare
/// equal whatever each has derived.
#[derive(Default, Clone)]
pub struct Derived(OnceLock<Arc<dyn Any + Send + Sync>>);

impl Derived {
    /// What was derived, if it was, and is a `T`.
    pub fn get<T: Any + Send + Sync>(&self) -> Option<Arc<T>> {
        self.0.get()?.clone().downcast::<T>().ok()
    }

    /// Keep `value` unless something was derived first; returns what is kept.
    pub fn get_or_set<T: Any + Send + Sync>(&self, value: Arc<T>) -> Arc<T> {
        let _ = self.0.set(value.clone());
        self.get::<T>().unwrap_or(value)
    }
}

impl std::fmt::Debug for Derived {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.get().is_some() {
            "Derived(..)"
        } else {
            "Derived(none)"
        })
    }
}

impl PartialEq for Derived {
    fn eq(&self, _: &Derived) -> bool {
        true
    }
}
