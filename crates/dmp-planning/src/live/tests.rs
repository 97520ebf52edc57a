//! The live executor on an activity learned from synthetic demonstrations through the
//! planner's learning entry point.

use super::*;
use crate::model::{Boundaries, RawTrial};
use crate::{compile, learn, ActivityContext, LearnSettings};
use dmp_core::activities::{builtin, generate_demonstration, Scene, SyntheticConfig};
use dmp_core::kinematics::{forward, JOINTS};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::sync::OnceLock;

/// Drinking learned from three synthetic trials (seeds 1-3) in the default scene.
pub(crate) fn drinking() -> &'static (LiveProgram, Scene) {
    static PROGRAM: OnceLock<(LiveProgram, Scene)> = OnceLock::new();
    PROGRAM.get_or_init(|| {
        let template = builtin("drinking").unwrap();
        let scene = Scene::default();
        let trials =
            generate_demonstration(&template, &scene, 3, 1, &SyntheticConfig::default()).unwrap();
        let raw: Vec<RawTrial> = trials
            .iter()
            .map(|t| RawTrial {
                joint_names: (1..=JOINTS).map(|j| format!("j{j}")).collect(),
                times: t.times.clone(),
                joints: t.joints.clone(),
                pose: None,
            })
            .collect();
        let boundaries =
            Boundaries::PerTrial(trials.iter().map(|t| t.boundaries.clone()).collect());
        let context = ActivityContext {
            template,
            objects: scene.objects.clone(),
        };
        let model = learn(
            &raw,
            Some(&boundaries),
            &LearnSettings::default(),
            Some(&context),
        )
        .unwrap();
        let program = LiveProgram::from_compiled(&compile(&model).unwrap()).unwrap();
        (program, scene)
    })
}

/// A robot that follows every setpoint exactly, pushed by `force(t)`.
struct Run {
    exec: LiveExecutor,
    setpoints: Vec<Setpoint>,
    end: Option<Step>,
}

fn start(settings: LiveSettings) -> Run {
    let (program, scene) = drinking();
    let exec = LiveExecutor::new(
        program.clone(),
        settings,
        scene.rest_joints,
        scene.objects.clone(),
    )
    .unwrap();
    Run {
        exec,
        setpoints: Vec::new(),
        end: None,
    }
}

impl Run {
    /// Steps until the movement ends, `before(run, cycle)` called before each cycle and
    /// `force(t)` the push at the flange.
    fn run(
        &mut self,
        mut before: impl FnMut(&mut LiveExecutor, usize),
        force: impl Fn(f64) -> Vector3<f64>,
    ) {
        let mut joints = self.exec.joints();
        for k in 0..200_000 {
            before(&mut self.exec, k);
            let t = self.exec.time();
            match self.exec.step(&Measurement {
                joints,
                force: force(t),
            }) {
                Step::Setpoint(s) => {
                    joints = s.joints;
                    self.setpoints.push(s);
                }
                other => {
                    self.end = Some(other);
                    return;
                }
            }
        }
        panic!("the movement did not end");
    }

    /// The largest joint step between cycles in `range` of setpoints.
    fn largest_step(&self, range: std::ops::Range<usize>) -> f64 {
        self.setpoints[range]
            .windows(2)
            .flat_map(|w| (0..JOINTS).map(move |j| (w[1].joints[j] - w[0].joints[j]).abs()))
            .fold(0.0, f64::max)
    }
}

/// The largest change of a joint's step between consecutive cycles in `range`, rad.
fn largest_change(setpoints: &[Setpoint], range: std::ops::Range<usize>) -> f64 {
    setpoints[range]
        .windows(3)
        .flat_map(|w| {
            (0..JOINTS).map(move |j| (w[2].joints[j] - 2.0 * w[1].joints[j] + w[0].joints[j]).abs())
        })
        .fold(0.0, f64::max)
}

/// The cycle at which the first subtask ends in `run`.
fn reach_end(run: &Run) -> usize {
    run.setpoints
        .iter()
        .position(|s| s.subtask > 0)
        .expect("the reach ended")
}

#[test]
fn a_glass_moved_at_forty_percent_of_the_reach_is_reached_smoothly_within_the_limits() {
    let (program, scene) = drinking();
    let dt = 0.001;
    let tau = program.subtasks[0].duration;
    let at = (0.4 * tau / dt).round() as usize;
    let moved = scene.objects["glass"] + Vector3::new(0.0, 0.1, 0.0);

    let mut baseline = start(LiveSettings::default());
    baseline.run(|_, _| {}, |_| Vector3::zeros());
    assert_eq!(
        baseline.end,
        Some(Step::Finished),
        "{:?}",
        baseline.exec.events()
    );

    let mut run = start(LiveSettings::default());
    run.run(
        |exec, k| {
            if k == at {
                exec.update_object("glass", moved).unwrap();
            }
        },
        |_| Vector3::zeros(),
    );
    // Every setpoint passed the executor's position, velocity and acceleration checks (it
    // stops at the first that does not), and the activity went on to its end.
    assert_eq!(run.end, Some(Step::Finished), "{:?}", run.exec.events());
    let end = reach_end(&run);
    let targets = program
        .binding
        .targets(&BTreeMap::from([("glass".to_string(), moved)]))
        .unwrap();
    let hand = forward(&run.setpoints[end - 1].joints).translation.vector;
    let off = (hand - targets[0].pose.translation.vector).norm();
    assert!(
        off < 0.01,
        "the hand ends {off} m from the moved glass's grasp"
    );
    // The update is no jump: the joints' steps change across it no more than they do anywhere
    // along the reach to the unmoved glass, and no step is more than twice that reach's
    // largest (the moved reach covers 10 cm more in the same time).
    let base_end = reach_end(&baseline);
    let normal_change = largest_change(&baseline.setpoints, 0..base_end);
    let change = largest_change(&run.setpoints, at - 2..at + 50);
    assert!(
        change <= normal_change,
        "{change} rad per cycle^2 at the update, {normal_change} normal"
    );
    let normal_step = baseline.largest_step(0..base_end);
    let step = run.largest_step(0..end);
    assert!(
        step <= 2.0 * normal_step,
        "{step} rad per cycle, {normal_step} normal"
    );
    let changes: Vec<&Event> = run
        .exec
        .events()
        .iter()
        .filter(|e| matches!(e.kind, EventKind::GoalChanged { subtask: 0, .. }))
        .collect();
    assert_eq!(changes.len(), 1);
    eprintln!(
        "moved glass: hand {:.1} mm from its grasp, largest step {step:.2e} (normal {normal_step:.2e}) rad, change at the update {change:.2e} (normal {normal_change:.2e})",
        off * 1e3
    );
}
