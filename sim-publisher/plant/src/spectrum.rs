//! Spectral estimation of a recorded elevation: a radix-2 FFT, Welch's averaged periodogram, and
//! the sea-state statistics Hs = 4 sqrt(m0) and Tp = 1 / f_peak (docs/model.md section 4's check).
//!
//! [`sea_statistics`] decimates the record to at least 8 Hz (the synthesised sea has no content
//! above 5 f_p < 1 Hz, so taking every n-th sample does not alias), splits it into Hann-windowed
//! segments of the largest power of two not above a quarter of the record (50 % overlap, so at
//! least 7 segments; 256 s and 8 segments for a 20-minute record), averages their periodograms, smooths the average with a [1 2 1]/4 kernel
//! and takes the peak, refined by a parabola through the three highest bins. m0 is the integral
//! of the (unsmoothed) estimate.

use std::f64::consts::{PI, TAU};

/// In-place radix-2 complex FFT (forward, no scaling). `re.len()` must be a power of two equal
/// to `im.len()`.
pub fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    assert!(n.is_power_of_two() && im.len() == n, "fft: length {n}");
    let bits = n.trailing_zeros();
    for i in 0..n {
        let j = if bits == 0 {
            0
        } else {
            i.reverse_bits() >> (usize::BITS - bits)
        };
        if j > i {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let (ws, wc) = (-TAU / len as f64).sin_cos();
        for start in (0..n).step_by(len) {
            let (mut cr, mut ci) = (1.0, 0.0);
            for k in 0..len / 2 {
                let (a, b) = (start + k, start + k + len / 2);
                let tr = re[b] * cr - im[b] * ci;
                let ti = re[b] * ci + im[b] * cr;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
                let c = cr * wc - ci * ws;
                ci = cr * ws + ci * wc;
                cr = c;
            }
        }
        len *= 2;
    }
}

/// A one-sided power spectral density on the grid f_k = k df, k = 0 ..= N/2.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Bin spacing.
    pub df_hz: f64,
    /// S(f_k), (unit of the signal)^2 / Hz.
    pub density: Vec<f64>,
    /// Segments averaged.
    pub segments: usize,
}

impl Spectrum {
    /// The zeroth moment, sum S_k df.
    pub fn moment0(&self) -> f64 {
        self.density.iter().sum::<f64>() * self.df_hz
    }

    /// The frequency of the peak of the [1 2 1]/4-smoothed estimate (parabolic refinement).
    pub fn peak_frequency_hz(&self) -> f64 {
        let s = &self.density;
        let n = s.len();
        let smooth: Vec<f64> = (0..n)
            .map(|k| {
                let l = s[k.saturating_sub(1)];
                let r = s[(k + 1).min(n - 1)];
                0.25 * l + 0.5 * s[k] + 0.25 * r
            })
            .collect();
        let k = (1..n)
            .max_by(|&a, &b| smooth[a].total_cmp(&smooth[b]))
            .unwrap_or(0);
        let offset = if k >= 1 && k + 1 < n {
            let (a, b, c) = (smooth[k - 1], smooth[k], smooth[k + 1]);
            let d = a - 2.0 * b + c;
            if d < 0.0 { 0.5 * (a - c) / d } else { 0.0 }
        } else {
            0.0
        };
        (k as f64 + offset) * self.df_hz
    }
}

/// Welch's averaged periodogram of `x` sampled every `dt_s`: Hann window, segments of
/// `segment_len` (a power of two) with 50 % overlap, each segment's mean removed.
pub fn welch(x: &[f64], dt_s: f64, segment_len: usize) -> Spectrum {
    let n = segment_len;
    assert!(
        n.is_power_of_two() && n >= 4 && x.len() >= n,
        "welch: segment {n}, record {}",
        x.len()
    );
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos())
        .collect();
    let w2: f64 = window.iter().map(|w| w * w).sum();
    let fs = 1.0 / dt_s;
    let mut density = vec![0.0; n / 2 + 1];
    let (mut re, mut im) = (vec![0.0; n], vec![0.0; n]);
    let mut segments = 0;
    let mut start = 0;
    while start + n <= x.len() {
        let seg = &x[start..start + n];
        let mean = seg.iter().sum::<f64>() / n as f64;
        for i in 0..n {
            re[i] = (seg[i] - mean) * window[i];
            im[i] = 0.0;
        }
        fft(&mut re, &mut im);
        for (k, d) in density.iter_mut().enumerate() {
            let p = (re[k] * re[k] + im[k] * im[k]) / (fs * w2);
            *d += if k == 0 || k == n / 2 { p } else { 2.0 * p };
        }
        segments += 1;
        start += n / 2;
    }
    for d in &mut density {
        *d /= segments as f64;
    }
    Spectrum {
        df_hz: fs / n as f64,
        density,
        segments,
    }
}

/// Hs and Tp of a recorded elevation.
#[derive(Debug, Clone, PartialEq)]
pub struct SeaStatistics {
    /// 4 sqrt(m0), m0 from the spectral estimate.
    pub hs_m: f64,
    /// 1 / f_peak of the smoothed spectral estimate.
    pub tp_s: f64,
    /// m0 of the spectral estimate.
    pub m0_m2: f64,
    /// The variance of the record (an independent m0).
    pub variance_m2: f64,
    /// The spectral estimate.
    pub spectrum: Spectrum,
}

/// Hs and Tp of an elevation record sampled every `dt_s` (see the module documentation).
pub fn sea_statistics(eta: &[f64], dt_s: f64) -> SeaStatistics {
    let step = ((0.125 / dt_s).floor() as usize).max(1);
    let x: Vec<f64> = eta.iter().step_by(step).copied().collect();
    let dt = dt_s * step as f64;
    let mut seg = 1usize << (usize::BITS - 1 - (x.len() / 4).max(4).leading_zeros());
    while seg > x.len() {
        seg /= 2;
    }
    let spectrum = welch(&x, dt, seg.max(4));
    let mean = eta.iter().sum::<f64>() / eta.len() as f64;
    let variance_m2 = eta.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / eta.len() as f64;
    let m0 = spectrum.moment0();
    SeaStatistics {
        hs_m: 4.0 * m0.sqrt(),
        tp_s: 1.0 / spectrum.peak_frequency_hz(),
        m0_m2: m0,
        variance_m2,
        spectrum,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_matches_a_direct_dft() {
        let n = 64;
        let x: Vec<f64> = (0..n)
            .map(|i| ((i * 7 % 11) as f64).sin() + 0.1 * i as f64)
            .collect();
        let (mut re, mut im) = (x.clone(), vec![0.0; n]);
        fft(&mut re, &mut im);
        for k in 0..n {
            let (mut a, mut b) = (0.0, 0.0);
            for (i, xi) in x.iter().enumerate() {
                let ang = -TAU * (k * i) as f64 / n as f64;
                a += xi * ang.cos();
                b += xi * ang.sin();
            }
            assert!(
                (re[k] - a).abs() < 1e-9 && (im[k] - b).abs() < 1e-9,
                "bin {k}"
            );
        }
    }

    #[test]
    fn welch_of_a_sine_has_its_variance_and_frequency() {
        let dt = 0.125;
        let (a, f) = (1.5, 0.137);
        let x: Vec<f64> = (0..9600)
            .map(|i| a * (TAU * f * i as f64 * dt + 0.4).cos())
            .collect();
        let s = sea_statistics(&x, dt);
        assert!((s.m0_m2 / (a * a / 2.0) - 1.0).abs() < 0.01, "{}", s.m0_m2);
        assert!((1.0 / s.tp_s / f - 1.0).abs() < 0.01, "{}", 1.0 / s.tp_s);
        assert_eq!(s.spectrum.segments, 8);
    }
}
