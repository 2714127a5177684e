//! How a sample reaches a filter: exactly as in the estimator daemon.
//!
//! The daemon receives a [`SensorSample`] and hands it to its [`Channel`] (the per-WEC input
//! guard and filter step, `wec_filters::channel`), which returns the [`Estimate`] it publishes.
//! The evaluation and the batch tool do the same with the sample built by [`sensor_sample`]
//! (receipt time = sample time), so their numbers are the daemon's.

use wec_config::{EstimatorConfig, FilterKind, WecConfig};
use wec_filters::channel::Channel;
use wec_filters::{BuildError, Filter};
use wec_messages::{Estimate, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SensorSample};
use wec_model::HydroTable;

/// The WEC id of every offline sample.
pub const OFFLINE_WEC_ID: u32 = 0;

/// A sample's time in nanoseconds: `round(t_s * 1e9)`, as the recorder's CSV format converts it
/// ([`wec_formats::sample_time_ns_from_t_s`]); 0 for a time that has none (negative, non-finite
/// or beyond `u64` nanoseconds: the sensors reader rejects those before they get here).
pub fn sample_time_ns(t_s: f64) -> u64 {
    wec_formats::sample_time_ns_from_t_s(t_s).unwrap_or(0)
}

/// The daemon's input for one measured sample: both values flagged valid, send time 0.
pub fn sensor_sample(seq: u64, t_s: f64, z_m: f64, f_em_n: f64) -> SensorSample {
    sensor_sample_ns(seq, sample_time_ns(t_s), z_m, f_em_n)
}

/// [`sensor_sample`] with the sample time in nanoseconds (as a CSV reader gives it, exactly).
pub fn sensor_sample_ns(seq: u64, sample_time_ns: u64, z_m: f64, f_em_n: f64) -> SensorSample {
    SensorSample {
        seq,
        sample_time_ns,
        send_time_ns: 0,
        z_m,
        f_em_n,
        wec_id: OFFLINE_WEC_ID,
        flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
    }
}

/// The channel of filter `choice` for the WEC `wec` (its sensor period is the filter's Ts), with
/// the tuning and the input rules of `estimator`, as the daemon builds it.
pub fn channel(
    choice: FilterKind,
    wec: &WecConfig,
    hydro: &HydroTable,
    estimator: &EstimatorConfig,
) -> Result<Channel, BuildError> {
    let filter = Filter::new(
        choice,
        wec,
        hydro,
        estimator.tuning(choice),
        wec.sensors.period_s,
    )?;
    Ok(Channel::new(
        OFFLINE_WEC_ID,
        filter,
        estimator.input.clone(),
    ))
}

/// Feeds one sample to a channel, receipt time = sample time. `None` only for a sample the
/// channel drops (a sequence number at or below the last one: a duplicate or a late sample).
pub fn step(channel: &mut Channel, sample: &SensorSample) -> Option<Estimate> {
    channel.on_sample(sample, sample.sample_time_ns)
}

/// The name of a filter on command lines and in files.
pub fn filter_name(choice: FilterKind) -> &'static str {
    match choice {
        FilterKind::Ekf => "ekf",
        FilterKind::Kf => "kf",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_time_rounds_to_nanoseconds() {
        assert_eq!(sample_time_ns(0.0), 0);
        assert_eq!(sample_time_ns(0.001), 1_000_000);
        assert_eq!(sample_time_ns(629.999), 629_999_000_000);
        assert_eq!(sample_time_ns(1.0 / 3.0), 333_333_333);
        assert_eq!(sample_time_ns(f64::NAN), 0);
    }
}
