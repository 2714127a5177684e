//! The shipped control laws (docs/model.md section 9.6). Each one
//!
//! 1. holds the converter's safe passive damping (`converter.fallback_damping_n_s_per_m`)
//!    while the estimate is not usable (converging, just reset, non-finite) and until it has
//!    seen enough of the sea to design itself (`Tuning::warmup_s` of estimates);
//! 2. estimates the excitation spectrum from the estimates ([`SpectrumEstimator`]) and, every
//!    `Tuning::redesign_period_s`, designs its parameters for that spectrum
//!    ([`crate::design`]) within an RMS force and stroke budget (fractions of the limits),
//!    moving its parameters a fraction `Tuning::design_step` of the way to each new design (a
//!    spectrum from a few minutes of sea is noisy, and a sudden change of a reactive law costs
//!    the energy the buoy's wider motion then stores);
//! 3. computes its setpoint from each estimate, adds the stroke guard (extra damping and a
//!    spring pushing back once |z| passes `Tuning::guard_start` of the stroke while moving
//!    outward) and limits its force to the converter's limit, so it never asks for more than
//!    the converter can give.
//!
//! Per estimate the work is a few dozen flops and nothing allocates; the spectrum and the
//! design (about 100k and 30k multiply-adds) run once per redesign period inside `update`.

use serde::Serialize;
use wec_config::WecConfig;
use wec_messages::{ESTIMATE_CONVERGING, ESTIMATE_FILTER_RESET, Estimate};
use wec_model::HydroTable;

use crate::design::{
    Budget, DesignModel, Outcome, best_feedforward, best_passive, best_tracking_scale,
};
use crate::signal::{RateFilter, SpectrumEstimator};
use crate::{Controller, Forecast, Setpoint};

/// The laws' tuning. The defaults were chosen on wave and noise seeds that the evaluation does
/// not score (buoys 1001 to 1003 of S1 and S3, `Scenario::for_wec`), with
/// `cargo run --release -p wec-eval --example controller_tuning`: the budgets and the guard's
/// start trade power against the margin to the end stops (the guard starting at 0.8 of the
/// stroke kept |z| <= 1.38 m on every tuning seed; 0.85 gained 1 % and left 6 cm); docs/model.md
/// section 9.6 and the README give the numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tuning {
    /// RMS force a design may use, as a fraction of the force limit.
    pub force_budget: f64,
    /// RMS heave a design may use, as a fraction of the stroke limit.
    pub stroke_budget: f64,
    /// The stroke guard acts beyond this fraction of the stroke limit.
    pub guard_start: f64,
    /// The guard's extra damping, N s/m.
    pub guard_damping_n_s_per_m: f64,
    /// The guard's spring, N/m, on the distance past its start.
    pub guard_stiffness_n_per_m: f64,
    /// Cutoff of the rate filter on the excitation estimate, rad/s.
    pub rate_cutoff_rad_s: f64,
    /// Seconds between designs.
    pub redesign_period_s: f64,
    /// Seconds of usable estimates before the first design.
    pub warmup_s: f64,
    /// The fraction of the way from the parameters in use to a new design taken at each design
    /// (1: jump to it).
    pub design_step: f64,
    /// Velocity tracking: proportional gain of the velocity loop, N s/m (applied by the
    /// converter on its own velocity).
    pub tracking_kp_n_s_per_m: f64,
    /// Velocity tracking: integral gain of the velocity loop, N/m.
    pub tracking_ki_n_per_m: f64,
    /// The predictive law's horizon problem (its fallback is the feed-forward of this tuning).
    pub predictive: crate::predictive::PredictiveTuning,
}

impl Default for Tuning {
    fn default() -> Self {
        Self {
            force_budget: 0.55,
            stroke_budget: 0.45,
            guard_start: 0.8,
            guard_damping_n_s_per_m: 1e6,
            guard_stiffness_n_per_m: 5e5,
            rate_cutoff_rad_s: 8.0,
            redesign_period_s: 10.0,
            warmup_s: 60.0,
            design_step: 0.3,
            tracking_kp_n_s_per_m: 1e6,
            tracking_ki_n_per_m: 2e6,
            predictive: crate::predictive::PredictiveTuning::default(),
        }
    }
}

/// What a law is doing, for logs and reports.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LawStatus {
    /// Designs made so far.
    pub designs: u64,
    /// The estimated peak frequency of the excitation, rad/s (0 before the first design).
    pub peak_omega_rad_s: f64,
    /// The damping in use, N s/m.
    pub damping_n_s_per_m: f64,
    /// Feed-forward: the rate gain in use, s.
    pub rate_gain_s: f64,
    /// Velocity tracking: the velocity gain in use, m/s per N.
    pub velocity_gain_m_per_s_per_n: f64,
    /// The design's prediction for the estimated sea (linear: no drag, friction, saturation).
    pub predicted: Outcome,
    /// Estimates the law could not use (converging, reset, non-finite): the fallback damping.
    pub unusable_estimates: u64,
    /// Estimates on which the stroke guard acted.
    pub guarded_estimates: u64,
    /// Predictive: horizon problems solved (one per forecast received).
    pub solves: u64,
    /// Predictive: usable estimates with no usable forecast (missing, stale, converging,
    /// non-finite), on which the law fell back to the excitation feed-forward.
    pub forecast_fallbacks: u64,
}

/// What every law shares: the limits, the guard, the estimate's rate and spectrum, the design
/// schedule.
#[derive(Debug, Clone)]
struct Core {
    period_s: f64,
    force_limit_n: f64,
    stroke_limit_m: f64,
    fallback_damping: f64,
    tuning: Tuning,
    rate: RateFilter,
    spectrum: SpectrumEstimator,
    model: DesignModel,
    budget: Budget,
    since_design: u64,
    design_every: u64,
    status: LawStatus,
    wec: WecConfig,
    hydro: HydroTable,
}

/// One estimate as the laws see it.
#[derive(Debug, Clone, Copy)]
struct Observation {
    /// The estimate can be used.
    usable: bool,
    /// A new design is due and the spectrum was updated for it.
    redesign: bool,
    /// The filtered excitation force, N.
    f_ex_n: f64,
    /// Its rate, N/s.
    f_ex_rate_n_per_s: f64,
}

impl Core {
    fn new(wec: &WecConfig, hydro: &HydroTable, tuning: &Tuning) -> Self {
        let period_s = wec.sensors.period_s;
        let rate = RateFilter::new(tuning.rate_cutoff_rad_s, period_s);
        Self {
            period_s,
            force_limit_n: wec.converter.force_limit_n,
            stroke_limit_m: wec.stroke.limit_m,
            fallback_damping: wec.converter.fallback_damping_n_s_per_m,
            tuning: *tuning,
            rate,
            spectrum: SpectrumEstimator::new(period_s),
            model: DesignModel::new(wec, hydro, &rate),
            budget: Budget {
                force_rms_n: tuning.force_budget * wec.converter.force_limit_n,
                stroke_rms_m: tuning.stroke_budget * wec.stroke.limit_m,
            },
            since_design: 0,
            design_every: (tuning.redesign_period_s / period_s).round().max(1.0) as u64,
            status: LawStatus {
                damping_n_s_per_m: wec.converter.fallback_damping_n_s_per_m,
                ..LawStatus::default()
            },
            wec: wec.clone(),
            hydro: hydro.clone(),
        }
    }

    fn observe(&mut self, e: &Estimate) -> Observation {
        if e.flags & ESTIMATE_FILTER_RESET != 0 {
            self.rate.reset();
            self.spectrum.reset();
        }
        let usable = e.flags & (ESTIMATE_CONVERGING | ESTIMATE_FILTER_RESET) == 0 && e.is_finite();
        if !usable {
            self.status.unusable_estimates += 1;
            return Observation {
                usable: false,
                redesign: false,
                f_ex_n: 0.0,
                f_ex_rate_n_per_s: 0.0,
            };
        }
        let (f, rate) = self.rate.step(e.f_ex_n);
        self.spectrum.push(e.f_ex_n);
        self.since_design += 1;
        let redesign = self.since_design >= self.design_every
            && self.spectrum.recorded_s() >= self.tuning.warmup_s
            && self.spectrum.update();
        if redesign {
            self.since_design = 0;
            self.status.designs += 1;
            self.status.peak_omega_rad_s = self.spectrum.peak_omega_rad_s().unwrap_or(0.0);
        }
        Observation {
            usable: true,
            redesign,
            f_ex_n: f,
            f_ex_rate_n_per_s: rate,
        }
    }

    fn designed(&self) -> bool {
        self.status.designs > 0
    }

    /// A parameter moved `design_step` of the way from `now` to a new design's `new`.
    fn step(&self, now: f64, new: f64) -> f64 {
        now + self.tuning.design_step * (new - now)
    }

    /// The guard (beyond its start, moving outward) and the force limit.
    fn finish(&mut self, e: &Estimate, mut sp: Setpoint) -> Setpoint {
        let start = self.tuning.guard_start * self.stroke_limit_m;
        let (z, v) = (e.z_m, e.v_mps);
        if z.abs() > start && z * v > 0.0 {
            self.status.guarded_estimates += 1;
            let k = self.tuning.guard_stiffness_n_per_m;
            sp.damping_n_s_per_m += self.tuning.guard_damping_n_s_per_m;
            sp.stiffness_n_per_m += k;
            sp.force_n += k * start * z.signum();
        }
        let lim = self.force_limit_n;
        sp.force_n = sp.force_n.clamp(-lim, lim);
        sp
    }

    fn fallback(&self) -> Setpoint {
        Setpoint::damping(self.fallback_damping)
    }
}

/// Passive damping tuned to the sea state: `f = -B_p v` (applied by the converter on its own
/// velocity), B_p the electrically best passive damping for the estimated excitation spectrum
/// within the budget (copper loss included), redesigned as the sea changes.
#[derive(Debug, Clone)]
pub struct PassiveDamping {
    core: Core,
}

impl PassiveDamping {
    /// The law for the device of `wec` and `hydro`.
    pub fn new(wec: &WecConfig, hydro: &HydroTable, tuning: &Tuning) -> Self {
        Self {
            core: Core::new(wec, hydro, tuning),
        }
    }
}

impl Controller for PassiveDamping {
    fn name(&self) -> &'static str {
        crate::ControllerKind::Passive.as_str()
    }

    fn status(&self) -> LawStatus {
        self.core.status
    }

    fn update(&mut self, e: &Estimate, _forecast: Option<&dyn Forecast>) -> Setpoint {
        let c = &mut self.core;
        let o = c.observe(e);
        if o.redesign
            && let Some((b, out)) = best_passive(&c.model, c.spectrum.psd(), &c.budget)
        {
            c.status.damping_n_s_per_m = c.step(c.status.damping_n_s_per_m, b);
            c.status.predicted = out;
        }
        if !o.usable {
            return c.fallback();
        }
        let sp = Setpoint::damping(c.status.damping_n_s_per_m);
        c.finish(e, sp)
    }
}

/// Velocity tracking after Fusco and Ringwood ("a simple and effective real-time controller"):
/// the buoy's velocity is made to follow `v_ref = a G(w_p) f_ex`, in phase with the estimated
/// excitation force, where w_p is the estimated peak frequency of the excitation spectrum and
/// `G` the electrically best in-phase gain at w_p with the copper loss
/// (`(1 + 2kB) / (2B + 2k|Z_i|^2)`, which is their `1 / (2B)` without loss), scaled by the
/// `a <= 1` of most electrical power whose stroke keeps to the budget and whose RMS force keeps
/// below the force limit (in phase with f_ex the PTO must hold the buoy against the hydrostatic
/// spring: its force is at least the excitation's at any gain, so far below resonance this law
/// is force-hungry, and with the copper loss it can deliver less than passive damping). A PI loop tracks
/// v_ref: its proportional part is sent as damping (the converter applies it on its own
/// velocity), its integral (on the estimated velocity, anti-windup at the force limit) as force.
/// Inside the stroke guard v_ref is held at 0 where it points outward.
#[derive(Debug, Clone)]
pub struct VelocityTracking {
    core: Core,
    gain: f64,
    integral_n: f64,
}

impl VelocityTracking {
    /// The law for the device of `wec` and `hydro`.
    pub fn new(wec: &WecConfig, hydro: &HydroTable, tuning: &Tuning) -> Self {
        Self {
            core: Core::new(wec, hydro, tuning),
            gain: 0.0,
            integral_n: 0.0,
        }
    }
}

impl Controller for VelocityTracking {
    fn name(&self) -> &'static str {
        crate::ControllerKind::VelocityTracking.as_str()
    }

    fn status(&self) -> LawStatus {
        self.core.status
    }

    fn update(&mut self, e: &Estimate, _forecast: Option<&dyn Forecast>) -> Setpoint {
        let c = &mut self.core;
        let o = c.observe(e);
        if o.redesign && c.status.peak_omega_rad_s > 0.0 {
            let g = c
                .model
                .tracking_gain_at(&c.wec, &c.hydro, c.status.peak_omega_rad_s);
            // Tracking in phase needs a force at least the excitation's whatever the gain (the
            // buoy must be held against the hydrostatic spring), so it cannot keep to the
            // force budget; its stroke must.
            let budget = Budget {
                force_rms_n: c.force_limit_n,
                ..c.budget
            };
            if let Some((a, out)) = best_tracking_scale(&c.model, c.spectrum.psd(), g, &budget) {
                self.gain = if c.status.designs > 1 {
                    c.step(self.gain, a * g)
                } else {
                    a * g
                };
                c.status.velocity_gain_m_per_s_per_n = self.gain;
                c.status.damping_n_s_per_m = c.tuning.tracking_kp_n_s_per_m;
                c.status.predicted = out;
            }
        }
        if !o.usable || !c.designed() {
            self.integral_n = 0.0;
            return c.fallback();
        }
        let mut v_ref = self.gain * o.f_ex_n;
        let start = c.tuning.guard_start * c.stroke_limit_m;
        if e.z_m.abs() > start && e.z_m * v_ref > 0.0 {
            v_ref = 0.0;
        }
        let lim = c.force_limit_n;
        self.integral_n = (self.integral_n
            + c.tuning.tracking_ki_n_per_m * (v_ref - e.v_mps) * c.period_s)
            .clamp(-lim, lim);
        let kp = c.tuning.tracking_kp_n_s_per_m;
        let sp = Setpoint {
            force_n: kp * v_ref + self.integral_n,
            damping_n_s_per_m: kp,
            stiffness_n_per_m: 0.0,
        };
        c.finish(e, sp)
    }
}

/// The excitation feed-forward: `f = -c d/dt(f_ex) - B_p v`. Far below the floater's resonance
/// (its natural period is 3 s; these seas peak at 7 to 13 s) the buoy follows the hydrostatic
/// spring, `z ~ (f_ex + f) / S`, so the power the PTO absorbs is `-<f d/dt(f_ex)> / S`: a force
/// in quadrature with the excitation, `-c d/dt(f_ex)`, absorbs `c <d/dt(f_ex)^2> / S` without
/// widening the motion much, and with the copper loss `k f^2` the best gain is
/// `c = 1 / (2 k S)` at every frequency (the loss-limited complex-conjugate law). The rate comes
/// from the estimate through the rate filter; `c` and a damping `B_p` are designed for the
/// estimated spectrum within the force and stroke budget, with the filter's phase and the
/// floater's full impedance in the design.
#[derive(Debug, Clone)]
pub struct ExcitationFeedforward {
    core: Core,
    rate_gain_s: f64,
}

impl ExcitationFeedforward {
    /// The law for the device of `wec` and `hydro`.
    pub fn new(wec: &WecConfig, hydro: &HydroTable, tuning: &Tuning) -> Self {
        Self {
            core: Core::new(wec, hydro, tuning),
            rate_gain_s: 0.0,
        }
    }
}

impl Controller for ExcitationFeedforward {
    fn name(&self) -> &'static str {
        crate::ControllerKind::Feedforward.as_str()
    }

    fn status(&self) -> LawStatus {
        self.core.status
    }

    fn update(&mut self, e: &Estimate, _forecast: Option<&dyn Forecast>) -> Setpoint {
        match self.unfinished(e) {
            Ok(sp) => self.core.finish(e, sp),
            Err(fallback) => fallback,
        }
    }
}

impl ExcitationFeedforward {
    /// One estimate through the law without the guard and the force limit: `Ok` the law's
    /// setpoint, `Err` the fallback damping (an unusable estimate). The predictive law runs its
    /// feed-forward through this, so its design stays current while the forecast drives.
    pub(crate) fn unfinished(&mut self, e: &Estimate) -> Result<Setpoint, Setpoint> {
        let c = &mut self.core;
        let o = c.observe(e);
        if o.redesign
            && let Some(((rate_gain, b), out)) =
                best_feedforward(&c.model, c.spectrum.psd(), &c.budget)
        {
            self.rate_gain_s = c.step(self.rate_gain_s, rate_gain);
            c.status.rate_gain_s = self.rate_gain_s;
            c.status.damping_n_s_per_m = c.step(c.status.damping_n_s_per_m, b);
            c.status.predicted = out;
        }
        if !o.usable {
            return Err(c.fallback());
        }
        Ok(Setpoint {
            force_n: -self.rate_gain_s * o.f_ex_rate_n_per_s,
            damping_n_s_per_m: c.status.damping_n_s_per_m,
            stiffness_n_per_m: 0.0,
        })
    }

    /// The guard and the force limit on a setpoint (counted in the status).
    pub(crate) fn finish(&mut self, e: &Estimate, sp: Setpoint) -> Setpoint {
        self.core.finish(e, sp)
    }

    /// The status, mutable (the predictive law adds its counters).
    pub(crate) fn status_mut(&mut self) -> &mut LawStatus {
        &mut self.core.status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate(seq: u64, f_ex_n: f64, z_m: f64, v_mps: f64) -> Estimate {
        Estimate {
            seq,
            f_ex_n,
            z_m,
            v_mps,
            ..Estimate::default()
        }
    }

    #[test]
    fn unusable_estimates_get_the_fallback_damping() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let fb = Setpoint::damping(wec.converter.fallback_damping_n_s_per_m);
        for kind in crate::ControllerKind::ALL {
            let mut law = kind.build(&wec, &hydro, 0);
            let mut e = estimate(0, 1e5, 0.0, 0.0);
            e.flags = ESTIMATE_CONVERGING;
            assert_eq!(law.update(&e, None), fb, "{kind}");
            let e = estimate(1, f64::NAN, 0.0, 0.0);
            assert_eq!(law.update(&e, None), fb, "{kind}");
        }
    }

    #[test]
    fn designs_after_the_warmup_and_stays_within_the_limits() {
        let (wec, hydro) = (WecConfig::default(), HydroTable::default());
        let lim = wec.converter.force_limit_n;
        for kind in crate::ControllerKind::ALL {
            let mut law = kind.build(&wec, &hydro, 0);
            let (mut max_f, mut guarded) = (0.0f64, false);
            for k in 0..120_000u64 {
                let t = k as f64 * 1e-3;
                // A 9 s sea of 150 kN and a buoy drifting to the end of its stroke.
                let f = 1.5e5 * (0.7 * t).cos();
                let z = 1.4 * (0.7 * t).sin();
                let sp = law.update(&estimate(k, f, z, 0.98 * (0.7 * t).cos()), None);
                assert!(sp.force_n.is_finite() && sp.damping_n_s_per_m >= 0.0);
                max_f = max_f.max(sp.force_n.abs());
                guarded |= sp.stiffness_n_per_m > 0.0;
            }
            assert!(max_f <= lim, "{kind}: {max_f}");
            assert!(guarded, "{kind}: the guard never acted");
        }
        let mut ff = ExcitationFeedforward::new(&wec, &hydro, &Tuning::default());
        for k in 0..120_000u64 {
            let t = k as f64 * 1e-3;
            ff.update(&estimate(k, 1.5e5 * (0.7 * t).cos(), 0.0, 0.0), None);
        }
        let s = ff.status();
        assert!(s.designs >= 2, "{s:?}");
        assert!((s.peak_omega_rad_s - 0.7).abs() < 0.03, "{s:?}");
        assert!(
            s.rate_gain_s > 0.0 && s.predicted.electrical_w > 0.0,
            "{s:?}"
        );
    }
}
