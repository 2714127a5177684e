//! The sensor model (docs/model.md section 4): z with white Gaussian noise, quantised; f_em with white
//! Gaussian noise. The noise comes from its own seed (ChaCha8), independent of the waves, and is
//! drawn in a fixed order (z, then f_em) once per sample, so records are reproducible.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use wec_config::wec::Sensors;

/// What the sensors measured at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// Measured heave displacement z (noisy, quantised).
    pub z_m: f64,
    /// Measured generator force f_em (noisy).
    pub f_em_n: f64,
}

/// The two sensors.
#[derive(Debug, Clone)]
pub struct SensorModel {
    rng: ChaCha8Rng,
    z_noise_std_m: f64,
    z_quantum_m: f64,
    f_em_noise_std_n: f64,
}

impl SensorModel {
    /// Sensors with the parameters of `config/wec.toml` `[sensors]` and a noise seed.
    pub fn new(params: &Sensors, seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            z_noise_std_m: params.z_noise_std_m,
            z_quantum_m: params.z_quantum_m,
            f_em_noise_std_n: params.f_em_noise_std_n,
        }
    }

    /// Measures the true z and f_em. No allocation.
    #[inline]
    pub fn measure(&mut self, z_m: f64, f_em_n: f64) -> SensorReading {
        let nz: f64 = self.rng.sample(StandardNormal);
        let nf: f64 = self.rng.sample(StandardNormal);
        let z = z_m + self.z_noise_std_m * nz;
        SensorReading {
            z_m: quantise(z, self.z_quantum_m),
            f_em_n: f_em_n + self.f_em_noise_std_n * nf,
        }
    }
}

/// Rounds to the nearest multiple of `quantum` (no quantisation for `quantum` = 0).
#[inline]
pub fn quantise(x: f64, quantum: f64) -> f64 {
    if quantum > 0.0 {
        (x / quantum).round() * quantum
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_config::WecConfig;

    #[test]
    fn noise_has_the_configured_statistics_and_z_is_quantised() {
        let cfg = WecConfig::default();
        let mut s = SensorModel::new(&cfg.sensors, 7);
        let n = 200_000;
        let (mut sz, mut szz, mut sf, mut sff) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let r = s.measure(0.123_456, -1000.0);
            let k = r.z_m / 1e-4;
            assert!(
                (k - k.round()).abs() < 1e-6,
                "not on the 0.1 mm grid: {}",
                r.z_m
            );
            let (dz, df) = (r.z_m - 0.123_456, r.f_em_n + 1000.0);
            sz += dz;
            szz += dz * dz;
            sf += df;
            sff += df * df;
        }
        let n = n as f64;
        let std_z = (szz / n - (sz / n).powi(2)).sqrt();
        let std_f = (sff / n - (sf / n).powi(2)).sqrt();
        // 1 mm noise plus 0.1 mm quantisation (variance q^2/12).
        let want_z = (1e-6f64 + 1e-8 / 12.0).sqrt();
        assert!((std_z / want_z - 1.0).abs() < 0.01, "{std_z}");
        assert!((std_f / 500.0 - 1.0).abs() < 0.01, "{std_f}");
        assert!((sz / n).abs() < 1e-5 && (sf / n).abs() < 5.0);
    }

    #[test]
    fn same_seed_same_noise_other_seed_other_noise() {
        let cfg = WecConfig::default();
        let mut a = SensorModel::new(&cfg.sensors, 1);
        let mut b = SensorModel::new(&cfg.sensors, 1);
        let mut c = SensorModel::new(&cfg.sensors, 2);
        let (ra, rb, rc) = (
            a.measure(0.0, 0.0),
            b.measure(0.0, 0.0),
            c.measure(0.0, 0.0),
        );
        assert_eq!(ra, rb);
        assert_ne!(ra, rc);
    }
}
