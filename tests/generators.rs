//! The second demonstration generator (`tests/support/kinesthetic/`): what it promises about its
//! scenes, paths, speed profiles, pauses, speeds and trials.

#[path = "support/kinesthetic/mod.rs"]
mod kinesthetic;

use dmp_planner::kinematics::forward;
use kinesthetic::shapes::{bends, HandPath};
use kinesthetic::timing::Profile;
use kinesthetic::{demonstration, Boundaries, Config, Scene};
use nalgebra::Vector3;

fn quick() -> Config {
    Config {
        rate_hz: 200.0,
        trials: 3,
        ..Config::default()
    }
}

#[test]
fn scenes_put_the_object_near_and_far_on_either_side_at_several_table_heights() {
    let scenes: Vec<Scene> = (1..=12).map(|seed| Scene::draw(seed, 0)).collect();
    let glass: Vec<Vector3<f64>> = scenes.iter().map(|s| s.objects["glass"]).collect();
    let distance: Vec<f64> = glass.iter().map(|g| g.xy().norm()).collect();
    assert!(
        distance.iter().all(|d| (0.35..=0.65).contains(d)),
        "{distance:?}"
    );
    assert!(
        distance.iter().cloned().fold(1.0, f64::min) < 0.42,
        "{distance:?}"
    );
    assert!(
        distance.iter().cloned().fold(0.0, f64::max) > 0.58,
        "{distance:?}"
    );
    // Odd seeds to the robot's right, even ones to its left.
    for (k, g) in glass.iter().enumerate() {
        assert_eq!(g.y < 0.0, k % 2 == 0, "seed {}: {g:?}", k + 1);
    }
    let tables: Vec<f64> = scenes.iter().map(|s| s.table_z).collect();
    assert!(tables.iter().all(|z| (-0.36..=-0.24).contains(z)));
    let spread = tables.iter().cloned().fold(f64::MIN, f64::max)
        - tables.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.06, "{tables:?}");
    // The objects stand on the table, the hand holds them from the side, the glass upright.
    for s in &scenes {
        assert!((s.objects["glass"].z - s.table_z - 0.06).abs() < 1e-12);
        let (centre, axis) = s.held("glass");
        assert!(centre.norm() > 0.08 && centre.norm() < 0.12, "{centre}");
        let up = s.grasps["glass"].rotation * axis;
        assert!((up - Vector3::z()).norm() < 1e-12);
    }
}

#[test]
fn profiles_are_skewed_or_two_peaked() {
    let mut rng = kinesthetic::rng::Rng::new(5);
    let (mut skewed, mut two) = (0, 0);
    for _ in 0..40 {
        let p = Profile::draw(&mut rng);
        let v: Vec<f64> = (0..=200).map(|k| p.speed(k as f64 / 200.0)).collect();
        let peak = v.iter().cloned().fold(0.0, f64::max);
        let maxima: Vec<usize> = (1..200)
            .filter(|&k| v[k] > v[k - 1] && v[k] >= v[k + 1] && v[k] > 0.3 * peak)
            .collect();
        match p {
            Profile::Skewed { .. } => {
                skewed += 1;
                assert_eq!(maxima.len(), 1, "{p:?}");
                let at = maxima[0] as f64 / 200.0;
                assert!(!(0.45..=0.55).contains(&at), "{p:?} peaks at {at}");
            }
            Profile::TwoPeaks { .. } => {
                two += 1;
                assert_eq!(maxima.len(), 2, "{p:?}");
                let dip = v[maxima[0]..maxima[1]].iter().cloned().fold(peak, f64::min);
                // Two sub-movements, but no rest between them (the service's segmentation
                // splits at 10 % of the peak speed).
                assert!(
                    dip < 0.8 * peak && dip > 0.3 * peak,
                    "{p:?}: dip {dip} of {peak}"
                );
            }
        }
        let progress = p.progress();
        assert!(progress.at(0.0).abs() < 1e-12 && (progress.at(1.0) - 1.0).abs() < 1e-12);
    }
    assert!(skewed > 10 && two > 10);
}

#[test]
fn paths_are_bent_like_the_lasa_shapes_and_stay_above_the_table() {
    assert!(bends().len() >= 100, "{} bends", bends().len());
    let (a, b) = (Vector3::new(0.5, -0.2, -0.1), Vector3::new(0.4, 0.2, 0.1));
    for (k, bend) in bends().iter().enumerate().step_by(7) {
        let path = HandPath::new(a, b, bend, 0.08, 0.5, 0.4, -0.2);
        assert!((path.at(0.0) - a).norm() < 1e-12 && (path.at(1.0) - b).norm() < 1e-12);
        let chord = (b - a).normalize();
        let off = (0..=100)
            .map(|i| {
                let p = path.at(i as f64 / 100.0) - a;
                (p - chord * p.dot(&chord)).norm()
            })
            .fold(0.0, f64::max);
        assert!(off > 0.02 && off < 0.12, "{} {}: {off}", bend.shape, k);
        let lowest = (0..=100)
            .map(|i| path.at(i as f64 / 100.0).z)
            .fold(f64::INFINITY, f64::min);
        assert!(lowest > -0.2 - 0.03, "{}: {lowest}", bend.shape);
    }
}

#[test]
fn trials_pause_between_subtasks_for_varying_times_and_differ_in_timing() {
    let d = demonstration("drinking", 2, &quick());
    assert_eq!(d.trials.len(), 3);
    let n_sub = d.activity.subtasks.len();
    let mut pauses = Vec::new();
    for t in &d.trials {
        assert_eq!(t.boundaries.len(), n_sub - 1);
        assert_eq!(t.movements.len(), n_sub);
        for (i, b) in t.boundaries.iter().enumerate() {
            let (end, next) = (t.movements[i].1, t.movements[i + 1].0);
            assert!(
                end < *b && *b < next,
                "boundary {b} outside the pause {end}-{next}"
            );
            pauses.push(next - end);
        }
        // Each subtask ends where the trial says (the spline and the noise, millimetres).
        for ((_, end), pose) in t.movements.iter().zip(&t.ends) {
            let k = t.times.partition_point(|s| s < end).min(t.times.len() - 1);
            let hand = forward(&t.joints[k]).translation.vector;
            assert!(
                (hand - pose.translation.vector).norm() < 0.004,
                "{hand} {pose}"
            );
        }
    }
    let (lo, hi) = pauses
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(*p), b.max(*p)));
    assert!(lo >= 0.19 && hi <= 0.91 && hi - lo > 0.2, "{pauses:?}");
    // The same subtask lasts differently from trial to trial.
    for i in 0..n_sub {
        let durations: Vec<f64> = d
            .trials
            .iter()
            .map(|t| t.movements[i].1 - t.movements[i].0)
            .collect();
        let (lo, hi) = durations
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
        assert!(hi / lo > 1.04, "subtask {i}: {durations:?}");
    }
    // Reproducible from the seed, different for another.
    let again = demonstration("drinking", 2, &quick());
    assert_eq!(again.trials[1].joints, d.trials[1].joints);
    assert_ne!(
        demonstration("drinking", 4, &quick()).trials[0]
            .joints
            .len(),
        0
    );
}

#[test]
fn some_demonstrations_move_faster_than_the_robot_may() {
    let ratios: Vec<f64> = (1..=4)
        .map(|seed| demonstration("pouring", seed, &quick()).velocity_ratio())
        .chain((1..=2).map(|seed| demonstration("eating", seed, &quick()).velocity_ratio()))
        .collect();
    assert!(ratios.iter().any(|r| *r > 1.0), "{ratios:?}");
    assert!(ratios.iter().all(|r| *r < 2.0), "{ratios:?}");
}

#[test]
fn uploads_carry_the_objects_and_the_boundaries_asked_for() {
    let d = demonstration("eating", 1, &quick());
    let none = d.upload(Boundaries::None);
    assert!(none.get("boundaries").is_none());
    assert_eq!(none["trials"].as_array().unwrap().len(), 3);
    let plate = &none["objects"]["plate"];
    assert_eq!(plate.as_array().unwrap().len(), 3);
    let mean = d.upload(Boundaries::Mean)["boundaries"].clone();
    assert_eq!(mean.as_array().unwrap().len(), 4);
    let per = d.upload(Boundaries::PerTrial)["boundaries"].clone();
    assert_eq!(per.as_array().unwrap().len(), 3);
    assert_eq!(per[2].as_array().unwrap().len(), 4);
    assert_eq!(d.moved_object(), "plate");
}
