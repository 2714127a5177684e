//! `wec-eval tune`: the filters' noise (and the harmonic model's size, band and spacing) from sensor
//! records alone, without the true f_ex (docs/model.md section 9.4).
//!
//! **Criterion: maximum likelihood of the innovations.** For a (locally) linear-Gaussian filter
//! the innovation e_k = z_k - z_k^- has variance S_k, and the log-likelihood of the record
//! given the noise parameters is -1/2 sum(ln(2 pi S_k) + e_k^2 / S_k). Tuning maximises its
//! mean per sample, over every record given, after the first `transient_s` of each. A q too
//! small makes the filter lag (large e_k against small S_k); a q too large inflates S_k: the
//! likelihood peaks between, and it needs no truth.
//!
//! **Search.** Coordinate ascent in log10 of each continuous parameter (the excitation model's
//! q, then the white force on v, then R), with steps of 1, 1/2 and 1/4 decade; then, for the
//! harmonic model, each oscillator count of [`HARMONIC_COMPONENTS`] and a few bands, each with
//! both spacings, at the continuous optimum; then one more continuous pass. Every evaluation runs the filter
//! over every record; records are spread over threads.

use std::path::PathBuf;
use std::time::Instant;

use wec_config::estimator::{
    Excitation, FrictionModel, HARMONIC_COMPONENTS, HarmonicTuning, Spacing,
};
use wec_config::{EstimatorConfig, FilterKind, FilterTuning, WecConfig};
use wec_filters::{BuildError, Filter, StateEstimator};
use wec_model::HydroTable;

use crate::batch::{self, BatchError, SensorRecord};

/// The bands tried for a harmonic model, rad/s: the default wave band, a lower and a wider one.
pub const BANDS_RAD_PER_S: [[f64; 2]; 4] = [[0.3, 2.5], [0.2, 2.0], [0.3, 3.0], [0.4, 2.0]];

/// The spacings tried for a harmonic model's oscillators over each band.
pub const SPACINGS: [Spacing; 2] = [Spacing::Linear, Spacing::Geometric];

/// What to tune.
#[derive(Debug, Clone)]
pub struct TuneOptions {
    /// The sensor records.
    pub sensors: Vec<PathBuf>,
    /// Which filters to tune.
    pub filters: Vec<FilterKind>,
    /// The configuration to start from (and to write back with the tuned sections).
    pub base: EstimatorConfig,
    /// The WEC (its sensor period is replaced by the records').
    pub wec: WecConfig,
    /// The floater's table.
    pub hydro: HydroTable,
    /// Seconds of each record not scored by the criterion (the filter's start).
    pub transient_s: f64,
    /// Whether to search the harmonic model's size and band too.
    pub search_structure: bool,
}

/// One tuned filter.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// Which filter.
    pub filter: FilterKind,
    /// Its tuning.
    pub tuning: FilterTuning,
    /// Mean innovation log-likelihood per sample at the optimum.
    pub log_likelihood: f64,
    /// The same for the starting tuning.
    pub start_log_likelihood: f64,
    /// Criterion evaluations.
    pub evaluations: usize,
}

/// A tuning that cannot be done.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// A record cannot be read.
    #[error(transparent)]
    Batch(#[from] BatchError),
    /// The starting tuning does not make a filter.
    #[error("{0}")]
    Build(#[from] BuildError),
    /// A usage error.
    #[error("{0}")]
    Usage(String),
}

/// One record, ready to replay: the rows in sequence and the WEC at its period.
struct Replay {
    wec: WecConfig,
    z_m: Vec<f64>,
    f_em_n: Vec<f64>,
    /// Samples missing before each row (0 but after a gap).
    gap: Vec<u32>,
    skip: usize,
}

fn load(path: &std::path::Path, opts: &TuneOptions) -> Result<Replay, TuneError> {
    let rec: SensorRecord = batch::read_sensors(path).map_err(BatchError::from)?;
    let keep = batch::in_sequence(&rec, opts.base.input.max_gap_samples);
    let period_s = batch::sensor_period_s(&rec, &keep).map_err(BatchError::from)?;
    let wec = batch::wec_at_period(&opts.wec, period_s).map_err(BatchError::from)?;
    let mut r = Replay {
        wec,
        z_m: Vec::with_capacity(rec.len()),
        f_em_n: Vec::with_capacity(rec.len()),
        gap: Vec::with_capacity(rec.len()),
        skip: (opts.transient_s / period_s) as usize,
    };
    let mut last: Option<u64> = None;
    for i in (0..rec.len()).filter(|&i| keep[i]) {
        let (z, f) = (rec.z_m[i], rec.f_em_n[i]);
        if !(z.is_finite() && f.is_finite()) {
            continue;
        }
        let gap = last.map_or(0, |l| rec.seq[i].saturating_sub(l + 1).min(1000) as u32);
        last = Some(rec.seq[i]);
        r.z_m.push(z);
        r.f_em_n.push(f);
        r.gap.push(gap);
    }
    if r.z_m.len() <= r.skip + 100 {
        return Err(TuneError::Usage(format!(
            "{}: {} usable rows: the criterion needs more than the {} s transient plus 100 samples",
            path.display(),
            r.z_m.len(),
            opts.transient_s
        )));
    }
    Ok(r)
}

/// Mean innovation log-likelihood per sample of `tuning` over one record; -inf when the
/// filter cannot be built or diverges.
fn log_likelihood(
    r: &Replay,
    hydro: &HydroTable,
    kind: FilterKind,
    tuning: &FilterTuning,
) -> (f64, usize) {
    let Ok(mut f) = Filter::new(kind, &r.wec, hydro, tuning, r.wec.sensors.period_s) else {
        return (f64::NEG_INFINITY, 0);
    };
    let mut sum = 0.0;
    let mut n = 0usize;
    let mut u_prev = 0.0;
    let ln_2pi = (2.0 * std::f64::consts::PI).ln();
    for k in 0..r.z_m.len() {
        for _ in 0..r.gap[k] {
            f.predict(u_prev);
        }
        f.predict(u_prev);
        let upd = f.update(r.z_m[k], f64::INFINITY);
        u_prev = r.f_em_n[k];
        if k >= r.skip {
            let s = upd.innovation_variance_m2;
            if !(s.is_finite() && s > 0.0) {
                return (f64::NEG_INFINITY, 0);
            }
            sum += -0.5 * (ln_2pi + s.ln() + upd.innovation_m * upd.innovation_m / s);
            n += 1;
        }
    }
    if f.health().is_err() {
        return (f64::NEG_INFINITY, 0);
    }
    (sum, n)
}

/// The criterion over every record (in parallel): mean log-likelihood per sample.
fn criterion(
    records: &[Replay],
    hydro: &HydroTable,
    kind: FilterKind,
    tuning: &FilterTuning,
) -> f64 {
    let parts: Vec<(f64, usize)> = std::thread::scope(|s| {
        let handles: Vec<_> = records
            .iter()
            .map(|r| s.spawn(move || log_likelihood(r, hydro, kind, tuning)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or((f64::NEG_INFINITY, 0)))
            .collect()
    });
    let (sum, n) = parts
        .iter()
        .fold((0.0, 0usize), |(s, n), (a, b)| (s + a, n + b));
    if n == 0 {
        f64::NEG_INFINITY
    } else {
        sum / n as f64
    }
}

/// The smallest gain of the criterion (per sample) that moves a parameter: below it the
/// likelihood is flat and the parameter does not matter.
pub const MIN_GAIN: f64 = 1e-6;

/// The continuous parameters searched, as (name, getter, setter) on log10 of the value; the
/// getter gives `None` where the parameter is not part of the tuning (the EKF's friction
/// options in the KF, the friction scale's noise where it is not estimated).
type Param = (
    &'static str,
    fn(&FilterTuning) -> Option<f64>,
    fn(&mut FilterTuning, f64),
);

fn excitation_q(t: &FilterTuning) -> f64 {
    match &t.excitation {
        Excitation::RandomWalk(rw) => rw.q_f_n2_per_s,
        Excitation::Harmonic(h) => h.q_n2_per_s,
    }
}

fn set_excitation_q(t: &mut FilterTuning, q: f64) {
    match &mut t.excitation {
        Excitation::RandomWalk(rw) => rw.q_f_n2_per_s = q,
        Excitation::Harmonic(h) => h.q_n2_per_s = q,
    }
}

const PARAMS: [Param; 5] = [
    (
        "excitation q (N^2/s)",
        |t| Some(excitation_q(t)),
        set_excitation_q,
    ),
    (
        "q_v_m2_per_s3",
        |t| Some(t.q_v_m2_per_s3),
        |t, v| t.q_v_m2_per_s3 = v,
    ),
    ("r_z_m2", |t| Some(t.r_z_m2), |t, v| t.r_z_m2 = v),
    (
        "friction_sharpness_s_per_m",
        |t| {
            t.nonlinear
                .as_ref()
                .filter(|n| n.friction != FrictionModel::None)
                .map(|n| n.friction_sharpness_s_per_m)
        },
        |t, v| {
            if let Some(n) = &mut t.nonlinear {
                n.friction_sharpness_s_per_m = v;
            }
        },
    ),
    (
        "friction_scale_q_per_s",
        |t| t.nonlinear.as_ref().and_then(|n| n.friction_scale_q_per_s),
        |t, v| {
            if let Some(n) = &mut t.nonlinear {
                n.friction_scale_q_per_s = Some(v);
            }
        },
    ),
];

struct Search<'a> {
    records: &'a [Replay],
    hydro: &'a HydroTable,
    kind: FilterKind,
    evaluations: usize,
    started: Instant,
}

impl Search<'_> {
    /// The criterion of `t` with its configured noise held (no `noise_adaptation`: the noise
    /// the search picks is the noise the filter starts from, and the adaptation, which the
    /// written configuration keeps, would otherwise rescale it and flatten the likelihood).
    fn score(&mut self, t: &FilterTuning) -> f64 {
        self.evaluations += 1;
        let mut held = t.clone();
        held.noise_adaptation = None;
        criterion(self.records, self.hydro, self.kind, &held)
    }

    fn report(&self, what: &str, best: f64) {
        eprintln!(
            "  [{:>5.0} s] {} {:<28} log-likelihood {best:.6} per sample ({} evaluations)",
            self.started.elapsed().as_secs_f64(),
            self.kind.as_str(),
            what,
            self.evaluations
        );
    }

    /// Coordinate ascent over the continuous parameters.
    fn continuous(&mut self, t: &mut FilterTuning, mut best: f64) -> f64 {
        for step in [1.0, 0.5, 0.25] {
            for (name, get, set) in PARAMS {
                // (a parameter the tuning does not have is skipped)
                while let Some(x) = get(t).map(f64::log10) {
                    let mut moved = false;
                    for dir in [1.0, -1.0] {
                        let mut c = t.clone();
                        set(&mut c, 10f64.powf(x + dir * step));
                        let s = self.score(&c);
                        // a gain below MIN_GAIN is flat ground: stop walking this way
                        if s > best + MIN_GAIN {
                            (best, *t, moved) = (s, c, true);
                            let value = get(t).unwrap_or(f64::NAN);
                            self.report(&format!("{name} = {value:.3e}"), best);
                            break;
                        }
                    }
                    if !moved {
                        break;
                    }
                }
            }
        }
        best
    }

    /// Each oscillator count, band and spacing at the current noise.
    fn structure(&mut self, t: &mut FilterTuning, mut best: f64) -> f64 {
        let Excitation::Harmonic(h0) = &t.excitation else {
            return best;
        };
        let h0: HarmonicTuning = h0.clone();
        for n in HARMONIC_COMPONENTS {
            for band in BANDS_RAD_PER_S {
                for spacing in SPACINGS {
                    if n == h0.components && band == h0.band_rad_per_s && spacing == h0.spacing {
                        continue;
                    }
                    let mut c = t.clone();
                    if let Excitation::Harmonic(h) = &mut c.excitation {
                        h.components = n;
                        h.band_rad_per_s = band;
                        h.spacing = spacing;
                        // the same total variance spread over n oscillators
                        h.q_n2_per_s = h0.q_n2_per_s * h0.components as f64 / n as f64;
                    }
                    let s = self.score(&c);
                    if s > best {
                        (best, *t) = (s, c);
                        self.report(
                            &format!("{n} oscillators, {band:?} rad/s, {}", spacing.as_str()),
                            best,
                        );
                    }
                }
            }
        }
        best
    }
}

/// Tunes each filter of `opts.filters` and returns them in that order.
pub fn tune(opts: &TuneOptions) -> Result<Vec<Tuned>, TuneError> {
    if opts.sensors.is_empty() {
        return Err(TuneError::Usage(
            "--sensors: give at least one record".into(),
        ));
    }
    if !(opts.transient_s.is_finite() && opts.transient_s >= 0.0) {
        return Err(TuneError::Usage(format!(
            "--transient {}: must be a finite number of seconds >= 0",
            opts.transient_s
        )));
    }
    let records = opts
        .sensors
        .iter()
        .map(|p| load(p, opts))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = Vec::new();
    for &kind in &opts.filters {
        let mut t = opts.base.tuning(kind).clone();
        // the starting tuning must build: its errors are the user's to see
        Filter::new(
            kind,
            &records[0].wec,
            &opts.hydro,
            &t,
            records[0].wec.sensors.period_s,
        )?;
        let mut search = Search {
            records: &records,
            hydro: &opts.hydro,
            kind,
            evaluations: 0,
            started: Instant::now(),
        };
        let start = search.score(&t);
        search.report("start", start);
        let mut best = search.continuous(&mut t, start);
        if opts.search_structure {
            best = search.structure(&mut t, best);
            best = search.continuous(&mut t, best);
        }
        search.report("done", best);
        out.push(Tuned {
            filter: kind,
            tuning: t,
            log_likelihood: best,
            start_log_likelihood: start,
            evaluations: search.evaluations,
        });
    }
    Ok(out)
}

/// The configuration to write: the base with the tuned filters' sections replaced.
pub fn tuned_config(base: &EstimatorConfig, tuned: &[Tuned]) -> EstimatorConfig {
    let mut cfg = base.clone();
    for t in tuned {
        match t.filter {
            FilterKind::Ekf => cfg.ekf = t.tuning.clone(),
            FilterKind::Kf => cfg.kf = t.tuning.clone(),
        }
    }
    cfg
}

/// The TOML text of a tuned configuration, with a header saying how it was made.
pub fn config_text(cfg: &EstimatorConfig, tuned: &[Tuned], sensors: &[PathBuf]) -> String {
    let mut head = String::from(
        "# Written by `wec-eval tune`: the noise intensities (and, for a harmonic model, the\n\
         # oscillator count, band and spacing) that maximise the mean innovation log-likelihood per sample\n\
         # over these sensor records (no truth used):\n",
    );
    for p in sensors {
        head.push_str(&format!("#   {}\n", p.display()));
    }
    for t in tuned {
        head.push_str(&format!(
            "# {}: log-likelihood {:.6} per sample (start {:.6}), {} evaluations\n",
            t.filter.as_str(),
            t.log_likelihood,
            t.start_log_likelihood,
            t.evaluations
        ));
    }
    head.push_str("# Every key is documented in config/estimator.toml.\n\n");
    let body = toml::to_string(cfg).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"));
    head + &body
}
