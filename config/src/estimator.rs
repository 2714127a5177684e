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
    /// A gap of more missing samples than this resets the filter instead of predicting through it.
    pub max_gap_samples: u64,
    /// The input is stale after this many sensor periods without a sample.
    pub stale_after_periods: f64,
}

/// Tuning of one filter over the 7-state augmented model [z, v, q_r (4), f_ex].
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
    /// Process noise intensity of the f_ex random walk, N^2/s: the one that sets the filters'
    /// bandwidth.
    pub q_f_n2_per_s: f64,
    /// Variance of the z measurement noise R, m^2.
    pub r_z_m2: f64,
    /// Initial variance of z, m^2 (the first measurement replaces it by R).
    pub p0_z_m2: f64,
    /// Initial variance of v, m^2/s^2.
    pub p0_v_m2_per_s2: f64,
    /// Initial variance of each radiation state, (their unit)^2.
    pub p0_qr: f64,
    /// Initial variance of f_ex, N^2.
    pub p0_f_n2: f64,
    /// The estimate reports "converging" until sqrt(P[f_ex]) is below this and has settled.
    pub converged_std_f_ex_n: f64,
    /// Settled means: sqrt(P[f_ex]) changed by at most `settle_relative_change` of itself over
    /// one window of this length, s.
    pub settle_window_s: f64,
    /// See `settle_window_s` (a fraction, e.g. 0.01).
    pub settle_relative_change: f64,
}

impl FilterTuning {
    /// The names of the process noise intensities, in the state order [z, v, q_r1..q_r4, f_ex].
    pub const Q_KEYS: [&'static str; 7] = [
        "q_z_m2_per_s",
        "q_v_m2_per_s3",
        "q_qr_per_s",
        "q_qr_per_s",
        "q_qr_per_s",
        "q_qr_per_s",
        "q_f_n2_per_s",
    ];
    /// The names of the initial variances, in the state order.
    pub const P0_KEYS: [&'static str; 7] = [
        "p0_z_m2",
        "p0_v_m2_per_s2",
        "p0_qr",
        "p0_qr",
        "p0_qr",
        "p0_qr",
        "p0_f_n2",
    ];

    /// The process noise intensities in the state order [z, v, q_r1..q_r4, f_ex].
    pub fn q_diag(&self) -> [f64; 7] {
        let r = self.q_qr_per_s;
        [
            self.q_z_m2_per_s,
            self.q_v_m2_per_s3,
            r,
            r,
            r,
            r,
            self.q_f_n2_per_s,
        ]
    }

    /// The initial variances in the state order.
    pub fn p0_diag(&self) -> [f64; 7] {
        let r = self.p0_qr;
        [self.p0_z_m2, self.p0_v_m2_per_s2, r, r, r, r, self.p0_f_n2]
    }

    fn named_q(&self) -> [(&'static str, f64); 4] {
        [
            ("q_z_m2_per_s", self.q_z_m2_per_s),
            ("q_v_m2_per_s3", self.q_v_m2_per_s3),
            ("q_qr_per_s", self.q_qr_per_s),
            ("q_f_n2_per_s", self.q_f_n2_per_s),
        ]
    }

    fn named_p0(&self) -> [(&'static str, f64); 4] {
        [
            ("p0_z_m2", self.p0_z_m2),
            ("p0_v_m2_per_s2", self.p0_v_m2_per_s2),
            ("p0_qr", self.p0_qr),
            ("p0_f_n2", self.p0_f_n2),
        ]
    }
}

/// The shipped `config/estimator.toml`.
pub const BUILTIN_ESTIMATOR_TOML: &str = include_str!("../estimator.toml");

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self::from_toml(
            BUILTIN_ESTIMATOR_TOML,
            &Origin::Builtin("config/estimator.toml"),
        )
        .expect("the shipped config/estimator.toml is valid (tested)")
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
        }
        Ok(())
    }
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
    fn rejects_q_and_r_not_positive_definite() {
        let e = with(|t| t.replacen("q_f_n2_per_s = ", "q_f_n2_per_s = -", 1)).unwrap_err();
        assert!(e.to_string().contains("`ekf.q_f_n2_per_s` = -4"), "{e}");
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
