//! Numerical derivatives of a demonstration, chosen to agree with the integrator.
//!
//! **Scheme.** With samples `y_k` at times `t_k` and steps `h_k = t_{k+1} - t_k`:
//! velocity `v_k = (y_k - y_{k-1}) / h_{k-1}` (backward difference; `v_0 = (y_1 - y_0) / h_0`),
//! acceleration `a_k = (v_{k+1} - v_k) / h_k` (which on a uniform grid is the central second
//! difference), and the last acceleration repeats the one before. Semi-implicit Euler on the same
//! grid (see [`super::transformation::Integrator`]) then reproduces `y` exactly from the
//! forcing-term target of eq. 10; a generic central gradient would leave an error floor of several
//! percent of the range of motion that no kernel count removes.

/// The samples a central difference at sample `k` of `n` (at least two) is taken between: its
/// two neighbours, or the sample and its one neighbour at either end.
pub(crate) fn central_neighbours(k: usize, n: usize) -> (usize, usize) {
    if k == 0 {
        (0, 1)
    } else if k == n - 1 {
        (n - 2, n - 1)
    } else {
        (k - 1, k + 1)
    }
}

/// Velocity and acceleration of `y` sampled at `t`.
pub fn derivatives(t: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = y.len();
    if n < 2 {
        return (vec![0.0; n], vec![0.0; n]);
    }
    // On a uniform grid one reciprocal serves every step (a division per sample and dimension
    // is a measurable part of a fit).
    let inv_steps: Vec<f64> = if n > 2 && super::trajectory::is_uniform(t) {
        vec![(n - 1) as f64 / (t[n - 1] - t[0]); n - 1]
    } else {
        t.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect()
    };
    let mut v = Vec::with_capacity(n);
    v.push(0.0);
    v.extend(
        y.windows(2)
            .zip(&inv_steps)
            .map(|(w, inv)| (w[1] - w[0]) * inv),
    );
    v[0] = v[1];
    let mut a: Vec<f64> = v
        .windows(2)
        .zip(&inv_steps)
        .map(|(w, inv)| (w[1] - w[0]) * inv)
        .collect();
    a.push(a[n - 2]);
    (v, a)
}
