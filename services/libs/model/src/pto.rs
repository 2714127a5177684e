//! The active power take-off (docs/model.md section 9.6): the converter's force law (a current
//! loop that makes the generator force follow its reference through a first-order lag, limited
//! in magnitude), the copper loss of the generator's stator resistance, and the end stops of
//! the heave stroke. One definition, used by the plant (which integrates them) and by the
//! controllers and the evaluation (which need the loss and the limits to plan and to score).
//!
//! The converter controls the generator in the dq frame with i_d = 0 (no field weakening), so
//! the force is carried by i_q alone, `f = (3/2)(pi/tau) lambda_m i_q` (section 4.4), and the
//! copper loss is `(3/2) R_s i_q^2 = k f^2` with `k = (3/2) R_s / K_f^2`, `K_f = (3/2)(pi/tau)
//! lambda_m` the force constant. The electrical power the converter delivers is the mechanical
//! power the buoy gives the generator, `-f v`, less that loss. Switching losses and the
//! converter's voltage limit are not modelled.

use wec_config::wec::{Converter, Generator, Stroke, WecConfig};

/// K_f = (3/2)(pi/tau) lambda_m: the generator force per ampere of i_q (amplitude-invariant dq).
pub fn force_constant_n_per_a(g: &Generator) -> f64 {
    1.5 * std::f64::consts::PI / g.pole_pitch_m * g.flux_linkage_wb
}

/// The copper loss of the generator as a function of its force, with i_d = 0:
/// `P_cu = (3/2) R_s i_q^2 = k f^2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopperLoss {
    /// k = (3/2) R_s / K_f^2, W/N^2.
    pub coefficient_w_per_n2: f64,
}

impl CopperLoss {
    /// The loss law of the generator of `config/wec.toml`.
    pub fn new(g: &Generator) -> Self {
        let kf = force_constant_n_per_a(g);
        Self {
            coefficient_w_per_n2: 1.5 * g.stator_resistance_ohm / (kf * kf),
        }
    }

    /// The loss at force `f`, W.
    #[inline]
    pub fn loss_w(&self, force_n: f64) -> f64 {
        self.coefficient_w_per_n2 * force_n * force_n
    }

    /// The electrical power delivered at force `f` on a buoy moving at `v`: the mechanical
    /// power absorbed, `-f v`, less the copper loss. Negative when the converter drives the buoy
    /// (reactive power flows back) or when the loss exceeds what is absorbed.
    #[inline]
    pub fn electrical_power_w(&self, force_n: f64, v_mps: f64) -> f64 {
        -force_n * v_mps - self.loss_w(force_n)
    }
}

/// The converter's force law: the force follows its reference through the current loop's
/// first-order lag, `df/dt = (sat(f_ref) - f) / tau`, the reference saturated at the force
/// limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConverterLaw {
    /// tau of the closed current loop, s.
    pub time_constant_s: f64,
    /// The largest force magnitude, N.
    pub force_limit_n: f64,
    /// The generator's copper loss.
    pub copper: CopperLoss,
}

impl ConverterLaw {
    /// The converter of `config/wec.toml` on its generator.
    pub fn new(c: &Converter, g: &Generator) -> Self {
        Self {
            time_constant_s: c.current_loop_time_constant_s,
            force_limit_n: c.force_limit_n,
            copper: CopperLoss::new(g),
        }
    }

    /// The converter of a WEC configuration.
    pub fn from_wec(cfg: &WecConfig) -> Self {
        Self::new(&cfg.converter, &cfg.generator)
    }

    /// The reference limited to the force limit (a NaN reference gives 0: the current loop
    /// never follows a non-finite reference).
    #[inline]
    pub fn saturate(&self, reference_n: f64) -> f64 {
        if reference_n.is_nan() {
            0.0
        } else {
            reference_n.clamp(-self.force_limit_n, self.force_limit_n)
        }
    }

    /// df/dt for the force `f` and an (unsaturated) reference.
    #[inline]
    pub fn force_rate(&self, force_n: f64, reference_n: f64) -> f64 {
        (self.saturate(reference_n) - force_n) / self.time_constant_s
    }
}

/// The end stops of the heave stroke: beyond |z| = limit the translator compresses a stiff,
/// damped stop, `f = -K d - C v` with d the penetration, never pulling the buoy back into the
/// stop (the force is cut at zero as it leaves).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndStopLaw {
    /// The stroke limit, m.
    pub limit_m: f64,
    /// K, N/m.
    pub stiffness_n_per_m: f64,
    /// C, N s/m.
    pub damping_n_s_per_m: f64,
}

impl EndStopLaw {
    /// The end stops of `config/wec.toml`.
    pub fn new(s: &Stroke) -> Self {
        Self {
            limit_m: s.limit_m,
            stiffness_n_per_m: s.end_stop_stiffness_n_per_m,
            damping_n_s_per_m: s.end_stop_damping_n_s_per_m,
        }
    }

    /// Whether z is beyond the stroke limit.
    #[inline]
    pub fn violated(&self, z_m: f64) -> bool {
        z_m.abs() > self.limit_m
    }

    /// The end stops' force at z, v (0 within the stroke).
    #[inline]
    pub fn force_n(&self, z_m: f64, v_mps: f64) -> f64 {
        if z_m > self.limit_m {
            (-self.stiffness_n_per_m * (z_m - self.limit_m) - self.damping_n_s_per_m * v_mps)
                .min(0.0)
        } else if z_m < -self.limit_m {
            (self.stiffness_n_per_m * (-self.limit_m - z_m) - self.damping_n_s_per_m * v_mps)
                .max(0.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copper_loss_is_three_halves_r_i_squared() {
        let cfg = WecConfig::default();
        let kf = force_constant_n_per_a(&cfg.generator);
        assert!((kf - 1.5 * std::f64::consts::PI / 0.1 * 18.8).abs() < 1e-9);
        let loss = CopperLoss::new(&cfg.generator);
        let i_q = 100.0;
        let f = kf * i_q;
        assert!((loss.loss_w(f) - 1.5 * 0.29 * i_q * i_q).abs() < 1e-6);
        // Generating at 100 kN and 1 m/s: 100 kW in, the loss out.
        let p = loss.electrical_power_w(-1e5, 1.0);
        assert!((p - (1e5 - loss.loss_w(1e5))).abs() < 1e-6);
    }

    #[test]
    fn converter_saturates_and_lags() {
        let law = ConverterLaw::from_wec(&WecConfig::default());
        let lim = law.force_limit_n;
        assert_eq!(law.saturate(2.0 * lim), lim);
        assert_eq!(law.saturate(-2.0 * lim), -lim);
        assert_eq!(law.saturate(f64::NAN), 0.0);
        assert_eq!(law.saturate(f64::INFINITY), lim);
        assert!((law.force_rate(0.0, 1000.0) - 1000.0 / law.time_constant_s).abs() < 1e-9);
    }

    #[test]
    fn end_stops_push_back_and_never_pull() {
        let es = EndStopLaw::new(&WecConfig::default().stroke);
        assert_eq!(es.force_n(0.0, 3.0), 0.0);
        assert_eq!(es.force_n(es.limit_m, 3.0), 0.0);
        assert!(es.force_n(es.limit_m + 0.01, 0.0) < 0.0);
        assert!(es.force_n(-es.limit_m - 0.01, 0.0) > 0.0);
        // Leaving the stop fast: the damping would pull; the force is cut at zero.
        assert_eq!(es.force_n(es.limit_m + 0.001, -5.0), 0.0);
        assert_eq!(es.force_n(-es.limit_m - 0.001, 5.0), 0.0);
        assert!(es.violated(1.6) && es.violated(-1.6) && !es.violated(1.4));
    }
}
