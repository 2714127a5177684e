//! The sea: the JONSWAP spectrum (IEC TS 62600-2 form), its seeded random-phase synthesis, and
//! the fast synthesizer that gives the plant the elevation eta, the surface velocity v_f and the
//! true excitation force f_ex at every sensor sample (docs/model.md section 4).
//!
//! # Synthesis
//! `eta(t) = sum_i a_i cos(omega_i t + phi_i)` with `N` components, one per equal-width bin of
//! `[f_min, f_max]`; each frequency is jittered uniformly within its bin and each phase is uniform
//! in `[0, 2 pi)`, both drawn from the sea seed (ChaCha8), so a record never repeats and every run
//! is reproducible. `a_i = sqrt(2 S(f_i) df)`.
//!
//! # Excitation
//! Capytaine's convention (`config/hydro/README.md`): a component `a cos(omega t + phi)` causes
//! `Re{F(omega) a exp(-i (omega t + phi))} = a (Re F cos(omega t + phi) + Im F sin(omega t + phi))`.
//!
//! # Speed
//! Evaluating several hundred cosines at every RK4 stage is far too slow for the real-time
//! targets. [`WaveSynthesizer`] keeps each component as a unit phasor `c_i = exp(i (omega_i t +
//! phi_i))`, advances it by one complex multiplication per sensor sample, and re-synchronises it
//! to the exact `sin_cos` every [`RESYNC_SAMPLES`] samples so that rounding cannot drift. Per sample
//! it returns eta, v_f, f_ex and the time derivatives of v_f and f_ex, from which the plant
//! interpolates (cubic Hermite) within the sensor period: the wave content is below 1 Hz, so over
//! one sensor period (<= 10 ms) the interpolation error is below 1e-8 of the amplitude.

use std::f64::consts::TAU;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wec_config::scenario::SeaState;
use wec_model::HydroTable;

/// The JONSWAP spectrum in the IEC TS 62600-2 form:
/// `S(f) = C (Hs^2/4)(5/4) Tp^-4 f^-5 exp(-1.25 (Tp f)^-4) gamma^exp(-(f - f_p)^2 / (2 sigma^2 f_p^2))`,
/// `sigma = 0.07` below `f_p` and `0.09` above, `C = 1 - 0.287 ln(gamma)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jonswap {
    /// Significant wave height Hs.
    pub hs_m: f64,
    /// Peak period Tp.
    pub tp_s: f64,
    /// Peak enhancement factor gamma.
    pub gamma: f64,
}

impl Jonswap {
    /// The spectrum of a scenario's sea state.
    pub fn from_sea(sea: &SeaState) -> Self {
        Self {
            hs_m: sea.hs_m,
            tp_s: sea.tp_s,
            gamma: sea.gamma,
        }
    }

    /// f_p = 1 / Tp.
    pub fn peak_frequency_hz(&self) -> f64 {
        1.0 / self.tp_s
    }

    /// S(f), m^2/Hz (zero for f <= 0).
    pub fn density_m2_per_hz(&self, f_hz: f64) -> f64 {
        if f_hz <= 0.0 {
            return 0.0;
        }
        let fp = self.peak_frequency_hz();
        let sigma = if f_hz <= fp { 0.07 } else { 0.09 };
        let c = 1.0 - 0.287 * self.gamma.ln();
        let r = (f_hz - fp) / (sigma * fp);
        let tp4 = self.tp_s.powi(4);
        c * (self.hs_m * self.hs_m / 4.0) * 1.25 / tp4
            * f_hz.powi(-5)
            * (-1.25 / (tp4 * f_hz.powi(4))).exp()
            * self.gamma.powf((-0.5 * r * r).exp())
    }

    /// S(omega) = S(f) / (2 pi), m^2 s/rad.
    pub fn density_m2_s_per_rad(&self, omega_rad_s: f64) -> f64 {
        self.density_m2_per_hz(omega_rad_s / TAU) / TAU
    }

    /// m0 = integral of S(f) over `[f_lo, f_hi]` (composite Simpson, 20000 intervals).
    pub fn moment0_m2(&self, f_lo_hz: f64, f_hi_hz: f64) -> f64 {
        let n = 20_000;
        let h = (f_hi_hz - f_lo_hz) / n as f64;
        let mut sum = self.density_m2_per_hz(f_lo_hz) + self.density_m2_per_hz(f_hi_hz);
        for i in 1..n {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            sum += w * self.density_m2_per_hz(f_lo_hz + i as f64 * h);
        }
        sum * h / 3.0
    }
}

/// One regular wave component, `eta = a cos(omega t + phi)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveComponent {
    /// a.
    pub amplitude_m: f64,
    /// omega.
    pub omega_rad_s: f64,
    /// phi.
    pub phase_rad: f64,
}

/// A long-crested wave field at the buoy: a sum of regular components.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveField {
    components: Vec<WaveComponent>,
}

impl WaveField {
    /// The seeded JONSWAP sea of a scenario (see the module documentation).
    pub fn jonswap(sea: &SeaState) -> Self {
        let spectrum = Jonswap::from_sea(sea);
        let fp = spectrum.peak_frequency_hz();
        let f_lo = sea.f_min_over_fp * fp;
        let f_hi = sea.f_max_over_fp * fp;
        let n = sea.components as usize;
        let df = (f_hi - f_lo) / n as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(sea.seed);
        let components = (0..n)
            .map(|i| {
                let jitter: f64 = rng.random();
                let phase_rad = TAU * rng.random::<f64>();
                let f = f_lo + (i as f64 + jitter) * df;
                WaveComponent {
                    amplitude_m: (2.0 * spectrum.density_m2_per_hz(f) * df).sqrt(),
                    omega_rad_s: TAU * f,
                    phase_rad,
                }
            })
            .collect();
        Self { components }
    }

    /// A single regular wave.
    pub fn regular(amplitude_m: f64, omega_rad_s: f64, phase_rad: f64) -> Self {
        Self::from_components(vec![WaveComponent {
            amplitude_m,
            omega_rad_s,
            phase_rad,
        }])
    }

    /// Still water (for free-decay tests).
    pub fn calm() -> Self {
        Self::from_components(Vec::new())
    }

    /// Any set of components.
    pub fn from_components(components: Vec<WaveComponent>) -> Self {
        Self { components }
    }

    /// The components.
    pub fn components(&self) -> &[WaveComponent] {
        &self.components
    }

    /// The lowest and highest component frequency (None for still water).
    pub fn omega_range_rad_s(&self) -> Option<(f64, f64)> {
        let mut it = self.components.iter().map(|c| c.omega_rad_s);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), w| (lo.min(w), hi.max(w))))
    }

    /// The variance of the synthesised elevation, sum a_i^2 / 2 (its m0).
    pub fn variance_m2(&self) -> f64 {
        self.components
            .iter()
            .map(|c| 0.5 * c.amplitude_m * c.amplitude_m)
            .sum()
    }

    /// eta(t), evaluated directly (slow: for tests and checks).
    pub fn elevation_m(&self, t_s: f64) -> f64 {
        self.components
            .iter()
            .map(|c| c.amplitude_m * (c.omega_rad_s * t_s + c.phase_rad).cos())
            .sum()
    }

    /// f_ex(t), evaluated directly (slow: for tests and checks).
    pub fn excitation_force_n(&self, t_s: f64, hydro: &HydroTable) -> f64 {
        self.components
            .iter()
            .map(|c| {
                let (re, im) = hydro.excitation(c.omega_rad_s);
                let (s, co) = (c.omega_rad_s * t_s + c.phase_rad).sin_cos();
                c.amplitude_m * (re * co + im * s)
            })
            .sum()
    }
}

/// The wave quantities at one sensor sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WaveSample {
    /// eta, the surface elevation at the buoy.
    pub eta_m: f64,
    /// v_f = d eta / dt.
    pub v_f_mps: f64,
    /// d v_f / dt.
    pub a_f_mps2: f64,
    /// The true excitation force f_ex.
    pub f_ex_n: f64,
    /// d f_ex / dt.
    pub df_ex_n_per_s: f64,
}

/// Phasors are re-synchronised to the exact `sin_cos` this often (in samples).
pub const RESYNC_SAMPLES: u64 = 1024;

/// Lanes of the component loop (independent accumulators, so that the compiler vectorises it and
/// the summation order is fixed).
const LANES: usize = 4;

/// Advances a [`WaveField`] by one sensor period per call; see the module documentation.
#[derive(Debug, Clone)]
pub struct WaveSynthesizer {
    period_s: f64,
    sample: u64,
    omega: Vec<f64>,
    phase: Vec<f64>,
    /// c_i = exp(i (omega_i t + phi_i)), real and imaginary parts.
    c_re: Vec<f64>,
    c_im: Vec<f64>,
    /// exp(i omega_i Ts).
    r_re: Vec<f64>,
    r_im: Vec<f64>,
    /// Coefficients of Re c_i and Im c_i in each output (see [`WaveSynthesizer::new`]).
    eta_re: Vec<f64>,
    vf_im: Vec<f64>,
    af_re: Vec<f64>,
    fex_re: Vec<f64>,
    fex_im: Vec<f64>,
    dfex_re: Vec<f64>,
    dfex_im: Vec<f64>,
    current: WaveSample,
}

impl WaveSynthesizer {
    /// A synthesizer at t = 0 with sensor period `period_s`. F(omega) comes from the table
    /// (linearly interpolated; the caller checks that every component lies within it).
    pub fn new(field: &WaveField, hydro: &HydroTable, period_s: f64) -> Self {
        let n = field.components.len().div_ceil(LANES) * LANES;
        let mut s = Self {
            period_s,
            sample: 0,
            omega: vec![0.0; n],
            phase: vec![0.0; n],
            c_re: vec![0.0; n],
            c_im: vec![0.0; n],
            r_re: vec![0.0; n],
            r_im: vec![0.0; n],
            eta_re: vec![0.0; n],
            vf_im: vec![0.0; n],
            af_re: vec![0.0; n],
            fex_re: vec![0.0; n],
            fex_im: vec![0.0; n],
            dfex_re: vec![0.0; n],
            dfex_im: vec![0.0; n],
            current: WaveSample::default(),
        };
        // Padding components (beyond the field's) have zero coefficients.
        for (i, c) in field.components.iter().enumerate() {
            let (a, w) = (c.amplitude_m, c.omega_rad_s);
            let (f_re, f_im) = hydro.excitation(w);
            s.omega[i] = w;
            s.phase[i] = c.phase_rad;
            let (sin, cos) = (w * period_s).sin_cos();
            s.r_re[i] = cos;
            s.r_im[i] = sin;
            // eta = a Re c; v_f = -a w Im c; dv_f/dt = -a w^2 Re c;
            // f_ex = a (Re F Re c + Im F Im c); df_ex/dt = a w (Im F Re c - Re F Im c).
            s.eta_re[i] = a;
            s.vf_im[i] = -a * w;
            s.af_re[i] = -a * w * w;
            s.fex_re[i] = a * f_re;
            s.fex_im[i] = a * f_im;
            s.dfex_re[i] = a * w * f_im;
            s.dfex_im[i] = -a * w * f_re;
        }
        s.resync();
        s.current = s.accumulate();
        s
    }

    /// The sensor period.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The index k of the current sample (t = k Ts).
    pub fn sample_index(&self) -> u64 {
        self.sample
    }

    /// The wave quantities at the current sample.
    pub fn current(&self) -> WaveSample {
        self.current
    }

    /// Advances one sensor period and returns the new current sample. No allocation.
    pub fn advance(&mut self) -> WaveSample {
        self.sample += 1;
        if self.sample.is_multiple_of(RESYNC_SAMPLES) {
            self.resync();
        } else {
            self.rotate();
        }
        self.current = self.accumulate();
        self.current
    }

    /// c_i = exp(i (omega_i t_k + phi_i)) exactly.
    fn resync(&mut self) {
        let t = self.sample as f64 * self.period_s;
        for i in 0..self.omega.len() {
            let arg = (self.omega[i] * t + self.phase[i]) % TAU;
            let (s, c) = arg.sin_cos();
            self.c_re[i] = c;
            self.c_im[i] = s;
        }
    }

    /// c_i *= exp(i omega_i Ts).
    fn rotate(&mut self) {
        let n = self.c_re.len();
        let (c_re, c_im) = (&mut self.c_re[..n], &mut self.c_im[..n]);
        let (r_re, r_im) = (&self.r_re[..n], &self.r_im[..n]);
        for i in 0..n {
            let (a, b) = (c_re[i], c_im[i]);
            c_re[i] = a * r_re[i] - b * r_im[i];
            c_im[i] = a * r_im[i] + b * r_re[i];
        }
    }

    // Indexed lanes over equal-length slices: the form the compiler vectorises.
    #[allow(clippy::needless_range_loop)]
    fn accumulate(&self) -> WaveSample {
        let n = self.c_re.len();
        let c_re = &self.c_re[..n];
        let c_im = &self.c_im[..n];
        let eta_re = &self.eta_re[..n];
        let vf_im = &self.vf_im[..n];
        let af_re = &self.af_re[..n];
        let fex_re = &self.fex_re[..n];
        let fex_im = &self.fex_im[..n];
        let dfex_re = &self.dfex_re[..n];
        let dfex_im = &self.dfex_im[..n];
        let mut acc = [[0.0f64; LANES]; 5];
        for j in (0..n).step_by(LANES) {
            for l in 0..LANES {
                let i = j + l;
                let (re, im) = (c_re[i], c_im[i]);
                acc[0][l] += eta_re[i] * re;
                acc[1][l] += vf_im[i] * im;
                acc[2][l] += af_re[i] * re;
                acc[3][l] += fex_re[i] * re + fex_im[i] * im;
                acc[4][l] += dfex_re[i] * re + dfex_im[i] * im;
            }
        }
        let sum = |a: &[f64; LANES]| (a[0] + a[1]) + (a[2] + a[3]);
        WaveSample {
            eta_m: sum(&acc[0]),
            v_f_mps: sum(&acc[1]),
            a_f_mps2: sum(&acc[2]),
            f_ex_n: sum(&acc[3]),
            df_ex_n_per_s: sum(&acc[4]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sea(hs: f64, tp: f64, seed: u64) -> SeaState {
        SeaState {
            hs_m: hs,
            tp_s: tp,
            gamma: 3.3,
            components: 600,
            f_min_over_fp: 0.5,
            f_max_over_fp: 5.0,
            seed,
        }
    }

    #[test]
    fn jonswap_m0_matches_hs_and_peaks_at_fp() {
        for (hs, tp) in [(3.0, 13.0), (2.75, 7.0), (1.0, 8.0)] {
            let s = Jonswap::from_sea(&sea(hs, tp, 1));
            let m0 = s.moment0_m2(0.2 / tp, 20.0 / tp);
            // The IEC normalisation C = 1 - 0.287 ln(gamma) is approximate (about 1 %).
            assert!(
                ((4.0 * m0.sqrt()) / hs - 1.0).abs() < 0.02,
                "Hs {hs}: {}",
                4.0 * m0.sqrt()
            );
            let fp = 1.0 / tp;
            let peak = s.density_m2_per_hz(fp);
            assert!(peak > s.density_m2_per_hz(0.97 * fp));
            assert!(peak > s.density_m2_per_hz(1.03 * fp));
        }
    }

    #[test]
    fn synthesis_is_seeded_jittered_and_keeps_the_variance() {
        let s = sea(2.75, 7.0, 4);
        let a = WaveField::jonswap(&s);
        assert_eq!(a, WaveField::jonswap(&s));
        let b = WaveField::jonswap(&SeaState {
            seed: 5,
            ..s.clone()
        });
        assert_ne!(a, b);
        assert_eq!(a.components().len(), 600);
        let fp = 1.0 / 7.0;
        let df = 4.5 * fp / 600.0;
        let mut spacings = Vec::new();
        for (i, c) in a.components().iter().enumerate() {
            let f = c.omega_rad_s / TAU;
            let lo = 0.5 * fp + i as f64 * df;
            assert!(f >= lo && f < lo + df, "component {i} outside its bin");
            assert!((0.0..TAU).contains(&c.phase_rad));
            if i > 0 {
                spacings.push(f - a.components()[i - 1].omega_rad_s / TAU);
            }
        }
        // Jittered: the spacing is not uniform (no repetition period).
        let (mn, mx) = spacings
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(mx - mn > 0.5 * df);
        let m0 = Jonswap::from_sea(&s).moment0_m2(0.5 * fp, 5.0 * fp);
        assert!((a.variance_m2() / m0 - 1.0).abs() < 0.03);
    }

    #[test]
    fn synthesizer_matches_direct_evaluation() {
        let hydro = HydroTable::default();
        let field = WaveField::jonswap(&sea(2.75, 7.0, 9));
        let ts = 1e-3;
        let mut synth = WaveSynthesizer::new(&field, &hydro, ts);
        let mut worst = [0.0f64; 2];
        for k in 0..3000u64 {
            let w = if k == 0 {
                synth.current()
            } else {
                synth.advance()
            };
            let t = k as f64 * ts;
            worst[0] = worst[0].max((w.eta_m - field.elevation_m(t)).abs());
            worst[1] = worst[1].max((w.f_ex_n - field.excitation_force_n(t, &hydro)).abs());
            if k % 500 == 0 {
                let h = 1e-5;
                let fd_eta = (field.elevation_m(t + h) - field.elevation_m(t - h)) / (2.0 * h);
                assert!((w.v_f_mps - fd_eta).abs() < 1e-6, "v_f at {t}");
                let fd_f = (field.excitation_force_n(t + h, &hydro)
                    - field.excitation_force_n(t - h, &hydro))
                    / (2.0 * h);
                assert!((w.df_ex_n_per_s - fd_f).abs() < 1e-3 * fd_f.abs().max(1.0));
            }
        }
        assert!(worst[0] < 1e-11, "eta drift {}", worst[0]);
        assert!(worst[1] < 1e-6, "f_ex drift {}", worst[1]);
    }
}
