//! The control law: impedance matching (complex-conjugate control) in velocity form.
//!
//! A heaving body with intrinsic impedance Z_i(omega) = B(omega) + i (omega (M + A(omega)) -
//! S_h / omega) absorbs the most power from a wave of frequency omega when its velocity is in
//! phase with the excitation force and of amplitude
//!
//! ```text
//!     v_opt = F_ex / (2 B(omega))        (B: radiation damping, N s/m)
//! ```
//!
//! (Falnes, *Ocean Waves and Oscillating Systems*, ch. 6). In velocity form this needs no
//! model of the reactive part: a lower-level PTO controller only has to track
//! `v_ref(t) = f_ex(t) / (2 B(omega_p))`. For an irregular sea the damping is taken at the
//! spectrum's peak frequency omega_p = 2 pi / Tp, the usual narrow-band approximation.
//!
//! This is the textbook, *unconstrained* law: it ignores stroke, velocity and force limits
//! (at the 13 s peak period B is small, so v_ref is large) and is only meaningful once the
//! estimate has converged (`ESTIMATE_CONVERGING` clear). A real controller adds those limits.

use wec_model::HydroTable;

/// Why the control law cannot be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The peak period is not a positive number of seconds.
    #[error("`peak_period_s` = {0}: must be a finite number of seconds > 0")]
    PeakPeriod(f64),
    /// The hydrodynamic table gives no usable damping at that frequency.
    #[error("radiation damping B({omega_rad_s} rad/s) = {b} N s/m: must be > 0")]
    Damping {
        /// The frequency.
        omega_rad_s: f64,
        /// The damping found.
        b: f64,
    },
}

/// Impedance-matching reference velocity at one frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceMatching {
    /// Peak period Tp of the sea state, s.
    pub peak_period_s: f64,
    /// omega_p = 2 pi / Tp, rad/s.
    pub omega_p_rad_s: f64,
    /// B(omega_p), N s/m.
    pub radiation_damping_n_s_per_m: f64,
}

impl ImpedanceMatching {
    /// The law for a sea with peak period `peak_period_s`, with B from `hydro`.
    pub fn new(peak_period_s: f64, hydro: &HydroTable) -> Result<Self, ControlError> {
        if !(peak_period_s.is_finite() && peak_period_s > 0.0) {
            return Err(ControlError::PeakPeriod(peak_period_s));
        }
        let omega_p_rad_s = 2.0 * std::f64::consts::PI / peak_period_s;
        let b = hydro.radiation_damping(omega_p_rad_s);
        if !(b.is_finite() && b > 0.0) {
            return Err(ControlError::Damping {
                omega_rad_s: omega_p_rad_s,
                b,
            });
        }
        Ok(Self {
            peak_period_s,
            omega_p_rad_s,
            radiation_damping_n_s_per_m: b,
        })
    }

    /// v_ref = f_ex / (2 B(omega_p)), m/s.
    #[inline]
    pub fn reference_velocity_mps(&self, f_ex_n: f64) -> f64 {
        f_ex_n / (2.0 * self.radiation_damping_n_s_per_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_velocity_is_f_ex_over_twice_the_damping() {
        let hydro = HydroTable::default();
        let law = ImpedanceMatching::new(13.0, &hydro).unwrap();
        let b = hydro.radiation_damping(2.0 * std::f64::consts::PI / 13.0);
        assert_eq!(law.radiation_damping_n_s_per_m, b);
        assert!(b > 0.0);
        assert_eq!(law.reference_velocity_mps(2.0 * b), 1.0);
        assert_eq!(law.reference_velocity_mps(-b), -0.5);
        // shorter waves radiate more: more damping, smaller reference velocity
        let short = ImpedanceMatching::new(7.0, &hydro).unwrap();
        assert!(short.radiation_damping_n_s_per_m > b);
    }

    #[test]
    fn rejects_bad_periods() {
        let hydro = HydroTable::default();
        for tp in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(ImpedanceMatching::new(tp, &hydro).is_err(), "{tp}");
        }
    }
}
