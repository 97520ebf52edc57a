//! The live executor on an activity learned from synthetic demonstrations through the
//! planner's learning entry point.

use super::*;
use crate::live_synthetic;
use dmp_core::activities::Scene;
use dmp_core::kinematics::{forward, JOINTS};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::sync::OnceLock;

/// Drinking learned from three synthetic trials (seeds 1-3) in the default scene.
pub(crate) fn drinking() -> &'static (LiveProgram, Scene) {
    static PROGRAM: OnceLock<(LiveProgram, Scene)> = OnceLock::new();
    PROGRAM.get_or_init(|| {
        let scene = Scene::default();
        (live_synthetic("drinking", &scene, 3, 1).unwrap(), scene)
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
    let before = run.exec.target_joints(0).unwrap();
    let attached = program
        .binding
        .subtasks
        .iter()
        .filter(|b| matches!(&b.goal, dmp_core::activities::GoalAnchor::Object { object, .. } if object == "glass"))
        .count();
    assert!(attached >= 2);
    // The moved target's solve is spread over the cycles after the update, a few iterations
    // each: pending after the update, ended some cycles later with the new target's joints.
    let mut solve_cycles = None;
    run.run(
        |exec, k| {
            if k == at {
                exec.update_object("glass", moved).unwrap();
                // The reach and the putting back, both attached to the glass.
                assert_eq!(exec.pending_solves(), attached);
            } else if k > at && solve_cycles.is_none() && exec.pending_solves() == 0 {
                solve_cycles = Some(k - at);
            }
        },
        |_| Vector3::zeros(),
    );
    let solve_cycles = solve_cycles.expect("the moved target was solved");
    assert!(solve_cycles > 1, "solved within the update's cycle");
    let solved = run.exec.target_joints(0).unwrap();
    assert_ne!(solved, before);
    // Every setpoint passed the executor's position, velocity and acceleration checks (it
    // stops at the first that does not), and the activity went on to its end.
    assert_eq!(run.end, Some(Step::Finished), "{:?}", run.exec.events());
    let end = reach_end(&run);
    let targets = program
        .binding
        .targets(&BTreeMap::from([("glass".to_string(), moved)]))
        .unwrap();
    let solved_at = forward(&solved).translation.vector;
    assert!((solved_at - targets[0].pose.translation.vector).norm() < 1e-4);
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
        "moved glass: target solved over {solve_cycles} cycles; hand {:.1} mm from its grasp, largest step {step:.2e} (normal {normal_step:.2e}) rad, change at the update {change:.2e} (normal {normal_change:.2e})",
        off * 1e3
    );
}

/// What a 20 N push against the hand, from `fraction` of the reach's duration for 1 s, did.
struct Push {
    /// From the push to standing still, s.
    to_pause_s: f64,
    /// From where the push began to where the hand stood still, m.
    travelled_m: f64,
    /// The farthest the hand moved from there while held, m.
    held_m: f64,
    /// From the end of the push to the resume, s.
    resumed_after_s: f64,
    /// The fastest joint before the push, rad/s.
    joint_speed: f64,
}

fn push_at(fraction: f64) -> Push {
    let (program, _) = drinking();
    let onset = fraction * program.subtasks[0].duration;
    let direction = std::cell::Cell::new(Vector3::zeros());
    let mut run = start(LiveSettings::default());
    run.run(
        |exec, _| {
            if direction.get() == Vector3::zeros() && exec.time() >= onset - 1e-9 {
                direction.set(-exec.hand_direction());
            }
        },
        |t| {
            if (onset..onset + 1.0).contains(&t) {
                direction.get() * 20.0
            } else {
                Vector3::zeros()
            }
        },
    );
    assert_eq!(run.end, Some(Step::Finished), "{:?}", run.exec.events());
    let events = run.exec.events();
    let when = |f: &dyn Fn(&EventKind) -> bool| events.iter().find(|e| f(&e.kind)).map(|e| e.t);
    let asked = when(&|k| matches!(k, EventKind::HoldRequested { .. })).expect("hold asked");
    let paused = when(&|k| matches!(k, EventKind::Paused { .. })).expect("paused");
    let resumed = when(&|k| matches!(k, EventKind::Resumed { .. })).expect("resumed");
    assert!(
        asked - onset < 2e-3,
        "asked {asked} s for a push at {onset} s"
    );
    let index_at = |t: f64| run.setpoints.iter().position(|s| s.t >= t - 1e-9).unwrap();
    let (k_onset, k_paused) = (index_at(onset), index_at(paused));
    let at_pause = run.setpoints[k_paused].hand.position;
    let held_m = run.setpoints[k_paused..index_at(onset + 1.0)]
        .iter()
        .map(|s| (s.hand.position - at_pause).norm())
        .fold(0.0, f64::max);
    let joint_speed = run.largest_step(k_onset - 2..k_onset) / 0.001;
    let p = Push {
        to_pause_s: paused - onset,
        travelled_m: (at_pause - run.setpoints[k_onset].hand.position).norm(),
        held_m,
        resumed_after_s: resumed - (onset + 1.0),
        joint_speed,
    };
    eprintln!(
        "push at {:.0} %: joints up to {:.2} rad/s, paused {:.1} ms after it, {:.2} mm on, moved {:.3} mm while held, resumed {:.0} ms after it ended",
        fraction * 1e2, p.joint_speed, p.to_pause_s * 1e3, p.travelled_m * 1e3, p.held_m * 1e3, p.resumed_after_s * 1e3
    );
    p
}

#[test]
fn a_push_early_in_the_reach_pauses_within_20_ms_holds_within_2_mm_then_resumes_to_the_end() {
    let p = push_at(0.1);
    assert!(
        p.to_pause_s <= 0.020,
        "paused {:.1} ms after the push",
        p.to_pause_s * 1e3
    );
    assert!(
        p.travelled_m < 0.002 && p.held_m < 0.002,
        "{} m, {} m",
        p.travelled_m,
        p.held_m
    );
    let resume = LiveSettings::default().coupling.resume_after_s;
    assert!(p.resumed_after_s > 0.0 && p.resumed_after_s < resume + 0.01);
}

#[test]
fn a_push_at_the_reachs_fastest_pauses_as_fast_as_the_acceleration_limits_allow() {
    let p = push_at(0.5);
    // Stopping the fastest joint at the share of its limit the executor allows takes at least
    // v / (share a); every joint's limit is at least the shoulder's 19.2 rad/s^2.
    let a = LiveSettings::default().coupling.slow_down_s;
    let bound = (p.joint_speed / (executor::DECELERATION_SHARE * 19.19)).max(a);
    assert!(
        p.to_pause_s <= bound + 0.005,
        "paused {:.1} ms after the push, bound {:.1}",
        p.to_pause_s * 1e3,
        bound * 1e3
    );
    assert!(p.held_m < 0.002, "moved {} m while held", p.held_m);
    let resume = LiveSettings::default().coupling.resume_after_s;
    assert!(p.resumed_after_s > 0.0 && p.resumed_after_s < resume + 0.01);
}

#[test]
fn a_push_along_the_movement_does_not_hold_it() {
    let direction = std::cell::Cell::new(Vector3::zeros());
    let mut run = start(LiveSettings::default());
    run.run(
        |exec, _| {
            if direction.get() == Vector3::zeros() && exec.time() >= 0.5 {
                direction.set(exec.hand_direction());
            }
        },
        |t| {
            if (0.5..0.8).contains(&t) {
                direction.get() * 20.0
            } else {
                Vector3::zeros()
            }
        },
    );
    assert_eq!(run.end, Some(Step::Finished));
    assert!(!run
        .exec
        .events()
        .iter()
        .any(|e| matches!(e.kind, EventKind::HoldRequested { .. })));
}

#[test]
fn held_longer_than_allowed_ends_with_the_reason() {
    let settings = LiveSettings {
        coupling: CouplingSettings {
            max_hold_s: 0.5,
            ..CouplingSettings::default()
        },
        ..LiveSettings::default()
    };
    let mut run = start(settings);
    run.run(
        |_, _| {},
        |t| {
            if t > 0.3 {
                Vector3::new(0.0, 0.0, 30.0)
            } else {
                Vector3::zeros()
            }
        },
    );
    match run.end {
        Some(Step::Stopped(StopReason::HeldTooLong { held_s, limit_s })) => {
            assert!(held_s > 0.5 && held_s < 0.502 && limit_s == 0.5, "{held_s}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_glass_moved_out_of_reach_stops_with_the_reason_and_nothing_after() {
    let (program, scene) = drinking();
    let at = (0.4 * program.subtasks[0].duration / 0.001) as usize;
    let far = scene.objects["glass"] + Vector3::new(1.0, 0.0, 0.0);
    let mut refused = None;
    let mut run = start(LiveSettings::default());
    run.run(
        |exec, k| {
            if k == at {
                refused = Some(exec.update_object("glass", far));
            }
        },
        |_| Vector3::zeros(),
    );
    match refused {
        Some(Err(StopReason::Unreachable {
            subtask: 0,
            ref object,
            ..
        })) => assert_eq!(object, "glass"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        run.end,
        Some(Step::Stopped(StopReason::Unreachable { .. }))
    ));
    assert_eq!(run.setpoints.len(), at, "no setpoint after the refusal");
    let last = run.exec.events().last().unwrap();
    assert!(matches!(
        last.kind,
        EventKind::Stopped {
            code: "target_unreachable",
            ..
        }
    ));
    // A finished subtask is not replayed: moving the glass while the hand is at the mouth
    // re-targets only the later subtask attached to it.
    let moved = scene.objects["glass"] + Vector3::new(0.0, 0.05, 0.0);
    let mut run = start(LiveSettings::default());
    let mut subtasks_seen = Vec::new();
    run.run(
        |exec, _| {
            if exec.subtask() == 1 && subtasks_seen.is_empty() {
                exec.update_object("glass", moved).unwrap();
                subtasks_seen.push(1);
            }
        },
        |_| Vector3::zeros(),
    );
    assert_eq!(run.end, Some(Step::Finished));
    let started: Vec<usize> = run
        .exec
        .events()
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::SubtaskStarted { subtask, .. } => Some(subtask),
            _ => None,
        })
        .collect();
    assert_eq!(started, vec![0, 1, 2, 3]);
    let put_back = run.setpoints.iter().rposition(|s| s.subtask == 2).unwrap();
    let targets = program
        .binding
        .targets(&BTreeMap::from([("glass".to_string(), moved)]))
        .unwrap();
    let off = (run.setpoints[put_back].hand.position - targets[2].pose.translation.vector).norm();
    assert!(
        off < 0.002,
        "the glass is put back {off} m from its moved place"
    );
}

#[test]
fn a_program_reads_back_and_an_unknown_version_is_refused() {
    let (program, _) = drinking();
    let text = program.to_json();
    assert_eq!(&LiveProgram::from_json(&text).unwrap(), program);
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["version"] = serde_json::json!(LIVE_VERSION + 1);
    match LiveProgram::from_json(&v.to_string()) {
        Err(LiveError::UnknownVersion { found, supported }) => {
            assert_eq!((found, supported), (LIVE_VERSION + 1, LIVE_VERSION));
        }
        other => panic!("{other:?}"),
    }
    v.as_object_mut().unwrap().remove("version");
    assert!(matches!(
        LiveProgram::from_json(&v.to_string()),
        Err(LiveError::Malformed(_))
    ));
    eprintln!("live program: {} bytes of JSON", text.len());
}

#[test]
fn a_program_slowed_by_the_plans_time_scales_lasts_that_much_longer() {
    let (program, _) = drinking();
    let n = program.subtasks.len();
    let mut scales = vec![1.0; n];
    scales[1] = 1.5;
    let slowed = program.clone().slowed(&scales).unwrap();
    for (i, (a, b)) in program.subtasks.iter().zip(&slowed.subtasks).enumerate() {
        assert!(
            (b.duration - a.duration * scales[i]).abs() < 1e-12,
            "subtask {i}"
        );
        assert_eq!(a.primitive, b.primitive, "the path is the same");
    }
    assert_eq!(
        &program.clone().slowed(&[]).unwrap(),
        program,
        "no scales: as demonstrated"
    );
    for bad in [vec![1.0; n - 1], vec![0.5; n], vec![f64::NAN; n]] {
        assert!(program.clone().slowed(&bad).is_err(), "{bad:?}");
    }
}
