//! What the bridge receives to execute an activity live: per subtask its Cartesian primitive
//! and duration, the binding of the subtasks to the objects (which goal follows which object,
//! and with what hand-object offset), and the arm's limits. Serialised as JSON with a
//! `version`; a reader refuses any version but [`LIVE_VERSION`] before reading further, so a
//! bridge never executes a form it does not know.
//!
//! **Choice: the primitives' weights as stored, nothing sampled.** The weights, kernels and
//! boundary values of a drinking activity are a few kilobytes, where its plan at 1 kHz is
//! megabytes; the bridge integrates them itself.

use crate::codec::Compiled;
use dmp_core::activities::ActivityBinding;
use dmp_core::dmp::CartesianPrimitive;
use dmp_core::kinematics::JointLimits;
use serde::{Deserialize, Serialize};

use super::reason::LiveError;
use super::settings::CouplingSettings;
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// The version of the form this crate writes and reads.
pub const LIVE_VERSION: u32 = 1;

/// One subtask as the bridge executes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveSubtask {
    pub name: String,
    /// Seconds (`tau`): the demonstrated duration unless the program was made slower.
    pub duration: f64,
    pub primitive: CartesianPrimitive,
}

/// A learned activity in the form the bridge executes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveProgram {
    /// [`LIVE_VERSION`].
    pub version: u32,
    pub subtasks: Vec<LiveSubtask>,
    /// The subtasks bound to the objects (goals, offsets, recorded object positions).
    pub binding: ActivityBinding,
    /// Position, velocity and acceleration limits every setpoint is checked against.
    pub limits: JointLimits,
}

/// The field every version has: read first.
#[derive(Deserialize)]
struct Versioned {
    version: u32,
}

impl LiveProgram {
    /// The program of a compiled activity, at its demonstrated durations, checked against the
    /// default (LWR 4+) limits.
    pub fn from_compiled(model: &Compiled) -> Result<Self, LiveError> {
        let binding = model.binding.clone().ok_or(LiveError::NotAnActivity)?;
        if binding.subtasks.len() != model.subtasks.len() {
            return Err(LiveError::Malformed(format!(
                "{} subtasks bound to the activity, {} learned",
                binding.subtasks.len(),
                model.subtasks.len()
            )));
        }
        let subtasks = model
            .subtasks
            .iter()
            .zip(&binding.subtasks)
            .enumerate()
            .map(|(index, (s, b))| {
                let primitive = s
                    .cartesian
                    .clone()
                    .ok_or(LiveError::NoCartesianPrimitive { index })?;
                Ok(LiveSubtask {
                    name: b.name.clone(),
                    duration: primitive.position.duration,
                    primitive,
                })
            })
            .collect::<Result<Vec<_>, LiveError>>()?;
        let program = Self {
            version: LIVE_VERSION,
            subtasks,
            binding,
            limits: JointLimits::default(),
        };
        program.validate()?;
        Ok(program)
    }

    /// The program with each subtask `scales[i]` times as long (the plan's `time_scale`: at
    /// least 1, one per subtask). A subtask's clock runs slower, its path unchanged.
    pub fn slowed(mut self, scales: &[f64]) -> Result<Self, LiveError> {
        if scales.is_empty() {
            return Ok(self);
        }
        if scales.len() != self.subtasks.len()
            || scales.iter().any(|k| !(k.is_finite() && *k >= 1.0 - 1e-9))
        {
            return Err(LiveError::Malformed(format!(
                "time scales {scales:?} for {} subtasks",
                self.subtasks.len()
            )));
        }
        for (s, k) in self.subtasks.iter_mut().zip(scales) {
            s.duration *= k.max(1.0);
        }
        Ok(self)
    }

    /// The program as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a program serialises")
    }

    /// Reads a program, refusing a version other than [`LIVE_VERSION`] before anything else.
    pub fn from_json(text: &str) -> Result<Self, LiveError> {
        let v: Versioned =
            serde_json::from_str(text).map_err(|e| LiveError::Malformed(e.to_string()))?;
        if v.version != LIVE_VERSION {
            return Err(LiveError::UnknownVersion {
                found: v.version,
                supported: LIVE_VERSION,
            });
        }
        let program: Self =
            serde_json::from_str(text).map_err(|e| LiveError::Malformed(e.to_string()))?;
        program.validate()?;
        Ok(program)
    }

    /// What the executor relies on: a subtask per bound subtask, positive durations, Cartesian
    /// primitives of 3 axes.
    pub fn validate(&self) -> Result<(), LiveError> {
        if self.subtasks.is_empty() || self.subtasks.len() != self.binding.subtasks.len() {
            return Err(LiveError::Malformed(format!(
                "{} subtasks for {} bound ones",
                self.subtasks.len(),
                self.binding.subtasks.len()
            )));
        }
        for (index, s) in self.subtasks.iter().enumerate() {
            if !(s.duration.is_finite() && s.duration > 0.0) {
                return Err(LiveError::Malformed(format!(
                    "subtask {index} has a duration of {} s",
                    s.duration
                )));
            }
            if s.primitive.position.dims.len() != 3 || s.primitive.orientation.axes.len() != 3 {
                return Err(LiveError::NoCartesianPrimitive { index });
            }
        }
        Ok(())
    }
}

/// What the service hands the bridge to start a live execution: the program, the patient's
/// coupling constants for the task, where the objects stand (the start request's positions
/// with every update received since), the last update's sequence number (later ones are
/// forwarded as they arrive), and the execution's update secret (64 hex digits; the
/// object-update datagram's key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveStart {
    pub program: LiveProgram,
    pub coupling: CouplingSettings,
    /// Object name to x, y, z, m, robot base frame (`[x, y, z]` in JSON).
    pub objects: BTreeMap<String, Vector3<f64>>,
    /// The sequence of the newest update included in `objects` (0: none).
    pub objects_sequence: u64,
    pub update_key: String,
}
