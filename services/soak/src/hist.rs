//! Latency histograms: the HdrHistogram every stage is recorded in, its transfer from the probe
//! to the orchestrator (HdrHistogram V2 encoding, hex in JSON), and the percentiles a report
//! shows.

use anyhow::Context;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
use serde::{Deserialize, Serialize};

/// Values are nanoseconds from 1 ns to 60 s, 3 significant digits (0.1 % resolution): every
/// bucket is allocated up front, so recording never allocates.
pub fn latency_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

/// The coarse per-second histogram of the latency-over-time series: 1 us to 60 s, 2 significant
/// digits, small enough (a few thousand buckets) that reading its percentiles once a second
/// takes microseconds.
pub fn interval_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1_000, 60_000_000_000, 2).expect("valid histogram bounds")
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
}
