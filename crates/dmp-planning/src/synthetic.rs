//! An activity learned from the core's synthetic generator
//! ([`dmp_core::activities::generate_demonstration`]) the way an upload is learned: the trials'
//! joints only, each trial's own boundaries, the scene's objects bound to the activity. What the
//! live executor's tests and benchmark and the bridge's live tests start from, in one place so
//! that they all learn the same movement.

use crate::live::{LiveError, LiveProgram};
use crate::model::{Boundaries, LearnedModel, RawTrial};
use crate::{compile, learn, ActivityContext, LearnSettings, PlanError};
use dmp_core::activities::SyntheticError;
use dmp_core::activities::{builtin, generate_demonstration, Scene, SyntheticConfig};
use dmp_core::kinematics::JOINTS;
use thiserror::Error;

/// Why a synthetic activity could not be learned.
#[derive(Debug, Error)]
pub enum SyntheticLearnError {
    #[error("there is no built-in activity {0:?}")]
    UnknownActivity(String),
    #[error("the demonstration could not be generated: {0}")]
    Generate(#[from] SyntheticError),
    #[error("the demonstration could not be learned: {0}")]
    Learn(#[from] PlanError),
    #[error("the learned activity cannot run live: {0}")]
    Live(#[from] LiveError),
}

/// The built-in `activity` learned from trials `first_seed..first_seed + trials` of the
/// synthetic generator (default configuration) in `scene`, with the default settings.
pub fn learn_synthetic(
    activity: &str,
    scene: &Scene,
    trials: usize,
    first_seed: u64,
) -> Result<LearnedModel, SyntheticLearnError> {
    let template =
        builtin(activity).ok_or_else(|| SyntheticLearnError::UnknownActivity(activity.into()))?;
    let generated = generate_demonstration(
        &template,
        scene,
        trials,
        first_seed,
        &SyntheticConfig::default(),
    )?;
    let raw: Vec<RawTrial> = generated
        .iter()
        .map(|t| RawTrial {
            joint_names: (1..=JOINTS).map(|j| format!("j{j}")).collect(),
            times: t.times.clone(),
            joints: t.joints.clone(),
            pose: None,
        })
        .collect();
    let boundaries = Boundaries::PerTrial(generated.iter().map(|t| t.boundaries.clone()).collect());
    let context = ActivityContext {
        template,
        objects: scene.objects.clone(),
    };
    Ok(learn(
        &raw,
        Some(&boundaries),
        &LearnSettings::default(),
        Some(&context),
    )?)
}

/// [`learn_synthetic`] compiled into the program the live executor runs.
pub fn live_synthetic(
    activity: &str,
    scene: &Scene,
    trials: usize,
    first_seed: u64,
) -> Result<LiveProgram, SyntheticLearnError> {
    let model = learn_synthetic(activity, scene, trials, first_seed)?;
    Ok(LiveProgram::from_compiled(&compile(&model)?)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_activity_is_named_in_the_error() {
        let e = learn_synthetic("juggling", &Scene::default(), 1, 1).unwrap_err();
        assert!(matches!(&e, SyntheticLearnError::UnknownActivity(n) if n == "juggling"));
        assert!(e.to_string().contains("juggling"));
    }
}
