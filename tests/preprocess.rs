//! Filtering, segmentation and trial averaging (paper III.B).

mod support;

use dmp_planner::dmp::preprocess::{
    align_trials, low_pass, mean_of_trials, segment, SegmentOptions,
};
use dmp_planner::dmp::Trajectory;
use support::min_jerk;

fn sampled(f: impl Fn(f64) -> f64, rate: f64, duration: f64) -> Trajectory {
    let n = (rate * duration) as usize + 1;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
    let y = times.iter().map(|t| f(*t)).collect();
    Trajectory::new(vec!["q".into()], times, vec![y]).unwrap()
}

#[test]
fn low_pass_removes_jitter_without_delaying_the_movement() {
    let clean = |t: f64| min_jerk(t / 2.0);
    let noisy = sampled(
        |t| clean(t) + 0.01 * (2.0 * std::f64::consts::PI * 150.0 * t).sin(),
        1000.0,
        2.0,
    );
    let filtered = low_pass(&noisy, 20.0);
    let err = |traj: &Trajectory| {
        traj.times
            .iter()
            .zip(&traj.columns[0])
            .map(|(t, y)| (y - clean(*t)).abs())
            .fold(0.0, f64::max)
    };
    assert!(err(&noisy) > 0.009);
    // 150 Hz through a zero-phase first-order 20 Hz filter: attenuated about 56 times.
    assert!(err(&filtered) < 0.002, "{}", err(&filtered));
    // No lag: the half-way point of the movement stays at t = 1 s.
    let k = filtered.columns[0].iter().position(|y| *y >= 0.5).unwrap();
    assert!((filtered.times[k] - 1.0).abs() < 0.002);
    // Disabled filter changes nothing.
    assert_eq!(low_pass(&noisy, 0.0), noisy);
}

#[test]
fn segmentation_splits_at_ten_percent_of_peak_speed() {
    // Two reaches with a rest in between: 0..1 s, rest 1..1.5 s, 1.5..2.5 s.
    let f = |t: f64| {
        if t < 1.0 {
            min_jerk(t)
        } else if t < 1.5 {
            1.0
        } else {
            1.0 - 0.5 * min_jerk(t - 1.5)
        }
    };
    let traj = sampled(f, 500.0, 2.5);
    let segments = segment(&traj, &SegmentOptions::default());
    assert_eq!(segments.len(), 2, "{segments:?}");
    // Minimum-jerk speed 30 s^2 (1 - s)^2 is 10 % of its peak where s (1 - s) = 0.0791:
    // s ~ 0.0861 and s ~ 0.9139.
    let t = |k: usize| traj.times[k];
    assert!(
        (t(segments[0].start) - 0.0861).abs() < 0.005,
        "{}",
        t(segments[0].start)
    );
    assert!((t(segments[0].end - 1) - 0.9139).abs() < 0.005);
    // The second reach peaks at half the speed of the first; 10 % of the global peak is 20 % of
    // its own, where s (1 - s) = 0.1118: s ~ 0.1268.
    assert!(
        (t(segments[1].start) - 1.6268).abs() < 0.005,
        "{}",
        t(segments[1].start)
    );
}

#[test]
fn mean_of_time_scaled_trials_is_the_common_shape() {
    let a = sampled(|t| min_jerk(t / 1.0), 200.0, 1.0);
    let b = sampled(|t| min_jerk(t / 1.2), 200.0, 1.2);
    let mean = mean_of_trials(&[a.clone(), b], Some(300)).unwrap();
    assert_eq!(mean.len(), 300);
    assert!((mean.duration() - 1.1).abs() < 1e-12);
    for (k, y) in mean.columns[0].iter().enumerate() {
        let s = k as f64 / 299.0;
        assert!((y - min_jerk(s)).abs() < 1e-3);
    }
    let other = Trajectory::new(vec!["other".into()], a.times.clone(), a.columns.clone()).unwrap();
    assert!(mean_of_trials(&[a, other], None).is_err());
    assert!(mean_of_trials(&[], None).is_err());
}

#[test]
fn a_brief_dip_does_not_split_a_movement_and_a_rest_does() {
    // Two half-second reaches back to back: the speed falls under 10 % of its peak for about
    // 0.09 s between them, shorter than a pause.
    let joined = |hold: f64| {
        move |t: f64| {
            if t < 0.5 {
                min_jerk(t / 0.5)
            } else if t < 0.5 + hold {
                1.0
            } else {
                1.0 + min_jerk(((t - 0.5 - hold) / 0.5).min(1.0))
            }
        }
    };
    let through = sampled(joined(0.0), 500.0, 1.2);
    let segments = segment(&through, &SegmentOptions::default());
    assert_eq!(segments.len(), 1, "{segments:?}");
    // Held for 0.3 s in between: a rest, two movements.
    let rested = sampled(joined(0.3), 500.0, 1.5);
    assert_eq!(segment(&rested, &SegmentOptions::default()).len(), 2);
    // With no minimum pause, the dip splits.
    let strict = SegmentOptions {
        min_pause: 0.0,
        ..SegmentOptions::default()
    };
    assert_eq!(segment(&through, &strict).len(), 2);
}

#[test]
fn trials_lined_up_at_their_movement_average_without_blurring_it() {
    // The same 1 s reach after a rest of 0.2 s in one trial and 0.8 s in the other.
    let rested = |rest: f64| sampled(move |t| min_jerk((t - rest).max(0.0)), 500.0, rest + 1.2);
    let (a, b) = (rested(0.2), rested(0.8));
    let landmarks = vec![vec![0.2, 1.2], vec![0.8, 1.8]];
    let aligned = align_trials(&[a.clone(), b.clone()], &landmarks, Some(700)).unwrap();
    let mean = &aligned.mean;
    assert!((mean.duration() - 1.7).abs() < 1e-12);
    // The movement runs from the mean landmark 0.5 s to 1.5 s, a reach like each trial's.
    for (t, y) in mean.times.iter().zip(&mean.columns[0]) {
        assert!((y - min_jerk(t - 0.5)).abs() < 2e-3, "at {t}: {y}");
    }
    // Each trial on the common axis keeps its own ends.
    for (trial, own) in aligned.trials.iter().zip([&a, &b]) {
        assert_eq!(trial.times, mean.times);
        assert_eq!(trial.columns[0][0], own.columns[0][0]);
        assert_eq!(trial.columns[0][699], *own.columns[0].last().unwrap());
    }
    // Time normalisation alone puts the two reaches at different phases: a blurred mean.
    let plain = mean_of_trials(&[a, b], Some(700)).unwrap();
    let worst = plain
        .times
        .iter()
        .zip(&plain.columns[0])
        .map(|(t, y)| (y - min_jerk(t - 0.5)).abs())
        .fold(0.0, f64::max);
    assert!(worst > 0.05, "{worst}");
}
