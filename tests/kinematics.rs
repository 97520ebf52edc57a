//! Integration tests of `dmp_planner::kinematics` (KUKA LWR 4+).

use dmp_planner::kinematics::{
    forward, frames, inverse, inverse_detailed, inverse_path, jacobian, pose_error, IkConfig,
    IkError, JointLimits, JOINTS, MAX_REACH_M, SHOULDER_HEIGHT_M,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;

/// Small deterministic RNG (SplitMix64) so the tests need no extra crate and
/// always draw the same samples.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
    /// Uniform joint vector inside the limits reduced by `margin`.
    fn joints(&mut self, limits: &JointLimits, margin: f64) -> [f64; JOINTS] {
        std::array::from_fn(|i| self.uniform(limits.lower(i, margin), limits.upper(i, margin)))
    }
}

fn deg(v: f64) -> f64 {
    v.to_radians()
}

fn dist(a: &[f64; JOINTS], b: &[f64; JOINTS]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn assert_position(q: [f64; JOINTS], expect: [f64; 3]) {
    let p = forward(&q).translation.vector;
    let e = Vector3::from(expect);
    assert!(
        (p - e).norm() < 1e-6,
        "q = {q:?}: flange at {p:?}, expected {e:?}"
    );
}

#[test]
fn forward_matches_published_test_vectors() {
    let z = [0.0; JOINTS];
    assert_position(z, [0.0, 0.0, 1.1785]);
    let r0 = forward(&z).rotation.to_rotation_matrix();
    assert!((r0.matrix() - nalgebra::Matrix3::identity()).norm() < 1e-12);

    let mut q = z;
    q[1] = FRAC_PI_2;
    assert_position(q, [-0.868, 0.0, 0.3105]);
    let mut q = z;
    q[3] = FRAC_PI_2;
    assert_position(q, [0.468, 0.0, 0.7105]);
    let mut q = z;
    q[5] = FRAC_PI_2;
    assert_position(q, [-0.078, 0.0, 1.1005]);
}

#[test]
fn forward_odd_joint_signs() {
    // Joints 1, 3, 5 rotate about the vertical when the arm is straight, so
    // they rotate the bends of the even joints about +z (right-hand rule).
    assert_position(
        [FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, -0.868, 0.3105],
    );
    assert_position(
        [0.0, 0.0, FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0],
        [0.0, 0.468, 0.7105],
    );
    assert_position(
        [0.0, 0.0, 0.0, 0.0, FRAC_PI_2, FRAC_PI_2, 0.0],
        [0.0, -0.078, 1.1005],
    );
    // Joint 7 only spins the flange about its own z axis.
    let t = forward(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.7]);
    let expect = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7);
    assert!(t.rotation.angle_to(&expect) < 1e-12);
    assert!((t.translation.vector - Vector3::new(0.0, 0.0, 1.1785)).norm() < 1e-12);
    // Flange z axis after q6 = +90°: tool points along -x.
    let t = forward(&[0.0, 0.0, 0.0, 0.0, 0.0, FRAC_PI_2, 0.0]);
    assert!((t.rotation * Vector3::z() - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn jacobian_matches_finite_differences() {
    let limits = JointLimits::default();
    let mut rng = Rng(7);
    let h = 1e-6;
    for _ in 0..50 {
        let q = rng.joints(&limits, 0.0);
        let j = jacobian(&q);
        let t0 = forward(&q);
        for i in 0..JOINTS {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let (tp, tm) = (forward(&qp), forward(&qm));
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            // Angular velocity: rotation vectors of R(q ± h) R(q)ᵀ.
            let wp = (tp.rotation * t0.rotation.inverse()).scaled_axis();
            let wm = (tm.rotation * t0.rotation.inverse()).scaled_axis();
            let w = (wp - wm) / (2.0 * h);
            let col = j.column(i);
            let lin = Vector3::new(col[0], col[1], col[2]);
            let ang = Vector3::new(col[3], col[4], col[5]);
            assert!(
                (lin - v).norm() < 1e-7,
                "joint {i}: linear {lin:?} vs {v:?}"
            );
            assert!(
                (ang - w).norm() < 1e-7,
                "joint {i}: angular {ang:?} vs {w:?}"
            );
        }
    }
}

#[test]
fn frames_are_consistent_with_forward() {
    let q = [0.4, -1.0, 0.3, 1.5, -2.0, 0.6, 1.1];
    let f = frames(&q);
    assert!((f[JOINTS].translation.vector - forward(&q).translation.vector).norm() < 1e-12);
    assert!((f[1].translation.vector - Vector3::new(0.0, 0.0, SHOULDER_HEIGHT_M)).norm() < 1e-12);
}

#[test]
fn ik_round_trips_random_reachable_poses() {
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    let mut rng = Rng(2024);
    let n = 250;
    let mut failures = Vec::new();
    let mut total_iterations = 0;
    for k in 0..n {
        let q_true = rng.joints(&limits, cfg.limit_margin_rad);
        let target = forward(&q_true);
        let seed: [f64; JOINTS] = std::array::from_fn(|i| q_true[i] + rng.uniform(-0.3, 0.3));
        match inverse_detailed(&target, &seed, &seed, &limits, &cfg) {
            Ok(sol) => {
                total_iterations += sol.iterations;
                let e = pose_error(&target, &forward(&sol.q));
                let pe = e.fixed_rows::<3>(0).norm();
                let oe = e.fixed_rows::<3>(3).norm();
                assert!(pe < 1e-4, "sample {k}: position error {pe}");
                assert!(oe < 1e-3, "sample {k}: orientation error {oe}");
                assert!((pe - sol.position_error_m).abs() < 1e-12);
                if let Err(v) = limits.check_position(&sol.q, cfg.limit_margin_rad) {
                    panic!("sample {k}: solution outside limits: {v}");
                }
            }
            Err(e) => failures.push((k, e)),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {n} failed: {failures:?}",
        failures.len()
    );
    eprintln!("mean iterations: {}", total_iterations as f64 / n as f64);
}

#[test]
fn ik_solution_stays_inside_margin_when_seeded_outside() {
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    // Reachable target whose seed is beyond the hard limits on two joints.
    let q_true = [1.0, 0.5, -0.4, 1.2, 0.3, -0.6, 0.2];
    let target = forward(&q_true);
    let mut seed = q_true;
    seed[0] = 3.1;
    seed[3] = -2.5;
    let q = inverse(&target, &seed, &q_true, &limits, &cfg).unwrap();
    limits.check_position(&q, cfg.limit_margin_rad).unwrap();
    let e = pose_error(&target, &forward(&q));
    assert!(e.norm() < 1e-4);
}

#[test]
fn ik_refuses_targets_beyond_reach() {
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    let shoulder = Vector3::new(0.0, 0.0, SHOULDER_HEIGHT_M);
    let dirs = [
        Vector3::x(),
        -Vector3::y(),
        Vector3::z(),
        Vector3::new(1.0, 1.0, -0.5).normalize(),
    ];
    for d in dirs {
        let target = Isometry3::from_parts(
            Translation3::from(shoulder + d * 1.5),
            UnitQuaternion::identity(),
        );
        let err = inverse(&target, &[0.0; JOINTS], &[0.0; JOINTS], &limits, &cfg).unwrap_err();
        match &err {
            IkError::OutOfReach {
                distance_m,
                reach_m,
            } => {
                assert!((distance_m - 1.5).abs() < 1e-12);
                assert!((reach_m - MAX_REACH_M).abs() < 1e-12);
            }
            other => panic!("expected OutOfReach, got {other:?}"),
        }
        assert!(err.is_unreachable());
        assert!(err.to_string().contains("beyond the arm's reach"), "{err}");
    }
}

#[test]
fn ik_refuses_wrist_positions_the_elbow_cannot_make() {
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    // Flange 0.85 m from the shoulder but pointing back toward it: the wrist
    // centre would be 0.928 m away, more than upper arm + forearm (0.79 m).
    let p = Vector3::new(0.85, 0.0, SHOULDER_HEIGHT_M);
    let r = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -FRAC_PI_2); // z -> -x
    let target = Isometry3::from_parts(Translation3::from(p), r);
    let err = inverse(&target, &[0.0; JOINTS], &[0.0; JOINTS], &limits, &cfg).unwrap_err();
    assert!(
        matches!(err, IkError::WristOutOfReach { distance_m, .. } if (distance_m - 0.928).abs() < 1e-9),
        "{err:?}"
    );
}

#[test]
fn ik_reports_unreachable_instead_of_approximating() {
    // With every joint limited to ±40° (±35° after the margin) the arm can
    // bend the flange by at most 105°; a pose needing more is inside the
    // sphere of reach but not attainable.
    let limits = JointLimits {
        position_rad: [deg(40.0); JOINTS],
        ..JointLimits::default()
    };
    let cfg = IkConfig::default();
    let q_true = [0.0, deg(80.0), 0.0, deg(30.0), 0.0, 0.0, 0.0];
    let target = forward(&q_true);
    let err = inverse(&target, &[0.0; JOINTS], &[0.0; JOINTS], &limits, &cfg).unwrap_err();
    match err {
        IkError::Unreachable {
            position_error_m,
            orientation_error_rad,
        } => {
            assert!(
                position_error_m > cfg.position_tolerance_m
                    || orientation_error_rad > cfg.orientation_tolerance_rad
            );
            assert!(orientation_error_rad > 0.01, "{orientation_error_rad}");
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
}

/// The solver's null-space terms, each to be seen alone.
enum NullspaceTerm {
    Posture,
    Limits,
}

/// The default solver with `term` alone in its null space, and the same solver with neither
/// term: what the term does is the difference.
fn with_and_without(term: NullspaceTerm) -> (IkConfig, IkConfig) {
    let default = IkConfig::default();
    let without = IkConfig {
        posture_gain: 0.0,
        limit_gain: 0.0,
        ..default
    };
    let with = match term {
        NullspaceTerm::Posture => IkConfig {
            posture_gain: default.posture_gain,
            ..without
        },
        NullspaceTerm::Limits => IkConfig {
            limit_gain: default.limit_gain,
            ..without
        },
    };
    (with, without)
}

#[test]
fn nullspace_term_pulls_toward_posture() {
    let limits = JointLimits::default();
    let (with, without) = with_and_without(NullspaceTerm::Posture);
    let mut rng = Rng(99);
    let n = 40;
    let (mut d_with, mut d_without) = (Vec::new(), Vec::new());
    for k in 0..n {
        // Keep away from the limits so that only the posture term matters.
        let q_true = rng.joints(&limits, deg(30.0));
        let target = forward(&q_true);
        let seed: [f64; JOINTS] = std::array::from_fn(|i| q_true[i] + rng.uniform(-0.3, 0.3));
        // q_true is on the target's self-motion manifold: a perfect posture.
        let a = inverse(&target, &seed, &q_true, &limits, &with).unwrap();
        let b = inverse(&target, &seed, &q_true, &limits, &without).unwrap();
        for q in [a, b] {
            assert!(
                pose_error(&target, &forward(&q)).norm() < 1e-4,
                "sample {k}"
            );
        }
        let (da, db) = (dist(&a, &q_true), dist(&b, &q_true));
        assert!(
            da <= db + 1e-6,
            "sample {k}: with posture {da}, without {db}"
        );
        d_with.push(da);
        d_without.push(db);
    }
    // A few seeds land on another IK branch (a different self-motion
    // manifold), where no null-space motion can reach the posture; compare
    // medians so that those do not dominate.
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v[v.len() / 2]
    };
    let (m_with, m_without) = (median(&mut d_with), median(&mut d_without));
    eprintln!("median distance to posture: with {m_with:.4} rad, without {m_without:.4} rad");
    assert!(m_with < 2e-3, "posture not reached: {m_with}");
    assert!(
        m_with < 0.1 * m_without,
        "with {m_with}, without {m_without}"
    );
    let reached = d_with.iter().filter(|&&d| d < 2e-3).count();
    assert!(
        reached * 10 >= n * 8,
        "posture reached in only {reached} of {n}"
    );
}

#[test]
fn nullspace_term_moves_elbow_toward_unreachable_posture() {
    // A posture that is not on the self-motion manifold is approached as
    // far as the task allows: the solution is closer to it than the seed.
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    let q0 = [0.3, 0.6, 0.0, -1.2, 0.2, 0.8, 0.0];
    let target = forward(&q0);
    let posture = [0.3, 0.6, 0.9, -1.2, 0.2, 0.8, 0.0];
    let q = inverse(&target, &q0, &posture, &limits, &cfg).unwrap();
    assert!(pose_error(&target, &forward(&q)).norm() < 1e-4);
    assert!(dist(&q, &posture) < dist(&q0, &posture) - 0.1, "{q:?}");
}

fn lerp_pose(a: &Isometry3<f64>, b: &Isometry3<f64>, t: f64) -> Isometry3<f64> {
    let p = a.translation.vector.lerp(&b.translation.vector, t);
    Isometry3::from_parts(Translation3::from(p), a.rotation.slerp(&b.rotation, t))
}

#[test]
fn inverse_path_tracks_a_line_continuously() {
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    let q_start = [0.2, 0.7, -0.1, -1.4, 0.3, 0.9, 0.0];
    let a = forward(&q_start);
    let b = Isometry3::from_parts(
        Translation3::from(a.translation.vector + Vector3::new(-0.15, 0.25, 0.1)),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3) * a.rotation,
    );
    let targets: Vec<_> = (0..=60)
        .map(|k| lerp_pose(&a, &b, k as f64 / 60.0))
        .collect();
    let path = inverse_path(&targets, &q_start, Some(&q_start), &limits, &cfg).unwrap();
    assert_eq!(path.len(), targets.len());
    let mut prev = q_start;
    for (k, (q, t)) in path.iter().zip(&targets).enumerate() {
        assert!(pose_error(t, &forward(q)).norm() < 1e-4, "point {k}");
        limits.check_position(q, cfg.limit_margin_rad).unwrap();
        assert!(
            dist(q, &prev) < 0.1,
            "jump of {} rad at point {k}",
            dist(q, &prev)
        );
        prev = *q;
    }
    // Without a fixed posture the previous solution is the posture.
    let path2 = inverse_path(&targets, &q_start, None, &limits, &cfg).unwrap();
    assert_eq!(path2.len(), targets.len());
}

#[test]
fn inverse_path_reports_first_failing_index() {
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    let q_start = [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0];
    let a = forward(&q_start);
    let far = Isometry3::from_parts(Translation3::new(1.2, 0.0, 0.9), a.rotation);
    let targets = vec![a, a, far, a];
    let err = inverse_path(&targets, &q_start, None, &limits, &cfg).unwrap_err();
    assert_eq!(err.index, 2);
    assert!(matches!(err.source, IkError::OutOfReach { .. }));
    assert!(err.to_string().contains("path point 2"), "{err}");
}

#[test]
fn ik_rejects_non_finite_input() {
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    let target = forward(&[0.1; JOINTS]);
    let mut seed = [0.0; JOINTS];
    seed[2] = f64::NAN;
    let err = inverse(&target, &seed, &[0.0; JOINTS], &limits, &cfg).unwrap_err();
    assert!(matches!(err, IkError::InvalidInput(_)));
    assert!(!err.is_unreachable());
}

#[test]
fn inverse_path_follows_a_long_sweep_without_jumps() {
    // A long motion from `qa` to `qb`, where `qb` is close to the
    // "shoulder-flipped" twin of `qa` (q1 + π, −q2, q3 + π gives the same
    // upper-arm frame). Solving the end of the path from `qa` directly lands
    // on the twin near `qa`; only seeding each solve with the previous
    // solution follows the demonstrated joint motion.
    let limits = JointLimits::default();
    let cfg = IkConfig::default();
    let qa = [-1.2, 0.6, -1.0, -1.3, 0.4, 0.8, -0.5];
    let qb = [1.9, -0.7, 2.0, -1.2, 0.5, 0.9, -0.4];
    let n = 80;
    let targets: Vec<_> = (0..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            forward(&std::array::from_fn(|i| qa[i] + s * (qb[i] - qa[i])))
        })
        .collect();
    let path = inverse_path(&targets, &qa, None, &limits, &cfg).unwrap();
    let mut prev = qa;
    for (k, q) in path.iter().enumerate() {
        assert!(
            pose_error(&targets[k], &forward(q)).norm() < 1e-4,
            "point {k}"
        );
        assert!(
            dist(q, &prev) < 0.15,
            "jump of {} rad at point {k}",
            dist(q, &prev)
        );
        prev = *q;
    }
    assert!(
        dist(&prev, &qb) < 0.3,
        "ended at {prev:?}, expected near {qb:?}"
    );
}

#[test]
fn limit_gain_keeps_solutions_away_from_limits() {
    // Target solved by a configuration with A3 close to its margin-reduced
    // limit; the redundant DoF lets the solver back A3 off.
    let limits = JointLimits::default();
    let (with, without) = with_and_without(NullspaceTerm::Limits);
    let upper3 = limits.upper(2, with.limit_margin_rad);
    let q_true = [0.2, 0.8, upper3 - 0.02, -1.1, 0.3, 0.7, 0.0];
    let target = forward(&q_true);
    let a = inverse(&target, &q_true, &q_true, &limits, &with).unwrap();
    let b = inverse(&target, &q_true, &q_true, &limits, &without).unwrap();
    for q in [a, b] {
        assert!(pose_error(&target, &forward(&q)).norm() < 1e-4);
        limits.check_position(&q, with.limit_margin_rad).unwrap();
    }
    assert!(
        (b[2] - q_true[2]).abs() < 1e-6,
        "nothing should move without a gradient"
    );
    assert!(
        upper3 - a[2] > 0.1,
        "A3 stayed {} rad from its bound",
        upper3 - a[2]
    );
}
