//! Natural cubic splines (continuous acceleration, zero curvature at both ends) through
//! equally spaced samples: how the 200 Hz solution of the hand path becomes a 1 kHz recording.

/// The second derivatives of the natural cubic spline through `y` (equally spaced), from the
/// tridiagonal system `m[k-1] + 4 m[k] + m[k+1] = 6 (y[k+1] - 2 y[k] + y[k-1]) / h^2`.
fn curvatures(y: &[f64], h: f64) -> Vec<f64> {
    let n = y.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    // Thomas algorithm on the interior unknowns.
    let inner = n - 2;
    let mut c = vec![0.0; inner];
    let mut d = vec![0.0; inner];
    for i in 0..inner {
        let k = i + 1;
        let rhs = 6.0 * (y[k + 1] - 2.0 * y[k] + y[k - 1]) / (h * h);
        let (prev_c, prev_d) = if i == 0 {
            (0.0, 0.0)
        } else {
            (c[i - 1], d[i - 1])
        };
        let denom = 4.0 - prev_c;
        c[i] = 1.0 / denom;
        d[i] = (rhs - prev_d) / denom;
    }
    for i in (0..inner).rev() {
        let next = if i + 1 < inner { m[i + 2] } else { 0.0 };
        m[i + 1] = d[i] - c[i] * next;
    }
    m
}

/// Samples `y` (spaced `h` s apart from t = 0) at `rate_hz` up to the last sample's time.
pub fn resample(y: &[f64], h: f64, rate_hz: f64) -> Vec<f64> {
    let m = curvatures(y, h);
    let end = (y.len() - 1) as f64 * h;
    let count = (end * rate_hz + 1e-9).floor() as usize + 1;
    (0..count)
        .map(|k| {
            let t = k as f64 / rate_hz;
            let i = ((t / h).floor() as usize).min(y.len() - 2);
            let a = (t - i as f64 * h) / h;
            let b = 1.0 - a;
            b * y[i]
                + a * y[i + 1]
                + ((b * b * b - b) * m[i] + (a * a * a - a) * m[i + 1]) * h * h / 6.0
        })
        .collect()
}
