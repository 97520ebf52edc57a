//! The kernel-count search (the paper's "recursive method", III.B): the smallest `N` whose
//! reconstruction error is below a threshold, with a logarithmic number of fits.
//!
//! Exponential bracketing (`N = 2, 4, 8, ...`) finds a count that passes, bisection between the
//! last failing and the first passing count narrows it down, and a final check of the few counts
//! just below the answer guards against the error not falling monotonically with `N` (it does
//! not, quite: with a non-uniform layout bisection alone can overshoot by a few kernels).

use std::collections::BTreeMap;

/// Settings of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOptions {
    pub min_kernels: usize,
    pub max_kernels: usize,
    /// The error must be at most this.
    pub threshold: f64,
    /// How many counts just below the bisection's answer are checked as well.
    pub neighbourhood: usize,
}

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchOutcome<T> {
    /// The chosen count: the smallest passing count found, or `max_kernels` if none passed.
    pub kernels: usize,
    /// True when the chosen count meets the threshold.
    pub passed: bool,
    /// Number of fits evaluated.
    pub fits: usize,
    /// The evaluation at the chosen count.
    pub value: T,
}

/// Runs the search; `evaluate(n)` fits with `n` kernels and returns the error and whatever the
/// caller wants to keep of that fit. Each count is evaluated at most once.
pub fn search<T: Clone>(
    opts: &SearchOptions,
    mut evaluate: impl FnMut(usize) -> (f64, T),
) -> SearchOutcome<T> {
    let min = opts.min_kernels.max(1);
    let max = opts.max_kernels.max(min);
    let mut seen: BTreeMap<usize, (f64, T)> = BTreeMap::new();
    let mut eval = |n: usize, seen: &mut BTreeMap<usize, (f64, T)>| -> bool {
        seen.entry(n).or_insert_with(|| evaluate(n)).0 <= opts.threshold
    };

    // Bracket: last failing `lo`, first passing `hi`.
    let mut lo = None;
    let mut n = min;
    let hi = loop {
        if eval(n, &mut seen) {
            break Some(n);
        }
        lo = Some(n);
        if n >= max {
            break None;
        }
        n = (n * 2).min(max);
    };
    let Some(mut hi) = hi else {
        let (_, value) = seen[&max].clone();
        return SearchOutcome {
            kernels: max,
            passed: false,
            fits: seen.len(),
            value,
        };
    };
    if let Some(mut lo) = lo {
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if eval(mid, &mut seen) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
    }
    // Neighbourhood check below the answer, repeated while it finds something smaller.
    loop {
        let below =
            (hi.saturating_sub(opts.neighbourhood).max(min)..hi).find(|&m| eval(m, &mut seen));
        match below {
            Some(m) => hi = m,
            None => break,
        }
    }
    let (_, value) = seen[&hi].clone();
    SearchOutcome {
        kernels: hi,
        passed: true,
        fits: seen.len(),
        value,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(threshold: f64) -> SearchOptions {
        SearchOptions {
            min_kernels: 2,
            max_kernels: 500,
            threshold,
            neighbourhood: 3,
        }
    }

    #[test]
    fn matches_exhaustive_search_on_monotone_errors() {
        for decay in [0.5, 1.0, 1.3, 2.0] {
            for threshold in [0.2, 0.05, 0.01, 0.001] {
                let error = |n: usize| 10.0 / (n as f64).powf(decay);
                let exhaustive = (2..=500).find(|&n| error(n) <= threshold);
                let mut calls = 0;
                let r = search(&opts(threshold), |n| {
                    calls += 1;
                    (error(n), ())
                });
                match exhaustive {
                    Some(n) => {
                        assert!(r.passed);
                        assert_eq!(r.kernels, n, "decay {decay} threshold {threshold}");
                    }
                    None => assert!(!r.passed),
                }
                // Logarithmic: bracketing + bisection + neighbourhood.
                assert!(calls <= 2 * 9 + 3 + 1, "{calls} fits");
                assert_eq!(calls, r.fits);
            }
        }
    }

    #[test]
    fn neighbourhood_catches_a_dip_below_the_bisection_answer() {
        // Passes from 40 on and at 37 alone: bisection between 32 and 64 probes 48, 40, 36 and
        // 38 and settles on 40; only the neighbourhood check finds 37.
        let error = |n: usize| if n >= 40 || n == 37 { 0.0 } else { 1.0 };
        let r = search(&opts(0.5), |n| (error(n), ()));
        assert_eq!(r.kernels, 37);
    }
}
