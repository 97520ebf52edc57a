//! The paper's lookup table: of a patient's demonstrations of a task recorded with the objects
//! at several positions, the one recorded nearest to where the objects stand now.
//! Demonstrations at the same positions (within [`SAME_POSITIONS_M`]) count once, the newest.

use super::codec::Compiled;
use crate::error::{code, PlanError};
use crate::model::StoredModel;
use dmp_core::activities::nearest;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Demonstrations recorded with the objects this close count as recorded at one position: a
/// newer one replaces an older one there.
pub const SAME_POSITIONS_M: f64 = 0.01;

/// One stored demonstration's model, rebuilt.
pub struct Candidate {
    pub stored: Arc<StoredModel>,
    pub compiled: Arc<Compiled>,
}

/// The choice: which candidate, its distance (m), and among how many distinct positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    pub index: usize,
    pub distance_m: f64,
    pub positions: usize,
}

/// Of `candidates` (newest first), the one recorded nearest to `objects`.
pub fn select(
    candidates: &[Candidate],
    objects: &BTreeMap<String, Vector3<f64>>,
) -> Result<Choice, PlanError> {
    // Newest first: keep a candidate unless a newer one was recorded at its positions.
    let mut kept: Vec<usize> = Vec::new();
    for (i, c) in candidates.iter().enumerate() {
        let Some(b) = &c.compiled.binding else {
            continue;
        };
        let shadowed = kept.iter().any(|&k| {
            candidates[k]
                .compiled
                .binding
                .as_ref()
                .is_some_and(|n| n.same_positions(b, SAME_POSITIONS_M))
        });
        if !shadowed {
            kept.push(i);
        }
    }
    if kept.is_empty() {
        return Err(PlanError::invalid(
            code::NOT_AN_ACTIVITY,
            "This task's demonstrations were uploaded without object positions, so its goals cannot follow objects. Upload one with \"objects\" (where each object stood), or plan without objects.",
        ));
    }
    let bindings = kept.iter().map(|&k| {
        candidates[k]
            .compiled
            .binding
            .as_ref()
            .expect("kept ones have one")
    });
    let (j, distance_m) = nearest(bindings, objects).ok_or_else(|| {
        let needed = candidates[kept[0]]
            .compiled
            .binding
            .as_ref()
            .map(|b| b.anchored_objects().join(", "))
            .unwrap_or_default();
        PlanError::invalid(
            code::INVALID_OBJECTS,
            format!("objects must give the position of every object the activity's goals follow: {needed}."),
        )
    })?;
    Ok(Choice {
        index: kept[j],
        distance_m,
        positions: kept.len(),
    })
}
