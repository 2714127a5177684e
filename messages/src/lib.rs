//! # wec-messages: the contract between processes and languages
//!
//! Every payload exchanged over iceoryx2 by the wave-energy-converter (WEC) estimation service
//! is defined here, once, as a `#[repr(C)]` struct with a stable iceoryx2 type name. Processes
//! built separately, and clients written in C, C++ or Python, open the same services only if
//! they agree on the type name, the size and the alignment of the payload; `README.md` next to
//! this crate documents every field with its byte offset so that such a client can be written
//! from it alone.
//!
//! Rules every payload follows:
//! * `#[repr(C)]`, only fixed-size integers and `f64`, no pointers;
//! * fields ordered from 8-byte to 4-byte members so that there is no implicit padding
//!   (an explicit `_reserved` field completes the last 8-byte slot where needed);
//! * every field carries its unit in its name (`_ns`, `_m`, `_n`, `_mps`, `_w`, `_hz`) or, for
//!   counters and dimensionless values, in its doc comment;
//! * the iceoryx2 type name ends in a layout version (`.v1`); any change of layout must bump
//!   it, so that an old process fails to open the service instead of misreading it.
//!
//! Times: `*_time_ns` fields named `send_time_ns`, `receive_time_ns` or `sensor_send_time_ns`
//! are `CLOCK_MONOTONIC` nanoseconds, the same clock in every process on the machine, so
//! latencies can be computed across processes. `sample_time_ns` is the sample instant in the
//! plant publisher's own time base (nanoseconds since the publisher started).

#![warn(missing_docs)]

use core::fmt;
use core::str::FromStr;

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

pub mod frame;
pub mod seq;
pub use seq::{SeqEvent, SeqTracker};

/// Validity flags and status bits of every payload, grouped in one place.
///
/// All constants are also re-exported at the crate root.
pub mod flags {
    // ----- SensorSample::flags -----
    /// `SensorSample::flags`: `z_m` holds a valid measurement.
    pub const SENSOR_Z_VALID: u32 = 1 << 0;
    /// `SensorSample::flags`: `f_em_n` holds a valid measurement.
    pub const SENSOR_F_EM_VALID: u32 = 1 << 1;

    // ----- Estimate::flags -----
    /// `Estimate::flags`: the filter is still converging (warm-up after start or reset); the
    /// estimate and its variances should not yet be trusted by a controller.
    pub const ESTIMATE_CONVERGING: u32 = 1 << 0;
    /// `Estimate::flags`: one or more sensor samples were missing before this one; the filter
    /// predicted through the missing sample periods before this estimate.
    pub const ESTIMATE_GAP_FILLED: u32 = 1 << 1;
    /// `Estimate::flags`: the sensor sample was rejected (non-finite or physically impossible
    /// value, or not flagged valid); the estimate is a prediction only, no update was made.
    pub const ESTIMATE_SAMPLE_REJECTED: u32 = 1 << 2;
    /// `Estimate::flags`: the normalized innovation squared (`nis`) exceeded the gate; the
    /// measurement update was skipped and the estimate is a prediction only.
    pub const ESTIMATE_UPDATE_GATED: u32 = 1 << 3;
    /// `Estimate::flags`: the filter was reset (re-initialized) at this sample, e.g. after a
    /// long input gap, a divergence or a sequence restart of the publisher.
    pub const ESTIMATE_FILTER_RESET: u32 = 1 << 4;
    /// `Estimate::flags`: the input was stale, i.e. no sensor sample had arrived for longer than
    /// the configured stale timeout before this estimate.
    pub const ESTIMATE_STALE_INPUT: u32 = 1 << 5;

    // ----- EstimatorStatus::flags -----
    /// `EstimatorStatus::flags`: no sensor sample arrived for longer than the stale timeout.
    pub const STATUS_STALE_INPUT: u32 = 1 << 0;
    /// `EstimatorStatus::flags`: the filter is still converging.
    pub const STATUS_CONVERGING: u32 = 1 << 1;
    /// `EstimatorStatus::flags`: real-time setup requested in the configuration (CPU pinning,
    /// `SCHED_FIFO`, memory locking) could not be applied; the estimator runs degraded.
    pub const STATUS_RT_DEGRADED: u32 = 1 << 2;
    /// `EstimatorStatus::flags`: the estimator is shutting down; this is its last heartbeat.
    pub const STATUS_SHUTTING_DOWN: u32 = 1 << 3;

    // ----- PlantTruth::flags -----
    /// `PlantTruth::flags`: the generator is driven by the active converter (it follows
    /// [`PtoCommand`](crate::PtoCommand)s), not by a passive load.
    pub const TRUTH_PTO_ACTIVE: u32 = 1 << 0;
    /// `PlantTruth::flags`: no valid command arrived for `converter.command_timeout_periods`
    /// (or none yet): the converter applies its safe passive fallback damping.
    pub const TRUTH_PTO_FALLBACK: u32 = 1 << 1;
    /// `PlantTruth::flags`: the converter's force reference is at the force limit.
    pub const TRUTH_PTO_SATURATED: u32 = 1 << 2;
    /// `PlantTruth::flags`: a command received in the period ending at this sample was
    /// rejected (non-finite, for another WEC, stale, or out of its admissible range).
    pub const TRUTH_COMMAND_REJECTED: u32 = 1 << 3;
    /// `PlantTruth::flags`: a command received in the period ending at this sample asked for
    /// more than the force limit and was clamped.
    pub const TRUTH_COMMAND_CLAMPED: u32 = 1 << 4;
    /// `PlantTruth::flags`: |z| is beyond the stroke limit: the translator is in its end stops.
    pub const TRUTH_END_STOP: u32 = 1 << 5;
}

pub use flags::*;

/// `EstimatorStatus::wait_mode` value: the estimator blocks on iceoryx2 events (WaitSet).
pub const WAIT_MODE_EVENT: u32 = 1;
/// `EstimatorStatus::wait_mode` value: the estimator busy-polls its subscribers.
pub const WAIT_MODE_BUSY_POLL: u32 = 2;
/// `EstimatorStatus::wait_mode` value: the estimator sleeps until shortly before the next
/// sample is due, then busy-polls, then falls back to an event wait.
pub const WAIT_MODE_PREDICTIVE: u32 = 3;

/// How a process waits for its next sample (`daemon.wait` in `estimator.toml`, `--wait` on
/// command lines, `EstimatorStatus::wait_mode` on the wire). One definition for all three.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum WaitMode {
    /// Sleep in an iceoryx2 WaitSet until the publisher's event wakes the process.
    #[default]
    Event = WAIT_MODE_EVENT,
    /// Spin on the subscribers (a dedicated core).
    BusyPoll = WAIT_MODE_BUSY_POLL,
    /// Sleep until shortly before the next sample is due, poll from there, fall back to the event.
    Predictive = WAIT_MODE_PREDICTIVE,
}

impl WaitMode {
    /// Every wait mode, in wire-value order.
    pub const ALL: [WaitMode; 3] = [WaitMode::Event, WaitMode::BusyPoll, WaitMode::Predictive];

    /// The name used on command lines and in files: `event`, `busy-poll`, `predictive`.
    pub const fn as_str(self) -> &'static str {
        match self {
            WaitMode::Event => "event",
            WaitMode::BusyPoll => "busy-poll",
            WaitMode::Predictive => "predictive",
        }
    }

    /// The wire value in `EstimatorStatus::wait_mode` (`WAIT_MODE_*`).
    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    /// Decodes a wire value; `None` if unknown.
    pub const fn from_u32(value: u32) -> Option<WaitMode> {
        match value {
            WAIT_MODE_EVENT => Some(WaitMode::Event),
            WAIT_MODE_BUSY_POLL => Some(WaitMode::BusyPoll),
            WAIT_MODE_PREDICTIVE => Some(WaitMode::Predictive),
            _ => None,
        }
    }
}

impl fmt::Display for WaitMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for WaitMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        WaitMode::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| format!("`{s}`: must be one of event, busy-poll, predictive"))
    }
}

/// The kind of state estimator that produced an [`Estimate`] or [`EstimatorStatus`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum FilterKind {
    /// Extended Kalman filter (estimates the excitation force with a nonlinear model).
    Ekf = 1,
    /// Linear Kalman filter.
    Kf = 2,
}

impl FilterKind {
    /// Every filter kind, in wire-value order.
    pub const ALL: [FilterKind; 2] = [FilterKind::Ekf, FilterKind::Kf];

    /// The lower-case name used in service names and on the command line: `"ekf"` or `"kf"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            FilterKind::Ekf => "ekf",
            FilterKind::Kf => "kf",
        }
    }

    /// The wire value stored in the `filter_kind` fields (`1` = EKF, `2` = KF).
    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    /// Decodes a wire value; `None` for an unknown value.
    pub const fn from_u32(value: u32) -> Option<FilterKind> {
        match value {
            1 => Some(FilterKind::Ekf),
            2 => Some(FilterKind::Kf),
            _ => None,
        }
    }
}

impl fmt::Display for FilterKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Error returned when parsing an unknown filter kind name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownFilterKind(pub String);

impl fmt::Display for UnknownFilterKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown filter kind `{}`: must be `ekf` or `kf`", self.0)
    }
}

impl std::error::Error for UnknownFilterKind {}

impl FromStr for FilterKind {
    type Err = UnknownFilterKind;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "ekf" => Ok(FilterKind::Ekf),
            "kf" => Ok(FilterKind::Kf),
            _ => Err(UnknownFilterKind(s.to_owned())),
        }
    }
}

/// One sensor sample of one WEC, published by the plant (simulated or real) at the sample rate
/// on [`sensors_service`].
///
/// 48 bytes, alignment 8, iceoryx2 type name [`SensorSample::TYPE_NAME`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("wec::SensorSample.v1"))]
pub struct SensorSample {
    /// Sequence number, starting at 0 and incremented by 1 per sample of this WEC. A gap means
    /// lost samples; a decrease means the publisher restarted.
    pub seq: u64,
    /// Sample instant in nanoseconds, in the publisher's time base (since the publisher's start).
    pub sample_time_ns: u64,
    /// `CLOCK_MONOTONIC` nanoseconds at which the publisher sent the sample (same clock in every
    /// process on the machine).
    pub send_time_ns: u64,
    /// Measured heave position in metres (valid if `flags & SENSOR_Z_VALID`).
    pub z_m: f64,
    /// Measured electromagnetic (power take-off) force in newtons (valid if
    /// `flags & SENSOR_F_EM_VALID`).
    pub f_em_n: f64,
    /// Id of the WEC this sample belongs to.
    pub wec_id: u32,
    /// Validity bits: [`SENSOR_Z_VALID`], [`SENSOR_F_EM_VALID`]; other bits are 0.
    pub flags: u32,
}

/// One state estimate of one WEC, published by an estimator (one per filter kind) for every
/// sensor sample on [`estimate_service`].
///
/// 120 bytes, alignment 8, iceoryx2 type name [`Estimate::TYPE_NAME`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("wec::Estimate.v1"))]
pub struct Estimate {
    /// `seq` of the sensor sample this estimate was computed from.
    pub seq: u64,
    /// `sample_time_ns` of that sensor sample (publisher's time base).
    pub sample_time_ns: u64,
    /// `send_time_ns` of that sensor sample (`CLOCK_MONOTONIC` ns); end-to-end latency is
    /// measured from here.
    pub sensor_send_time_ns: u64,
    /// `CLOCK_MONOTONIC` nanoseconds at which the estimator received the sensor sample.
    pub receive_time_ns: u64,
    /// `CLOCK_MONOTONIC` nanoseconds at which the estimator sent this estimate.
    pub send_time_ns: u64,
    /// Estimated wave excitation force in newtons.
    pub f_ex_n: f64,
    /// Estimated heave velocity in metres per second.
    pub v_mps: f64,
    /// Estimated heave position in metres.
    pub z_m: f64,
    /// Variance of `f_ex_n` in N^2.
    pub var_f_ex_n2: f64,
    /// Variance of `v_mps` in (m/s)^2.
    pub var_v_m2ps2: f64,
    /// Variance of `z_m` in m^2.
    pub var_z_m2: f64,
    /// Innovation (measured minus predicted heave position) in metres; 0 if no update was made.
    pub innovation_m: f64,
    /// Normalized innovation squared (dimensionless); 0 if no update was made.
    pub nis: f64,
    /// Id of the WEC.
    pub wec_id: u32,
    /// [`FilterKind`] wire value: 1 = EKF, 2 = KF.
    pub filter_kind: u32,
    /// Status bits: [`ESTIMATE_CONVERGING`], [`ESTIMATE_GAP_FILLED`],
    /// [`ESTIMATE_SAMPLE_REJECTED`], [`ESTIMATE_UPDATE_GATED`], [`ESTIMATE_FILTER_RESET`],
    /// [`ESTIMATE_STALE_INPUT`]; other bits are 0.
    pub flags: u32,
    /// Reserved, always 0 (keeps the size a multiple of 8 without implicit padding).
    pub _reserved: u32,
}

/// Most horizons an [`ExcitationForecast`] carries.
pub const FORECAST_MAX_HORIZONS: usize = 64;

/// The excitation force f_ex of one WEC predicted by one filter's excitation model at the
/// horizons `0, horizon_step_s, 2 horizon_step_s, ...` after the sensor sample `seq`, with
/// the variance of each prediction; published on [`forecast_service`] every
/// `[forecast] every_samples` estimates (the estimator's config). Entries at and beyond
/// `horizon_count` are 0. A random-walk excitation model predicts its present value with a
/// variance growing linearly; the harmonic model rotates its oscillators.
///
/// 1,080 bytes, alignment 8, iceoryx2 type name [`ExcitationForecast::TYPE_NAME`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("wec::ExcitationForecast.v1"))]
pub struct ExcitationForecast {
    /// `seq` of the sensor sample the forecast starts from (that of the estimate it follows).
    pub seq: u64,
    /// `sample_time_ns` of that sample: horizon 0's instant (publisher's time base).
    pub sample_time_ns: u64,
    /// `send_time_ns` of that sample (`CLOCK_MONOTONIC` ns).
    pub sensor_send_time_ns: u64,
    /// `CLOCK_MONOTONIC` nanoseconds at which the estimator sent this forecast.
    pub send_time_ns: u64,
    /// Spacing of the horizons in seconds.
    pub horizon_step_s: f64,
    /// Predicted f_ex in newtons at horizon `j * horizon_step_s`, j < `horizon_count`.
    pub f_ex_n: [f64; FORECAST_MAX_HORIZONS],
    /// Variance of each prediction in N^2.
    pub var_f_ex_n2: [f64; FORECAST_MAX_HORIZONS],
    /// Id of the WEC.
    pub wec_id: u32,
    /// [`FilterKind`] wire value: 1 = EKF, 2 = KF.
    pub filter_kind: u32,
    /// Number of horizons filled, 1 ..= [`FORECAST_MAX_HORIZONS`].
    pub horizon_count: u32,
    /// The flags of the estimate it follows (`ESTIMATE_*`: a converging filter's forecast is
    /// not to be trusted either).
    pub flags: u32,
}

impl Default for ExcitationForecast {
    fn default() -> Self {
        Self {
            seq: 0,
            sample_time_ns: 0,
            sensor_send_time_ns: 0,
            send_time_ns: 0,
            horizon_step_s: 0.0,
            f_ex_n: [0.0; FORECAST_MAX_HORIZONS],
            var_f_ex_n2: [0.0; FORECAST_MAX_HORIZONS],
            wec_id: 0,
            filter_kind: 0,
            horizon_count: 0,
            flags: 0,
        }
    }
}

impl ExcitationForecast {
    /// The iceoryx2 type name; must equal the `#[type_name]` attribute.
    pub const TYPE_NAME: &'static str = "wec::ExcitationForecast.v1";

    /// The filter kind of this forecast, `None` for an unknown wire value.
    pub const fn filter_kind(&self) -> Option<FilterKind> {
        FilterKind::from_u32(self.filter_kind)
    }

    /// The filled horizons: (horizon s, f_ex N, variance N^2), at most
    /// [`FORECAST_MAX_HORIZONS`] whatever `horizon_count` says.
    pub fn horizons(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        let n = (self.horizon_count as usize).min(FORECAST_MAX_HORIZONS);
        (0..n).map(|j| {
            (
                j as f64 * self.horizon_step_s,
                self.f_ex_n[j],
                self.var_f_ex_n2[j],
            )
        })
    }
}

/// The plant's ground truth for one sample of one WEC (simulation only), published next to the
/// sensor sample on [`truth_service`] for evaluation.
///
/// 80 bytes, alignment 8, iceoryx2 type name [`PlantTruth::TYPE_NAME`] (v2: v1 with its last
/// reserved field turned into `flags`, the power take-off's state).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("wec::PlantTruth.v2"))]
pub struct PlantTruth {
    /// Sequence number; equal to the `seq` of the sensor sample of the same instant.
    pub seq: u64,
    /// Sample instant in nanoseconds, in the publisher's time base.
    pub sample_time_ns: u64,
    /// `CLOCK_MONOTONIC` nanoseconds at which the publisher sent this message.
    pub send_time_ns: u64,
    /// Wave surface elevation in metres.
    pub eta_m: f64,
    /// True wave excitation force in newtons.
    pub f_ex_n: f64,
    /// True heave position in metres.
    pub z_m: f64,
    /// True heave velocity in metres per second.
    pub v_mps: f64,
    /// True electromagnetic (power take-off) force in newtons.
    pub f_em_n: f64,
    /// Instantaneous electrical power in watts: into the load resistor(s) of a passive load, or
    /// delivered by the active converter (the absorbed power `-f_em v` less the copper loss).
    pub power_w: f64,
    /// Id of the WEC.
    pub wec_id: u32,
    /// The power take-off's state: [`TRUTH_PTO_ACTIVE`], [`TRUTH_PTO_FALLBACK`],
    /// [`TRUTH_PTO_SATURATED`], [`TRUTH_COMMAND_REJECTED`], [`TRUTH_COMMAND_CLAMPED`],
    /// [`TRUTH_END_STOP`]; other bits are 0 (all 0 for a passive load within its stroke).
    pub flags: u32,
}

/// A command to the active power take-off of one WEC, published by a controller on
/// [`pto_command_service`]; the plant applies the newest valid one.
///
/// The converter's force reference is `force_n - damping_n_s_per_m * v - stiffness_n_per_m * z`,
/// with v and z from the converter's own (fast) measurement, limited to the force limit; the
/// force follows it through the current loop. A pure force command sets damping and stiffness
/// to 0; a passive damper sends its damping and no force.
///
/// 64 bytes, alignment 8, iceoryx2 type name [`PtoCommand::TYPE_NAME`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("wec::PtoCommand.v1"))]
pub struct PtoCommand {
    /// Sequence number of the command, +1 per command of this controller.
    pub seq: u64,
    /// `seq` of the sensor sample (through its estimate) the command was computed from. The
    /// plant rejects a command computed from a sample older than its timeout as stale.
    pub source_seq: u64,
    /// `send_time_ns` of that sensor sample (`Estimate::sensor_send_time_ns`), passed on: the
    /// plant measures the loop's latency, sensor send to command applied, from it.
    pub sensor_send_time_ns: u64,
    /// `CLOCK_MONOTONIC` nanoseconds at which the controller sent the command.
    pub send_time_ns: u64,
    /// Force feed-forward on the buoy in newtons (positive upwards, like `f_em_n`).
    pub force_n: f64,
    /// Damping in N s/m the converter applies from its own velocity measurement (>= 0).
    pub damping_n_s_per_m: f64,
    /// Stiffness in N/m the converter applies from its own position measurement (either sign:
    /// negative partly cancels the hydrostatic and PTO springs).
    pub stiffness_n_per_m: f64,
    /// Id of the WEC the command is for.
    pub wec_id: u32,
    /// Reserved, always 0.
    pub _reserved: u32,
}

/// Heartbeat of one estimator (one WEC, one filter kind), published once per second on
/// [`status_service`]. Counters are totals since the estimator started.
///
/// 152 bytes, alignment 8, iceoryx2 type name [`EstimatorStatus::TYPE_NAME`] (v2: v1 plus
/// `sample_period_ns`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("wec::EstimatorStatus.v2"))]
pub struct EstimatorStatus {
    /// `CLOCK_MONOTONIC` nanoseconds at which this heartbeat was sent.
    pub send_time_ns: u64,
    /// Nanoseconds since the estimator started.
    pub uptime_ns: u64,
    /// Count of sensor samples received.
    pub received: u64,
    /// Count of samples used in a measurement update.
    pub used: u64,
    /// Count of samples rejected (non-finite, impossible or not valid; predict only).
    pub rejected: u64,
    /// Count of samples dropped as duplicate or out of order.
    pub dropped: u64,
    /// Count of sample periods predicted through because samples were missing.
    pub gap_filled: u64,
    /// Count of updates skipped because the NIS exceeded the gate.
    pub gated: u64,
    /// Count of filter resets.
    pub resets: u64,
    /// Count of estimates published.
    pub published: u64,
    /// `seq` of the last sensor sample received (0 if none yet).
    pub last_seq: u64,
    /// Nanoseconds between the last sample's receipt and this heartbeat (`u64::MAX` if none).
    pub last_sample_age_ns: u64,
    /// Median over the last heartbeat interval of `Estimate::send_time_ns -
    /// Estimate::receive_time_ns`, in nanoseconds: the same interval a client computes from the
    /// estimates it receives (receipt of the sample to the estimate's send stamp; the publish and
    /// the notification that follow the stamp are not in it).
    pub proc_p50_ns: u64,
    /// 99th percentile of the same interval in nanoseconds, over the last heartbeat interval.
    pub proc_p99_ns: u64,
    /// Maximum of the same interval in nanoseconds, over the last heartbeat interval.
    pub proc_max_ns: u64,
    /// Measured input sample rate in hertz over the last interval.
    pub input_rate_hz: f64,
    /// Id of the WEC.
    pub wec_id: u32,
    /// [`FilterKind`] wire value: 1 = EKF, 2 = KF.
    pub filter_kind: u32,
    /// Status bits: [`STATUS_STALE_INPUT`], [`STATUS_CONVERGING`], [`STATUS_RT_DEGRADED`],
    /// [`STATUS_SHUTTING_DOWN`]; other bits are 0.
    pub flags: u32,
    /// How the estimator waits for input: [`WAIT_MODE_EVENT`], [`WAIT_MODE_BUSY_POLL`] or
    /// [`WAIT_MODE_PREDICTIVE`].
    pub wait_mode: u32,
    /// The sensor period the deployment's filters are discretised for (`sensors.period_s` of
    /// its `wec.toml`), in nanoseconds: the rate publishers must send at (1,000,000 = 1 kHz).
    pub sample_period_ns: u64,
}

impl SensorSample {
    /// The iceoryx2 type name; must equal the `#[type_name]` attribute.
    pub const TYPE_NAME: &'static str = "wec::SensorSample.v1";
}

impl Estimate {
    /// The iceoryx2 type name; must equal the `#[type_name]` attribute.
    pub const TYPE_NAME: &'static str = "wec::Estimate.v1";

    /// The filter kind of this estimate, `None` for an unknown wire value.
    pub const fn filter_kind(&self) -> Option<FilterKind> {
        FilterKind::from_u32(self.filter_kind)
    }

    /// Whether every floating-point field is finite (the estimator never publishes one that is
    /// not).
    pub fn is_finite(&self) -> bool {
        [
            self.f_ex_n,
            self.v_mps,
            self.z_m,
            self.var_f_ex_n2,
            self.var_v_m2ps2,
            self.var_z_m2,
            self.innovation_m,
            self.nis,
        ]
        .iter()
        .all(|x| x.is_finite())
    }
}

impl PlantTruth {
    /// The iceoryx2 type name; must equal the `#[type_name]` attribute.
    pub const TYPE_NAME: &'static str = "wec::PlantTruth.v2";
}

impl PtoCommand {
    /// The iceoryx2 type name; must equal the `#[type_name]` attribute.
    pub const TYPE_NAME: &'static str = "wec::PtoCommand.v1";

    /// Whether every floating-point field is finite.
    pub fn is_finite(&self) -> bool {
        self.force_n.is_finite()
            && self.damping_n_s_per_m.is_finite()
            && self.stiffness_n_per_m.is_finite()
    }
}

impl EstimatorStatus {
    /// The iceoryx2 type name; must equal the `#[type_name]` attribute.
    pub const TYPE_NAME: &'static str = "wec::EstimatorStatus.v2";

    /// The filter kind of this status, `None` for an unknown wire value.
    pub const fn filter_kind(&self) -> Option<FilterKind> {
        FilterKind::from_u32(self.filter_kind)
    }
}

const _: () = assert!(size_of::<SensorSample>() == 48);
const _: () = assert!(align_of::<SensorSample>() == 8);
const _: () = assert!(size_of::<Estimate>() == 120);
const _: () = assert!(align_of::<Estimate>() == 8);
const _: () = assert!(size_of::<PlantTruth>() == 80);
const _: () = assert!(align_of::<PlantTruth>() == 8);
const _: () = assert!(size_of::<EstimatorStatus>() == 152);
const _: () = assert!(align_of::<EstimatorStatus>() == 8);
const _: () = assert!(size_of::<PtoCommand>() == 64);
const _: () = assert!(align_of::<PtoCommand>() == 8);
const _: () = assert!(size_of::<ExcitationForecast>() == 1080);
const _: () = assert!(align_of::<ExcitationForecast>() == 8);

/// Service name of the sensor samples of WEC `wec_id`: `wec/{wec_id}/sensors`
/// (payload [`SensorSample`]).
pub fn sensors_service(wec_id: u32) -> String {
    format!("wec/{wec_id}/sensors")
}

/// Service name of the plant ground truth of WEC `wec_id`: `wec/{wec_id}/truth`
/// (payload [`PlantTruth`]).
pub fn truth_service(wec_id: u32) -> String {
    format!("wec/{wec_id}/truth")
}

/// Service name of the estimates of WEC `wec_id` by filter `kind`: `wec/{wec_id}/estimate/ekf`
/// or `wec/{wec_id}/estimate/kf` (payload [`Estimate`]).
pub fn estimate_service(wec_id: u32, kind: FilterKind) -> String {
    format!("wec/{wec_id}/estimate/{}", kind.as_str())
}

/// Service name of the f_ex forecasts of WEC `wec_id` by filter `kind`:
/// `wec/{wec_id}/forecast/ekf` or `wec/{wec_id}/forecast/kf` (payload [`ExcitationForecast`]).
pub fn forecast_service(wec_id: u32, kind: FilterKind) -> String {
    format!("wec/{wec_id}/forecast/{}", kind.as_str())
}

/// Service name of the power take-off commands of WEC `wec_id`: `wec/{wec_id}/pto/command`
/// (payload [`PtoCommand`]; published by a controller, applied by the plant).
pub fn pto_command_service(wec_id: u32) -> String {
    format!("wec/{wec_id}/pto/command")
}

/// Service name of the estimator heartbeat of WEC `wec_id` and filter `kind`:
/// `wec/{wec_id}/status/ekf` or `wec/{wec_id}/status/kf` (payload [`EstimatorStatus`]).
pub fn status_service(wec_id: u32, kind: FilterKind) -> String {
    format!("wec/{wec_id}/status/{}", kind.as_str())
}

/// The sensors' tick: an event service (no payload) that a publisher of many WECs' sensor
/// samples notifies once per period, after that period's last sample is sent. The estimator
/// daemon sleeps on it alone and then drains every WEC's `wec/{id}/sensors`, instead of being
/// woken once per WEC (`messages/README.md`, "Ticks").
pub const SENSORS_TICK_SERVICE: &str = "wec/tick/sensors";

/// The estimates' tick: the estimator daemon notifies it once per wake-up, after the last
/// estimate (and forecast) of that wake-up is sent; a reader of many WECs' estimates (a farm
/// controller, a probe, a gateway) sleeps on it and drains every `wec/{id}/estimate/{filter}`.
pub const ESTIMATES_TICK_SERVICE: &str = "wec/tick/estimates";

/// The farm's sensor batches: payload a slice of [`SensorSample`] (`[wec::SensorSample.v1]`),
/// one sample per period from each publisher of many WECs, holding one `SensorSample` per WEC
/// it serves (each names its `wec_id`), followed by a notification of
/// [`SENSORS_TICK_SERVICE`]. A daemon with `daemon.wake = "farm"` reads only this service: one
/// loan, one send and one receive per period instead of one per WEC (`messages/README.md`,
/// "Farm batches").
pub const FARM_SENSORS_SERVICE: &str = "wec/farm/sensors";

/// The farm's estimate batches of filter `kind`: `wec/farm/estimate/ekf` or
/// `wec/farm/estimate/kf`, payload a slice of [`Estimate`]: one sample per daemon pass (per
/// thread) holding every estimate of that pass, followed by a notification of
/// [`ESTIMATES_TICK_SERVICE`].
pub fn farm_estimate_service(kind: FilterKind) -> String {
    format!("wec/farm/estimate/{}", kind.as_str())
}

#[cfg(test)]
mod enum_tests {
    use super::*;

    #[test]
    fn wait_mode_names_and_wire_values_round_trip() {
        for mode in WaitMode::ALL {
            assert_eq!(WaitMode::from_u32(mode.as_u32()), Some(mode));
            assert_eq!(mode.as_str().parse::<WaitMode>(), Ok(mode));
            assert_eq!(mode.to_string(), mode.as_str());
        }
        assert_eq!(WaitMode::Event.as_u32(), WAIT_MODE_EVENT);
        assert_eq!(WaitMode::BusyPoll.as_u32(), WAIT_MODE_BUSY_POLL);
        assert_eq!(WaitMode::Predictive.as_u32(), WAIT_MODE_PREDICTIVE);
        assert_eq!(WaitMode::from_u32(0), None);
        assert!("spin".parse::<WaitMode>().is_err());
    }

    #[test]
    fn filter_kind_names_and_wire_values_round_trip() {
        for kind in FilterKind::ALL {
            assert_eq!(FilterKind::from_u32(kind.as_u32()), Some(kind));
            assert_eq!(kind.as_str().parse::<FilterKind>(), Ok(kind));
        }
    }
}

#[cfg(all(test, feature = "iceoryx2"))]
mod tests {
    use super::*;
    use core::mem::offset_of;

    fn type_name_of<T: ZeroCopySend>() -> &'static str {
        // SAFETY: `type_name` only returns the name set by the derive; the layout guarantee the
        // trait asks for is what the rest of this test module checks.
        unsafe { <T as ZeroCopySend>::type_name() }
    }

    #[test]
    fn sensor_sample_layout_matches_readme() {
        assert_eq!(size_of::<SensorSample>(), 48);
        assert_eq!(align_of::<SensorSample>(), 8);
        assert_eq!(offset_of!(SensorSample, seq), 0);
        assert_eq!(offset_of!(SensorSample, sample_time_ns), 8);
        assert_eq!(offset_of!(SensorSample, send_time_ns), 16);
        assert_eq!(offset_of!(SensorSample, z_m), 24);
        assert_eq!(offset_of!(SensorSample, f_em_n), 32);
        assert_eq!(offset_of!(SensorSample, wec_id), 40);
        assert_eq!(offset_of!(SensorSample, flags), 44);
        assert_eq!(type_name_of::<SensorSample>(), SensorSample::TYPE_NAME);
        assert_eq!(SensorSample::TYPE_NAME, "wec::SensorSample.v1");
    }

    #[test]
    fn estimate_layout_matches_readme() {
        assert_eq!(size_of::<Estimate>(), 120);
        assert_eq!(align_of::<Estimate>(), 8);
        assert_eq!(offset_of!(Estimate, seq), 0);
        assert_eq!(offset_of!(Estimate, sample_time_ns), 8);
        assert_eq!(offset_of!(Estimate, sensor_send_time_ns), 16);
        assert_eq!(offset_of!(Estimate, receive_time_ns), 24);
        assert_eq!(offset_of!(Estimate, send_time_ns), 32);
        assert_eq!(offset_of!(Estimate, f_ex_n), 40);
        assert_eq!(offset_of!(Estimate, v_mps), 48);
        assert_eq!(offset_of!(Estimate, z_m), 56);
        assert_eq!(offset_of!(Estimate, var_f_ex_n2), 64);
        assert_eq!(offset_of!(Estimate, var_v_m2ps2), 72);
        assert_eq!(offset_of!(Estimate, var_z_m2), 80);
        assert_eq!(offset_of!(Estimate, innovation_m), 88);
        assert_eq!(offset_of!(Estimate, nis), 96);
        assert_eq!(offset_of!(Estimate, wec_id), 104);
        assert_eq!(offset_of!(Estimate, filter_kind), 108);
        assert_eq!(offset_of!(Estimate, flags), 112);
        assert_eq!(offset_of!(Estimate, _reserved), 116);
        assert_eq!(type_name_of::<Estimate>(), Estimate::TYPE_NAME);
        assert_eq!(Estimate::TYPE_NAME, "wec::Estimate.v1");
    }

    #[test]
    fn plant_truth_layout_matches_readme() {
        assert_eq!(size_of::<PlantTruth>(), 80);
        assert_eq!(align_of::<PlantTruth>(), 8);
        assert_eq!(offset_of!(PlantTruth, seq), 0);
        assert_eq!(offset_of!(PlantTruth, sample_time_ns), 8);
        assert_eq!(offset_of!(PlantTruth, send_time_ns), 16);
        assert_eq!(offset_of!(PlantTruth, eta_m), 24);
        assert_eq!(offset_of!(PlantTruth, f_ex_n), 32);
        assert_eq!(offset_of!(PlantTruth, z_m), 40);
        assert_eq!(offset_of!(PlantTruth, v_mps), 48);
        assert_eq!(offset_of!(PlantTruth, f_em_n), 56);
        assert_eq!(offset_of!(PlantTruth, power_w), 64);
        assert_eq!(offset_of!(PlantTruth, wec_id), 72);
        assert_eq!(offset_of!(PlantTruth, flags), 76);
        assert_eq!(type_name_of::<PlantTruth>(), PlantTruth::TYPE_NAME);
        assert_eq!(PlantTruth::TYPE_NAME, "wec::PlantTruth.v2");
    }

    #[test]
    fn pto_command_layout_matches_readme() {
        assert_eq!(size_of::<PtoCommand>(), 64);
        assert_eq!(align_of::<PtoCommand>(), 8);
        assert_eq!(offset_of!(PtoCommand, seq), 0);
        assert_eq!(offset_of!(PtoCommand, source_seq), 8);
        assert_eq!(offset_of!(PtoCommand, sensor_send_time_ns), 16);
        assert_eq!(offset_of!(PtoCommand, send_time_ns), 24);
        assert_eq!(offset_of!(PtoCommand, force_n), 32);
        assert_eq!(offset_of!(PtoCommand, damping_n_s_per_m), 40);
        assert_eq!(offset_of!(PtoCommand, stiffness_n_per_m), 48);
        assert_eq!(offset_of!(PtoCommand, wec_id), 56);
        assert_eq!(offset_of!(PtoCommand, _reserved), 60);
        assert_eq!(type_name_of::<PtoCommand>(), PtoCommand::TYPE_NAME);
        assert_eq!(PtoCommand::TYPE_NAME, "wec::PtoCommand.v1");
    }

    #[test]
    fn excitation_forecast_layout_matches_readme() {
        assert_eq!(size_of::<ExcitationForecast>(), 1080);
        assert_eq!(align_of::<ExcitationForecast>(), 8);
        assert_eq!(offset_of!(ExcitationForecast, horizon_step_s), 32);
        assert_eq!(offset_of!(ExcitationForecast, f_ex_n), 40);
        assert_eq!(offset_of!(ExcitationForecast, var_f_ex_n2), 552);
        assert_eq!(offset_of!(ExcitationForecast, wec_id), 1064);
        assert_eq!(offset_of!(ExcitationForecast, filter_kind), 1068);
        assert_eq!(offset_of!(ExcitationForecast, horizon_count), 1072);
        assert_eq!(offset_of!(ExcitationForecast, flags), 1076);
        assert_eq!(
            type_name_of::<ExcitationForecast>(),
            ExcitationForecast::TYPE_NAME
        );
        assert_eq!(ExcitationForecast::TYPE_NAME, "wec::ExcitationForecast.v1");
    }

    #[test]
    fn forecast_horizons_stop_at_the_count_and_the_capacity() {
        let mut f = ExcitationForecast {
            horizon_step_s: 0.5,
            horizon_count: 3,
            ..Default::default()
        };
        f.f_ex_n[2] = 7.0;
        let h: Vec<_> = f.horizons().collect();
        assert_eq!(h, vec![(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (1.0, 7.0, 0.0)]);
        f.horizon_count = u32::MAX;
        assert_eq!(f.horizons().count(), FORECAST_MAX_HORIZONS);
    }

    #[test]
    fn estimator_status_layout_matches_readme() {
        assert_eq!(size_of::<EstimatorStatus>(), 152);
        assert_eq!(align_of::<EstimatorStatus>(), 8);
        assert_eq!(offset_of!(EstimatorStatus, send_time_ns), 0);
        assert_eq!(offset_of!(EstimatorStatus, uptime_ns), 8);
        assert_eq!(offset_of!(EstimatorStatus, received), 16);
        assert_eq!(offset_of!(EstimatorStatus, used), 24);
        assert_eq!(offset_of!(EstimatorStatus, rejected), 32);
        assert_eq!(offset_of!(EstimatorStatus, dropped), 40);
        assert_eq!(offset_of!(EstimatorStatus, gap_filled), 48);
        assert_eq!(offset_of!(EstimatorStatus, gated), 56);
        assert_eq!(offset_of!(EstimatorStatus, resets), 64);
        assert_eq!(offset_of!(EstimatorStatus, published), 72);
        assert_eq!(offset_of!(EstimatorStatus, last_seq), 80);
        assert_eq!(offset_of!(EstimatorStatus, last_sample_age_ns), 88);
        assert_eq!(offset_of!(EstimatorStatus, proc_p50_ns), 96);
        assert_eq!(offset_of!(EstimatorStatus, proc_p99_ns), 104);
        assert_eq!(offset_of!(EstimatorStatus, proc_max_ns), 112);
        assert_eq!(offset_of!(EstimatorStatus, input_rate_hz), 120);
        assert_eq!(offset_of!(EstimatorStatus, wec_id), 128);
        assert_eq!(offset_of!(EstimatorStatus, filter_kind), 132);
        assert_eq!(offset_of!(EstimatorStatus, flags), 136);
        assert_eq!(offset_of!(EstimatorStatus, wait_mode), 140);
        assert_eq!(offset_of!(EstimatorStatus, sample_period_ns), 144);
        assert_eq!(
            type_name_of::<EstimatorStatus>(),
            EstimatorStatus::TYPE_NAME
        );
        assert_eq!(EstimatorStatus::TYPE_NAME, "wec::EstimatorStatus.v2");
    }

    #[test]
    fn flag_bits_are_distinct_single_bits() {
        let groups: [&[u32]; 4] = [
            &[SENSOR_Z_VALID, SENSOR_F_EM_VALID],
            &[
                ESTIMATE_CONVERGING,
                ESTIMATE_GAP_FILLED,
                ESTIMATE_SAMPLE_REJECTED,
                ESTIMATE_UPDATE_GATED,
                ESTIMATE_FILTER_RESET,
                ESTIMATE_STALE_INPUT,
            ],
            &[
                STATUS_STALE_INPUT,
                STATUS_CONVERGING,
                STATUS_RT_DEGRADED,
                STATUS_SHUTTING_DOWN,
            ],
            &[
                TRUTH_PTO_ACTIVE,
                TRUTH_PTO_FALLBACK,
                TRUTH_PTO_SATURATED,
                TRUTH_COMMAND_REJECTED,
                TRUTH_COMMAND_CLAMPED,
                TRUTH_END_STOP,
            ],
        ];
        for group in groups {
            let mut seen = 0u32;
            for &bit in group {
                assert_eq!(bit.count_ones(), 1, "{bit:#x} is not a single bit");
                assert_eq!(seen & bit, 0, "{bit:#x} used twice");
                seen |= bit;
            }
        }
        // Pinned to the README.
        assert_eq!(ESTIMATE_STALE_INPUT, 0x20);
        assert_eq!(STATUS_SHUTTING_DOWN, 0x8);
        assert_eq!(TRUTH_END_STOP, 0x20);
    }

    #[test]
    fn filter_kind_round_trips() {
        for kind in FilterKind::ALL {
            assert_eq!(FilterKind::from_u32(kind.as_u32()), Some(kind));
            assert_eq!(kind.as_str().parse::<FilterKind>(), Ok(kind));
        }
        assert_eq!(FilterKind::Ekf.as_u32(), 1);
        assert_eq!(FilterKind::Kf.as_u32(), 2);
        assert_eq!(FilterKind::from_u32(0), None);
        assert_eq!(FilterKind::from_u32(3), None);
        assert!("ukf".parse::<FilterKind>().is_err());
        assert_eq!("EKF".parse::<FilterKind>(), Ok(FilterKind::Ekf));
    }

    #[test]
    fn service_names() {
        assert_eq!(sensors_service(3), "wec/3/sensors");
        assert_eq!(truth_service(3), "wec/3/truth");
        assert_eq!(estimate_service(3, FilterKind::Ekf), "wec/3/estimate/ekf");
        assert_eq!(estimate_service(3, FilterKind::Kf), "wec/3/estimate/kf");
        assert_eq!(status_service(0, FilterKind::Ekf), "wec/0/status/ekf");
        assert_eq!(status_service(0, FilterKind::Kf), "wec/0/status/kf");
        assert_eq!(pto_command_service(3), "wec/3/pto/command");
    }

    #[test]
    fn defaults_are_zero() {
        assert_eq!(SensorSample::default().flags, 0);
        assert_eq!(Estimate::default()._reserved, 0);
        assert_eq!(Estimate::default().filter_kind(), None);
    }
}
