//! The bridge's real-time loop against the simulated KRC on loopback, plans handed over
//! directly (no service): streaming, aborts, faults, Cartesian mode, recording.

#![allow(clippy::needless_range_loop)] // joint-by-joint checks read best indexed

use dmp_planner::bridge::realtime::RealtimeConfig;
use dmp_planner::bridge::{
    resample, AbortReason, BridgeLoop, ControlStrategy, Event, JointPlan, RemoteConfig, ToLoop,
};
use dmp_planner::fri::{FriState, SafetyConfig};
use dmp_planner::krc_sim::{human_guided_reach, KrcSim, SimConfig, SimReport};
use std::sync::Arc;
use std::time::{Duration, Instant};
use uuid::Uuid;

/// These tests run real-time loops on loopback and share the machine's cores: one at a time, so
/// that none misses cycles because another test is running.
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

const CYCLE: f64 = 0.002;
const START: [f64; 7] = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];
const GOAL: [f64; 7] = [0.3, 0.5, -0.2, -1.0, 0.2, 0.4, 0.3];

fn min_jerk_plan(from: [f64; 7], to: [f64; 7], duration: f64, cycle: f64) -> Arc<JointPlan> {
    let n = (duration / 0.01) as usize + 1;
    let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let rows: Vec<Vec<f64>> = times
        .iter()
        .map(|t| {
            let s = (t / duration).clamp(0.0, 1.0);
            let a = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            (0..7).map(|j| from[j] + a * (to[j] - from[j])).collect()
        })
        .collect();
    Arc::new(resample(&times, &rows, None, cycle).unwrap())
}

fn bridge(strategy: ControlStrategy) -> BridgeLoop {
    BridgeLoop::spawn(RemoteConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        strategy,
        initial_seq: 65500,
        ..RemoteConfig::default()
    })
    .unwrap()
}

/// A joint-position bridge and a simulator, both scheduled as `realtime` says.
fn pair_with(realtime: RealtimeConfig) -> (BridgeLoop, KrcSim) {
    let b = BridgeLoop::spawn(RemoteConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        initial_seq: 65500,
        realtime,
        ..RemoteConfig::default()
    })
    .unwrap();
    let sim = sim_for(
        &b,
        SimConfig {
            realtime,
            ..SimConfig::default()
        },
    );
    (b, sim)
}

fn sim_for(b: &BridgeLoop, cfg: SimConfig) -> KrcSim {
    KrcSim::spawn(SimConfig {
        remote: b.local_addr(),
        cycle_s: CYCLE,
        start_after_cycles: Some(30),
        ..cfg
    })
    .unwrap()
}

/// Waits for the first terminal event of `id` (or panics after `secs`).
fn outcome(b: &BridgeLoop, id: Uuid, secs: f64) -> Event {
    let rx = b.events.as_ref().unwrap();
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < deadline {
        if let Ok(e) = rx.recv_timeout(Duration::from_millis(50)) {
            match &e {
                Event::Succeeded { id: i, .. } | Event::Aborted { id: i, .. } if *i == id => {
                    return e
                }
                _ => {}
            }
        }
    }
    panic!("no outcome for {id} within {secs} s");
}

/// No command executed in CMD crossed a limit (with the guard's margin) or a step bound.
fn assert_safe(r: &SimReport) {
    let safety = SafetyConfig::default();
    let max_step = safety.max_step(CYCLE);
    let mut prev: Option<[f32; 7]> = None;
    for c in &r.seen {
        if c.state != FriState::Cmd {
            prev = None;
            continue;
        }
        safety.check_position(&c.jnt_pos).unwrap();
        if let Some(p) = prev {
            for j in 0..7 {
                let step = (f64::from(c.jnt_pos[j]) - f64::from(p[j])).abs();
                assert!(step <= max_step[j] + 1e-6, "joint {j} step {step}");
            }
        }
        prev = Some(c.jnt_pos);
    }
    assert_eq!(r.interpolation_errors(), 0, "{:?}", r.events);
    assert!(
        r.counter_errors().is_empty(),
        "{:?}",
        &r.counter_errors()[..3.min(r.counter_errors().len())]
    );
}

#[test]
fn streams_a_plan_to_the_goal_in_joint_mode() {
    streams_to_the_goal(RealtimeConfig::default());
}

/// The same with both loops at SCHED_FIFO busy-waiting before each datagram is due: the waits
/// end on the datagram, every measurement is answered, and round trips are booked from the
/// actual sends. (Without the right to real-time priority both run without spinning.)
#[test]
fn streams_a_plan_to_the_goal_with_both_sides_spinning() {
    let r = streams_to_the_goal(RealtimeConfig {
        fifo_priority: Some(10),
        spin_us: 500,
        ..RealtimeConfig::default()
    });
    assert_eq!(r.timing.unanswered, 0);
    assert!(r.timing.round_trip.count as usize >= r.seen.len() * 9 / 10);
}

fn streams_to_the_goal(realtime: RealtimeConfig) -> SimReport {
    let _real_time = serial();
    let (b, sim) = pair_with(realtime);
    let id = Uuid::new_v4();
    b.control
        .send(ToLoop::Execute {
            id,
            plan: min_jerk_plan(START, GOAL, 1.0, CYCLE),
        })
        .unwrap();
    match outcome(&b, id, 10.0) {
        Event::Succeeded { progress, .. } => {
            assert!((progress.fraction - 1.0).abs() < 1e-12);
            assert!(progress.tracking_error <= 0.002);
        }
        other => panic!("{other:?}"),
    }
    let r = sim.stop();
    for j in 0..7 {
        assert!(
            (r.joints[j] - GOAL[j]).abs() < 0.003,
            "joint {j}: {:?}",
            r.joints
        );
    }
    assert_safe(&r);
    // Late answers come from scheduling on a loaded test machine (two cores, a busy build), not
    // from the bridge, which answers every measurement it reads: allow a tenth, fail on more.
    assert!(
        r.stale_answers() * 10 <= r.seen.len(),
        "{} late",
        r.stale_answers()
    );
    // The first command in CMD is the mirrored position.
    let first = r.seen.iter().find(|c| c.state == FriState::Cmd).unwrap();
    assert_eq!(first.jnt_pos, START.map(|v| v as f32));
    b.stop();
    r
}

#[test]
fn cartesian_impedance_mode_reaches_the_goal_frame() {
    let _real_time = serial();
    let b = bridge(ControlStrategy::CartesianImpedance);
    let sim = sim_for(
        &b,
        SimConfig {
            control: dmp_planner::fri::ControlMode::CartesianImpedance,
            ..SimConfig::default()
        },
    );
    let id = Uuid::new_v4();
    b.control
        .send(ToLoop::Execute {
            id,
            plan: min_jerk_plan(START, GOAL, 1.0, CYCLE),
        })
        .unwrap();
    let e = outcome(&b, id, 10.0);
    let r = sim.stop();
    assert!(matches!(e, Event::Succeeded { .. }), "{e:?}");
    let goal = dmp_planner::kinematics::forward(&GOAL).translation.vector;
    let got = dmp_planner::kinematics::forward(&r.joints)
        .translation
        .vector;
    assert!((goal - got).norm() < 0.003, "{goal} vs {got}");
    let first = r.seen.iter().find(|c| c.state == FriState::Cmd).unwrap();
    assert_eq!(first.flags, dmp_planner::fri::CmdFlags::CARTESIAN_IMPEDANCE);
    assert_eq!(r.interpolation_errors(), 0);
}

#[test]
fn drop_to_mon_mid_motion_aborts_cleanly() {
    let _real_time = serial();
    let b = bridge(ControlStrategy::JointPosition);
    let mut cfg = SimConfig::default();
    cfg.faults.drop_to_mon_after_cmd_cycles = Some(150);
    let sim = sim_for(&b, cfg);
    let id = Uuid::new_v4();
    b.control
        .send(ToLoop::Execute {
            id,
            plan: min_jerk_plan(START, GOAL, 1.0, CYCLE),
        })
        .unwrap();
    match outcome(&b, id, 10.0) {
        Event::Aborted {
            reason, progress, ..
        } => {
            assert_eq!(reason, AbortReason::CommandModeLost);
            assert!(
                progress.fraction > 0.1 && progress.fraction < 0.9,
                "{progress:?}"
            );
        }
        other => panic!("{other:?}"),
    }
    std::thread::sleep(Duration::from_millis(100));
    let r = sim.stop();
    assert_safe(&r);
    // After the drop the bridge mirrors: every later command equals the KRC's position.
    let last = r.seen.last().unwrap();
    assert_eq!(last.state, FriState::Mon);
    for j in 0..7 {
        assert!((f64::from(last.jnt_pos[j]) - r.joints[j]).abs() < 1e-5);
    }
}

#[test]
fn loss_reorder_duplicates_and_garbage_never_give_an_unsafe_command() {
    let _real_time = serial();
    for seed in [1, 2] {
        let b = bridge(ControlStrategy::JointPosition);
        let mut cfg = SimConfig::default();
        cfg.faults.seed = seed;
        cfg.faults.loss_out = 0.1;
        cfg.faults.loss_in = 0.1;
        cfg.faults.reorder = 0.05;
        cfg.faults.duplicate = 0.05;
        cfg.faults.garbage = 0.1;
        let sim = sim_for(&b, cfg);
        let id = Uuid::new_v4();
        b.control
            .send(ToLoop::Execute {
                id,
                plan: min_jerk_plan(START, GOAL, 1.0, CYCLE),
            })
            .unwrap();
        let e = outcome(&b, id, 20.0);
        let r = sim.stop();
        let stats = b.stop();
        assert_safe(&r);
        assert!(r.injected.garbage > 0 && r.injected.reordered > 0);
        assert_eq!(stats.rejected.total(), r.injected.garbage);
        assert!(
            stats.link.stale > 0,
            "reordered and duplicated measurements were seen"
        );
        match e {
            Event::Succeeded { progress, .. } => {
                assert!(progress.missed_cycles > 0);
                for j in 0..7 {
                    assert!((r.joints[j] - GOAL[j]).abs() < 0.003);
                }
            }
            Event::Aborted { reason, .. } => {
                // Only the reasons the injected faults can cause.
                assert!(
                    matches!(
                        reason,
                        AbortReason::QualityBelowThreshold | AbortReason::CommandModeLost
                    ),
                    "{reason:?}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn measurements_stopping_mid_motion_abort_the_execution() {
    measurements_stop_mid_motion(RealtimeConfig::default());
}

/// The watchdog fires the same when the loop spins for measurements that no longer come.
#[test]
fn measurements_stopping_abort_a_spinning_loop_too() {
    measurements_stop_mid_motion(RealtimeConfig {
        fifo_priority: Some(10),
        spin_us: 500,
        ..RealtimeConfig::default()
    });
}

fn measurements_stop_mid_motion(realtime: RealtimeConfig) {
    let _real_time = serial();
    let (b, sim) = pair_with(realtime);
    let id = Uuid::new_v4();
    b.control
        .send(ToLoop::Execute {
            id,
            plan: min_jerk_plan(START, GOAL, 2.0, CYCLE),
        })
        .unwrap();
    let h = sim.handle();
    while h.state() != FriState::Cmd || h.cycle() < 200 {
        std::thread::sleep(Duration::from_millis(10));
    }
    let r = sim.stop();
    match outcome(&b, id, 5.0) {
        Event::Aborted { reason, .. } => assert_eq!(reason, AbortReason::MeasurementsMissing),
        other => panic!("{other:?}"),
    }
    assert_safe(&r);
}

#[test]
fn a_plan_away_from_the_measured_pose_is_replanned_or_refused() {
    let _real_time = serial();
    let b = bridge(ControlStrategy::JointPosition);
    let sim = sim_for(&b, SimConfig::default());
    let mut elsewhere = START;
    elsewhere[0] += 0.1;
    let id = Uuid::new_v4();
    b.control
        .send(ToLoop::Execute {
            id,
            plan: min_jerk_plan(elsewhere, GOAL, 0.5, CYCLE),
        })
        .unwrap();
    let rx = b.events.as_ref().unwrap();
    let measured = loop {
        match rx.recv_timeout(Duration::from_secs(5)).expect("an event") {
            Event::NeedsReplan { id: i, measured } if i == id => break measured,
            Event::Started { .. } => panic!("streamed a plan that does not start at the arm"),
            _ => {}
        }
    };
    assert!((measured[0] - START[0]).abs() < 1e-6);
    // The re-plan from the measured pose streams.
    b.control
        .send(ToLoop::Execute {
            id,
            plan: min_jerk_plan(measured, GOAL, 0.5, CYCLE),
        })
        .unwrap();
    assert!(matches!(outcome(&b, id, 10.0), Event::Succeeded { .. }));
    let r = sim.stop();
    assert_safe(&r);

    // With re-planning off, the same plan is refused.
    let b = BridgeLoop::spawn(RemoteConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        stream: dmp_planner::bridge::StreamConfig {
            replan: false,
            ..Default::default()
        },
        ..RemoteConfig::default()
    })
    .unwrap();
    let sim = sim_for(&b, SimConfig::default());
    let id = Uuid::new_v4();
    b.control
        .send(ToLoop::Execute {
            id,
            plan: min_jerk_plan(elsewhere, GOAL, 0.5, CYCLE),
        })
        .unwrap();
    match outcome(&b, id, 10.0) {
        Event::Aborted { reason, .. } => assert_eq!(reason, AbortReason::StartMismatch),
        other => panic!("{other:?}"),
    }
    let r = sim.stop();
    assert!(r
        .seen
        .iter()
        .filter(|c| c.state == FriState::Cmd)
        .all(|c| c.jnt_pos == START.map(|v| v as f32)));
}

#[test]
fn records_a_guided_demonstration_in_monitor_mode() {
    let _real_time = serial();
    let b = bridge(ControlStrategy::JointPosition);
    let sim = KrcSim::spawn(SimConfig {
        remote: b.local_addr(),
        cycle_s: CYCLE,
        ..SimConfig::default()
    })
    .unwrap();
    let id = Uuid::new_v4();
    b.control
        .send(ToLoop::StartRecording {
            id,
            buffer: Vec::with_capacity(2000),
        })
        .unwrap();
    let rx = b.events.as_ref().unwrap();
    loop {
        if let Event::RecordingStarted { id: i } = rx.recv_timeout(Duration::from_secs(5)).unwrap()
        {
            assert_eq!(i, id);
            break;
        }
    }
    let demo = human_guided_reach(START, GOAL, 0.6, 0.1, 1e-4, CYCLE);
    sim.handle().start_playback(demo.clone());
    while sim.handle().playing() {
        std::thread::sleep(Duration::from_millis(10));
    }
    // The playback ends when its last sample is ticked, not when the loop has read it: a few
    // cycles more before stopping, so the recording holds the whole playback.
    std::thread::sleep(Duration::from_secs_f64(10.0 * CYCLE));
    b.control.send(ToLoop::StopRecording { id }).unwrap();
    let samples = loop {
        if let Event::Recorded { id: i, samples } = rx.recv_timeout(Duration::from_secs(5)).unwrap()
        {
            assert_eq!(i, id);
            break samples;
        }
    };
    sim.stop();
    // Every cycle of the playback was recorded, timed by the cycle, ending at the goal.
    assert!(
        samples.len() > demo.times.len(),
        "{} samples",
        samples.len()
    );
    for w in samples.windows(2) {
        assert!(w[1].t > w[0].t);
    }
    assert!((samples[1].t - samples[0].t - CYCLE).abs() < 1e-9);
    let last = samples.last().unwrap();
    for j in 0..7 {
        assert!((f64::from(last.joints[j]) - GOAL[j]).abs() < 1e-5);
    }
    let p = dmp_planner::kinematics::forward(&GOAL).translation.vector;
    assert!((f64::from(last.frame[3]) - p.x).abs() < 1e-5);
}
