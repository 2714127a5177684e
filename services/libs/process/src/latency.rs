//! Latency summaries, one definition for every process that measures one (the controller, the
//! demo, the soak probe and report, the estimator's processing time):
//!
//! - [`latency_histogram`]: the HdrHistogram every latency is recorded in (1 ns to 60 s, 3
//!   significant digits, allocated up front: recording never allocates);
//! - [`LatencyStats`]: a reporting window and the whole run, with exact min and max;
//! - [`Percentiles`]: what a report prints, in microseconds;
//! - [`encode`] / [`decode`]: a histogram's transfer between processes (V2 encoding, hex).

use anyhow::Context;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
use serde::{Deserialize, Serialize};

/// Values are nanoseconds from 1 ns to 60 s, 3 significant digits (0.1 % resolution): every
/// bucket is allocated up front, so recording never allocates.
pub fn latency_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_TRACKED_LATENCY_NS, 3).expect("valid histogram bounds")
}

/// A heartbeat's histogram (the estimator's processing time per channel over one status
/// period): 1 ns to 10 s, 2 significant digits, 32-bit counts: about 14 kB, where the full
/// [`latency_histogram`] is about 220 kB. The lowest value is 1 ns, not more: HdrHistogram's
/// finest step is the power of two at or below it, so a floor of 100 ns counted in steps of
/// 64 ns, 3 % of a 2 us processing time, not the 2 digits stated here. A daemon of 1,000 WECs
/// keeps one per channel, touches one per sample and clears them all every second: at the
/// full size that was 220 MB of memory, a cache miss per sample and 220 MB cleared per second.
pub fn heartbeat_histogram() -> Histogram<u32> {
    Histogram::new_with_bounds(1, 10_000_000_000, 2).expect("valid histogram bounds")
}

/// The coarse per-second histogram of the latency-over-time series: 1 ns to 60 s, 2 significant
/// digits (a floor of 1 us would count in steps of 512 ns), small enough (a few thousand
/// buckets) that reading its percentiles once a second takes microseconds.
pub fn interval_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 2).expect("valid histogram bounds")
}

/// A histogram as hex text of its V2 encoding.
pub fn encode(h: &Histogram<u64>) -> anyhow::Result<String> {
    let mut bytes = Vec::new();
    V2Serializer::new()
        .serialize(h, &mut bytes)
        .map_err(|e| anyhow::anyhow!("serializing a histogram: {e:?}"))?;
    let mut text = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        text.push_str(&format!("{b:02x}"));
    }
    Ok(text)
}

/// The histogram of [`encode`]'s text.
pub fn decode(text: &str) -> anyhow::Result<Histogram<u64>> {
    if text.len() & 1 == 1 {
        anyhow::bail!("histogram hex text has odd length {}", text.len());
    }
    let bytes = (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16))
        .collect::<Result<Vec<u8>, _>>()
        .context("histogram hex text")?;
    Deserializer::new()
        .deserialize(&mut bytes.as_slice())
        .map_err(|e| anyhow::anyhow!("decoding a histogram: {e:?}"))
}

/// The percentiles of one stage, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Values recorded.
    pub count: u64,
    /// Smallest value.
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// 99.99th percentile.
    pub p9999: f64,
    /// Largest value.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Percentiles {
    /// The percentiles of a histogram of nanoseconds, in microseconds (all 0 when empty).
    pub fn of_ns(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let us = |ns: u64| ns as f64 * 1e-3;
        Self {
            count: h.len(),
            min: us(h.min()),
            p50: us(h.value_at_quantile(0.5)),
            p90: us(h.value_at_quantile(0.9)),
            p99: us(h.value_at_quantile(0.99)),
            p999: us(h.value_at_quantile(0.999)),
            p9999: us(h.value_at_quantile(0.9999)),
            max: us(h.max()),
            mean: h.mean() * 1e-3,
        }
    }
}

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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
        Self {
            window: latency_histogram(),
            window_max_ns: 0,
            total: latency_histogram(),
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

    /// The histogram of the whole run.
    pub fn total(&self) -> &Histogram<u64> {
        &self.total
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

impl Percentiles {
    /// "p50 61.7 us, p90 105.4 us, p99 159.0 us, p99.9 895.0 us, max 32637.2 us" (NaN when
    /// nothing was recorded).
    pub fn line(&self) -> String {
        let v = |x: f64| if self.count == 0 { f64::NAN } else { x };
        format!(
            "p50 {:.1} us, p90 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
            v(self.p50),
            v(self.p90),
            v(self.p99),
            v(self.p999),
            v(self.max)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_every_count() {
        let mut h = latency_histogram();
        for v in [1u64, 999, 12_345, 12_345, 5_000_000, 59_000_000_000] {
            h.record(v).unwrap();
        }
        let back = decode(&encode(&h).unwrap()).unwrap();
        assert_eq!(back.len(), h.len());
        assert_eq!(back.max(), h.max());
        assert_eq!(back.value_at_quantile(0.5), h.value_at_quantile(0.5));
        assert!(decode("abc").is_err());
        assert!(decode("zz").is_err());
    }

    #[test]
    fn the_heartbeat_histogram_is_small_and_within_one_percent() {
        let mut h = heartbeat_histogram();
        // Less than a tenth of the full histogram's memory (4-byte counts, fewer buckets).
        assert!(h.distinct_values() * 4 * 10 < latency_histogram().distinct_values() * 8);
        for v in [150u64, 2_345, 2_345, 870_000, 9_000_000_000] {
            h.saturating_record(v);
        }
        let p50 = h.value_at_quantile(0.5) as f64;
        assert!((p50 / 2_345.0 - 1.0).abs() < 0.01, "{p50}");
        // Two digits hold at a microsecond or two too (a floor of 100 ns counted in 64 ns
        // steps there, and read 2,111 for a median of 2,063): a bucket is at most 1/128 of its
        // values.
        for v in [150u64, 1_010, 2_033, 2_063, 5_000] {
            let mut one = heartbeat_histogram();
            one.saturating_record(v);
            let top = one.value_at_quantile(0.5);
            assert!(top >= v && top <= v + v / 128, "{v} read as {top}");
        }
        assert!((h.max() as f64 / 9e9 - 1.0).abs() < 0.01);
        // Beyond the range: clamped, not lost.
        h.saturating_record(20_000_000_000);
        assert_eq!(h.len(), 6);
    }

    #[test]
    fn the_interval_histogram_keeps_two_digits_at_tens_of_microseconds() {
        for v in [1_000u64, 39_000, 41_300, 96_000, 1_392_000] {
            let mut h = interval_histogram();
            h.saturating_record(v);
            let top = h.value_at_quantile(0.5);
            assert!(top >= v && top <= v + v / 128, "{v} read as {top}");
        }
    }

    #[test]
    fn percentiles_in_microseconds() {
        let mut h = latency_histogram();
        for v in 1..=10_000u64 {
            h.record(v * 1_000).unwrap();
        }
        let p = Percentiles::of_ns(&h);
        assert_eq!(p.count, 10_000);
        assert!((p.p50 - 5_000.0).abs() < 10.0, "{p:?}");
        assert!((p.p99 - 9_900.0).abs() < 10.0, "{p:?}");
        assert!((p.max - 10_000.0).abs() < 10.0, "{p:?}");
        assert_eq!(
            Percentiles::of_ns(&latency_histogram()),
            Percentiles::default()
        );
    }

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
