//! Signal processing on the estimates: the filtered excitation force and its rate
//! ([`RateFilter`]), and the excitation spectrum of the sea as the estimates show it
//! ([`SpectrumEstimator`]), from which the controllers are designed and the peak frequency is
//! taken. Fixed-size state: nothing allocates after construction.

use nalgebra::Complex;

/// A second-order low-pass (Butterworth, damping ratio 1/sqrt 2) in state-variable form, whose
/// states are the filtered signal and its rate: `x'' = wc^2 (u - x) - 2 zeta wc x'`, stepped
/// semi-implicitly once per sample. It gives the rate of the excitation force without
/// differentiating the estimate's noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateFilter {
    cutoff_rad_s: f64,
    dt_s: f64,
    x: f64,
    xd: f64,
    primed: bool,
}

/// Damping ratio of [`RateFilter`].
pub const RATE_FILTER_ZETA: f64 = std::f64::consts::FRAC_1_SQRT_2;

impl RateFilter {
    /// A filter with cutoff `cutoff_rad_s`, stepped every `dt_s`.
    pub fn new(cutoff_rad_s: f64, dt_s: f64) -> Self {
        Self {
            cutoff_rad_s,
            dt_s,
            x: 0.0,
            xd: 0.0,
            primed: false,
        }
    }

    /// Starts again from the next input (after a filter reset upstream).
    pub fn reset(&mut self) {
        self.primed = false;
    }

    /// One sample: returns (filtered value, its rate per second).
    #[inline]
    pub fn step(&mut self, u: f64) -> (f64, f64) {
        if !self.primed {
            self.primed = true;
            self.x = u;
            self.xd = 0.0;
        }
        let w = self.cutoff_rad_s;
        let a = w * w * (u - self.x) - 2.0 * RATE_FILTER_ZETA * w * self.xd;
        self.xd += a * self.dt_s;
        self.x += self.xd * self.dt_s;
        (self.x, self.xd)
    }

    /// The transfer function from the input to the rate output at omega: `j omega L(j omega)`.
    pub fn rate_response(&self, omega_rad_s: f64) -> Complex<f64> {
        let w = self.cutoff_rad_s;
        let l = Complex::new(w * w, 0.0)
            / Complex::new(
                w * w - omega_rad_s * omega_rad_s,
                2.0 * RATE_FILTER_ZETA * w * omega_rad_s,
            );
        Complex::new(0.0, omega_rad_s) * l
    }
}

/// Frequencies of the spectrum estimate: `BINS` bins of `BIN_WIDTH_RAD_S` from
/// `FIRST_BIN_RAD_S`, the band where seas carry energy for this floater.
pub const BINS: usize = 48;
/// The first bin's frequency, rad/s.
pub const FIRST_BIN_RAD_S: f64 = 0.2;
/// The bin spacing, rad/s.
pub const BIN_WIDTH_RAD_S: f64 = 0.05;
/// Rate of the decimated record the spectrum is computed from, Hz.
pub const DECIMATED_RATE_HZ: f64 = 4.0;
/// Length of the decimated record (256 s at 4 Hz).
pub const RECORD_LEN: usize = 1024;
/// Welch segment length (128 s at 4 Hz: 0.05 rad/s resolution), 50 % overlap.
pub const SEGMENT_LEN: usize = 512;

/// The one-sided power spectral density of the excitation force on the bins, estimated from the
/// decimated estimate (box-car averages over 1/4 s), by Welch's method (Hann segments of 128 s,
/// 50 % overlap; one shorter segment while less than 128 s is recorded) with a [1 2 1]/4
/// smoothing over the bins. `psd` integrates to the variance: `sum psd * BIN_WIDTH_RAD_S`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumEstimator {
    per_decimated: u32,
    acc: f64,
    acc_n: u32,
    ring: [f64; RECORD_LEN],
    head: usize,
    len: usize,
    psd: [f64; BINS],
    window: [f64; SEGMENT_LEN],
}

impl SpectrumEstimator {
    /// An estimator for estimates arriving every `period_s`.
    pub fn new(period_s: f64) -> Self {
        let per = (1.0 / (DECIMATED_RATE_HZ * period_s)).round().max(1.0) as u32;
        Self {
            per_decimated: per,
            acc: 0.0,
            acc_n: 0,
            ring: [0.0; RECORD_LEN],
            head: 0,
            len: 0,
            psd: [0.0; BINS],
            window: [0.0; SEGMENT_LEN],
        }
    }

    /// Forgets the record (after a filter reset upstream).
    pub fn reset(&mut self) {
        self.acc = 0.0;
        self.acc_n = 0;
        self.head = 0;
        self.len = 0;
    }

    /// Adds one estimate; true when a decimated sample was completed.
    #[inline]
    pub fn push(&mut self, f_ex_n: f64) -> bool {
        self.acc += f_ex_n;
        self.acc_n += 1;
        if self.acc_n < self.per_decimated {
            return false;
        }
        self.ring[self.head] = self.acc / f64::from(self.acc_n);
        self.head = (self.head + 1) % RECORD_LEN;
        self.len = (self.len + 1).min(RECORD_LEN);
        self.acc = 0.0;
        self.acc_n = 0;
        true
    }

    /// Seconds of decimated record held.
    pub fn recorded_s(&self) -> f64 {
        self.len as f64 / DECIMATED_RATE_HZ
    }

    /// The decimated sample `i` of the held record, oldest first.
    fn sample(&self, i: usize) -> f64 {
        self.ring[(self.head + RECORD_LEN - self.len + i) % RECORD_LEN]
    }

    /// Recomputes the spectrum from the record held (at least 16 decimated samples); returns
    /// false, leaving it unchanged, with fewer. About 100k multiply-adds: call it every few
    /// seconds, not every sample.
    pub fn update(&mut self) -> bool {
        if self.len < 16 {
            return false;
        }
        let seg = self.len.min(SEGMENT_LEN);
        for (i, w) in self.window[..seg].iter_mut().enumerate() {
            *w = 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / seg as f64).cos();
        }
        let w2: f64 = self.window[..seg].iter().map(|w| w * w).sum();
        let dt = 1.0 / DECIMATED_RATE_HZ;
        let hop = seg / 2;
        let mut raw = [0.0; BINS];
        let mut segments = 0usize;
        let mut start = 0usize;
        while start + seg <= self.len {
            let mean = (0..seg).map(|i| self.sample(start + i)).sum::<f64>() / seg as f64;
            for (b, r) in raw.iter_mut().enumerate() {
                let w = bin_omega(b);
                let (ds, dc) = (w * dt).sin_cos();
                let step = Complex::new(dc, -ds);
                let mut rot = Complex::new(1.0, 0.0);
                let mut acc = Complex::new(0.0, 0.0);
                for i in 0..seg {
                    acc += rot * ((self.sample(start + i) - mean) * self.window[i]);
                    rot *= step;
                }
                *r += dt / (std::f64::consts::PI * w2) * acc.norm_sqr();
            }
            segments += 1;
            start += hop.max(1);
        }
        let n = segments.max(1) as f64;
        for b in 0..BINS {
            let l = raw[b.saturating_sub(1)];
            let r = raw[(b + 1).min(BINS - 1)];
            self.psd[b] = (0.25 * l + 0.5 * raw[b] + 0.25 * r) / n;
        }
        true
    }

    /// The spectral density on the bins, N^2 s/rad.
    pub fn psd(&self) -> &[f64; BINS] {
        &self.psd
    }

    /// The frequency of the spectrum's peak (parabolic refinement), rad/s; `None` before the
    /// first update or for an empty spectrum.
    pub fn peak_omega_rad_s(&self) -> Option<f64> {
        peak_omega_rad_s(&self.psd)
    }
}

/// The frequency of bin `b`, rad/s.
pub fn bin_omega(b: usize) -> f64 {
    FIRST_BIN_RAD_S + BIN_WIDTH_RAD_S * b as f64
}

/// The peak of a spectrum on the bins (parabolic refinement), rad/s; `None` if all zero.
pub fn peak_omega_rad_s(psd: &[f64; BINS]) -> Option<f64> {
    let (k, max) = psd
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if max.is_nan() || max <= 0.0 {
        return None;
    }
    let offset = if k >= 1 && k + 1 < BINS {
        let (a, b, c) = (psd[k - 1], psd[k], psd[k + 1]);
        let d = a - 2.0 * b + c;
        if d < 0.0 { 0.5 * (a - c) / d } else { 0.0 }
    } else {
        0.0
    };
    Some(bin_omega(k) + offset * BIN_WIDTH_RAD_S)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_filter_gives_the_rate_of_a_slow_sine() {
        let (w, dt) = (0.6, 1e-3);
        let mut f = RateFilter::new(8.0, dt);
        let h = f.rate_response(w);
        let (mut err, mut norm) = (0.0f64, 0.0f64);
        for k in 0..100_000 {
            let t = k as f64 * dt;
            let (_, rate) = f.step((w * t).cos());
            if t > 20.0 {
                // The response predicted by the transfer function.
                let want = (h * Complex::new((w * t).cos(), (w * t).sin())).re;
                err = err.max((rate - want).abs());
                norm = norm.max(want.abs());
            }
        }
        assert!(err < 2e-3 * norm, "{err} vs {norm}");
        assert!((h.norm() / w - 1.0).abs() < 0.01, "|H| {}", h.norm());
    }

    #[test]
    fn spectrum_of_two_sines_has_their_variance_and_peak() {
        let mut s = SpectrumEstimator::new(1e-3);
        let (a1, w1, a2, w2) = (100.0, 0.62, 40.0, 1.3);
        for k in 0..300_000 {
            let t = k as f64 * 1e-3;
            s.push(a1 * (w1 * t).cos() + a2 * (w2 * t + 1.0).sin());
        }
        assert!(s.update());
        assert_eq!(s.recorded_s(), 256.0);
        let var: f64 = s.psd().iter().sum::<f64>() * BIN_WIDTH_RAD_S;
        let want = 0.5 * (a1 * a1 + a2 * a2);
        assert!((var / want - 1.0).abs() < 0.08, "{var} vs {want}");
        let p = s.peak_omega_rad_s().unwrap();
        assert!((p - w1).abs() < 0.02, "peak {p}");
    }

    #[test]
    fn spectrum_needs_a_few_samples() {
        let mut s = SpectrumEstimator::new(1e-3);
        assert!(!s.update());
        assert_eq!(s.peak_omega_rad_s(), None);
        for _ in 0..1000 {
            s.push(1.0);
        }
        assert!(!s.update(), "4 decimated samples");
    }
}
