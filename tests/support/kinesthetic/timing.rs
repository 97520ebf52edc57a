//! How far along its path the hand is over a subtask's time: speed profiles made of beta
//! functions `u^(a-1) (1-u)^(b-1)`, skewed (`a != b`: the peak early or late) or two-peaked
//! (a reach made of two sub-movements, the speed dipping to about half between them but never
//! to rest), integrated numerically into the progress `s(u)`, 0 to 1.

use super::rng::Rng;

/// A speed profile over normalised time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// One bell, peaking at `(a - 1) / (a + b - 2)`.
    Skewed { a: f64, b: f64 },
    /// Two bells, the first early and the second late, weighted `w` and `1 - w`.
    TwoPeaks { a: f64, b: f64, w: f64 },
}

fn beta(u: f64, a: f64, b: f64) -> f64 {
    if u <= 0.0 || u >= 1.0 {
        0.0
    } else {
        u.powf(a - 1.0) * (1.0 - u).powf(b - 1.0)
    }
}

fn beta_peak(a: f64, b: f64) -> f64 {
    beta((a - 1.0) / (a + b - 2.0), a, b)
}

/// Samples of the integrated progress.
const STEPS: usize = 2000;

impl Profile {
    /// A profile drawn for a subtask: skewed or two-peaked, half the time each.
    pub fn draw(rng: &mut Rng) -> Profile {
        if rng.unit() < 0.5 {
            let (mut a, mut b) = (rng.range(2.2, 4.5), rng.range(2.2, 4.5));
            // Clearly skewed one way or the other.
            if (a - b).abs() < 0.8 {
                if a < b {
                    a = (b - 0.8).max(2.0);
                } else {
                    b = (a - 0.8).max(2.0);
                }
            }
            Profile::Skewed { a, b }
        } else {
            Profile::TwoPeaks {
                a: rng.range(3.2, 3.8),
                b: rng.range(8.0, 9.0),
                w: rng.range(0.35, 0.65),
            }
        }
    }

    /// The same kind of profile, varied a little for one trial.
    pub fn varied(&self, rng: &mut Rng) -> Profile {
        match *self {
            Profile::Skewed { a, b } => Profile::Skewed {
                a: (a + rng.range(-0.2, 0.2)).max(2.0),
                b: (b + rng.range(-0.2, 0.2)).max(2.0),
            },
            Profile::TwoPeaks { a, b, w } => Profile::TwoPeaks {
                a: a + rng.range(-0.1, 0.1),
                b: b + rng.range(-0.2, 0.2),
                w: (w + rng.range(-0.05, 0.05)).clamp(0.3, 0.7),
            },
        }
    }

    /// The speed over normalised time, up to a constant factor.
    pub fn speed(&self, u: f64) -> f64 {
        match *self {
            Profile::Skewed { a, b } => beta(u, a, b),
            Profile::TwoPeaks { a, b, w } => {
                w * beta(u, a, b) / beta_peak(a, b) + (1.0 - w) * beta(u, b, a) / beta_peak(b, a)
            }
        }
    }

    /// The progress table: `s` at `STEPS + 1` equally spaced points of normalised time.
    pub fn progress(&self) -> Progress {
        let h = 1.0 / STEPS as f64;
        let mut s = vec![0.0; STEPS + 1];
        for k in 1..=STEPS {
            let (u0, u1) = ((k - 1) as f64 * h, k as f64 * h);
            let mid = 0.5 * (u0 + u1);
            // Simpson's rule on each step.
            s[k] = s[k - 1] + h / 6.0 * (self.speed(u0) + 4.0 * self.speed(mid) + self.speed(u1));
        }
        let total = s[STEPS];
        s.iter_mut().for_each(|v| *v /= total);
        Progress(s)
    }
}

/// A profile's progress, tabulated.
pub struct Progress(Vec<f64>);

impl Progress {
    /// The fraction of the path covered at normalised time `u`.
    pub fn at(&self, u: f64) -> f64 {
        let x = u.clamp(0.0, 1.0) * STEPS as f64;
        let i = (x.floor() as usize).min(STEPS - 1);
        let f = x - i as f64;
        self.0[i] + f * (self.0[i + 1] - self.0[i])
    }
}
