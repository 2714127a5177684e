//! End-to-end latency statistics in fixed HdrHistogram buckets (no allocation per sample).

use hdrhistogram::Histogram;
use serde::Serialize;

/// Largest latency resolved, ns (60 s); larger ones are recorded as this value.
pub const MAX_TRACKED_LATENCY_NS: u64 = 60_000_000_000;

/// Percentiles of the latencies of one reporting window (the last second).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowLatency {
    /// Latencies recorded in the window.
    pub count: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// Largest, ns (exact).
    pub max_ns: u64,
}

/// Latency of a whole run, ns: what `--json-summary` writes under `latency_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencySummary {
    /// Latencies recorded.
    pub count: u64,
    /// Smallest, exact.
    pub min: u64,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p99_9: u64,
    /// Largest, exact.
    pub max: u64,
}

/// Latencies of the current window and of the whole run.
///
/// Percentiles are HdrHistogram values with 3 significant digits (0.1 % resolution); min and
/// max are exact.
#[derive(Debug, Clone)]
pub struct LatencyStats {
    window: Histogram<u64>,
    window_max_ns: u64,
    total: Histogram<u64>,
    total_min_ns: u64,
    total_max_ns: u64,
}

impl Default for LatencyStats {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyStats {
    /// Empty statistics; allocates both histograms (about 200 kB each) up front.
    pub fn new() -> Self {
        let histogram = || {
            Histogram::new_with_bounds(1, MAX_TRACKED_LATENCY_NS, 3)
                .expect("constant bounds are valid")
        };
        Self {
            window: histogram(),
            window_max_ns: 0,
            total: histogram(),
            total_min_ns: u64::MAX,
            total_max_ns: 0,
        }
    }

    /// Records one latency. Does not allocate.
    #[inline]
    pub fn record(&mut self, latency_ns: u64) {
        let clamped = latency_ns.min(MAX_TRACKED_LATENCY_NS);
        self.window.saturating_record(clamped);
        self.total.saturating_record(clamped);
        self.window_max_ns = self.window_max_ns.max(latency_ns);
        self.total_min_ns = self.total_min_ns.min(latency_ns);
        self.total_max_ns = self.total_max_ns.max(latency_ns);
    }

    /// The current window (`None` if nothing was recorded since the last reset).
    pub fn window(&self) -> Option<WindowLatency> {
        (!self.window.is_empty()).then(|| WindowLatency {
            count: self.window.len(),
            p50_ns: self.window.value_at_quantile(0.5),
            p99_ns: self.window.value_at_quantile(0.99),
            max_ns: self.window_max_ns,
        })
    }

    /// Starts a new window.
    pub fn reset_window(&mut self) {
        self.window.reset();
        self.window_max_ns = 0;
    }

    /// The whole run (`None` if nothing was recorded).
    pub fn summary(&self) -> Option<LatencySummary> {
        let h = &self.total;
        (!h.is_empty()).then(|| LatencySummary {
            count: h.len(),
            min: self.total_min_ns,
            mean: h.mean(),
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p99_9: h.value_at_quantile(0.999),
            max: self.total_max_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_windows_and_extremes() {
        let mut s = LatencyStats::new();
        assert!(s.window().is_none() && s.summary().is_none());
        for us in 1..=1000u64 {
            s.record(us * 1000);
        }
        let w = s.window().unwrap();
        assert_eq!((w.count, w.max_ns), (1000, 1_000_000));
        assert!(w.p50_ns.abs_diff(500_000) <= 500, "{}", w.p50_ns);
        assert!(w.p99_ns.abs_diff(990_000) <= 1000, "{}", w.p99_ns);
        s.reset_window();
        assert!(s.window().is_none());
        s.record(0);
        s.record(u64::MAX);
        let t = s.summary().unwrap();
        assert_eq!((t.count, t.min, t.max), (1002, 0, u64::MAX));
        assert!(t.p90 <= t.p99 && t.p99 <= t.p99_9);
        assert_eq!(s.window().unwrap().count, 2);
    }
}
