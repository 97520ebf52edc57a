//! A fixed-size latency histogram: 1 µs bins up to 20 ms, so recording a value in the
//! real-time loop never allocates, and percentiles are exact to the microsecond.

use std::time::Duration;

const BINS: usize = 20_000;

#[derive(Clone)]
pub struct Histogram {
    bins: Box<[u32; BINS]>,
    overflow: u64,
    count: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            bins: Box::new([0; BINS]),
            overflow: 0,
            count: 0,
            max_ns: 0,
        }
    }
}

/// Percentiles of a histogram, microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LatencySummary {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Histogram {
    pub fn record(&mut self, d: Duration) {
        let ns = d.as_nanos().min(u128::from(u64::MAX)) as u64;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        let us = (ns / 1000) as usize;
        if us < BINS {
            self.bins[us] = self.bins[us].saturating_add(1);
        } else {
            self.overflow += 1;
        }
    }

    /// Copies `other` in place (no allocation, unlike `clone`).
    pub fn copy_from(&mut self, other: &Histogram) {
        self.bins.copy_from_slice(&other.bins[..]);
        self.overflow = other.overflow;
        self.count = other.count;
        self.max_ns = other.max_ns;
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// The smallest bin edge (µs, upper end of its bin) below which `q` of the values lie.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = ((q * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= target {
                return (i + 1) as f64;
            }
        }
        self.max_ns as f64 / 1000.0
    }

    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.count,
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            p999_us: self.quantile_us(0.999),
            max_us: self.max_ns as f64 / 1000.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles() {
        let mut h = Histogram::default();
        for us in 1..=100u64 {
            h.record(Duration::from_micros(us) - Duration::from_nanos(1));
        }
        h.record(Duration::from_millis(50));
        let s = h.summary();
        assert_eq!(s.count, 101);
        assert_eq!(s.p50_us, 51.0);
        assert_eq!(s.p99_us, 100.0);
        assert_eq!(s.max_us, 50_000.0);
    }
}
