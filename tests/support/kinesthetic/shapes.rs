//! Hand paths bent like the LASA handwriting shapes (`tests/data/lasa/`): each shape's
//! departure from its own chord, drawn as a function of its arc length, bends the chord of a
//! subtask in a plane turned about that chord.

use std::sync::OnceLock;

use nalgebra::Vector3;

/// A LASA shape reduced to its bend: at each fraction of its arc length, how far along its
/// chord it is (`along`, 0 at the start, 1 at the end) and how far beside it (`beside`, as a
/// fraction of the chord's length).
#[derive(Debug, Clone)]
pub struct Bend {
    pub shape: String,
    pub demo: usize,
    along: Vec<f64>,
    beside: Vec<f64>,
}

/// Samples a bend is resampled to.
const BEND_SAMPLES: usize = 201;

fn read(path: &std::path::Path) -> Vec<[f64; 2]> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            [v[1], v[2]]
        })
        .collect()
}

impl Bend {
    fn of(shape: &str, demo: usize, points: &[[f64; 2]]) -> Bend {
        let p0 = points[0];
        let p1 = points[points.len() - 1];
        let chord = [p1[0] - p0[0], p1[1] - p0[1]];
        let len = (chord[0] * chord[0] + chord[1] * chord[1]).sqrt();
        let e1 = [chord[0] / len, chord[1] / len];
        let e2 = [-e1[1], e1[0]];
        let mut arc = vec![0.0];
        for w in points.windows(2) {
            let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            arc.push(arc[arc.len() - 1] + d);
        }
        let total = arc[arc.len() - 1];
        let mut along = Vec::with_capacity(BEND_SAMPLES);
        let mut beside = Vec::with_capacity(BEND_SAMPLES);
        let mut j = 0;
        for k in 0..BEND_SAMPLES {
            let s = total * k as f64 / (BEND_SAMPLES - 1) as f64;
            while j + 2 < arc.len() && arc[j + 1] < s {
                j += 1;
            }
            let f = ((s - arc[j]) / (arc[j + 1] - arc[j]).max(1e-12)).clamp(0.0, 1.0);
            let p = [
                points[j][0] + f * (points[j + 1][0] - points[j][0]) - p0[0],
                points[j][1] + f * (points[j + 1][1] - points[j][1]) - p0[1],
            ];
            along.push((p[0] * e1[0] + p[1] * e1[1]) / len);
            beside.push((p[0] * e2[0] + p[1] * e2[1]) / len);
        }
        // Exactly on the chord at both ends.
        along[0] = 0.0;
        beside[0] = 0.0;
        along[BEND_SAMPLES - 1] = 1.0;
        beside[BEND_SAMPLES - 1] = 0.0;
        Bend {
            shape: shape.into(),
            demo,
            along,
            beside,
        }
    }

    /// Largest `|beside|`.
    pub fn depth(&self) -> f64 {
        self.beside.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// `(along, beside)` at fraction `u` of the arc length.
    pub fn at(&self, u: f64) -> (f64, f64) {
        let x = u.clamp(0.0, 1.0) * (BEND_SAMPLES - 1) as f64;
        let i = (x.floor() as usize).min(BEND_SAMPLES - 2);
        let f = x - i as f64;
        (
            self.along[i] + f * (self.along[i + 1] - self.along[i]),
            self.beside[i] + f * (self.beside[i + 1] - self.beside[i]),
        )
    }
}

/// Every demonstration of every shipped LASA shape, as bends (read once).
pub fn bends() -> &'static [Bend] {
    static BENDS: OnceLock<Vec<Bend>> = OnceLock::new();
    BENDS.get_or_init(|| {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lasa");
        let mut shapes: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        shapes.sort();
        let mut out = Vec::new();
        for s in shapes {
            let name = s.file_name().unwrap().to_string_lossy().to_string();
            for demo in 1.. {
                let f = s.join(format!("demo{demo}.csv"));
                if !f.exists() {
                    break;
                }
                out.push(Bend::of(&name, demo, &read(&f)));
            }
        }
        assert!(!out.is_empty(), "no LASA shapes under {}", dir.display());
        out
    })
}

/// A subtask's hand path: the chord from `from` to `to` bent by `bend`, so that its largest
/// departure from the chord is `depth_m`, in the plane through the chord turned `plane_rad`
/// from the vertical; `pull` (0 to 1) says how much of the shape's own progress along its
/// chord is kept (0 keeps the hand moving steadily along the chord, 1 follows the shape's
/// back-and-forth). Sampled densely and by arc length.
pub struct HandPath {
    points: Vec<Vector3<f64>>,
    arc: Vec<f64>,
}

/// Samples of a hand path.
const PATH_SAMPLES: usize = 400;

impl HandPath {
    pub fn new(
        from: Vector3<f64>,
        to: Vector3<f64>,
        bend: &Bend,
        depth_m: f64,
        plane_rad: f64,
        pull: f64,
        floor_z: f64,
    ) -> HandPath {
        let chord = to - from;
        let len = chord.norm().max(1e-9);
        let d = chord / len;
        let up = Vector3::z();
        let mut lift = up - d * up.dot(&d);
        if lift.norm() < 1e-6 {
            lift = Vector3::x();
        }
        let lift = lift.normalize();
        let side = d.cross(&lift);
        let normal = lift * plane_rad.cos() + side * plane_rad.sin();
        let scale = if bend.depth() > 1e-9 {
            depth_m / (bend.depth() * len)
        } else {
            0.0
        };
        let point = |u: f64, sign: f64| {
            let (a, b) = bend.at(u);
            let along = (1.0 - pull) * u + pull * a;
            from + chord * along + normal * (sign * b * scale * len)
        };
        // A bend that would take the hand below `floor_z` bends the other way.
        let lowest = |sign: f64| {
            (0..=50)
                .map(|k| point(k as f64 / 50.0, sign).z)
                .fold(f64::INFINITY, f64::min)
        };
        let floor = floor_z.min(from.z).min(to.z);
        let sign = if lowest(1.0) < floor - 1e-9 && lowest(-1.0) > lowest(1.0) {
            -1.0
        } else {
            1.0
        };
        let mut raw: Vec<Vector3<f64>> = (0..PATH_SAMPLES)
            .map(|k| point(k as f64 / (PATH_SAMPLES - 1) as f64, sign))
            .collect();
        // What still dips below the floor (a shape that overshoots its start) is lifted by a
        // smooth arch, zero at both ends.
        let arch = |k: usize| (std::f64::consts::PI * k as f64 / (PATH_SAMPLES - 1) as f64).sin();
        let lift = (1..PATH_SAMPLES - 1)
            .filter(|&k| arch(k) > 0.05)
            .map(|k| (floor - raw[k].z).max(0.0) / arch(k))
            .fold(0.0, f64::max);
        for (k, p) in raw.iter_mut().enumerate() {
            p.z += lift * arch(k);
        }
        let mut arc = vec![0.0];
        for w in raw.windows(2) {
            arc.push(arc[arc.len() - 1] + (w[1] - w[0]).norm());
        }
        HandPath { points: raw, arc }
    }

    pub fn length(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// The point at fraction `s` of the arc length.
    pub fn at(&self, s: f64) -> Vector3<f64> {
        let target = s.clamp(0.0, 1.0) * self.length();
        let k = self
            .arc
            .partition_point(|&a| a < target)
            .clamp(1, self.arc.len() - 1);
        let span = self.arc[k] - self.arc[k - 1];
        let f = if span > 0.0 {
            ((target - self.arc[k - 1]) / span).clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.points[k - 1].lerp(&self.points[k], f)
    }
}
