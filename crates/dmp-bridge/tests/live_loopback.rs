//! The bridge's live mode against the simulated KRC on loopback: real UDP sockets on
//! 127.0.0.1, the live executor stepped by the bridge's real-time loop each FRI cycle from the
//! simulator's measured joints and `estExtTcpFT`, object updates sent by the simulator (or
//! the test) as datagrams to the bridge's update port; no service. Drinking is learned from
//! the synthetic generator, as the planning crate's live tests do.
//!
//! The cycle is 2 ms (the simulator's default, as in the streamed-plan loopback tests): at
//! 1 kHz the two loops, sharing the machine's cores with other builds, would miss cycles and
//! the watchdog would end the session for reasons that are not the executor's.
//!
//! The tests run side by side, as the workspace's `tests/bridge_loop.rs` (which says why).

#![allow(clippy::needless_range_loop)] // joint-by-joint checks read best indexed

use dmp_bridge::messages::Trace;
use dmp_bridge::{AbortReason, BridgeLoop, Event, LiveRun, RemoteConfig, ToLoop};
use dmp_core::activities::Scene;
use dmp_core::kinematics::{forward, JointLimits};
use dmp_fri::{FriState, SafetyConfig};
use dmp_krc_sim::SimReport;
use dmp_krc_sim::{ForceSegment, KrcSim, ObjectPoint, ObjectScript, PushConfig, SimConfig};
use dmp_planning::live::{LiveExecutor, LiveProgram, LiveSettings};
use dmp_planning::live_synthetic;
use dmp_wire::object_update::{ObjectUpdate, UpdateGate, UpdateKey};
use nalgebra::Vector3;
use std::net::UdpSocket;
use std::sync::OnceLock;
use std::time::{Duration, Instant};
use uuid::Uuid;

const CYCLE: f64 = 0.002;
const KEY: [u8; 32] = [0x5a; 32];

/// Drinking learned from three synthetic trials (seeds 1-3) in the default scene.
fn drinking() -> &'static (LiveProgram, Scene) {
    static PROGRAM: OnceLock<(LiveProgram, Scene)> = OnceLock::new();
    PROGRAM.get_or_init(|| {
        let scene = Scene::default();
        (live_synthetic("drinking", &scene, 3, 1).unwrap(), scene)
    })
}

fn reach_s() -> f64 {
    drinking().0.subtasks[0].duration
}

/// The reach's target with the glass at `glass`.
fn grasp(glass: Vector3<f64>) -> Vector3<f64> {
    let (program, _) = drinking();
    let objects = [("glass".to_string(), glass)].into_iter().collect();
    program.binding.targets(&objects).unwrap()[0]
        .pose
        .translation
        .vector
}

/// How close the measured hand came to `target` during the reach, m (it rests there at the
/// reach's end; later subtasks go elsewhere).
fn closest_during_reach(trace: &Trace, target: Vector3<f64>) -> f64 {
    trace
        .t
        .iter()
        .zip(&trace.measured)
        .filter(|(t, _)| **t < 2.0 * reach_s())
        .map(|(_, q)| (forward(q).translation.vector - target).norm())
        .fold(f64::INFINITY, f64::min)
}

/// A bridge taking object updates, and a simulator of the scene's arm pushed by `push` and
/// moving the glass as `objects` says (its `to` filled in).
fn pair(push: PushConfig, objects: Option<ObjectScript>) -> (BridgeLoop, KrcSim) {
    let b = BridgeLoop::spawn(RemoteConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        updates_bind: Some("127.0.0.1:0".parse().unwrap()),
        ..RemoteConfig::default()
    })
    .unwrap();
    let to = b.updates_addr().unwrap();
    let sim = KrcSim::spawn(SimConfig {
        remote: b.local_addr(),
        cycle_s: CYCLE,
        start_after_cycles: Some(30),
        initial_joints: drinking().1.rest_joints,
        push,
        objects: objects.map(|o| ObjectScript { to, ..o }),
        ..SimConfig::default()
    })
    .unwrap();
    (b, sim)
}

/// How much of drinking an execution runs: the tests of a push, an unreachable update and
/// refused datagrams look only at the reach, and each second of real time a test runs is a
/// second of `cargo test`.
#[derive(Clone, Copy)]
enum Part {
    Whole,
    Reach,
}

/// Hands drinking (or its first subtask) to the loop as a live execution `id`.
fn execute_live(b: &BridgeLoop, id: Uuid, part: Part) {
    let (whole, scene) = drinking();
    let mut program = whole.clone();
    if let Part::Reach = part {
        program.subtasks.truncate(1);
        program.binding.subtasks.truncate(1);
        program.binding.activity.subtasks.truncate(1);
    }
    let settings = LiveSettings {
        dt: CYCLE,
        ..LiveSettings::default()
    };
    let total: f64 = program.subtasks.iter().map(|s| s.duration).sum();
    let exec =
        LiveExecutor::new(program, settings, scene.rest_joints, scene.objects.clone()).unwrap();
    let gate = UpdateGate::new(*id.as_bytes(), UpdateKey(KEY));
    let live = Box::new(LiveRun::new(exec, gate, CYCLE, total));
    b.control.send(ToLoop::ExecuteLive { id, live }).unwrap();
}

/// The glass script of execution `id`: at the recorded place until `at_s` of command mode,
/// then at `moved` (one jump, as a tracker reports an object put down elsewhere).
fn glass_script(id: Uuid, at_s: f64, moved: Vector3<f64>) -> ObjectScript {
    ObjectScript {
        to: "127.0.0.1:9".parse().unwrap(),
        execution: *id.as_bytes(),
        key: KEY,
        object: "glass".into(),
        every_cycles: 5,
        points: vec![ObjectPoint {
            t_s: at_s,
            position: moved.into(),
        }],
    }
}

/// `part` of drinking executed live, the simulator moving the glass to `to` at 40 % of the
/// reach: the execution's end and what the simulator saw.
fn glass_moved_at_40_percent_of_the_reach(to: Vector3<f64>, part: Part) -> (Event, SimReport) {
    let id = Uuid::new_v4();
    let (b, sim) = pair(
        PushConfig::default(),
        Some(glass_script(id, 0.4 * reach_s(), to)),
    );
    execute_live(&b, id, part);
    let end = outcome(&b, id, 60.0);
    (end, sim.stop())
}

/// The end of execution `id` (or a panic after `secs`).
fn outcome(b: &BridgeLoop, id: Uuid, secs: f64) -> Event {
    b.wait_outcome(id, Duration::from_secs_f64(secs))
        .unwrap_or_else(|| panic!("no outcome for {id} within {secs} s"))
}

fn wait_started(b: &BridgeLoop, id: Uuid) {
    let rx = b.events.as_ref().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        if let Ok(Event::Started { id: i }) = rx.recv_timeout(Duration::from_millis(50)) {
            if i == id {
                return;
            }
        }
    }
    panic!("{id} did not start");
}

/// The executed commands in command mode, with their time since command mode began, s.
fn executed(r: &SimReport) -> Vec<(f64, [f64; 7])> {
    let Some(first) = r.seen.iter().find(|c| c.state == FriState::Cmd) else {
        return Vec::new();
    };
    // The simulator counts command mode from the cycle before the first command it saw in it.
    let c0 = first.cycle - 1;
    r.seen
        .iter()
        .filter(|c| c.state == FriState::Cmd && c.executed)
        .map(|c| ((c.cycle - c0) as f64 * CYCLE, c.jnt_pos.map(f64::from)))
        .collect()
}

/// No command sent crossed a joint's position limit or the guard's step bound; the joints' velocities (differences of
/// executed commands over the time between them) and accelerations (second differences of
/// consecutive executed commands) within the arm's limits; no interpolation error.
fn assert_within_limits(r: &SimReport) {
    let safety = SafetyConfig::default();
    let limits = JointLimits::default();
    let max_step = safety.max_step(CYCLE);
    // The guard bounds the step between consecutive commands the bridge sent; the KRC may not
    // execute one that comes late (a loaded machine), so the executed ones can be further apart.
    for w in r.seen.windows(2) {
        if w[0].state == FriState::Cmd && w[1].state == FriState::Cmd {
            safety.check_position(&w[1].jnt_pos).unwrap();
            for j in 0..7 {
                let step = f64::from((w[1].jnt_pos[j] - w[0].jnt_pos[j]).abs());
                assert!(step <= max_step[j] + 1e-6, "joint {j} step {step}");
            }
        }
    }
    let cmds = executed(r);
    let (mut v_max, mut a_max) = ([0.0f64; 7], [0.0f64; 7]);
    for w in cmds.windows(3) {
        let consecutive = (w[2].0 - w[0].0 - 2.0 * CYCLE).abs() < 1e-9;
        for j in 0..7 {
            let step = (w[1].1[j] - w[0].1[j]).abs();
            v_max[j] = v_max[j].max(step / (w[1].0 - w[0].0));
            if consecutive {
                let a = (w[2].1[j] - 2.0 * w[1].1[j] + w[0].1[j]).abs() / (CYCLE * CYCLE);
                a_max[j] = a_max[j].max(a);
            }
        }
    }
    for j in 0..7 {
        assert!(
            v_max[j] <= limits.velocity_rad_s[j],
            "joint {j}: {} rad/s",
            v_max[j]
        );
        assert!(
            a_max[j] <= limits.acceleration_rad_s2[j],
            "joint {j}: {} rad/s2",
            a_max[j]
        );
    }
    assert_eq!(r.interpolation_errors(), 0, "{:?}", r.events);
    eprintln!("fastest joint {v_max:.3?} rad/s, largest acceleration {a_max:.2?} rad/s2");
}

#[test]
fn a_glass_moved_10_cm_at_40_percent_of_the_reach_is_reached_within_1_cm_within_the_limits() {
    let (_, scene) = drinking();
    let moved = scene.objects["glass"] + Vector3::new(0.0, 0.1, 0.0);
    let (outcome, r) = glass_moved_at_40_percent_of_the_reach(moved, Part::Whole);
    let Event::Succeeded { trace, .. } = outcome else {
        panic!("{outcome:?}");
    };
    let target = grasp(moved);
    let off = closest_during_reach(&trace, target);
    assert!(off < 0.01, "the hand came {off} m from the moved grasp");
    let unmoved = (grasp(scene.objects["glass"]) - target).norm();
    assert!(unmoved > 0.05, "the move was {unmoved} m at the grasp");
    assert_within_limits(&r);
    eprintln!(
        "moved glass over loopback: the hand within {:.1} mm",
        off * 1e3
    );
}

/// The patient holds the reach (executed alone) back with 20 N for 1 s, from 20 % of it: the
/// bridge's live movement pauses, holds, resumes and finishes.
///
/// **What is asserted, and why not 20 ms.** Early in the reach the arm is slow and the
/// coupling's own ramp (`slow_down_s`, 15 ms) stops it, plus the cycle the force is measured
/// in: the planning crate's tests find about 20 ms at 1 kHz. At the reach's peak speed the
/// slowing down is bounded by the joints' acceleration limits (70 % of them): there it takes
/// about 42 ms, and a 20 ms pause cannot be met without exceeding them. Here the push is early
/// and the pause asserted within 40 ms of command-mode time, over a 2 ms link whose force
/// arrives a cycle late.
#[test]
fn a_patient_force_for_one_second_pauses_holds_and_resumes_to_the_end() {
    let (_, scene) = drinking();
    let from_s = 0.2 * reach_s();
    let hand = forward(&scene.rest_joints).translation.vector;
    let against = (hand - grasp(scene.objects["glass"])).normalize() * 20.0;
    let push = PushConfig {
        profile: vec![ForceSegment {
            from_s,
            to_s: from_s + 1.0,
            force_n: against.into(),
        }],
        spring: None,
    };
    let id = Uuid::new_v4();
    let (b, sim) = pair(push, None);
    execute_live(&b, id, Part::Reach);
    let outcome = outcome(&b, id, 60.0);
    let r = sim.stop();
    assert!(matches!(outcome, Event::Succeeded { .. }), "{outcome:?}");
    assert_within_limits(&r);
    let cmds = executed(&r);
    let still = |w: &[(f64, [f64; 7])]| (0..7).all(|j| (w[1].1[j] - w[0].1[j]).abs() < 1e-6);
    let paused_at = cmds
        .windows(2)
        .find(|w| w[0].0 >= from_s && still(w))
        .map(|w| w[0].0)
        .expect("the movement paused");
    let to_pause = paused_at - from_s;
    assert!(to_pause <= 0.04, "paused {to_pause} s after the push began");
    // Held still until the push ends (the last few cycles before its end, and the coupling's
    // resume delay after it, are still held).
    let held: Vec<_> = cmds
        .windows(2)
        .filter(|w| w[0].0 >= paused_at && w[1].0 <= from_s + 1.0)
        .collect();
    assert!(held.iter().all(|w| still(w)), "moved while held");
    let resumed_at = cmds
        .windows(2)
        .find(|w| w[0].0 >= from_s + 1.0 && !still(w))
        .map(|w| w[0].0)
        .expect("the movement resumed");
    eprintln!(
        "patient force over loopback: paused {:.0} ms after the push, resumed {:.0} ms after it ended",
        to_pause * 1e3,
        (resumed_at - from_s - 1.0) * 1e3
    );
}

#[test]
fn an_unreachable_update_stops_with_the_executors_reason() {
    let (_, scene) = drinking();
    let far = scene.objects["glass"] + Vector3::new(1.0, 0.0, 0.0);
    let (outcome, r) = glass_moved_at_40_percent_of_the_reach(far, Part::Reach);
    match outcome {
        Event::Aborted { reason, detail, .. } => {
            assert_eq!(reason, AbortReason::Live("target_unreachable"));
            assert_eq!(reason.code(), "target_unreachable");
            assert!(detail.unwrap().contains("glass"));
        }
        other => panic!("{other:?}"),
    }
    assert_within_limits(&r);
}

/// A stale (replayed) and a foreign datagram, each moving the glass out of reach, are refused:
/// had either been applied, the movement would have stopped as unreachable; it finishes, and
/// the hand reaches the glass where the one valid update put it.
#[test]
fn stale_and_foreign_datagrams_are_refused_and_change_nothing() {
    let (_, scene) = drinking();
    let id = Uuid::new_v4();
    let (b, sim) = pair(PushConfig::default(), None);
    let to = b.updates_addr().unwrap();
    let tracker = UdpSocket::bind("127.0.0.1:0").unwrap();
    execute_live(&b, id, Part::Reach);
    wait_started(&b, id);
    let moved = scene.objects["glass"] + Vector3::new(0.0, 0.03, 0.0);
    let far = scene.objects["glass"] + Vector3::new(1.0, 0.0, 0.0);
    let send = |u: ObjectUpdate, key: &UpdateKey| {
        tracker.send_to(&u.encode(key), to).unwrap();
    };
    let key = UpdateKey(KEY);
    let valid = ObjectUpdate::new(*id.as_bytes(), 10, "glass", moved.into()).unwrap();
    // One socket to one on loopback: the datagrams arrive, and are read, in the order sent.
    send(valid, &key);
    // Replayed (the same sequence) and stale (an older one), out of reach.
    send(
        ObjectUpdate::new(*id.as_bytes(), 10, "glass", far.into()).unwrap(),
        &key,
    );
    send(
        ObjectUpdate::new(*id.as_bytes(), 9, "glass", far.into()).unwrap(),
        &key,
    );
    // Foreign: another secret, a newer sequence.
    send(
        ObjectUpdate::new(*id.as_bytes(), 11, "glass", far.into()).unwrap(),
        &UpdateKey([0x11; 32]),
    );
    let outcome = outcome(&b, id, 60.0);
    let r = sim.stop();
    let Event::Succeeded { trace, .. } = outcome else {
        panic!("{outcome:?}");
    };
    let target = grasp(moved);
    let off = closest_during_reach(&trace, target);
    assert!(
        off < 0.01,
        "the hand came {off} m from the validly moved grasp"
    );
    assert_within_limits(&r);
}
