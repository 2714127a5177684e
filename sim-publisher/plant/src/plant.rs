//! The plant: the simulated WEC, wave to wire (docs/model.md section 4).
//!
//! Per sensor period Ts the plant
//! 1. advances the wave synthesizer to the end of the period (eta, v_f, f_ex and their rates);
//! 2. integrates the heave mechanics ([`wec_model::physics::HeaveModel`] with the plant's sharp
//!    friction and the relative-velocity drag, the ONE definition of the equations) together with
//!    the generator's electrical state, with fixed-step RK4 at `substeps` steps per period; within
//!    the period f_ex and v_f are cubic-Hermite interpolated from the two end samples (essentially
//!    exact for wave content below 1 Hz);
//! 3. samples the truth and the sensors at the end of the period.
//!
//! The number of RK4 steps per period is the configured `plant.substeps` (>= 10), raised if the
//! fastest time constant of the plant (the electrical L/(R_s+R_L), the friction law's
//! M / (k (F_c + F_s)), the bridge's LC loop) would get fewer than [`STEPS_PER_TIME_CONSTANT`]
//! steps: at 1 kHz sensors that is 10 steps of 0.1 ms; at 100 Hz with the linear load 54 steps.

use std::ops::Range;

use wec_config::{Scenario, WecConfig};
use wec_messages::{PtoCommand, TRUTH_END_STOP, TRUTH_PTO_SATURATED};
use wec_model::HydroTable;
use wec_model::physics::{DragLaw, FrictionLaw, HeaveModel, HeaveState, V, Z};
use wec_model::pto::{ConverterLaw, EndStopLaw};

use crate::generator::{ActiveConverter, ElectricalState, Generator, GeneratorModel};
use crate::pto::{PtoSupervisor, Verdict};
use crate::sensors::{SensorModel, SensorReading};
use crate::waves::{WaveField, WaveSample, WaveSynthesizer};

/// RK4 steps at least per fastest time constant of the plant.
pub const STEPS_PER_TIME_CONSTANT: f64 = 4.0;

/// The plant's true values at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Surface elevation at the buoy, eta.
    pub eta_m: f64,
    /// True wave excitation force f_ex.
    pub f_ex_n: f64,
    /// Heave displacement z.
    pub z_m: f64,
    /// Heave velocity v.
    pub v_mps: f64,
    /// Generator force on the buoy f_em (opposes the motion when generating).
    pub f_em_n: f64,
    /// Electrical power into the load: (3/2) R_L (i_d^2 + i_q^2) for the linear load,
    /// v_dc^2 / R for the diode bridge, 0 for open terminals.
    pub power_w: f64,
    /// Vertical velocity of the water surface, v_f = d eta / dt.
    pub v_f_mps: f64,
    /// The power take-off's state, `wec_messages::TRUTH_*` bits (0 for a passive load within
    /// its stroke).
    pub flags: u32,
}

/// One sensor sample with the plant's truth at the same instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSample {
    /// Sample index k, from 0.
    pub seq: u64,
    /// t = k Ts.
    pub t_s: f64,
    /// What the sensors measured.
    pub sensors: SensorReading,
    /// The true values.
    pub truth: Truth,
}

/// A plant that cannot be built from its inputs. Every cause lies in the configuration.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// A wave component outside the frequency range of the hydrodynamic table (whose values
    /// would be extrapolated as constants).
    #[error(
        "scenario `{scenario}`: a wave component at omega = {omega_rad_s:.4} rad/s lies outside the hydrodynamic table ({lo_rad_s} ..= {hi_rad_s} rad/s); narrow `sea.f_min_over_fp` / `sea.f_max_over_fp` or extend the table"
    )]
    OutsideHydroTable {
        scenario: String,
        omega_rad_s: f64,
        lo_rad_s: f64,
        hi_rad_s: f64,
    },
    /// A substep override of zero.
    #[error("plant: substeps = {0}: must be an integer >= 1 (RK4 steps per sensor period)")]
    InvalidSubsteps(u32),
    /// A non-finite initial state.
    #[error("plant: initial state z = {z_m} m, v = {v_mps} m/s: must be finite")]
    NonFiniteInitialState { z_m: f64, v_mps: f64 },
}

impl PlantError {
    /// Exit code a binary uses: every plant error is a configuration error.
    pub const EXIT_CODE: i32 = wec_config::ConfigError::EXIT_CODE;
}

/// Builds a [`Plant`] with options beyond the configuration (tests, checks, experiments).
#[derive(Debug, Clone)]
pub struct PlantBuilder<'a> {
    wec: &'a WecConfig,
    scenario: &'a Scenario,
    hydro: &'a HydroTable,
    waves: Option<WaveField>,
    z0_m: f64,
    v0_mps: f64,
    substeps: Option<u32>,
    active_pto: Option<u32>,
    end_stops: bool,
}

impl<'a> PlantBuilder<'a> {
    /// The plant of a WEC in a scenario, with the scenario's seeded sea, at rest.
    pub fn new(wec: &'a WecConfig, scenario: &'a Scenario, hydro: &'a HydroTable) -> Self {
        Self {
            wec,
            scenario,
            hydro,
            waves: None,
            z0_m: 0.0,
            v0_mps: 0.0,
            substeps: None,
            active_pto: None,
            end_stops: false,
        }
    }

    /// The closed-loop plant of WEC `wec_id`: the active converter (`config/wec.toml`
    /// `[converter]`) replaces the scenario's load and follows the commands handed to
    /// [`Plant::receive_command`] ([`crate::pto`]), and the end stops of the stroke act
    /// (`[stroke]`).
    pub fn active_pto(mut self, wec_id: u32) -> Self {
        self.active_pto = Some(wec_id);
        self.end_stops = true;
        self
    }

    /// The end stops of the stroke with the scenario's own load (the closed loop's passive
    /// baselines; the paper's plant has none).
    pub fn end_stops(mut self) -> Self {
        self.end_stops = true;
        self
    }

    /// Replaces the scenario's sea by the given wave field (e.g. [`WaveField::regular`] or
    /// [`WaveField::calm`]).
    pub fn waves(mut self, field: WaveField) -> Self {
        self.waves = Some(field);
        self
    }

    /// Initial heave displacement z(0) (default 0).
    pub fn initial_displacement_m(mut self, z_m: f64) -> Self {
        self.z0_m = z_m;
        self
    }

    /// Initial heave velocity v(0) (default 0).
    pub fn initial_velocity_mps(mut self, v_mps: f64) -> Self {
        self.v0_mps = v_mps;
        self
    }

    /// RK4 steps per sensor period, overriding the rule of the module documentation.
    pub fn substeps(mut self, n: u32) -> Self {
        self.substeps = Some(n);
        self
    }

    /// The plant.
    pub fn build(self) -> Result<Plant, PlantError> {
        let (wec, scenario) = (self.wec, self.scenario);
        if !(self.z0_m.is_finite() && self.v0_mps.is_finite()) {
            return Err(PlantError::NonFiniteInitialState {
                z_m: self.z0_m,
                v_mps: self.v0_mps,
            });
        }
        let field = self
            .waves
            .unwrap_or_else(|| WaveField::jonswap(&scenario.sea));
        let (lo, hi) = self.hydro.omega_range();
        if let Some((w_lo, w_hi)) = field.omega_range_rad_s() {
            for w in [w_lo, w_hi] {
                if !(lo..=hi).contains(&w) {
                    return Err(PlantError::OutsideHydroTable {
                        scenario: scenario.name.clone(),
                        omega_rad_s: w,
                        lo_rad_s: lo,
                        hi_rad_s: hi,
                    });
                }
            }
        }
        let drag = if scenario.drag {
            DragLaw::new(wec)
        } else {
            DragLaw::none()
        };
        let friction = if scenario.friction {
            FrictionLaw::plant(wec)
        } else {
            FrictionLaw::none()
        };
        let model = HeaveModel::new(wec, drag, friction);
        let pto = self.active_pto.map(|id| PtoSupervisor::new(wec, id));
        let generator = match &pto {
            Some(p) => GeneratorModel::Active(ActiveConverter::new(
                ConverterLaw::from_wec(wec),
                p.fallback(),
            )),
            None => GeneratorModel::new(&wec.generator, &scenario.load),
        };
        let end_stop = self.end_stops.then(|| EndStopLaw::new(&wec.stroke));
        let substeps = match self.substeps {
            Some(0) => return Err(PlantError::InvalidSubsteps(0)),
            Some(n) => n,
            None => required_substeps(wec, &model, &generator),
        };
        let period_s = wec.sensors.period_s;
        let waves = WaveSynthesizer::new(&field, self.hydro, period_s);
        let rate = 1.0 / period_s;
        let sample_rate_hz = ((rate - rate.round()).abs() < 1e-9 * rate).then(|| rate.round());
        let mut x = HeaveState::zeros();
        x[Z] = self.z0_m;
        x[V] = self.v0_mps;
        Ok(Plant {
            model,
            generator,
            wave_now: waves.current(),
            waves,
            sensors: SensorModel::new(&wec.sensors, scenario.sensors.seed),
            x,
            e: [0.0; 2],
            pto,
            end_stop,
            seq: 0,
            started: false,
            period_s,
            sample_rate_hz,
            substeps,
            h_s: period_s / substeps as f64,
            hermite: hermite_weights(substeps, period_s),
        })
    }
}

/// RK4 steps per sensor period: `plant.substeps`, or more if the fastest time constant needs it.
fn required_substeps(wec: &WecConfig, model: &HeaveModel, generator: &GeneratorModel) -> u32 {
    let f = &model.friction;
    let friction_gain = f.sharpness_s_per_m * (f.coulomb_n + f.stribeck_n) + f.viscous_n_s_per_m;
    let tau_friction = if friction_gain > 0.0 {
        model.total_mass_kg / friction_gain
    } else {
        f64::INFINITY
    };
    let tau = generator.fastest_time_constant_s().min(tau_friction);
    let needed = (STEPS_PER_TIME_CONSTANT * wec.sensors.period_s / tau).ceil();
    // `needed` is finite and small for any validated configuration; a huge value saturates.
    (needed as u32).max(wec.plant.substeps)
}

/// Cubic Hermite weights at the 2n+1 RK4 stage instants theta = m / (2n) of a period T:
/// p(theta) = h00 y0 + h10 T y0' + h01 y1 + h11 T y1', stored as [h00, h10 T, h01, h11 T].
fn hermite_weights(substeps: u32, period_s: f64) -> Vec<[f64; 4]> {
    let m = 2 * substeps as usize;
    (0..=m)
        .map(|j| {
            let t = j as f64 / m as f64;
            let (t2, t3) = (t * t, t * t * t);
            [
                2.0 * t3 - 3.0 * t2 + 1.0,
                (t3 - 2.0 * t2 + t) * period_s,
                -2.0 * t3 + 3.0 * t2,
                (t3 - t2) * period_s,
            ]
        })
        .collect()
}

/// The simulated WEC.
#[derive(Debug, Clone)]
pub struct Plant {
    model: HeaveModel,
    generator: GeneratorModel,
    waves: WaveSynthesizer,
    wave_now: WaveSample,
    sensors: SensorModel,
    x: HeaveState,
    e: ElectricalState,
    pto: Option<PtoSupervisor>,
    end_stop: Option<EndStopLaw>,
    seq: u64,
    started: bool,
    period_s: f64,
    /// 1/Ts when it is an integer number of hertz (then t = k / f_s, correctly rounded).
    sample_rate_hz: Option<f64>,
    substeps: u32,
    h_s: f64,
    hermite: Vec<[f64; 4]>,
}

impl Plant {
    /// The plant of a WEC in a scenario (the scenario's sea, load, forces and seeds), at rest.
    pub fn new(
        wec: &WecConfig,
        scenario: &Scenario,
        hydro: &HydroTable,
    ) -> Result<Plant, PlantError> {
        PlantBuilder::new(wec, scenario, hydro).build()
    }

    /// Buoy `index` of a farm in the scenario: its own waves and sensor noise
    /// ([`Scenario::for_wec`]; index 0 is the scenario itself).
    pub fn new_for_wec(
        wec: &WecConfig,
        scenario: &Scenario,
        hydro: &HydroTable,
        index: u32,
    ) -> Result<Plant, PlantError> {
        Plant::new(wec, &scenario.for_wec(index), hydro)
    }

    /// A builder with more options.
    pub fn builder<'a>(
        wec: &'a WecConfig,
        scenario: &'a Scenario,
        hydro: &'a HydroTable,
    ) -> PlantBuilder<'a> {
        PlantBuilder::new(wec, scenario, hydro)
    }

    /// Ts.
    pub fn sensor_period_s(&self) -> f64 {
        self.period_s
    }

    /// RK4 steps per sensor period.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// The generator and load model.
    pub fn generator(&self) -> &GeneratorModel {
        &self.generator
    }

    /// The heave model in use (plant friction and drag as the scenario selects).
    pub fn heave_model(&self) -> &HeaveModel {
        &self.model
    }

    /// The electrical state of the load model at the last sample ([i_d, i_q] for the linear load,
    /// [i, v_dc] for the diode bridge).
    pub fn electrical_state(&self) -> ElectricalState {
        self.e
    }

    /// The heave state [z, v, q_r] at the last sample.
    pub fn heave_state(&self) -> HeaveState {
        self.x
    }

    /// The active converter's command handling (`None` with a passive load).
    pub fn pto(&self) -> Option<&PtoSupervisor> {
        self.pto.as_ref()
    }

    /// The same, mutable (to take its transitions for the log).
    pub fn pto_mut(&mut self) -> Option<&mut PtoSupervisor> {
        self.pto.as_mut()
    }

    /// The end stops (`None`: the paper's plant, without).
    pub fn end_stop(&self) -> Option<&EndStopLaw> {
        self.end_stop.as_ref()
    }

    /// Hands the active converter a command that arrived `fraction` (0 ..= 1) into the period
    /// after the last sample; it acts from there if valid ([`crate::pto`]). `None` with a
    /// passive load (the command is ignored).
    pub fn receive_command(&mut self, cmd: &PtoCommand, fraction: f64) -> Option<Verdict> {
        let seq = self.seq;
        self.pto.as_mut().map(|p| p.receive(cmd, seq, fraction))
    }

    /// Advances one sensor period (except the first call, which returns the initial sample at
    /// t = 0) and returns the sample. No allocation, no logging.
    pub fn step(&mut self) -> PlantSample {
        if self.started {
            let w0 = self.wave_now;
            let w1 = self.waves.advance();
            let (m, x, e, hw, h, es) = (
                &self.model,
                &mut self.x,
                &mut self.e,
                &self.hermite,
                self.h_s,
                self.end_stop.as_ref(),
            );
            let n = self.substeps;
            match (&mut self.generator, &mut self.pto) {
                (GeneratorModel::Active(g), Some(pto)) => {
                    let p = pto.schedule(self.seq, n);
                    let (before, after) = (g.with_reference(p.before), g.with_reference(p.after));
                    integrate(m, &before, x, e, &w0, &w1, hw, h, 0..p.switch_step, es);
                    integrate(m, &after, x, e, &w0, &w1, hw, h, p.switch_step..n, es);
                    *g = after;
                }
                (GeneratorModel::Linear(g), _) => integrate(m, g, x, e, &w0, &w1, hw, h, 0..n, es),
                (GeneratorModel::DiodeBridge(g), _) => {
                    integrate(m, g, x, e, &w0, &w1, hw, h, 0..n, es)
                }
                (GeneratorModel::Open(g), _) => integrate(m, g, x, e, &w0, &w1, hw, h, 0..n, es),
                (GeneratorModel::Active(g), None) => {
                    integrate(m, g, x, e, &w0, &w1, hw, h, 0..n, es)
                }
            }
            self.wave_now = w1;
            self.seq += 1;
        } else {
            self.started = true;
        }
        self.sample()
    }

    fn sample(&mut self) -> PlantSample {
        let (z, v) = (self.x[Z], self.x[V]);
        let f_em = self.generator.force_n(&self.e, z, v);
        let mut flags = self.pto.as_mut().map_or(0, PtoSupervisor::end_period);
        if let GeneratorModel::Active(g) = &self.generator
            && g.saturated_reference_n(z, v).abs() >= g.law.force_limit_n
        {
            flags |= TRUTH_PTO_SATURATED;
        }
        if self.end_stop.is_some_and(|es| es.violated(z)) {
            flags |= TRUTH_END_STOP;
        }
        let w = &self.wave_now;
        let truth = Truth {
            eta_m: w.eta_m,
            f_ex_n: w.f_ex_n,
            z_m: z,
            v_mps: v,
            f_em_n: f_em,
            power_w: self.generator.load_power_w(&self.e, v),
            v_f_mps: w.v_f_mps,
            flags,
        };
        let t_s = match self.sample_rate_hz {
            Some(rate) => self.seq as f64 / rate,
            None => self.seq as f64 * self.period_s,
        };
        PlantSample {
            seq: self.seq,
            t_s,
            sensors: self.sensors.measure(z, f_em),
            truth,
        }
    }
}

/// RK4 over the steps `steps` of one sensor period for the joint state (heave x, electrical
/// e), the wave inputs Hermite-interpolated between the period's end samples `w0` and `w1`, the
/// end stops' force added to the generator's when the plant has them.
#[allow(clippy::too_many_arguments)]
#[inline]
fn integrate<G: Generator>(
    model: &HeaveModel,
    generator: &G,
    x: &mut HeaveState,
    e: &mut ElectricalState,
    w0: &WaveSample,
    w1: &WaveSample,
    hermite: &[[f64; 4]],
    h: f64,
    steps: Range<u32>,
    end_stop: Option<&EndStopLaw>,
) {
    // (f_ex, v_f) at stage instant m.
    let input = |m: usize| {
        let c = &hermite[m];
        (
            c[0] * w0.f_ex_n + c[1] * w0.df_ex_n_per_s + c[2] * w1.f_ex_n + c[3] * w1.df_ex_n_per_s,
            c[0] * w0.v_f_mps + c[1] * w0.a_f_mps2 + c[2] * w1.v_f_mps + c[3] * w1.a_f_mps2,
        )
    };
    let deriv = |x: &HeaveState, e: &ElectricalState, (f_ex, v_f): (f64, f64)| {
        let (mut u, de) = generator.force_and_derivative(e, x[Z], x[V]);
        if let Some(es) = end_stop {
            u += es.force_n(x[Z], x[V]);
        }
        (model.derivative(x, f_ex, u, v_f), de)
    };
    let add = |a: &ElectricalState, k: &ElectricalState, c: f64| [a[0] + c * k[0], a[1] + c * k[1]];
    if steps.is_empty() {
        return;
    }
    let mut in0 = input(2 * steps.start as usize);
    for j in steps.start as usize..steps.end as usize {
        let in_mid = input(2 * j + 1);
        let in1 = input(2 * j + 2);
        let (kx1, ke1) = deriv(x, e, in0);
        let (kx2, ke2) = deriv(&(*x + kx1 * (0.5 * h)), &add(e, &ke1, 0.5 * h), in_mid);
        let (kx3, ke3) = deriv(&(*x + kx2 * (0.5 * h)), &add(e, &ke2, 0.5 * h), in_mid);
        let (kx4, ke4) = deriv(&(*x + kx3 * h), &add(e, &ke3, h), in1);
        *x += (kx1 + (kx2 + kx3) * 2.0 + kx4) * (h / 6.0);
        for i in 0..2 {
            e[i] += h / 6.0 * (ke1[i] + 2.0 * (ke2[i] + ke3[i]) + ke4[i]);
        }
        generator.constrain(e);
        in0 = in1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_config::Load;
    use wec_model::physics::HeaveModel;

    fn setup(name: &str) -> (WecConfig, Scenario, HydroTable) {
        (
            WecConfig::default(),
            Scenario::builtin(name).unwrap(),
            HydroTable::default(),
        )
    }

    #[test]
    fn first_step_is_the_initial_sample_then_one_period_each() {
        let (wec, s, hydro) = setup("s1");
        let mut p = Plant::builder(&wec, &s, &hydro)
            .initial_displacement_m(0.05)
            .build()
            .unwrap();
        assert_eq!(p.substeps(), 10);
        let s0 = p.step();
        assert_eq!(
            (s0.seq, s0.t_s, s0.truth.z_m, s0.truth.v_mps),
            (0, 0.0, 0.05, 0.0)
        );
        let field = WaveField::jonswap(&s.sea);
        assert!((s0.truth.eta_m - field.elevation_m(0.0)).abs() < 1e-12);
        for k in 1..=2500u64 {
            let smp = p.step();
            assert_eq!(smp.seq, k);
            assert_eq!(smp.t_s, k as f64 / 1000.0);
            if k % 500 == 0 {
                let t = smp.t_s;
                assert!((smp.truth.eta_m - field.elevation_m(t)).abs() < 1e-10);
                assert!(
                    (smp.truth.f_ex_n - field.excitation_force_n(t, &hydro)).abs() < 1e-5,
                    "f_ex at {t}"
                );
            }
        }
    }

    #[test]
    fn regular_wave_excitation_has_the_table_amplitude_and_phase() {
        let (wec, s, hydro) = setup("s1");
        // One row of the table and one between rows, where the phase of F is large.
        for (omega, a, phi) in [(0.9, 0.8, 0.3), (2.37, 0.5, -1.1), (3.5, 0.25, 2.0)] {
            let mut p = Plant::builder(&wec, &s, &hydro)
                .waves(WaveField::regular(a, omega, phi))
                .build()
                .unwrap();
            // Least-squares fit f_ex = alpha cos(omega t + phi) + beta sin(omega t + phi) over an
            // integer number of periods.
            let periods = 20.0;
            let n = (periods * std::f64::consts::TAU / omega / p.sensor_period_s()).round() as u64;
            let (mut cc, mut cs, mut ss, mut fc, mut fs) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for _ in 0..n {
                let smp = p.step();
                let (sn, cn) = (omega * smp.t_s + phi).sin_cos();
                cc += cn * cn;
                cs += cn * sn;
                ss += sn * sn;
                fc += smp.truth.f_ex_n * cn;
                fs += smp.truth.f_ex_n * sn;
            }
            let det = cc * ss - cs * cs;
            let alpha = (fc * ss - fs * cs) / det;
            let beta = (fs * cc - fc * cs) / det;
            // Capytaine: f = |F| a cos(omega t + phi - arg F) = a (Re F cos + Im F sin).
            let (re, im) = hydro.excitation(omega);
            let (amp, phase) = ((alpha * alpha + beta * beta).sqrt(), beta.atan2(alpha));
            let (amp_t, phase_t) = (a * re.hypot(im), im.atan2(re));
            println!(
                "omega {omega}: |f_ex| / a = {:.1} N/m (table {:.1}), phase {phase:.4} rad (table {phase_t:.4})",
                amp / a,
                amp_t / a
            );
            assert!(
                (amp / amp_t - 1.0).abs() < 0.01,
                "omega {omega}: |f_ex| {amp}, table {amp_t}"
            );
            assert!(
                (phase - phase_t).abs() < 0.01 * phase_t.abs().max(1.0),
                "omega {omega}: phase {phase}, table {phase_t}"
            );
        }
    }

    /// Free decay, linear plant: no waves, no load, no friction, no drag, z(0) = 0.1 m.
    #[test]
    fn free_decay_matches_the_linear_model_eigenvalues() {
        let (wec, mut s, hydro) = setup("s1");
        s.friction = false;
        s.drag = false;
        s.load = Load::Open;
        let mut p = Plant::builder(&wec, &s, &hydro)
            .waves(WaveField::calm())
            .initial_displacement_m(0.1)
            .build()
            .unwrap();
        let (a, _) = HeaveModel::linear(&wec).linear_system();
        let eig = a.complex_eigenvalues();
        // The floater's mode: the least damped oscillatory pair (the others are radiation modes).
        let mode = eig
            .iter()
            .filter(|l| l.im > 1e-6)
            .min_by(|x, y| (x.re.abs() / x.norm()).total_cmp(&(y.re.abs() / y.norm())))
            .copied()
            .unwrap();
        let period_model = std::f64::consts::TAU / mode.im;
        let decay_model = -mode.re;
        // Peaks of z(t): times (parabolic refinement) and values.
        let mut z = Vec::new();
        for _ in 0..=40_000 {
            z.push(p.step().truth.z_m);
        }
        let ts = p.sensor_period_s();
        let mut peaks = Vec::new();
        for k in 1..z.len() - 1 {
            if z[k] > z[k - 1] && z[k] >= z[k + 1] && z[k] > 0.0 {
                let d = (z[k - 1] - z[k + 1]) / (2.0 * (z[k - 1] - 2.0 * z[k] + z[k + 1]));
                peaks.push(((k as f64 + d) * ts, z[k]));
            }
        }
        // Skip the first peaks (the radiation modes decay within a few seconds).
        let late: Vec<_> = peaks.iter().filter(|(t, _)| *t > 6.0).copied().collect();
        assert!(late.len() >= 4, "too few peaks: {peaks:?}");
        let (t0, z0) = late[0];
        let (t1, z1) = late[late.len() - 1];
        let cycles = (late.len() - 1) as f64;
        let period = (t1 - t0) / cycles;
        let decay = (z0 / z1).ln() / (t1 - t0);
        println!(
            "free decay: period {period:.4} s (eigenvalues {period_model:.4} s), decay rate {decay:.4} /s (eigenvalues {decay_model:.4} /s)"
        );
        assert!(
            (period / period_model - 1.0).abs() < 0.05,
            "period {period} s, eigenvalues {period_model} s"
        );
        assert!(
            (decay / decay_model - 1.0).abs() < 0.05,
            "decay rate {decay} /s, eigenvalues {decay_model} /s"
        );
        // The whole trajectory matches the exact linear solution exp(A t) x0.
        let mut x0 = HeaveState::zeros();
        x0[Z] = 0.1;
        for k in [500usize, 3000, 12_345, 40_000] {
            let exact = ((a * (k as f64 * ts)).exp() * x0)[Z];
            assert!(
                (z[k] - exact).abs() < 1e-9,
                "t = {}: {} vs {exact}",
                k as f64 * ts,
                z[k]
            );
        }
    }

    #[test]
    fn same_seeds_same_samples_other_seed_other_waves() {
        let (wec, s, hydro) = setup("s4");
        let run = |sc: &Scenario| {
            let mut p = Plant::new(&wec, sc, &hydro).unwrap();
            (0..2000).map(|_| p.step()).collect::<Vec<_>>()
        };
        let a = run(&s);
        assert_eq!(a, run(&s));
        let other = s.for_wec(1);
        let b = run(&other);
        assert_ne!(a[1000].truth.eta_m, b[1000].truth.eta_m);
        assert_ne!(a[0].sensors.f_em_n, b[0].sensors.f_em_n);
        let c = Plant::new_for_wec(&wec, &s, &hydro, 1).unwrap().step();
        assert_eq!(c, b[0]);
    }

    #[test]
    fn substeps_follow_the_time_constants() {
        let (mut wec, s, hydro) = setup("s3");
        assert_eq!(Plant::new(&wec, &s, &hydro).unwrap().substeps(), 10);
        wec.sensors.period_s = 0.01; // 100 Hz: L/(R_s+R_L) = 0.74 ms needs >= 54 steps
        assert_eq!(Plant::new(&wec, &s, &hydro).unwrap().substeps(), 54);
        let err = Plant::builder(&wec, &s, &hydro)
            .substeps(0)
            .build()
            .unwrap_err();
        assert!(err.to_string().contains("substeps = 0"), "{err}");
    }

    #[test]
    fn rejects_waves_outside_the_hydro_table() {
        let (wec, mut s, hydro) = setup("s3");
        s.sea.f_max_over_fp = 20.0; // 2.9 Hz > 8 rad/s
        let err = Plant::new(&wec, &s, &hydro).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("scenario `s3`: a wave component at omega = "),
            "{err}"
        );
    }

    fn command(seq: u64, force_n: f64, damping: f64, stiffness: f64) -> PtoCommand {
        PtoCommand {
            source_seq: seq,
            force_n,
            damping_n_s_per_m: damping,
            stiffness_n_per_m: stiffness,
            ..PtoCommand::default()
        }
    }

    #[test]
    fn the_converter_follows_a_force_command_through_its_lag() {
        let (wec, s, hydro) = setup("s1");
        let mut p = Plant::builder(&wec, &s, &hydro)
            .waves(WaveField::calm())
            .active_pto(0)
            .build()
            .unwrap();
        let first = p.step();
        assert_ne!(first.truth.flags & wec_messages::TRUTH_PTO_FALLBACK, 0);
        let tau = wec.converter.current_loop_time_constant_s;
        let steps = (tau / p.sensor_period_s()).round() as u64;
        let mut last = first;
        for k in 0..steps {
            p.receive_command(&command(k, 1e5, 0.0, 0.0), 0.0);
            last = p.step();
        }
        // One time constant of the lag: 1 - 1/e of the step, within the buoy's own response.
        let f = last.truth.f_em_n;
        assert!((f / 1e5 - (1.0 - (-1.0f64).exp())).abs() < 0.03, "f_em {f}");
        assert_eq!(last.truth.flags & wec_messages::TRUTH_PTO_FALLBACK, 0);
        assert_ne!(last.truth.flags & wec_messages::TRUTH_PTO_ACTIVE, 0);
        for k in steps..steps + 50 {
            p.receive_command(&command(k, 1e5, 0.0, 0.0), 0.0);
            last = p.step();
        }
        assert!((last.truth.f_em_n / 1e5 - 1.0).abs() < 1e-3);
        // Delivering nothing to a buoy at rest: the copper loss only.
        let loss = wec_model::CopperLoss::new(&wec.generator).loss_w(last.truth.f_em_n);
        let p_el = last.truth.power_w;
        assert!((p_el + loss + last.truth.f_em_n * last.truth.v_mps).abs() < 1e-6 * loss);
    }

    #[test]
    fn without_commands_the_fallback_damps_as_configured() {
        let (wec, s, hydro) = setup("s3");
        let mut p = Plant::builder(&wec, &s, &hydro)
            .active_pto(0)
            .build()
            .unwrap();
        let b = wec.converter.fallback_damping_n_s_per_m;
        let (mut fv, mut vv) = (0.0, 0.0);
        for _ in 0..60_000 {
            let smp = p.step();
            assert_ne!(smp.truth.flags & wec_messages::TRUTH_PTO_FALLBACK, 0);
            fv += smp.truth.f_em_n * smp.truth.v_mps;
            vv += smp.truth.v_mps * smp.truth.v_mps;
        }
        // f = -B v through a 2 ms lag: the effective damping is B within a percent.
        assert!((-fv / vv / b - 1.0).abs() < 0.01, "{}", -fv / vv);
        let c = p.pto().unwrap().counters();
        assert_eq!((c.received, c.fallback_entries), (0, 1));
        assert_eq!(c.fallback_periods, 60_000);
    }

    #[test]
    fn hostile_commands_never_make_the_plant_diverge() {
        // Commands that pump energy in: the full force along the velocity, and a spring that
        // cancels five times the hydrostatic stiffness. The force limit and the end stops hold.
        let (wec, s, hydro) = setup("s1");
        let lim = wec.converter.force_limit_n;
        let mut p = Plant::builder(&wec, &s, &hydro)
            .active_pto(0)
            .build()
            .unwrap();
        let mut smp = p.step();
        let mut max_z = 0.0f64;
        let mut in_stops = 0u64;
        for k in 0..120_000u64 {
            let c = if k < 60_000 {
                command(smp.seq, lim * smp.truth.v_mps.signum(), 0.0, 0.0)
            } else {
                command(smp.seq, 0.0, 0.0, -1e6)
            };
            p.receive_command(&c, 0.5);
            smp = p.step();
            let t = smp.truth;
            assert!(t.z_m.is_finite() && t.v_mps.is_finite() && t.f_em_n.is_finite());
            assert!(t.f_em_n.abs() <= lim * (1.0 + 1e-9), "f_em {}", t.f_em_n);
            max_z = max_z.max(t.z_m.abs());
            in_stops += u64::from(t.flags & TRUTH_END_STOP != 0);
        }
        let limit = wec.stroke.limit_m;
        assert!(in_stops > 0, "the hostile commands reach the end stops");
        assert!(max_z < limit + 0.3, "|z| {max_z} m beyond the stops' reach");
    }

    #[test]
    fn end_stops_act_only_where_asked() {
        let (wec, s, hydro) = setup("s1");
        assert!(Plant::new(&wec, &s, &hydro).unwrap().end_stop().is_none());
        assert!(Plant::new(&wec, &s, &hydro).unwrap().pto().is_none());
        let p = Plant::builder(&wec, &s, &hydro)
            .end_stops()
            .build()
            .unwrap();
        assert!(p.end_stop().is_some() && p.pto().is_none());
        let mut p = Plant::builder(&wec, &s, &hydro)
            .active_pto(3)
            .build()
            .unwrap();
        assert!(p.end_stop().is_some());
        assert_eq!(p.pto().unwrap().wec_id(), 3);
        // A passive plant ignores commands.
        let mut q = Plant::new(&wec, &s, &hydro).unwrap();
        assert_eq!(q.receive_command(&command(0, 1.0, 0.0, 0.0), 0.0), None);
        p.step();
        assert!(p.receive_command(&command(0, 1.0, 0.0, 0.0), 0.0).is_some());
    }
}
