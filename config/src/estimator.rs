//! The estimator daemon's configuration (`config/estimator.toml`): which WECs and filters it
//! serves, how it waits, how it judges input, and the tuning of both filters.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Origin, Validator, parse_toml, read_file};
pub use wec_messages::{FilterKind, WaitMode};

/// The whole estimator configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    pub daemon: Daemon,
    pub input: InputRules,
    pub ekf: FilterTuning,
    pub kf: FilterTuning,
    /// The f_ex forecast published beside the estimates (`[forecast]`; the defaults when the
    /// table is absent).
    #[serde(default)]
    pub forecast: ForecastConfig,
}

/// Most horizons one `ExcitationForecast` carries (`wec_messages::FORECAST_MAX_HORIZONS`).
pub const FORECAST_MAX_HORIZONS: usize = wec_messages::FORECAST_MAX_HORIZONS;

/// The f_ex forecast: f_ex predicted at the horizons 0, `horizon_step_s`, 2 `horizon_step_s`,
/// ... up to `horizon_max_s`, with its variance, every `every_samples` estimates
/// (docs/model.md section 9.7), by the forecaster `method` names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForecastConfig {
    /// Publish forecasts at all (topic `wec/{id}/forecast/{filter}`).
    pub enabled: bool,
    /// The longest horizon, s (a multiple of `horizon_step_s`).
    pub horizon_max_s: f64,
    /// The spacing of the horizons, s.
    pub horizon_step_s: f64,
    /// One forecast per this many estimates (1: every sample).
    pub every_samples: u32,
    /// Which forecaster (absent: the default, autoregressive).
    #[serde(default)]
    pub method: ForecastMethod,
    /// The autoregressive model's order (past values per prediction; `method =
    /// "autoregressive"`).
    #[serde(default = "default_ar_order")]
    pub ar_order: usize,
    /// The autoregressive model's sample period, s: the f_ex estimates are decimated to it (a
    /// whole number of sensor periods).
    #[serde(default = "default_ar_sample_period_s")]
    pub ar_sample_period_s: f64,
    /// The memory of the model's fit, s: the time constant of the exponential forgetting of
    /// the recursive least squares.
    #[serde(default = "default_ar_memory_s")]
    pub ar_memory_s: f64,
    /// How often the coefficients are solved from the accumulated normal equations, s.
    #[serde(default = "default_ar_refit_period_s")]
    pub ar_refit_period_s: f64,
}

/// The forecaster of `[forecast] method`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForecastMethod {
    /// The filter's own excitation model propagated without measurements (the harmonic
    /// oscillators rotated forward; a random walk holds its value).
    Filter,
    /// An autoregressive model of the decimated f_ex estimates, fitted online by exponentially
    /// weighted least squares and iterated to each horizon (`wec_filters::forecaster`).
    #[default]
    Autoregressive,
}

impl ForecastMethod {
    /// The name as written in the toml.
    pub fn as_str(self) -> &'static str {
        match self {
            ForecastMethod::Filter => "filter",
            ForecastMethod::Autoregressive => "autoregressive",
        }
    }
}

/// The most past values an autoregressive forecaster may use.
pub const AR_MAX_ORDER: usize = 128;

fn default_ar_order() -> usize {
    ForecastConfig::default().ar_order
}
fn default_ar_sample_period_s() -> f64 {
    ForecastConfig::default().ar_sample_period_s
}
fn default_ar_memory_s() -> f64 {
    ForecastConfig::default().ar_memory_s
}
fn default_ar_refit_period_s() -> f64 {
    ForecastConfig::default().ar_refit_period_s
}

impl Default for ForecastConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            horizon_max_s: 8.0,
            horizon_step_s: 0.25,
            every_samples: 10,
            method: ForecastMethod::Autoregressive,
            ar_order: 64,
            ar_sample_period_s: 0.25,
            ar_memory_s: 600.0,
            ar_refit_period_s: 1.0,
        }
    }
}

impl ForecastConfig {
    /// The number of horizons, 0 included: `horizon_max_s / horizon_step_s + 1`.
    pub fn horizon_count(&self) -> usize {
        (self.horizon_max_s / self.horizon_step_s).round() as usize + 1
    }

    /// The horizons, s.
    pub fn horizons_s(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.horizon_count()).map(|j| j as f64 * self.horizon_step_s)
    }
}

/// The daemon's process settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Daemon {
    /// WEC ids served, one filter (or two) per WEC.
    pub wecs: Vec<u32>,
    /// Filters run per WEC, each on its own topic.
    pub filters: Vec<FilterKind>,
    /// How the daemon waits for samples.
    pub wait: WaitMode,
    /// iceoryx2 prefix isolating this deployment's services from any other on the machine.
    pub ipc_prefix: String,
    /// Period of the status message.
    pub status_period_s: f64,
    /// Period of the summary log line.
    pub log_period_s: f64,
    /// In predictive mode: wake this long before the next sample is due.
    pub predictive_margin_s: f64,
    /// What wakes the daemon: the sensors' tick (default) or each WEC's own topic.
    #[serde(default)]
    pub wake: Wake,
    /// Threads the WECs are spread over (each its own wait); 1 to [`MAX_DAEMON_THREADS`].
    #[serde(default = "one_thread")]
    pub threads: u32,
    /// Whether several threads are pinned, thread k to CPU k (`--cpu` always pins).
    #[serde(default)]
    pub pin_threads: PinThreads,
    /// Whether each estimate and status topic has its own event service the daemon notifies
    /// (`auto`, the default: yes up to [`TOPIC_EVENTS_AUTO_MAX_WECS`] WECs, no above).
    #[serde(default)]
    pub topic_events: TopicEvents,
}

/// Up to this many WECs per daemon `daemon.topic_events = "auto"` keeps the per-topic event
/// services: the size of a deployment whose one-WEC clients listen on their own topics, and
/// well within the open-file limit (three open files per topic and WEC).
pub const TOPIC_EVENTS_AUTO_MAX_WECS: usize = 256;

/// Whether the daemon notifies each estimate and status topic's own event service
/// (`daemon.topic_events`): `messages/README.md`, "Ticks".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TopicEvents {
    /// `on` up to [`TOPIC_EVENTS_AUTO_MAX_WECS`] WECs, `off` above.
    #[default]
    Auto,
    /// Every estimate and status topic has its event service, notified after each sample (and
    /// the estimates tick after each pass): a one-WEC client listens on its own topic.
    On,
    /// Only the estimates tick (`wec/tick/estimates`) is notified, after each pass that
    /// published estimates or heartbeats: clients follow the tick (or poll). Saves three open
    /// files per topic, six per WEC and filter.
    Off,
}

impl TopicEvents {
    /// The name used in files and on command lines.
    pub fn as_str(self) -> &'static str {
        match self {
            TopicEvents::Auto => "auto",
            TopicEvents::On => "on",
            TopicEvents::Off => "off",
        }
    }

    /// True if a daemon of `wecs` WECs opens and notifies the per-topic event services.
    pub fn enabled_for(self, wecs: usize) -> bool {
        match self {
            TopicEvents::Auto => wecs <= TOPIC_EVENTS_AUTO_MAX_WECS,
            TopicEvents::On => true,
            TopicEvents::Off => false,
        }
    }
}

/// Most threads of one daemon.
pub const MAX_DAEMON_THREADS: u32 = 64;

/// Whether the daemon's threads are pinned (`daemon.pin_threads`), thread k to CPU k.
///
/// A pinned thread waits for its CPU while another is idle; it pays when the daemon's threads
/// leave CPUs to the publisher and the clients, and costs when they do not. On a 2-core VM with
/// the publisher and a client beside a two-thread daemon, unpinned threads cut the sensor ->
/// estimator p99.9 at 1,000 WECs about in half (README, "Pinned or not").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PinThreads {
    /// Pinned if the threads are fewer than the CPUs this process may use, so that at least
    /// one CPU is left for everything else; unpinned otherwise.
    #[default]
    Auto,
    /// Always pinned (where permitted: a warning and the heartbeat's degraded flag if not).
    On,
    /// Never pinned: the scheduler places the threads.
    Off,
}

impl PinThreads {
    /// The name used in files and on command lines.
    pub fn as_str(self) -> &'static str {
        match self {
            PinThreads::Auto => "auto",
            PinThreads::On => "on",
            PinThreads::Off => "off",
        }
    }

    /// True if a daemon of `threads` threads (more than one) on `cpus` usable CPUs pins them.
    pub fn pins(self, threads: usize, cpus: usize) -> bool {
        match self {
            PinThreads::Auto => threads < cpus,
            PinThreads::On => true,
            PinThreads::Off => false,
        }
    }
}

fn one_thread() -> u32 {
    1
}

/// What wakes the estimator daemon (`daemon.wake`): `messages/README.md`, "Ticks".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Wake {
    /// One notification per period on `wec/tick/sensors`, sent by the publisher after the
    /// period's last sample, wakes the daemon, which then drains every WEC's sensors: one
    /// wake-up per period whatever the number of WECs. Every publisher of ours sends it; a
    /// publisher that does not is still read, at the wait's timeout (at most 10 sensor
    /// periods or 100 ms later), so it should use `per-topic`.
    #[default]
    Tick,
    /// Each WEC's own topic notifications wake the daemon (one wake-up per sample, at most
    /// 256 WECs per thread): for publishers that do not send the tick.
    PerTopic,
    /// Woken by `wec/tick/sensors` like `tick`, the daemon reads one batch per period from
    /// `wec/farm/sensors` (every WEC's sample in one slice) instead of one topic per WEC, and
    /// sends each pass's estimates as one batch on `wec/farm/estimate/{filter}` besides each
    /// WEC's own topic (sent there only while a subscriber is connected): for farms of
    /// hundreds of WECs, whose per-WEC loans and receives would fill a core.
    Farm,
}

impl Wake {
    /// The name used in files and on command lines.
    pub fn as_str(self) -> &'static str {
        match self {
            Wake::Tick => "tick",
            Wake::PerTopic => "per-topic",
            Wake::Farm => "farm",
        }
    }
}

fn default_suspend_gate_median_nis() -> f64 {
    2.0
}

/// What the daemon accepts as a sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputRules {
    /// |z| beyond this is physically impossible for the floater: the sample is rejected.
    pub max_abs_z_m: f64,
    /// |f_em| beyond this is physically impossible for the generator: the sample is rejected.
    pub max_abs_f_em_n: f64,
    /// An innovation whose NIS exceeds this skips the update (chi-square, 1 degree of freedom).
    pub nis_gate: f64,
    /// When the median NIS of one second's innovations exceeds this, the filter's noise is
    /// understated (a sensor noisier than R: every innovation is wide, where outliers are a few),
    /// and gating starves the filter of the tails of the real signal: the gate is suspended for
    /// the next second. A consistent filter's median NIS is 0.45 (chi-square, 1 dof).
    #[serde(default = "default_suspend_gate_median_nis")]
    pub suspend_gate_median_nis: f64,
    /// A gap of more missing samples than this resets the filter instead of predicting through it.
    pub max_gap_samples: u64,
    /// The input is stale after this many sensor periods without a sample.
    pub stale_after_periods: f64,
}

/// Tuning of one filter: process and measurement noise, initial variances, the settling rule,
/// the model of the excitation force and (EKF) the nonlinear forces' options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterTuning {
    /// Process noise intensity on z (continuous white noise), m^2/s. The filter's discrete Q_k
    /// is Ts times each intensity, so one tuning holds at every sensor rate.
    pub q_z_m2_per_s: f64,
    /// Process noise intensity on v (a white force per unit mass), m^2/s^3.
    pub q_v_m2_per_s3: f64,
    /// Process noise intensity on each of the four radiation states, (their unit)^2/s.
    pub q_qr_per_s: f64,
    /// Variance of the z measurement noise R, m^2.
    pub r_z_m2: f64,
    /// Initial variance of z, m^2 (the first measurement replaces it by R).
    pub p0_z_m2: f64,
    /// Initial variance of v, m^2/s^2.
    pub p0_v_m2_per_s2: f64,
    /// Initial variance of each radiation state, (their unit)^2.
    pub p0_qr: f64,
    /// The estimate reports "converging" until sqrt(P[f_ex]) is below this and has settled.
    pub converged_std_f_ex_n: f64,
    /// Settled means: sqrt(P[f_ex]) changed by at most `settle_relative_change` of itself over
    /// one window of this length, s.
    pub settle_window_s: f64,
    /// See `settle_window_s` (a fraction, e.g. 0.01).
    pub settle_relative_change: f64,
    /// How the filter models f_ex over time (`[ekf.excitation]`).
    pub excitation: Excitation,
    /// The EKF's options for the nonlinear forces (`[ekf.nonlinear]`): required for the EKF,
    /// rejected for the KF, whose model is linear.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nonlinear: Option<NonlinearOptions>,
    /// Matching the sensors' noise to the innovations (`[ekf.noise_adaptation]`); absent: the
    /// configured noise holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_adaptation: Option<NoiseAdaptation>,
}

/// The sensor-noise scale lambda the filter matches to its innovations: R and the white force
/// on v (`r_z_m2`, `q_v_m2_per_s3`, the two noises the sensors set: z's and f_em's) times
/// lambda, with lambda = (mean innovation^2 - mean predicted P[z][z]) / r_z_m2, means taken
/// with exponential forgetting over `time_constant_s` once the filter has converged, over the
/// updates the NIS gate let through, and lambda kept within [`min_scale`, `max_scale`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseAdaptation {
    /// The memory of the means, s.
    pub time_constant_s: f64,
    /// The smallest lambda (<= 1).
    pub min_scale: f64,
    /// The largest lambda (>= 1).
    pub max_scale: f64,
}

/// The filter's model of the excitation force (docs/model.md section 5). In TOML a table with
/// `model = "random-walk"` or `model = "harmonic"` and that model's keys, and no other.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawExcitation", into = "RawExcitation")]
pub enum Excitation {
    /// f_ex a random walk, one state (the paper's eq. 13).
    RandomWalk(RandomWalkTuning),
    /// f_ex the sum of N oscillators at fixed frequencies over the wave band, two states each.
    Harmonic(HarmonicTuning),
}

/// The excitation table as written: the model's name and every model's keys, so that an
/// unknown key is rejected (serde's tagged enums would let it through) and a key of the other
/// model is named.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExcitation {
    model: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    q_f_n2_per_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    p0_f_n2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    components: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    band_rad_per_s: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spacing: Option<Spacing>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    damping_ratio: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    q_n2_per_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    p0_n2: Option<f64>,
}

impl TryFrom<RawExcitation> for Excitation {
    type Error = String;

    fn try_from(r: RawExcitation) -> Result<Self, String> {
        let need = |v: Option<f64>, key: &str| {
            v.ok_or_else(|| format!("model = \"{}\" needs the key `{key}`", r.model))
        };
        let forbid = |present: bool, key: &str| {
            if present {
                Err(format!("`{key}` is not a key of model = \"{}\"", r.model))
            } else {
                Ok(())
            }
        };
        match r.model.as_str() {
            "random-walk" => {
                forbid(r.components.is_some(), "components")?;
                forbid(r.band_rad_per_s.is_some(), "band_rad_per_s")?;
                forbid(r.spacing.is_some(), "spacing")?;
                forbid(r.damping_ratio.is_some(), "damping_ratio")?;
                forbid(r.q_n2_per_s.is_some(), "q_n2_per_s")?;
                forbid(r.p0_n2.is_some(), "p0_n2")?;
                Ok(Excitation::RandomWalk(RandomWalkTuning {
                    q_f_n2_per_s: need(r.q_f_n2_per_s, "q_f_n2_per_s")?,
                    p0_f_n2: need(r.p0_f_n2, "p0_f_n2")?,
                }))
            }
            "harmonic" => {
                forbid(r.q_f_n2_per_s.is_some(), "q_f_n2_per_s")?;
                forbid(r.p0_f_n2.is_some(), "p0_f_n2")?;
                Ok(Excitation::Harmonic(HarmonicTuning {
                    components: r
                        .components
                        .ok_or("model = \"harmonic\" needs the key `components`")?,
                    band_rad_per_s: r
                        .band_rad_per_s
                        .ok_or("model = \"harmonic\" needs the key `band_rad_per_s`")?,
                    // absent: the equal bins of the configurations written before the key
                    spacing: r.spacing.unwrap_or(Spacing::Linear),
                    damping_ratio: need(r.damping_ratio, "damping_ratio")?,
                    q_n2_per_s: need(r.q_n2_per_s, "q_n2_per_s")?,
                    p0_n2: need(r.p0_n2, "p0_n2")?,
                }))
            }
            other => Err(format!(
                "model = \"{other}\": must be \"harmonic\" or \"random-walk\""
            )),
        }
    }
}

impl From<Excitation> for RawExcitation {
    fn from(e: Excitation) -> Self {
        let mut r = RawExcitation {
            model: String::new(),
            q_f_n2_per_s: None,
            p0_f_n2: None,
            components: None,
            band_rad_per_s: None,
            spacing: None,
            damping_ratio: None,
            q_n2_per_s: None,
            p0_n2: None,
        };
        match e {
            Excitation::RandomWalk(rw) => {
                r.model = "random-walk".into();
                r.q_f_n2_per_s = Some(rw.q_f_n2_per_s);
                r.p0_f_n2 = Some(rw.p0_f_n2);
            }
            Excitation::Harmonic(h) => {
                r.model = "harmonic".into();
                r.components = Some(h.components);
                r.band_rad_per_s = Some(h.band_rad_per_s);
                r.spacing = Some(h.spacing);
                r.damping_ratio = Some(h.damping_ratio);
                r.q_n2_per_s = Some(h.q_n2_per_s);
                r.p0_n2 = Some(h.p0_n2);
            }
        }
        r
    }
}

/// The random walk f_ex_k = f_ex_{k-1} + w_k.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomWalkTuning {
    /// Intensity of the random walk, N^2/s: the one that sets the filter's bandwidth.
    pub q_f_n2_per_s: f64,
    /// Initial variance of f_ex, N^2.
    pub p0_f_n2: f64,
}

/// The harmonic model: f_ex = sum of c_i, each [c_i, s_i] rotating at w_i and decaying by
/// exp(-zeta w_i Ts) per step, with white noise of intensity `q_n2_per_s` on both states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HarmonicTuning {
    /// Number of oscillators N, one of [`HARMONIC_COMPONENTS`].
    pub components: usize,
    /// [w_lo, w_hi], rad/s: the oscillators sit at the centres of N bins of this band.
    pub band_rad_per_s: [f64; 2],
    /// How the band is cut into the N bins (key `spacing`, optional: absent is `"linear"`).
    pub spacing: Spacing,
    /// zeta of every oscillator (0 = undamped; a little damping forgets old amplitude).
    pub damping_ratio: f64,
    /// Process noise intensity on each c_i and s_i, N^2/s.
    pub q_n2_per_s: f64,
    /// Initial variance of each c_i and s_i, N^2.
    pub p0_n2: f64,
}

/// The numbers of oscillators the filters are built for (static matrix sizes).
pub const HARMONIC_COMPONENTS: [usize; 5] = [4, 6, 8, 10, 12];

/// How a harmonic model's band is cut into its oscillators' bins.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Spacing {
    /// N bins of equal width; each oscillator at its bin's centre (w_lo + (i + 1/2) width).
    Linear,
    /// N bins of equal width in ln w (the same ratio w_hi/w_lo per bin); each oscillator at its
    /// bin's geometric centre, w_lo (w_hi/w_lo)^((i + 1/2)/N). A sea spectrum's width scales
    /// with its peak frequency, so this puts the same number of oscillators under a long
    /// swell's peak as under a short sea's (docs/model.md section 9.1).
    Geometric,
}

impl Spacing {
    /// The value as written in `estimator.toml`.
    pub fn as_str(self) -> &'static str {
        match self {
            Spacing::Linear => "linear",
            Spacing::Geometric => "geometric",
        }
    }
}

impl HarmonicTuning {
    /// The oscillators' frequencies: the centres of `components` bins of the band (equal in w
    /// or in ln w, by `spacing`), rad/s, ascending.
    pub fn frequencies_rad_per_s(&self) -> impl Iterator<Item = f64> + '_ {
        let [lo, hi] = self.band_rad_per_s;
        let n = self.components as f64;
        let (width, spacing) = ((hi - lo) / n, self.spacing);
        (0..self.components).map(move |i| match spacing {
            Spacing::Linear => lo + (i as f64 + 0.5) * width,
            Spacing::Geometric => lo * (hi / lo).powf((i as f64 + 0.5) / n),
        })
    }
}

/// The friction law the EKF models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionModel {
    /// The device's Coulomb + Stribeck + viscous law (`config/wec.toml`) with sign(v) replaced by
    /// tanh(k v), k = `friction_sharpness_s_per_m`.
    Smooth,
    /// No friction in the filter's model.
    None,
    /// The smooth law scaled by a factor the filter estimates online, a state of its own
    /// (harmonic excitation model only): the device's friction known to some tens of percent,
    /// or a friction that wears. The scale starts at 1 (the data sheet), with variance
    /// `friction_scale_p0`, and walks with intensity `friction_scale_q_per_s`; it is kept
    /// at or above 0.
    Estimated,
}

/// How the EKF's smooth sign of v, tanh(k v), takes the filter's own uncertainty of v.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionSign {
    /// tanh(k v) with k = `friction_sharpness_s_per_m` at every step.
    #[default]
    Fixed,
    /// The sign's expectation under the filter's uncertainty of v (v ~ N(v^, P_vv)):
    /// tanh(k_e v) with k_e = k / sqrt(1 + (pi/2) k^2 P_vv), so a sign the filter cannot
    /// resolve is not applied as if it could (harmonic excitation model only).
    Expected,
}

impl FrictionSign {
    /// The name as in `estimator.toml`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Expected => "expected",
        }
    }
}

/// The velocity the EKF's drag acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DragVelocity {
    /// v - v_f, with the water's heave velocity v_f rebuilt from the harmonic model's states
    /// (as the plant and the sea do). Needs `excitation.model = "harmonic"`.
    Relative,
    /// v alone (v_f = 0: the paper's approximation).
    Absolute,
}

/// The EKF's options for the nonlinear forces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NonlinearOptions {
    /// Which friction law the filter models.
    pub friction: FrictionModel,
    /// k in tanh(k v), s/m (the paper's alpha; the plant's is sharper still).
    pub friction_sharpness_s_per_m: f64,
    /// The velocity the drag acts on.
    pub drag_velocity: DragVelocity,
    /// Whether the smooth sign takes the filter's uncertainty of v (absent: "fixed").
    #[serde(default)]
    pub friction_sign: FrictionSign,
    /// With `friction = "estimated"` (required then, rejected otherwise): the intensity of the
    /// random walk of the friction scale, 1/s (the scale is dimensionless).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_scale_q_per_s: Option<f64>,
    /// With `friction = "estimated"` (required then, rejected otherwise): the initial variance
    /// of the friction scale, which starts at 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_scale_p0: Option<f64>,
}

impl NonlinearOptions {
    /// Whether the filter estimates a friction scale (one state more).
    pub fn estimates_friction(&self) -> bool {
        self.friction == FrictionModel::Estimated
    }
}

impl FilterTuning {
    /// Every noise intensity with its key, for checks and reports.
    pub fn named_q(&self) -> Vec<(&'static str, f64)> {
        let mut q = vec![
            ("q_z_m2_per_s", self.q_z_m2_per_s),
            ("q_v_m2_per_s3", self.q_v_m2_per_s3),
            ("q_qr_per_s", self.q_qr_per_s),
        ];
        match &self.excitation {
            Excitation::RandomWalk(rw) => q.push(("excitation.q_f_n2_per_s", rw.q_f_n2_per_s)),
            Excitation::Harmonic(h) => q.push(("excitation.q_n2_per_s", h.q_n2_per_s)),
        }
        q
    }

    /// Every initial variance with its key.
    pub fn named_p0(&self) -> Vec<(&'static str, f64)> {
        let mut p = vec![
            ("p0_z_m2", self.p0_z_m2),
            ("p0_v_m2_per_s2", self.p0_v_m2_per_s2),
            ("p0_qr", self.p0_qr),
        ];
        match &self.excitation {
            Excitation::RandomWalk(rw) => p.push(("excitation.p0_f_n2", rw.p0_f_n2)),
            Excitation::Harmonic(h) => p.push(("excitation.p0_n2", h.p0_n2)),
        }
        p
    }

    /// The excitation model's name as configured ("random-walk", "harmonic").
    pub fn excitation_name(&self) -> &'static str {
        match self.excitation {
            Excitation::RandomWalk(_) => "random-walk",
            Excitation::Harmonic(_) => "harmonic",
        }
    }
}

/// The shipped `config/estimator.toml`.
pub const BUILTIN_ESTIMATOR_TOML: &str = include_str!("../estimator.toml");
/// The shipped `config/estimator-random-walk.toml`: the paper's random-walk excitation model,
/// the baseline the harmonic default is compared with.
pub const RANDOM_WALK_ESTIMATOR_TOML: &str = include_str!("../estimator-random-walk.toml");

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self::from_toml(
            BUILTIN_ESTIMATOR_TOML,
            &Origin::Builtin("config/estimator.toml"),
        )
        .expect("the shipped config/estimator.toml is valid (tested)")
    }
}

impl EstimatorConfig {
    /// The shipped random-walk configuration (`config/estimator-random-walk.toml`).
    pub fn random_walk() -> Self {
        Self::from_toml(
            RANDOM_WALK_ESTIMATOR_TOML,
            &Origin::Builtin("config/estimator-random-walk.toml"),
        )
        .expect("the shipped config/estimator-random-walk.toml is valid (tested)")
    }
}

/// Highest WEC id the service names topics for.
pub const MAX_WEC_ID: u32 = 9999;

impl EstimatorConfig {
    /// Parses and validates a TOML text.
    pub fn from_toml(text: &str, origin: &Origin) -> Result<Self, ConfigError> {
        let cfg: Self = parse_toml(text, origin)?;
        cfg.validate(origin)?;
        Ok(cfg)
    }

    /// Loads and validates a file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let (text, origin) = read_file(path)?;
        Self::from_toml(&text, &origin)
    }

    /// The file if given, else the built-in default.
    pub fn load_or_default(path: Option<&std::path::Path>) -> Result<Self, ConfigError> {
        path.map_or_else(|| Ok(Self::default()), Self::load)
    }

    /// The tuning of one filter.
    pub fn tuning(&self, filter: FilterKind) -> &FilterTuning {
        match filter {
            FilterKind::Ekf => &self.ekf,
            FilterKind::Kf => &self.kf,
        }
    }

    /// Checks every rule.
    pub fn validate(&self, origin: &Origin) -> Result<(), ConfigError> {
        let v = Validator { origin };
        let d = &self.daemon;
        v.check(
            !d.wecs.is_empty(),
            "daemon.wecs",
            "[]",
            "must list at least one WEC id",
        )?;
        for (i, id) in d.wecs.iter().enumerate() {
            v.check(
                *id <= MAX_WEC_ID,
                &format!("daemon.wecs[{i}]"),
                id,
                &format!("must be a WEC id within 0 ..= {MAX_WEC_ID}"),
            )?;
            v.check(
                !d.wecs[..i].contains(id),
                &format!("daemon.wecs[{i}]"),
                id,
                "must not repeat a WEC id",
            )?;
        }
        v.check(
            !d.filters.is_empty(),
            "daemon.filters",
            "[]",
            "must list \"ekf\", \"kf\" or both",
        )?;
        v.check(
            d.filters.len() == 1 || d.filters[0] != d.filters[1],
            "daemon.filters",
            format!("{:?}", d.filters),
            "must not repeat a filter",
        )?;
        validate_prefix(&v, "daemon.ipc_prefix", &d.ipc_prefix)?;
        v.check(
            (1..=MAX_DAEMON_THREADS).contains(&d.threads),
            "daemon.threads",
            d.threads,
            &format!("must be within 1 ..= {MAX_DAEMON_THREADS}"),
        )?;
        v.check(
            d.threads as usize <= d.wecs.len(),
            "daemon.threads",
            d.threads,
            &format!("must not exceed the number of WECs ({})", d.wecs.len()),
        )?;
        v.within("daemon.status_period_s", d.status_period_s, 0.01, 60.0, "s")?;
        v.within("daemon.log_period_s", d.log_period_s, 0.1, 3600.0, "s")?;
        v.within(
            "daemon.predictive_margin_s",
            d.predictive_margin_s,
            0.0,
            0.01,
            "s",
        )?;

        let inp = &self.input;
        v.positive("input.max_abs_z_m", inp.max_abs_z_m, "m")?;
        v.positive("input.max_abs_f_em_n", inp.max_abs_f_em_n, "N")?;
        v.positive("input.nis_gate", inp.nis_gate, "(chi-square, 1 dof)")?;
        v.positive(
            "input.suspend_gate_median_nis",
            inp.suspend_gate_median_nis,
            "(chi-square, 1 dof)",
        )?;
        v.check(
            inp.max_gap_samples >= 1,
            "input.max_gap_samples",
            inp.max_gap_samples,
            "must be >= 1",
        )?;
        v.within(
            "input.stale_after_periods",
            inp.stale_after_periods,
            1.0,
            1e6,
            "sensor periods",
        )?;

        for (name, t) in [("ekf", &self.ekf), ("kf", &self.kf)] {
            validate_tuning(&v, name, t)?;
        }
        validate_forecast(&v, &self.forecast)
    }
}

/// The rules of `[forecast]`.
fn validate_forecast(v: &Validator<'_>, f: &ForecastConfig) -> Result<(), ConfigError> {
    v.within("forecast.horizon_step_s", f.horizon_step_s, 1e-3, 60.0, "s")?;
    v.within("forecast.horizon_max_s", f.horizon_max_s, 0.0, 600.0, "s")?;
    let steps = f.horizon_max_s / f.horizon_step_s;
    v.check(
        (steps - steps.round()).abs() < 1e-9 * steps.max(1.0),
        "forecast.horizon_max_s",
        f.horizon_max_s,
        &format!(
            "must be a whole multiple of forecast.horizon_step_s = {}",
            f.horizon_step_s
        ),
    )?;
    v.check(
        f.horizon_count() <= FORECAST_MAX_HORIZONS,
        "forecast.horizon_max_s",
        f.horizon_max_s,
        &format!(
            "gives {} horizons at forecast.horizon_step_s = {}; a forecast carries at most {FORECAST_MAX_HORIZONS}",
            f.horizon_count(),
            f.horizon_step_s
        ),
    )?;
    v.check(
        f.every_samples >= 1,
        "forecast.every_samples",
        f.every_samples,
        "must be >= 1",
    )?;
    v.check(
        (1..=AR_MAX_ORDER).contains(&f.ar_order),
        "forecast.ar_order",
        f.ar_order,
        &format!("must be within 1 ..= {AR_MAX_ORDER}"),
    )?;
    v.within(
        "forecast.ar_sample_period_s",
        f.ar_sample_period_s,
        1e-4,
        2.0,
        "s",
    )?;
    v.check(
        f.ar_memory_s.is_finite() && f.ar_memory_s >= 10.0 * f.ar_sample_period_s * f.ar_order as f64 && f.ar_memory_s <= 86_400.0,
        "forecast.ar_memory_s",
        f.ar_memory_s,
        &format!(
            "must be within 10 x forecast.ar_order x forecast.ar_sample_period_s = {} s and 86400 s (the fit needs many more samples than coefficients)",
            10.0 * f.ar_sample_period_s * f.ar_order as f64
        ),
    )?;
    v.within(
        "forecast.ar_refit_period_s",
        f.ar_refit_period_s,
        0.0,
        600.0,
        "s",
    )
}

/// The rules of one filter's tuning (`name` is "ekf" or "kf").
fn validate_tuning(v: &Validator<'_>, name: &str, t: &FilterTuning) -> Result<(), ConfigError> {
    for (key, q) in t.named_q() {
        v.check(
            q.is_finite() && q > 0.0,
            &format!("{name}.{key}"),
            q,
            "must be a finite number > 0 (Q must be positive definite)",
        )?;
    }
    v.check(
        t.r_z_m2.is_finite() && t.r_z_m2 > 0.0,
        &format!("{name}.r_z_m2"),
        t.r_z_m2,
        "must be a finite number of m^2 > 0 (R must be positive definite)",
    )?;
    for (key, p) in t.named_p0() {
        v.check(
            p.is_finite() && p > 0.0,
            &format!("{name}.{key}"),
            p,
            "must be a finite number > 0 (P0 must be positive definite)",
        )?;
    }
    v.positive(
        &format!("{name}.converged_std_f_ex_n"),
        t.converged_std_f_ex_n,
        "N",
    )?;
    v.within(
        &format!("{name}.settle_window_s"),
        t.settle_window_s,
        0.001,
        60.0,
        "s",
    )?;
    v.within(
        &format!("{name}.settle_relative_change"),
        t.settle_relative_change,
        1e-9,
        1.0,
        "(fraction)",
    )?;
    if let Excitation::Harmonic(h) = &t.excitation {
        v.check(
            HARMONIC_COMPONENTS.contains(&h.components),
            &format!("{name}.excitation.components"),
            h.components,
            &format!("must be one of {HARMONIC_COMPONENTS:?}"),
        )?;
        let [lo, hi] = h.band_rad_per_s;
        v.check(
            lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi && hi <= 20.0,
            &format!("{name}.excitation.band_rad_per_s"),
            format!("[{lo}, {hi}]"),
            "must be [w_lo, w_hi] with 0 < w_lo < w_hi <= 20 rad/s",
        )?;
        v.within(
            &format!("{name}.excitation.damping_ratio"),
            h.damping_ratio,
            0.0,
            0.5,
            "",
        )?;
    }
    if let Some(a) = &t.noise_adaptation {
        v.within(
            &format!("{name}.noise_adaptation.time_constant_s"),
            a.time_constant_s,
            1.0,
            3600.0,
            "s",
        )?;
        v.check(
            a.min_scale.is_finite() && 0.0 < a.min_scale && a.min_scale <= 1.0,
            &format!("{name}.noise_adaptation.min_scale"),
            a.min_scale,
            "must be a finite number within 0 < min_scale <= 1",
        )?;
        v.within(
            &format!("{name}.noise_adaptation.max_scale"),
            a.max_scale,
            1.0,
            1.0e4,
            "",
        )?;
    }
    match (name, &t.nonlinear) {
        ("kf", Some(_)) => v.check(
            false,
            "kf.nonlinear",
            "{ ... }",
            "the KF's model is linear (no drag, no friction): remove [kf.nonlinear]",
        )?,
        ("ekf", None) => v.check(
            false,
            "ekf.nonlinear",
            "(missing)",
            "is required: friction, friction_sharpness_s_per_m, drag_velocity",
        )?,
        (_, Some(n)) => {
            v.positive(
                &format!("{name}.nonlinear.friction_sharpness_s_per_m"),
                n.friction_sharpness_s_per_m,
                "s/m",
            )?;
            v.check(
                n.drag_velocity == DragVelocity::Absolute
                    || matches!(t.excitation, Excitation::Harmonic(_)),
                &format!("{name}.nonlinear.drag_velocity"),
                "\"relative\"",
                "needs excitation.model = \"harmonic\" (a random walk has no wave to take v_f from)",
            )?;
            v.check(
                n.friction_sign == FrictionSign::Fixed
                    || matches!(t.excitation, Excitation::Harmonic(_)),
                &format!("{name}.nonlinear.friction_sign"),
                "\"expected\"",
                "needs excitation.model = \"harmonic\" (the random-walk EKF is the paper's)",
            )?;
            let estimated = n.estimates_friction();
            v.check(
                !estimated || matches!(t.excitation, Excitation::Harmonic(_)),
                &format!("{name}.nonlinear.friction"),
                "\"estimated\"",
                "needs excitation.model = \"harmonic\"",
            )?;
            for (key, value, unit) in [
                ("friction_scale_q_per_s", n.friction_scale_q_per_s, "1/s"),
                ("friction_scale_p0", n.friction_scale_p0, "(dimensionless)"),
            ] {
                let key = format!("{name}.nonlinear.{key}");
                match (estimated, value) {
                    (true, Some(x)) => v.positive(&key, x, unit)?,
                    (true, None) => v.check(
                        false,
                        &key,
                        "(missing)",
                        "is required with friction = \"estimated\"",
                    )?,
                    (false, Some(x)) => v.check(
                        false,
                        &key,
                        x,
                        "applies to friction = \"estimated\" only: remove it",
                    )?,
                    (false, None) => {}
                }
            }
        }
        _ => {}
    }
    Ok(())
}

/// The iceoryx2 prefix: a short file-name-safe word.
pub(crate) fn validate_prefix(
    v: &Validator<'_>,
    key: &str,
    prefix: &str,
) -> Result<(), ConfigError> {
    v.check(
        !prefix.is_empty()
            && prefix.len() <= 32
            && prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'),
        key,
        format!("{prefix:?}"),
        "must be 1 to 32 characters of A-Z, a-z, 0-9, '_' or '-'",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(edit: impl Fn(&str) -> String) -> Result<EstimatorConfig, ConfigError> {
        EstimatorConfig::from_toml(
            &edit(BUILTIN_ESTIMATOR_TOML),
            &Origin::File("e.toml".into()),
        )
    }

    #[test]
    fn shipped_file_equals_default() {
        let disk = EstimatorConfig::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("estimator.toml"),
        )
        .unwrap();
        assert_eq!(disk, EstimatorConfig::default());
        assert_eq!(disk.daemon.filters, vec![FilterKind::Ekf]);
    }

    #[test]
    fn forecast_table_rules_and_default() {
        let shipped = EstimatorConfig::default().forecast;
        assert_eq!(shipped, ForecastConfig::default());
        assert_eq!(shipped.horizon_count(), 33);
        assert_eq!(shipped.horizons_s().last(), Some(8.0));
        // Absent: the defaults.
        let t = BUILTIN_ESTIMATOR_TOML;
        let cut = &t[..t.find("\n[forecast]").unwrap()];
        let without = EstimatorConfig::from_toml(cut, &Origin::File("e.toml".into())).unwrap();
        assert_eq!(without.forecast, shipped);
        let e = with(|t| t.replace("horizon_max_s = 8.0", "horizon_max_s = 8.1")).unwrap_err();
        assert!(
            e.to_string().contains("`forecast.horizon_max_s` = 8.1")
                && e.to_string().contains("whole multiple"),
            "{e}"
        );
        let e = with(|t| t.replace("horizon_max_s = 8.0", "horizon_max_s = 20.0")).unwrap_err();
        assert!(e.to_string().contains("81 horizons"), "{e}");
        let e = with(|t| t.replace("every_samples = 10", "every_samples = 0")).unwrap_err();
        assert!(
            e.to_string().contains("`forecast.every_samples` = 0"),
            "{e}"
        );
        let e = with(|t| t.replace("every_samples = 10", "every_samples = 10\nhorizons = 3"))
            .unwrap_err();
        assert!(e.to_string().contains("horizons"), "unknown key: {e}");
        let e = with(|t| t.replace("horizon_step_s = 0.25", "horizon_step_s = 0.0")).unwrap_err();
        assert!(
            e.to_string().contains("`forecast.horizon_step_s` = 0"),
            "{e}"
        );
    }

    #[test]
    fn forecast_method_and_ar_keys() {
        let shipped = EstimatorConfig::default().forecast;
        assert_eq!(shipped.method, ForecastMethod::Autoregressive);
        // Files written before the keys existed still load, with the defaults.
        let old = with(|t| {
            t.lines()
                .filter(|l| !l.starts_with("method =") && !l.starts_with("ar_"))
                .collect::<Vec<_>>()
                .join("\n")
        })
        .unwrap();
        assert_eq!(old.forecast, shipped);
        let filter =
            with(|t| t.replace("method = \"autoregressive\"", "method = \"filter\"")).unwrap();
        assert_eq!(filter.forecast.method, ForecastMethod::Filter);
        let e = with(|t| t.replace("method = \"autoregressive\"", "method = \"ar\"")).unwrap_err();
        assert!(
            e.to_string().contains("ar") && e.to_string().contains("autoregressive"),
            "{e}"
        );
        let e = with(|t| t.replace("ar_order = 64", "ar_order = 0")).unwrap_err();
        assert!(
            e.to_string()
                .contains("`forecast.ar_order` = 0: must be within 1 ..= 128"),
            "{e}"
        );
        let e = with(|t| t.replace("ar_order = 64", "ar_order = 129")).unwrap_err();
        assert!(e.to_string().contains("`forecast.ar_order` = 129"), "{e}");
        let e = with(|t| t.replace("ar_sample_period_s = 0.25", "ar_sample_period_s = -1.0"))
            .unwrap_err();
        assert!(
            e.to_string().contains("`forecast.ar_sample_period_s` = -1"),
            "{e}"
        );
        let e = with(|t| t.replace("ar_memory_s = 600.0", "ar_memory_s = 100.0")).unwrap_err();
        assert!(
            e.to_string().contains("`forecast.ar_memory_s` = 100")
                && e.to_string().contains("160 s"),
            "{e}"
        );
        let e =
            with(|t| t.replace("ar_refit_period_s = 1.0", "ar_refit_period_s = inf")).unwrap_err();
        assert!(
            e.to_string().contains("`forecast.ar_refit_period_s` = inf"),
            "{e}"
        );
        let e = with(|t| t.replace("ar_order = 64", "ar_order = 64\nar_ridge = 1e-9")).unwrap_err();
        assert!(e.to_string().contains("ar_ridge"), "unknown key: {e}");
    }

    #[test]
    fn wake_and_threads_rules_and_defaults() {
        let d = EstimatorConfig::default().daemon;
        assert_eq!((d.wake, d.threads), (Wake::Tick, 1));
        assert_eq!(d.pin_threads, PinThreads::Auto);
        // Absent keys: the defaults (files written before they existed still load).
        let old = with(|t| {
            t.replace("wake = \"tick\"", "")
                .replace("threads = 1 ", "")
                .replace("pin_threads = \"auto\"", "")
                .replace("topic_events = \"auto\"", "")
        })
        .unwrap();
        assert_eq!(old.daemon.pin_threads, PinThreads::Auto);
        let off = with(|t| t.replace("pin_threads = \"auto\"", "pin_threads = \"off\"")).unwrap();
        assert_eq!(off.daemon.pin_threads, PinThreads::Off);
        // a boolean is refused, with the file and the key's line
        let e = with(|t| t.replace("pin_threads = \"auto\"", "pin_threads = true")).unwrap_err();
        let line = 1 + BUILTIN_ESTIMATOR_TOML
            .lines()
            .position(|l| l.starts_with("pin_threads"))
            .unwrap();
        let text = e.to_string();
        assert!(
            text.contains("e.toml") && text.contains(&format!("line {line},")),
            "{text}"
        );
        let e =
            with(|t| t.replace("pin_threads = \"auto\"", "pin_threads = \"always\"")).unwrap_err();
        assert!(e.to_string().contains("always"), "{e}");
        // auto: pinned only while a CPU is left over
        assert!(PinThreads::Auto.pins(2, 4) && PinThreads::Auto.pins(3, 4));
        assert!(!PinThreads::Auto.pins(2, 2) && !PinThreads::Auto.pins(4, 2));
        assert!(PinThreads::On.pins(2, 2) && !PinThreads::Off.pins(2, 8));
        assert_eq!(old.daemon.topic_events, TopicEvents::Auto);
        assert_eq!((old.daemon.wake, old.daemon.threads), (Wake::Tick, 1));
        assert_eq!(d.topic_events, TopicEvents::Auto);
        assert!(TopicEvents::Auto.enabled_for(TOPIC_EVENTS_AUTO_MAX_WECS));
        assert!(!TopicEvents::Auto.enabled_for(TOPIC_EVENTS_AUTO_MAX_WECS + 1));
        assert!(TopicEvents::On.enabled_for(10_000) && !TopicEvents::Off.enabled_for(1));
        let off = with(|t| t.replace("topic_events = \"auto\"", "topic_events = \"off\"")).unwrap();
        assert_eq!(off.daemon.topic_events, TopicEvents::Off);
        let per_topic = with(|t| t.replace("wake = \"tick\"", "wake = \"per-topic\"")).unwrap();
        assert_eq!(per_topic.daemon.wake, Wake::PerTopic);
        let e = with(|t| t.replace("wake = \"tick\"", "wake = \"each\"")).unwrap_err();
        assert!(e.to_string().contains("each"), "{e}");
        let e = with(|t| t.replace("threads = 1 ", "threads = 2 ")).unwrap_err();
        assert!(
            e.to_string()
                .contains("`daemon.threads` = 2: must not exceed the number of WECs (1)"),
            "{e}"
        );
        let e = with(|t| t.replace("threads = 1 ", "threads = 0 ")).unwrap_err();
        assert!(e.to_string().contains("`daemon.threads` = 0"), "{e}");
    }

    #[test]
    fn rejects_q_and_r_not_positive_definite() {
        let e = with(|t| t.replacen("q_n2_per_s = ", "q_n2_per_s = -", 1)).unwrap_err();
        assert!(
            e.to_string()
                .contains("`ekf.excitation.q_n2_per_s` = -4680000"),
            "{e}"
        );
        let e = with(|t| t.replacen("[ekf]\n", "[ekf]\nq_diag = [1.0]\n", 1)).unwrap_err();
        assert!(
            e.to_string().contains("q_diag"),
            "the old array key is an unknown key: {e}"
        );
        let e = with(|t| t.replacen("r_z_m2 = ", "r_z_m2 = -", 1)).unwrap_err();
        assert!(e.to_string().contains("`ekf.r_z_m2` = -"), "{e}");
        assert!(e.to_string().contains("R must be positive definite"), "{e}");
    }

    #[test]
    fn an_estimated_friction_needs_its_keys_and_the_harmonic_model() {
        let shipped = EstimatorConfig::default();
        let n = shipped.ekf.nonlinear.as_ref().unwrap();
        assert!(n.estimates_friction());
        assert_eq!(
            (n.friction_scale_q_per_s, n.friction_scale_p0),
            (Some(1e-6), Some(0.25))
        );
        let e = with(|t| t.replace("friction_scale_p0 = 0.25\n", "")).unwrap_err();
        assert!(
            e.to_string().contains(
                "`ekf.nonlinear.friction_scale_p0` = (missing): is required with friction = \"estimated\""
            ),
            "{e}"
        );
        let e =
            with(|t| t.replace("friction = \"estimated\"", "friction = \"smooth\"")).unwrap_err();
        assert!(
            e.to_string()
                .contains("`ekf.nonlinear.friction_scale_q_per_s` = 0.000001: applies to friction = \"estimated\" only"),
            "{e}"
        );
        let e = with(|t| {
            t.replace(
                "friction_scale_q_per_s = 1.0e-6",
                "friction_scale_q_per_s = 0.0",
            )
        })
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("`ekf.nonlinear.friction_scale_q_per_s` = 0"),
            "{e}"
        );
        let smooth = with(|t| {
            t.replace("friction = \"estimated\"", "friction = \"smooth\"")
                .replace("friction_scale_q_per_s = 1.0e-6\n", "")
                .replace("friction_scale_p0 = 0.25\n", "")
        })
        .unwrap();
        assert!(!smooth.ekf.nonlinear.unwrap().estimates_friction());
        let rw = RANDOM_WALK_ESTIMATOR_TOML.replace(
            "friction = \"smooth\"",
            "friction = \"estimated\"\nfriction_scale_q_per_s = 1e-6\nfriction_scale_p0 = 0.25",
        );
        let e = EstimatorConfig::from_toml(&rw, &Origin::File("rw.toml".into())).unwrap_err();
        assert!(
            e.to_string().contains(
                "`ekf.nonlinear.friction` = \"estimated\": needs excitation.model = \"harmonic\""
            ),
            "{e}"
        );
    }

    #[test]
    fn noise_adaptation_is_optional_and_bounded() {
        let shipped = EstimatorConfig::default();
        let a = shipped.ekf.noise_adaptation.as_ref().unwrap();
        assert_eq!(
            (a.time_constant_s, a.min_scale, a.max_scale),
            (30.0, 0.25, 100.0)
        );
        assert!(shipped.kf.noise_adaptation.is_some());
        assert!(
            EstimatorConfig::random_walk()
                .ekf
                .noise_adaptation
                .is_none()
        );
        let e = with(|t| t.replacen("min_scale = 0.25", "min_scale = 2.0", 1)).unwrap_err();
        assert!(
            e.to_string()
                .contains("`ekf.noise_adaptation.min_scale` = 2: must be a finite number within 0 < min_scale <= 1"),
            "{e}"
        );
        let e = with(|t| t.replacen("max_scale = 100.0", "max_scale = 0.5", 1)).unwrap_err();
        assert!(
            e.to_string()
                .contains("`ekf.noise_adaptation.max_scale` = 0.5"),
            "{e}"
        );
        let e =
            with(|t| t.replacen("time_constant_s = 30.0", "time_constant_s = 0.1", 1)).unwrap_err();
        assert!(
            e.to_string()
                .contains("`ekf.noise_adaptation.time_constant_s` = 0.1"),
            "{e}"
        );
        let e = with(|t| t.replacen("max_scale = 100.0", "max_scale = 100.0\nfloor = 1.0", 1))
            .unwrap_err();
        assert!(e.to_string().contains("floor"), "unknown key: {e}");
        let held = with(|t| {
            t.replace(
                "[ekf.noise_adaptation]\ntime_constant_s = 30.0\nmin_scale = 0.25\nmax_scale = 100.0\n",
                "",
            )
        })
        .unwrap();
        assert!(held.ekf.noise_adaptation.is_none() && held.kf.noise_adaptation.is_some());
    }

    #[test]
    fn excitation_models_and_their_rules() {
        let rw = EstimatorConfig::random_walk();
        assert_eq!(rw.ekf.excitation_name(), "random-walk");
        assert_eq!(EstimatorConfig::default().ekf.excitation_name(), "harmonic");
        let e = with(|t| t.replacen("components = 12", "components = 7", 1)).unwrap_err();
        assert!(
            e.to_string()
                .contains("`ekf.excitation.components` = 7: must be one of [4, 6, 8, 10, 12]"),
            "{e}"
        );
        let e = with(|t| {
            t.replacen(
                "band_rad_per_s = [0.4, 2.0]",
                "band_rad_per_s = [2.0, 0.4]",
                1,
            )
        })
        .unwrap_err();
        assert!(
            e.to_string().contains("ekf.excitation.band_rad_per_s"),
            "{e}"
        );
        let e = with(|t| {
            t.replacen(
                "model = \"harmonic\"\ncomponents",
                "model = \"ar\"\ncomponents",
                1,
            )
        })
        .unwrap_err();
        assert!(
            e.to_string().contains("ar"),
            "an unknown model is named: {e}"
        );
        let e = with(|t| t.replacen("p0_n2 = ", "p0_n = 1.0\np0_n2 = ", 1)).unwrap_err();
        assert!(
            e.to_string().contains("p0_n"),
            "an unknown key is named: {e}"
        );
        let e = with(|t| format!("{t}\n[kf.nonlinear]\nfriction = \"none\"\nfriction_sharpness_s_per_m = 1.0\ndrag_velocity = \"absolute\"\n"))
            .unwrap_err();
        assert!(e.to_string().contains("`kf.nonlinear`"), "{e}");
        let e = EstimatorConfig::from_toml(
            &RANDOM_WALK_ESTIMATOR_TOML.replace(
                "drag_velocity = \"absolute\"",
                "drag_velocity = \"relative\"",
            ),
            &Origin::File("e.toml".into()),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("`ekf.nonlinear.drag_velocity`")
                && e.to_string().contains("harmonic"),
            "{e}"
        );
    }

    #[test]
    fn friction_sign_key() {
        let shipped = with(|t| t.to_string()).unwrap();
        let n = shipped.ekf.nonlinear.as_ref().unwrap();
        assert_eq!(n.friction_sign, FrictionSign::Expected);
        // absent: the fixed sharpness the key's older files meant
        let old = with(|t| t.replace("friction_sign = \"expected\"\n", "")).unwrap();
        let o = old.ekf.nonlinear.as_ref().unwrap();
        assert_eq!(o.friction_sign, FrictionSign::Fixed);
        assert_eq!(FrictionSign::Fixed.as_str(), "fixed");
        // a round trip keeps it
        let text = toml::to_string(&shipped).unwrap();
        assert!(text.contains("friction_sign = \"expected\""), "{text}");
        // a value it does not know is named
        let e = with(|t| t.replace("friction_sign = \"expected\"", "friction_sign = \"mean\""))
            .unwrap_err();
        assert!(
            e.to_string().contains("mean") && e.to_string().contains("expected"),
            "{e}"
        );
        // the random-walk EKF is the paper's
        let e = EstimatorConfig::from_toml(
            &RANDOM_WALK_ESTIMATOR_TOML.replace(
                "drag_velocity = \"absolute\"",
                "drag_velocity = \"absolute\"\nfriction_sign = \"expected\"",
            ),
            &Origin::File("e.toml".into()),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("`ekf.nonlinear.friction_sign`")
                && e.to_string().contains("harmonic"),
            "{e}"
        );
    }

    /// The shipped text with the EKF's `spacing` line (if any) replaced by `line` (or removed).
    fn with_ekf_spacing(line: Option<&str>) -> Result<EstimatorConfig, ConfigError> {
        with(|t| {
            let kept: Vec<&str> = t.lines().filter(|l| !l.starts_with("spacing =")).collect();
            let mut out = Vec::new();
            let mut done = false;
            for l in kept {
                out.push(l.to_string());
                if !done && l.starts_with("band_rad_per_s =") {
                    if let Some(line) = line {
                        out.push(line.to_string());
                    }
                    done = true;
                }
            }
            out.join("\n")
        })
    }

    fn ekf_harmonic(c: &EstimatorConfig) -> &HarmonicTuning {
        match &c.ekf.excitation {
            Excitation::Harmonic(h) => h,
            Excitation::RandomWalk(_) => panic!("the shipped EKF is harmonic"),
        }
    }

    #[test]
    fn harmonic_spacing_key() {
        // absent: the equal bins the key's older files meant
        let lin = with_ekf_spacing(None).unwrap();
        let h = ekf_harmonic(&lin).clone();
        assert_eq!(h.spacing, Spacing::Linear);
        let [lo, hi] = h.band_rad_per_s;
        let w: Vec<f64> = h.frequencies_rad_per_s().collect();
        let width = (hi - lo) / h.components as f64;
        assert!((w[0] - (lo + width / 2.0)).abs() < 1e-12, "{w:?}");
        assert!(w.windows(2).all(|p| (p[1] - p[0] - width).abs() < 1e-12));
        // geometric: a constant ratio, the first at lo (hi/lo)^(1/2N), the last at hi (lo/hi)^(1/2N)
        let geo = with_ekf_spacing(Some("spacing = \"geometric\"")).unwrap();
        let g = ekf_harmonic(&geo).clone();
        assert_eq!(g.spacing, Spacing::Geometric);
        let w: Vec<f64> = g.frequencies_rad_per_s().collect();
        let n = g.components as f64;
        let ratio = (hi / lo).powf(1.0 / n);
        assert!((w[0] - lo * ratio.sqrt()).abs() < 1e-12, "{w:?}");
        assert!((w[w.len() - 1] - hi / ratio.sqrt()).abs() < 1e-12, "{w:?}");
        assert!(w.windows(2).all(|p| (p[1] / p[0] - ratio).abs() < 1e-12));
        // the same band and count otherwise; a round trip keeps it
        assert_eq!(g.components, h.components);
        let text = toml::to_string(&geo).unwrap();
        let back = EstimatorConfig::from_toml(&text, &Origin::File("r.toml".into())).unwrap();
        assert_eq!(ekf_harmonic(&back).spacing, Spacing::Geometric);
        assert_eq!(
            with_ekf_spacing(Some("spacing = \"linear\"")).unwrap().ekf,
            lin.ekf
        );
        assert!(text.contains("spacing = \"geometric\""), "{text}");
        // a value it does not know is named
        let e = with_ekf_spacing(Some("spacing = \"log\"")).unwrap_err();
        assert!(
            e.to_string().contains("log") && e.to_string().contains("geometric"),
            "{e}"
        );
        // not a key of the random walk
        let e = EstimatorConfig::from_toml(
            &RANDOM_WALK_ESTIMATOR_TOML.replacen(
                "q_f_n2_per_s =",
                "spacing = \"linear\"\nq_f_n2_per_s =",
                1,
            ),
            &Origin::File("e.toml".into()),
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("`spacing` is not a key of model = \"random-walk\""),
            "{e}"
        );
    }

    #[test]
    fn rejects_wec_id_out_of_range_and_bad_prefix() {
        let e = with(|t| t.replace("wecs = [0]", "wecs = [0, 10000]")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "e.toml: `daemon.wecs[1]` = 10000: must be a WEC id within 0 ..= 9999"
        );
        let e = with(|t| t.replace("ipc_prefix = \"wec_\"", "ipc_prefix = \"a/b\"")).unwrap_err();
        assert!(
            e.to_string().contains("`daemon.ipc_prefix` = \"a/b\""),
            "{e}"
        );
    }

    #[test]
    fn wait_mode_parses_its_names() {
        for m in [WaitMode::Event, WaitMode::BusyPoll, WaitMode::Predictive] {
            assert_eq!(m.as_str().parse::<WaitMode>().unwrap(), m);
        }
        assert!("spin".parse::<WaitMode>().is_err());
    }
}
