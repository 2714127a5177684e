//! Designing a control law for the sea at hand, in the frequency domain (docs/model.md section
//! 9.6): each law is linear, so at every frequency of the estimated excitation spectrum it sets
//! the buoy's velocity and the PTO force as multiples of the excitation force; from those, the
//! absorbed power, the copper loss, and the RMS force and stroke follow. A design picks the
//! law's parameters that deliver the most electrical power within an RMS force and stroke
//! budget (the budget leaves room for the peaks of an irregular sea; the stroke guard and the
//! force limit handle what exceeds it in the time domain).
//!
//! With `Z_i = B(w) + i X(w)` the floater's intrinsic impedance ([`wec_model::power`]), a law
//! giving `V = v F` and `f = g F` (per unit of excitation F at w), the mean powers per unit of
//! mean-square excitation are `absorbed = -Re(g conj(v))` and `copper = k |g|^2`:
//!
//! - passive damping B_p: `v = 1 / (Z_i + B_p)`, `g = -B_p v`;
//! - excitation feed-forward `f = -c d/dt(f_ex) - B_p v` (the rate through the rate filter's
//!   response D(w)): `v = (1 - c D) / (Z_i + B_p)`, `g = -c D - B_p v`;
//! - velocity tracking `v_ref = G f_ex` (perfect tracking): `v = G`, `g = Z_i G - 1`.

use nalgebra::Complex;
use wec_config::WecConfig;
use wec_model::HydroTable;
use wec_model::power::intrinsic_impedance;
use wec_model::pto::CopperLoss;

use crate::signal::{BIN_WIDTH_RAD_S, BINS, RateFilter, bin_omega};

/// What a law delivers in a sea (linear prediction: no drag, friction or force saturation).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Outcome {
    /// Mean absorbed (mechanical) power, W.
    pub absorbed_w: f64,
    /// Mean electrical power after the copper loss, W.
    pub electrical_w: f64,
    /// RMS PTO force, N.
    pub force_rms_n: f64,
    /// RMS heave displacement, m.
    pub stroke_rms_m: f64,
}

impl Outcome {
    /// How far the outcome exceeds the budget: the larger of the force and stroke ratios.
    fn excess(&self, budget: &Budget) -> f64 {
        (self.force_rms_n / budget.force_rms_n).max(self.stroke_rms_m / budget.stroke_rms_m)
    }
}

/// The RMS force and stroke a design may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// RMS PTO force, N.
    pub force_rms_n: f64,
    /// RMS heave displacement, m.
    pub stroke_rms_m: f64,
}

/// The floater's response at the spectrum's bins.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignModel {
    z_i: [Complex<f64>; BINS],
    rate: [Complex<f64>; BINS],
    copper_w_per_n2: f64,
}

impl DesignModel {
    /// The model of the WEC of `wec` with `hydro`'s impedance, the rate filter `rate` and the
    /// generator's copper loss.
    pub fn new(wec: &WecConfig, hydro: &HydroTable, rate: &RateFilter) -> Self {
        let mut z_i = [Complex::new(0.0, 0.0); BINS];
        let mut d = [Complex::new(0.0, 0.0); BINS];
        for b in 0..BINS {
            let w = bin_omega(b);
            let (r, x) = intrinsic_impedance(hydro, wec, w);
            z_i[b] = Complex::new(r, x);
            d[b] = rate.rate_response(w);
        }
        Self {
            z_i,
            rate: d,
            copper_w_per_n2: CopperLoss::new(&wec.generator).coefficient_w_per_n2,
        }
    }

    /// The intrinsic impedance at bin `b`.
    pub fn impedance(&self, b: usize) -> Complex<f64> {
        self.z_i[b]
    }

    fn evaluate(
        &self,
        psd: &[f64; BINS],
        law: impl Fn(usize) -> (Complex<f64>, Complex<f64>),
    ) -> Outcome {
        let mut o = Outcome::default();
        let (mut f2, mut z2) = (0.0, 0.0);
        for (b, &s) in psd.iter().enumerate() {
            let ms = s * BIN_WIDTH_RAD_S; // mean square of f_ex in the bin
            if ms.is_nan() || ms <= 0.0 {
                continue;
            }
            let (v, g) = law(b);
            let w = bin_omega(b);
            let absorbed = -(g * v.conj()).re * ms;
            o.absorbed_w += absorbed;
            o.electrical_w += absorbed - self.copper_w_per_n2 * g.norm_sqr() * ms;
            f2 += g.norm_sqr() * ms;
            z2 += v.norm_sqr() / (w * w) * ms;
        }
        o.force_rms_n = f2.sqrt();
        o.stroke_rms_m = z2.sqrt();
        o
    }

    /// Passive damping `f = -B_p v`.
    pub fn passive(&self, psd: &[f64; BINS], damping: f64) -> Outcome {
        self.evaluate(psd, |b| {
            let v = Complex::new(1.0, 0.0) / (self.z_i[b] + damping);
            (v, -v * damping)
        })
    }

    /// Excitation feed-forward `f = -c d/dt(f_ex) - B_p v`.
    pub fn feedforward(&self, psd: &[f64; BINS], rate_gain_s: f64, damping: f64) -> Outcome {
        self.evaluate(psd, |b| {
            let cd = self.rate[b] * rate_gain_s;
            let v = (Complex::new(1.0, 0.0) - cd) / (self.z_i[b] + damping);
            (v, -cd - v * damping)
        })
    }

    /// Velocity tracking `v = G f_ex`, perfectly tracked.
    pub fn tracking(&self, psd: &[f64; BINS], gain_m_per_s_per_n: f64) -> Outcome {
        self.evaluate(psd, |b| {
            let v = Complex::new(gain_m_per_s_per_n, 0.0);
            (v, self.z_i[b] * v - 1.0)
        })
    }

    /// The velocity gain that maximises the electrical power of tracking `v = G f_ex` at one
    /// frequency, with the copper loss `k f^2`: `G = (1 + 2 k B) / (2 B + 2 k |Z_i|^2)`
    /// (maximising `G - B G^2 - k |Z_i G - 1|^2`); without loss it is Fusco and Ringwood's
    /// `1 / (2 B)`.
    pub fn tracking_gain_at(&self, wec: &WecConfig, hydro: &HydroTable, omega_rad_s: f64) -> f64 {
        let (b, x) = intrinsic_impedance(hydro, wec, omega_rad_s);
        let k = self.copper_w_per_n2;
        (1.0 + 2.0 * k * b) / (2.0 * b + 2.0 * k * (b * b + x * x))
    }
}

/// The best candidate: the most electrical power among those within the budget, or, if none is,
/// the one that exceeds it least.
fn pick<P: Copy>(
    candidates: impl Iterator<Item = (P, Outcome)>,
    budget: &Budget,
) -> Option<(P, Outcome)> {
    let mut best_in: Option<(P, Outcome)> = None;
    let mut least_out: Option<(P, Outcome, f64)> = None;
    for (p, o) in candidates {
        let excess = o.excess(budget);
        if excess <= 1.0 {
            if best_in.is_none_or(|(_, b)| o.electrical_w > b.electrical_w) {
                best_in = Some((p, o));
            }
        } else if least_out.is_none_or(|(_, _, e)| excess < e) {
            least_out = Some((p, o, excess));
        }
    }
    best_in.or(least_out.map(|(p, o, _)| (p, o)))
}

/// Passive dampings searched, N s/m (geometric, 10 kN s/m to 2 MN s/m).
fn damping_grid() -> impl Iterator<Item = f64> {
    (0..=32).map(|i| 1e4 * 200f64.powf(f64::from(i) / 32.0))
}

/// The best passive damping within the budget.
pub fn best_passive(
    model: &DesignModel,
    psd: &[f64; BINS],
    budget: &Budget,
) -> Option<(f64, Outcome)> {
    pick(damping_grid().map(|b| (b, model.passive(psd, b))), budget)
}

/// The best excitation feed-forward (rate gain c in s, damping B_p) within the budget.
pub fn best_feedforward(
    model: &DesignModel,
    psd: &[f64; BINS],
    budget: &Budget,
) -> Option<((f64, f64), Outcome)> {
    let candidates = (0..=30).flat_map(|i| {
        let c = 0.1 * f64::from(i);
        (0..=20).map(move |j| (c, 25e3 * f64::from(j)))
    });
    pick(
        candidates.map(|(c, b)| ((c, b), model.feedforward(psd, c, b))),
        budget,
    )
}

/// The best scale `a` (0.05 ..= 1) of the velocity-tracking gain `G` within the budget.
pub fn best_tracking_scale(
    model: &DesignModel,
    psd: &[f64; BINS],
    gain: f64,
    budget: &Budget,
) -> Option<(f64, Outcome)> {
    pick(
        (1..=20).map(|i| {
            let a = 0.05 * f64::from(i);
            (a, model.tracking(psd, a * gain))
        }),
        budget,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> (WecConfig, HydroTable, DesignModel) {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let m = DesignModel::new(&wec, &hydro, &RateFilter::new(8.0, 1e-3));
        (wec, hydro, m)
    }

    /// One bin with unit mean square.
    fn line(b: usize) -> [f64; BINS] {
        let mut psd = [0.0; BINS];
        psd[b] = 1.0 / BIN_WIDTH_RAD_S;
        psd
    }

    #[test]
    fn passive_matches_the_model_crates_formula() {
        let (wec, hydro, m) = model();
        let b = 10;
        let w = bin_omega(b);
        let (re, im) = hydro.excitation(w);
        let cu = CopperLoss::new(&wec.generator);
        // A component of amplitude a has mean square |F a|^2 / 2.
        let a = (2.0 / (re * re + im * im)).sqrt();
        let (abs, el) = wec_model::power::passive_power_w(&hydro, &wec, [(a, w)], 2e5, Some(&cu));
        let o = m.passive(&line(b), 2e5);
        assert!(
            (o.absorbed_w - abs).abs() < 1e-9 * abs,
            "{} {abs}",
            o.absorbed_w
        );
        assert!((o.electrical_w - el).abs() < 1e-9 * abs);
        // Without control the passive damper matches the feed-forward with c = 0.
        assert_eq!(m.feedforward(&line(b), 0.0, 2e5), o);
    }

    #[test]
    fn tracking_gain_maximises_tracking_power() {
        let (wec, hydro, m) = model();
        let b = 14;
        let g = m.tracking_gain_at(&wec, &hydro, bin_omega(b));
        let p = |x: f64| m.tracking(&line(b), x).electrical_w;
        assert!(p(g) > p(0.9 * g) && p(g) > p(1.1 * g));
        assert!(p(g) > 0.0);
    }

    #[test]
    fn a_tight_budget_lowers_the_design() {
        let (_, _, m) = model();
        let mut psd = [0.0; BINS];
        for (b, s) in psd.iter_mut().enumerate() {
            let w = bin_omega(b);
            *s = 1e10 * (-((w - 0.9) / 0.2).powi(2)).exp(); // a band around 0.9 rad/s
        }
        let loose = Budget {
            force_rms_n: 1e9,
            stroke_rms_m: 1e9,
        };
        let tight = Budget {
            force_rms_n: 5e4,
            stroke_rms_m: 0.3,
        };
        let (_, a) = best_feedforward(&m, &psd, &loose).unwrap();
        let (_, b) = best_feedforward(&m, &psd, &tight).unwrap();
        assert!(b.electrical_w < a.electrical_w);
        assert!(b.force_rms_n <= tight.force_rms_n && b.stroke_rms_m <= tight.stroke_rms_m);
        let (_, p) = best_passive(&m, &psd, &tight).unwrap();
        assert!(
            b.electrical_w > p.electrical_w,
            "feed-forward beats passive in the same budget"
        );
    }
}
