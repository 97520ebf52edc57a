//! The bridge's real-time loop against the simulated KRC on loopback, plans handed over
//! directly (no service): streaming, aborts, faults, Cartesian mode, recording; and the link's
//! robustness: spoofed datagrams from another socket (one, a burst, a replay with a raised
//! counter), the simulator restarted mid-session, flipped bits.
//!
//! The tests run side by side (as many as the test harness runs at once): each real-time pair
//! is mostly waiting for its next cycle (the three real-time test targets took 5 s of CPU over
//! 80 s when they ran one at a time), and the checks of late answers and missed cycles below
//! are what would catch a machine too loaded for it.

#![allow(clippy::needless_range_loop)] // joint-by-joint checks read best indexed

mod support;

use dmp_planner::bridge::realtime::RealtimeConfig;
use dmp_planner::bridge::{
    resample, AbortReason, BridgeLoop, ControlStrategy, Event, JointPlan, LinkState, LoopStats,
    RemoteConfig, SessionConfig, ToLoop,
};
use dmp_planner::fri::{FriState, Measurement, SafetyConfig, MSR_SIZE};
use dmp_planner::krc_sim::{human_guided_reach, KrcSim, SimConfig, SimReport};
use std::net::UdpSocket;
use std::sync::Arc;
use std::time::{Duration, Instant};
use uuid::Uuid;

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

/// Hands `plan` to the loop as a new execution; returns its id.
fn execute(b: &BridgeLoop, plan: Arc<JointPlan>) -> Uuid {
    let id = Uuid::new_v4();
    b.control.send(ToLoop::Execute { id, plan }).unwrap();
    id
}

/// The end of execution `id` (or a panic after `secs`).
fn outcome(b: &BridgeLoop, id: Uuid, secs: f64) -> Event {
    b.wait_outcome(id, Duration::from_secs_f64(secs))
        .unwrap_or_else(|| panic!("no outcome for {id} within {secs} s"))
}

/// No command executed in CMD crossed a limit (with the guard's margin) or a step bound, no
/// interpolation error, and both counters right in every command.
fn assert_safe(r: &SimReport) {
    assert_safe_commands(r);
    assert!(
        r.counter_errors().is_empty(),
        "{:?}",
        &r.counter_errors()[..3.min(r.counter_errors().len())]
    );
}

/// No command executed in CMD crossed a limit (with the guard's margin) or a step bound, and
/// no interpolation error.
fn assert_safe_commands(r: &SimReport) {
    support::assert_cmd_commands_within_the_guard(r, CYCLE);
    assert_eq!(r.interpolation_errors(), 0, "{:?}", r.events);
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
    let (b, sim) = pair_with(realtime);
    let id = execute(&b, min_jerk_plan(START, GOAL, 1.0, CYCLE));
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
    let b = bridge(ControlStrategy::CartesianImpedance);
    let sim = sim_for(
        &b,
        SimConfig {
            control: dmp_planner::fri::ControlMode::CartesianImpedance,
            ..SimConfig::default()
        },
    );
    let id = execute(&b, min_jerk_plan(START, GOAL, 1.0, CYCLE));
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
    let b = bridge(ControlStrategy::JointPosition);
    let mut cfg = SimConfig::default();
    cfg.faults.drop_to_mon_after_cmd_cycles = Some(150);
    let sim = sim_for(&b, cfg);
    let id = execute(&b, min_jerk_plan(START, GOAL, 1.0, CYCLE));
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
        let id = execute(&b, min_jerk_plan(START, GOAL, 1.0, CYCLE));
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
    let (b, sim) = pair_with(realtime);
    let id = execute(&b, min_jerk_plan(START, GOAL, 2.0, CYCLE));
    let h = sim.handle();
    until(10.0, "command mode for 200 cycles", || {
        h.state() == FriState::Cmd && h.cycle() >= 200
    });
    let r = sim.stop();
    match outcome(&b, id, 5.0) {
        Event::Aborted { reason, .. } => assert_eq!(reason, AbortReason::MeasurementsMissing),
        other => panic!("{other:?}"),
    }
    assert_safe(&r);
}

#[test]
fn a_plan_away_from_the_measured_pose_is_replanned_or_refused() {
    let b = bridge(ControlStrategy::JointPosition);
    let sim = sim_for(&b, SimConfig::default());
    let mut elsewhere = START;
    elsewhere[0] += 0.1;
    let id = execute(&b, min_jerk_plan(elsewhere, GOAL, 0.5, CYCLE));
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
    let e = outcome(&b, id, 10.0);
    assert!(matches!(e, Event::Succeeded { .. }), "{e:?}");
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
    let id = execute(&b, min_jerk_plan(elsewhere, GOAL, 0.5, CYCLE));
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
    until(10.0, "the playback to end", || !sim.handle().playing());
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

// --- the link answers only its own controller, and survives the controller's restart -------

/// Waits for the first event that `pick` accepts (events before it are dropped), or panics
/// after `secs`.
fn wait_event(b: &BridgeLoop, secs: f64, mut pick: impl FnMut(&Event) -> bool) -> Event {
    let rx = b.events.as_ref().unwrap();
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < deadline {
        if let Ok(e) = rx.recv_timeout(Duration::from_millis(20)) {
            if pick(&e) {
                return e;
            }
        }
    }
    panic!("no such event within {secs} s");
}

/// Polls `done` every 5 ms until it holds; returns how long that took, or panics after `secs`.
fn until(secs: f64, what: &str, mut done: impl FnMut() -> bool) -> Duration {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < Duration::from_secs_f64(secs),
            "{what}: not within {secs} s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    start.elapsed()
}

/// A socket on another port of this host, as a spoofer on the KRC's network would have.
fn spoofer() -> UdpSocket {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    s
}

/// The simulator's newest measurement as a spoofer could have captured it: put back in MON,
/// its counter raised by `raise` and joint A1 moved by `dq` rad (mirrored joints and frames
/// moved alike).
fn forged(sim: &KrcSim, raise: u16, dq: f32) -> [u8; MSR_SIZE] {
    let mut m = sim
        .handle()
        .last_measurement()
        .expect("the simulator has sent");
    m.state = FriState::Mon;
    m.seq.send = m.seq.send.wrapping_add(raise);
    m.msr_jnt_pos[0] += dq;
    m.cmd_jnt_pos[0] += dq;
    let mut out = [0u8; MSR_SIZE];
    m.encode(&mut out);
    out
}

/// The spoofer got no answer at all.
fn assert_unanswered(s: &UdpSocket) {
    let mut buf = [0u8; 2048];
    match s.recv_from(&mut buf) {
        Ok((n, from)) => panic!("the bridge answered the spoofer: {n} bytes from {from}"),
        Err(e) => assert!(matches!(
            e.kind(),
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
        )),
    }
}

/// Starts a 1 s reach and waits until the bridge streams it; returns its id.
fn streaming(b: &BridgeLoop) -> Uuid {
    let id = execute(b, min_jerk_plan(START, GOAL, 1.0, CYCLE));
    wait_event(
        b,
        10.0,
        |e| matches!(e, Event::Started { id: i } if *i == id),
    );
    // Well into the motion.
    std::thread::sleep(Duration::from_millis(100));
    id
}

/// The execution went on to the goal and the simulated KRC saw only safe, smooth commands
/// (no interpolation error), and nothing of the real stream was made stale.
fn assert_went_on(b: BridgeLoop, sim: KrcSim, id: Uuid) -> LoopStats {
    match outcome(&b, id, 10.0) {
        Event::Succeeded { .. } => {}
        other => panic!("the execution did not go on: {other:?}"),
    }
    let r = sim.stop();
    let stats = b.stop();
    assert_safe(&r);
    for j in 0..7 {
        assert!((r.joints[j] - GOAL[j]).abs() < 0.003, "{:?}", r.joints);
    }
    let l = stats.link;
    assert_eq!((l.stale, l.implausible, l.sessions), (0, 0, 1), "{l:?}");
    stats
}

/// The probe: one replayed monitor-mode measurement from another port, its counter
/// raised by 30000, 0.3 rad away (and the same with no pose difference), in the middle of a
/// motion. Must hold: it is not answered, it is counted, no real measurement becomes stale, the
/// execution goes on to the goal, zero interpolation errors.
#[test]
fn a_single_spoofed_datagram_changes_nothing() {
    for dq in [0.3f32, 0.0] {
        let (b, sim) = pair_with(RealtimeConfig::default());
        let id = streaming(&b);
        let s = spoofer();
        s.send_to(&forged(&sim, 30000, dq), b.local_addr()).unwrap();
        assert_unanswered(&s);
        let stats = assert_went_on(b, sim, id);
        let l = stats.link;
        assert_eq!((l.foreign, l.off_stream, l.missed), (1, 0, 0), "{l:?}");
    }
}

/// A burst: 3000 forged measurements as fast as the spoofer can send, counters raised by
/// anything, poses up to 0.3 rad away, some garbage. Must hold: none answered, all counted, the
/// execution goes on, zero interpolation errors.
#[test]
fn a_burst_of_spoofed_datagrams_changes_nothing() {
    let (b, sim) = pair_with(RealtimeConfig::default());
    let id = streaming(&b);
    let s = spoofer();
    let to = b.local_addr();
    let mut sent = 0u64;
    for k in 0..3000u16 {
        let bytes = forged(&sim, k.wrapping_mul(7919), f32::from(k % 31) * 0.01);
        let n = if k % 10 == 0 { 100 } else { MSR_SIZE };
        if s.send_to(&bytes[..n], to).is_ok() {
            sent += 1;
        }
        if k % 100 == 0 {
            std::thread::sleep(Duration::from_micros(500));
        }
    }
    assert_unanswered(&s);
    // A burst can fill the socket's buffer, and loopback then drops datagrams, the KRC's too
    // (counted as missed, or off the stream after two in a row); none of the spoofer's that
    // arrived was answered, and no real measurement was made stale.
    let stats = assert_went_on(b, sim, id);
    assert!(
        stats.link.foreign > 0 && stats.link.foreign <= sent,
        "{sent} sent, {:?}",
        stats.link
    );
    assert_eq!(
        stats.rejected.total(),
        0,
        "nothing from others was even decoded"
    );
}

/// With the KRC's address configured, a spoofer that sends before the KRC does is never
/// answered, and the KRC's session begins as usual.
#[test]
fn a_configured_krc_address_keeps_out_a_spoofer_that_comes_first() {
    let krc = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let b = BridgeLoop::spawn(RemoteConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        session: SessionConfig {
            krc: Some(krc.to_string().parse().unwrap()),
            ..SessionConfig::default()
        },
        ..RemoteConfig::default()
    })
    .unwrap();
    // A spoofer's well-formed measurement stream, before there is any session.
    let s = spoofer();
    let mut m = Measurement::holding(0, FriState::Mon, &START, CYCLE as f32);
    let mut bytes = [0u8; MSR_SIZE];
    for k in 0..50 {
        m.seq.send = k;
        m.encode(&mut bytes);
        s.send_to(&bytes, b.local_addr()).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_unanswered(&s);
    assert_eq!(b.snapshot().link, LinkState::NoMeasurements);
    let sim = sim_for(
        &b,
        SimConfig {
            bind: krc,
            ..SimConfig::default()
        },
    );
    let id = streaming(&b);
    let stats = assert_went_on(b, sim, id);
    assert_eq!(stats.link.foreign, 50);
}

/// `krc-sim` stopped mid-motion and started again (counter from 0), from a new port after a
/// pause and from the same port at once. Must hold: the motion is stopped with a reason; the
/// bridge follows the new controller without a restart, is in command mode within 1 s of the
/// new friStart, and a new execution runs to its goal with zero interpolation errors.
#[test]
fn the_simulator_restarted_mid_session_is_followed_within_a_second() {
    for same_port in [false, true] {
        let b = bridge(ControlStrategy::JointPosition);
        let first = sim_for(&b, SimConfig::default());
        let id = streaming(&b);
        let old = first.local_addr();
        let r = first.stop();
        assert_eq!(r.interpolation_errors(), 0);
        if !same_port {
            // The first run's last commands are done; give the session time to end by silence.
            std::thread::sleep(Duration::from_millis(100));
        }
        match outcome(&b, id, 5.0) {
            Event::Aborted { reason, .. } => assert!(
                matches!(
                    reason,
                    AbortReason::MeasurementsMissing | AbortReason::ControllerRestarted
                ),
                "{reason:?}"
            ),
            other => panic!("{other:?}"),
        }
        let second = KrcSim::spawn(SimConfig {
            remote: b.local_addr(),
            bind: if same_port {
                old
            } else {
                "127.0.0.1:0".parse().unwrap()
            },
            cycle_s: CYCLE,
            initial_joints: r.joints,
            ..SimConfig::default()
        })
        .unwrap();
        let h = second.handle();
        until(5.0, "the new controller in MON", || {
            h.state() == FriState::Mon
        });
        h.request_start(); // KRL friStart
        let took = until(1.0, "the link back in command mode", || {
            let s = b.snapshot();
            s.link == LinkState::Command && s.peer == Some(second.local_addr())
        });
        eprintln!("same port {same_port}: command mode {took:?} after friStart");
        let back = execute(&b, min_jerk_plan(r.joints, START, 0.5, CYCLE));
        let e = outcome(&b, back, 10.0);
        assert!(matches!(e, Event::Succeeded { .. }), "{e:?}");
        let r2 = second.stop();
        assert_safe(&r2);
        let stats = b.stop();
        assert_eq!(stats.link.sessions, 2, "{:?}", stats.link);
    }
}

/// Every tenth measurement with one flipped bit among the fields the bridge uses (header,
/// state, cycle times, joints, frames), then every second one anywhere, with the arm standing
/// in MON. Must hold: no command ever follows an implausible pose (every command the KRC gets
/// is its own mirrored position, up to what a few cycles of motion at the velocity limits
/// could explain), the bridge counts them, zero interpolation errors.
#[test]
fn bit_flipped_measurements_are_never_mirrored() {
    for (p, bytes) in [(0.1, [144usize, 444]), (0.5, [0, MSR_SIZE])] {
        let b = bridge(ControlStrategy::JointPosition);
        let mut cfg = SimConfig::default();
        cfg.faults.bit_flip = p;
        cfg.faults.bit_flip_bytes = bytes;
        cfg.faults.seed = 11;
        let sim = KrcSim::spawn(SimConfig {
            remote: b.local_addr(),
            cycle_s: CYCLE,
            ..cfg
        })
        .unwrap();
        let h = sim.handle();
        until(20.0, "1500 cycles", || h.cycle() >= 1500);
        let r = sim.stop();
        let stats = b.stop();
        // A flip that leaves a value within plausible motion may pass, and is harmless:
        // nothing beyond a few cycles of motion at the velocity limits ever reaches a command.
        let bound = plausible_move(4.0);
        let mut worst = [0f64; 7];
        let mut answered = 0;
        for c in r.seen.iter().filter(|c| c.state == FriState::Mon) {
            answered += 1;
            for j in 0..7 {
                let off = (f64::from(c.jnt_pos[j]) - f64::from(c.krc_cmd[j])).abs();
                worst[j] = worst[j].max(off);
            }
        }
        for j in 0..7 {
            assert!(
                worst[j] <= bound[j],
                "joint {j}: a command {} rad off",
                worst[j]
            );
        }
        let l = stats.link;
        let caught = l.implausible + l.off_stream + l.rejected;
        eprintln!(
            "{p}: {} flipped, {caught} caught ({} implausible, {} off the stream, {} not measurements), {answered} answered in MON, worst per joint {worst:?} rad",
            r.injected.bit_flipped, l.implausible, l.off_stream, l.rejected
        );
        assert!(r.injected.bit_flipped > 100 && caught > 0, "{l:?}");
        assert_eq!(r.interpolation_errors(), 0);
        assert!(own_counter_errors(&r).is_empty());
    }
}

/// The largest plausible move per joint over `cycles` cycles (the plausibility defaults).
fn plausible_move(cycles: f64) -> [f64; 7] {
    let p = dmp_planner::fri::PlausibilityConfig::default();
    SafetyConfig::default()
        .limits
        .velocity_rad_s
        .map(|v| v * p.velocity_factor * CYCLE * cycles + p.step_slack_rad)
}

/// Errors of the bridge's own counter (a flipped counter may be reflected: the KRC then does
/// not take that answer, which is all a flipped counter can cause).
fn own_counter_errors(r: &SimReport) -> Vec<String> {
    r.counter_errors()
        .into_iter()
        .filter(|e| e.contains("sendSeqCount"))
        .collect()
}

/// Bit flips during a motion, in the fields the bridge uses, one measurement in twenty. Must
/// hold: zero interpolation errors and only safe commands; the execution stops with the
/// reason `implausible_measurement` and holds.
#[test]
fn bit_flips_during_a_motion_stop_it_safely_with_a_reason() {
    let b = bridge(ControlStrategy::JointPosition);
    let mut cfg = SimConfig::default();
    cfg.faults.bit_flip = 0.05;
    cfg.faults.bit_flip_bytes = [0, 444];
    cfg.faults.seed = 5;
    let sim = sim_for(&b, cfg);
    let id = streaming(&b);
    let e = outcome(&b, id, 10.0);
    std::thread::sleep(Duration::from_millis(100));
    let r = sim.stop();
    let stats = b.stop();
    eprintln!("{e:?}\n{:?}", stats.link);
    // About 25 flips land during the second of motion, most of them implausible: it stops
    // with that reason, long before it could end.
    match e {
        Event::Aborted { reason, detail, .. } => {
            assert_eq!(reason, AbortReason::ImplausibleMeasurement, "{detail:?}");
            assert!(detail.is_some_and(|d| d.starts_with("measurement ")));
        }
        other => panic!("{other:?}"),
    }
    assert!(stats.link.implausible > 0);
    assert!(r.injected.bit_flipped > 0);
    assert_safe_commands(&r);
    assert!(own_counter_errors(&r).is_empty());
}
