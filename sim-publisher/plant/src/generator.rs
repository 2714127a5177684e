//! The permanent-magnet linear generator (PMLG) and its electrical loads (docs/model.md section 4).
//! Plant-only: the estimators see the generator only through the measured force f_em.
//!
//! # Conventions
//! Phase currents are in the motor convention of the paper's voltage equations (positive into the
//! machine): `v = R_s i + L_s di/dt + e`, with the PM flux linkage of phase a
//! `psi_a = lambda_m cos(theta_e)`, `theta_e = pi z / tau`, so its back-emf is
//! `e_a = d psi_a / dt = -(pi/tau) lambda_m v sin(theta_e)` (b, c: theta_e -/+ 2 pi/3).
//! The force the generator puts on the buoy follows from the power balance
//! `f_em v = sum_k e_k i_k` (motor convention), which in the amplitude-invariant dq frame is
//! `f_em = (3/2)(pi/tau) lambda_m i_q`. When generating, i_q < 0 for v > 0, so f_em opposes the
//! motion. (the paper writes `f_em = -(3/2)(pi/tau) lambda_m i_q`, which is the same force with the
//! current counted positive out of the machine; with its motor-convention voltage equations the
//! minus sign would make the generator push the buoy along, so here the sign is the one that makes
//! f_em oppose the motion, as docs/model.md section 4 requires.)
//!
//! # Loads
//! - [`LinearLoad`]: 3-phase resistor R_L per phase, simulated in dq, state `[i_d, i_q]`.
//! - [`DiodeBridge`]: 3-phase diode bridge into C || R, simulated in the phase frame with ideal
//!   commutation, state `[i, v_dc]` (i: the bridge's DC current, >= 0).
//! - [`OpenCircuit`]: no current, no force.
//! - [`ActiveConverter`]: the active power take-off of the closed loop: the converter's current
//!   loop makes the force follow a reference (the newest command, or the fallback damping), state
//!   `[f, 0]` (the force law is `wec_model::pto`'s).

use std::f64::consts::PI;

use wec_config::Load;
use wec_config::wec::Generator as GeneratorParams;
use wec_model::pto::ConverterLaw;

/// The electrical state of a load model (its meaning depends on the load).
pub type ElectricalState = [f64; 2];

/// An electrical model of the generator with its load.
pub trait Generator {
    /// d(state)/dt at displacement z and velocity v.
    fn derivative(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> ElectricalState;
    /// f_em, the force on the buoy.
    fn force_n(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> f64;
    /// f_em and d(state)/dt together (one evaluation of the shared parts, for the integrator).
    #[inline]
    fn force_and_derivative(
        &self,
        s: &ElectricalState,
        z_m: f64,
        v_mps: f64,
    ) -> (f64, ElectricalState) {
        (self.force_n(s, z_m, v_mps), self.derivative(s, z_m, v_mps))
    }
    /// The electrical power into the load (the resistor(s)), or delivered by the active
    /// converter, at velocity v.
    fn load_power_w(&self, s: &ElectricalState, v_mps: f64) -> f64;
    /// Projects the state onto its admissible set after an integration step.
    fn constrain(&self, _s: &mut ElectricalState) {}
    /// The fastest time constant of the electrical dynamics (for choosing the RK4 step).
    fn fastest_time_constant_s(&self) -> f64;
}

/// The machine's own parameters, with derived constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pmlg {
    /// tau, pole pitch.
    pub pole_pitch_m: f64,
    /// lambda_m, amplitude invariant.
    pub flux_linkage_wb: f64,
    /// R_s per phase.
    pub stator_resistance_ohm: f64,
    /// L_s per phase.
    pub stator_inductance_h: f64,
    /// V_f per diode.
    pub diode_drop_v: f64,
}

impl Pmlg {
    /// From `config/wec.toml` `[generator]`.
    pub fn new(g: &GeneratorParams) -> Self {
        Self {
            pole_pitch_m: g.pole_pitch_m,
            flux_linkage_wb: g.flux_linkage_wb,
            stator_resistance_ohm: g.stator_resistance_ohm,
            stator_inductance_h: g.stator_inductance_h,
            diode_drop_v: g.diode_drop_v,
        }
    }

    /// pi / tau: electrical radians per metre.
    pub fn electrical_rad_per_m(&self) -> f64 {
        PI / self.pole_pitch_m
    }

    /// (pi/tau) lambda_m: peak phase emf per m/s (V s/m).
    pub fn emf_constant_v_s_per_m(&self) -> f64 {
        self.electrical_rad_per_m() * self.flux_linkage_wb
    }

    /// (3/2)(pi/tau) lambda_m: force per ampere of i_q.
    pub fn force_constant_n_per_a(&self) -> f64 {
        1.5 * self.emf_constant_v_s_per_m()
    }

    /// The peak phase emf at velocity v, E_peak = (pi/tau) lambda_m |v|.
    pub fn peak_phase_emf_v(&self, v_mps: f64) -> f64 {
        self.emf_constant_v_s_per_m() * v_mps.abs()
    }

    /// `g_k` such that the phase emfs are `e_k = v g_k`: `g = -(pi/tau) lambda_m sin(theta_k)`,
    /// theta_a = theta_e, theta_b = theta_e - 2 pi/3, theta_c = theta_e + 2 pi/3.
    #[inline]
    pub fn emf_per_velocity(&self, z_m: f64) -> [f64; 3] {
        const HALF_SQRT3: f64 = 0.866_025_403_784_438_6;
        let k = self.emf_constant_v_s_per_m();
        let (s, c) = (self.electrical_rad_per_m() * z_m).sin_cos();
        let sb = -0.5 * s - HALF_SQRT3 * c;
        let sc = -0.5 * s + HALF_SQRT3 * c;
        [-k * s, -k * sb, -k * sc]
    }

    /// The phase emfs e_a, e_b, e_c.
    pub fn phase_emfs_v(&self, z_m: f64, v_mps: f64) -> [f64; 3] {
        self.emf_per_velocity(z_m).map(|g| g * v_mps)
    }

    /// Amplitude-invariant Park transform of phase quantities (d axis on the PM flux):
    /// `x_d = (2/3) sum x_k cos(theta_k)`, `x_q = -(2/3) sum x_k sin(theta_k)`.
    pub fn park(&self, z_m: f64, x: [f64; 3]) -> (f64, f64) {
        let th = self.electrical_rad_per_m() * z_m;
        let angles = [th, th - 2.0 * PI / 3.0, th + 2.0 * PI / 3.0];
        let (mut d, mut q) = (0.0, 0.0);
        for (xk, a) in x.iter().zip(angles) {
            d += xk * a.cos();
            q -= xk * a.sin();
        }
        (2.0 / 3.0 * d, 2.0 / 3.0 * q)
    }
}

/// A 3-phase resistive load R_L per phase, in the dq frame (state `[i_d, i_q]`, motor
/// convention, `v_d = -R_L i_d`, `v_q = -R_L i_q`):
/// `L_s di_d/dt = -(R_s + R_L) i_d + omega_e L_s i_q`,
/// `L_s di_q/dt = -(R_s + R_L) i_q - omega_e (L_s i_d + lambda_m)`, `omega_e = pi v / tau`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearLoad {
    /// The machine.
    pub pmlg: Pmlg,
    /// R_L per phase.
    pub load_resistance_ohm: f64,
    r_total: f64,
    inv_l: f64,
}

impl LinearLoad {
    /// The machine with R_L per phase.
    pub fn new(pmlg: Pmlg, load_resistance_ohm: f64) -> Self {
        Self {
            pmlg,
            load_resistance_ohm,
            r_total: pmlg.stator_resistance_ohm + load_resistance_ohm,
            inv_l: 1.0 / pmlg.stator_inductance_h,
        }
    }

    /// The low-frequency damping c = (3/2)(pi/tau)^2 lambda_m^2 / (R_s + R_L): f_em -> -c v.
    pub fn damping_n_s_per_m(&self) -> f64 {
        self.pmlg.force_constant_n_per_a() * self.pmlg.emf_constant_v_s_per_m() / self.r_total
    }

    /// L_s / (R_s + R_L).
    pub fn time_constant_s(&self) -> f64 {
        self.pmlg.stator_inductance_h / self.r_total
    }
}

impl Generator for LinearLoad {
    #[inline]
    fn derivative(&self, s: &ElectricalState, _z_m: f64, v_mps: f64) -> ElectricalState {
        let [i_d, i_q] = *s;
        let l = self.pmlg.stator_inductance_h;
        let w = self.pmlg.electrical_rad_per_m() * v_mps;
        [
            (-self.r_total * i_d + w * l * i_q) * self.inv_l,
            (-self.r_total * i_q - w * (l * i_d + self.pmlg.flux_linkage_wb)) * self.inv_l,
        ]
    }

    #[inline]
    fn force_n(&self, s: &ElectricalState, _z_m: f64, _v_mps: f64) -> f64 {
        self.pmlg.force_constant_n_per_a() * s[1]
    }

    #[inline]
    fn load_power_w(&self, s: &ElectricalState, _v_mps: f64) -> f64 {
        1.5 * self.load_resistance_ohm * (s[0] * s[0] + s[1] * s[1])
    }

    fn fastest_time_constant_s(&self) -> f64 {
        self.time_constant_s()
    }
}

/// A 3-phase diode bridge into a capacitor C parallel to a resistor R, phase frame, ideal
/// commutation: only the phases of highest and lowest emf conduct, carrying the DC current i out
/// of the highest and into the lowest. State `[i, v_dc]`:
/// `2 L_s di/dt = e_max - e_min - 2 R_s i - 2 V_f - v_dc` (i >= 0: the diodes block),
/// `C dv_dc/dt = i - v_dc / R`.
/// The force from the phase currents (power balance): `f_em v = -(e_max - e_min) i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiodeBridge {
    /// The machine.
    pub pmlg: Pmlg,
    /// C of the DC link.
    pub capacitance_f: f64,
    /// R of the DC load.
    pub resistance_ohm: f64,
}

impl DiodeBridge {
    /// The machine with its bridge and DC load.
    pub fn new(pmlg: Pmlg, capacitance_f: f64, resistance_ohm: f64) -> Self {
        Self {
            pmlg,
            capacitance_f,
            resistance_ohm,
        }
    }

    /// The ideal six-pulse mean DC voltage (3 sqrt(3)/pi) E_peak, before any drop.
    pub fn six_pulse_voltage_v(&self, v_mps: f64) -> f64 {
        3.0 * 3f64.sqrt() / PI * self.pmlg.peak_phase_emf_v(v_mps)
    }

    /// The indices of the conducting phases (highest emf, lowest emf) and the emfs.
    #[inline]
    fn conducting(&self, z_m: f64, v_mps: f64) -> (usize, usize, [f64; 3]) {
        let g = self.pmlg.emf_per_velocity(z_m);
        let e = g.map(|gk| gk * v_mps);
        let mut hi = 0;
        let mut lo = 0;
        for k in 1..3 {
            if e[k] > e[hi] {
                hi = k;
            }
            if e[k] < e[lo] {
                lo = k;
            }
        }
        (hi, lo, g)
    }

    /// The phase currents (motor convention: positive into the machine), given the bridge state.
    pub fn phase_currents_a(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> [f64; 3] {
        let i = s[0].max(0.0);
        let mut out = [0.0; 3];
        if i > 0.0 && v_mps != 0.0 {
            let (hi, lo, _) = self.conducting(z_m, v_mps);
            out[hi] = -i;
            out[lo] = i;
        }
        out
    }

    /// sqrt(2 L_s C): the time scale of the conducting LC loop.
    fn lc_time_s(&self) -> f64 {
        (2.0 * self.pmlg.stator_inductance_h * self.capacitance_f).sqrt()
    }
}

impl DiodeBridge {
    /// d(state)/dt given the emf factors g_k (e_k = v g_k).
    #[inline]
    fn derivative_with(&self, s: &ElectricalState, g: &[f64; 3], v_mps: f64) -> ElectricalState {
        let i = s[0].max(0.0);
        let v_dc = s[1];
        let (g_max, g_min) = (g[0].max(g[1]).max(g[2]), g[0].min(g[1]).min(g[2]));
        // e_max - e_min = |v| (g_max - g_min) whatever the sign of v.
        let de = v_mps.abs() * (g_max - g_min);
        let p = &self.pmlg;
        let mut di = (de - 2.0 * p.stator_resistance_ohm * i - 2.0 * p.diode_drop_v - v_dc)
            / (2.0 * p.stator_inductance_h);
        if i <= 0.0 && di < 0.0 {
            di = 0.0; // the diodes block
        }
        [di, (i - v_dc / self.resistance_ohm) / self.capacitance_f]
    }

    /// f_em given the emf factors g_k.
    #[inline]
    fn force_with(s: &ElectricalState, g: &[f64; 3], v_mps: f64) -> f64 {
        let i = s[0].max(0.0);
        if i == 0.0 || v_mps == 0.0 {
            return 0.0;
        }
        // Power balance f_em v = sum_k e_k i_k (motor convention), e_k = v g_k; the current
        // leaves the machine through the phase of highest emf and returns through the lowest:
        // f_em = -(g_hi - g_lo) i. For v > 0 that is -(g_max - g_min) i, for v < 0 the opposite.
        let (g_max, g_min) = (g[0].max(g[1]).max(g[2]), g[0].min(g[1]).min(g[2]));
        -(g_max - g_min) * i * v_mps.signum()
    }
}

impl Generator for DiodeBridge {
    #[inline]
    fn derivative(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> ElectricalState {
        self.derivative_with(s, &self.pmlg.emf_per_velocity(z_m), v_mps)
    }

    #[inline]
    fn force_n(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> f64 {
        Self::force_with(s, &self.pmlg.emf_per_velocity(z_m), v_mps)
    }

    #[inline]
    fn force_and_derivative(
        &self,
        s: &ElectricalState,
        z_m: f64,
        v_mps: f64,
    ) -> (f64, ElectricalState) {
        let g = self.pmlg.emf_per_velocity(z_m);
        (
            Self::force_with(s, &g, v_mps),
            self.derivative_with(s, &g, v_mps),
        )
    }

    #[inline]
    fn load_power_w(&self, s: &ElectricalState, _v_mps: f64) -> f64 {
        s[1] * s[1] / self.resistance_ohm
    }

    #[inline]
    fn constrain(&self, s: &mut ElectricalState) {
        s[0] = s[0].max(0.0);
    }

    fn fastest_time_constant_s(&self) -> f64 {
        let p = &self.pmlg;
        let rl = if p.stator_resistance_ohm > 0.0 {
            p.stator_inductance_h / p.stator_resistance_ohm
        } else {
            f64::INFINITY
        };
        rl.min(self.lc_time_s())
            .min(self.resistance_ohm * self.capacitance_f)
    }
}

/// Open terminals: no current, no force.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OpenCircuit;

impl Generator for OpenCircuit {
    #[inline]
    fn derivative(&self, _s: &ElectricalState, _z_m: f64, _v_mps: f64) -> ElectricalState {
        [0.0, 0.0]
    }
    #[inline]
    fn force_n(&self, _s: &ElectricalState, _z_m: f64, _v_mps: f64) -> f64 {
        0.0
    }
    #[inline]
    fn load_power_w(&self, _s: &ElectricalState, _v_mps: f64) -> f64 {
        0.0
    }
    fn fastest_time_constant_s(&self) -> f64 {
        f64::INFINITY
    }
}

/// The converter's force reference over (part of) a period: `force - damping v - stiffness z`,
/// with v and z the converter's own measurement (the plant's true values), saturated by the
/// converter at its force limit. A passive damper is `{0, B, 0}`, a force command `{f, 0, 0}`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PtoReference {
    /// Force feed-forward, N.
    pub force_n: f64,
    /// Damping on the converter's velocity, N s/m.
    pub damping_n_s_per_m: f64,
    /// Stiffness on the converter's position, N/m.
    pub stiffness_n_per_m: f64,
}

impl PtoReference {
    /// A passive damper.
    pub const fn damping(damping_n_s_per_m: f64) -> Self {
        Self {
            force_n: 0.0,
            damping_n_s_per_m,
            stiffness_n_per_m: 0.0,
        }
    }

    /// The (unsaturated) reference at z, v.
    #[inline]
    pub fn at(&self, z_m: f64, v_mps: f64) -> f64 {
        self.force_n - self.damping_n_s_per_m * v_mps - self.stiffness_n_per_m * z_m
    }
}

/// The active converter: the generator force f (state `[f, 0]`) follows the saturated reference
/// through the current loop, `df/dt = (sat(f_ref) - f) / tau`; it delivers `-f v` less the
/// copper loss `k f^2` (`wec_model::pto`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveConverter {
    /// The force law, limit and loss.
    pub law: ConverterLaw,
    /// The reference in force.
    pub reference: PtoReference,
}

impl ActiveConverter {
    /// The converter with a reference.
    pub fn new(law: ConverterLaw, reference: PtoReference) -> Self {
        Self { law, reference }
    }

    /// The same converter following another reference.
    #[inline]
    pub fn with_reference(&self, reference: PtoReference) -> Self {
        Self { reference, ..*self }
    }

    /// The saturated reference at z, v.
    #[inline]
    pub fn saturated_reference_n(&self, z_m: f64, v_mps: f64) -> f64 {
        self.law.saturate(self.reference.at(z_m, v_mps))
    }
}

impl Generator for ActiveConverter {
    #[inline]
    fn derivative(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> ElectricalState {
        [
            self.law.force_rate(s[0], self.reference.at(z_m, v_mps)),
            0.0,
        ]
    }
    #[inline]
    fn force_n(&self, s: &ElectricalState, _z_m: f64, _v_mps: f64) -> f64 {
        s[0]
    }
    #[inline]
    fn load_power_w(&self, s: &ElectricalState, v_mps: f64) -> f64 {
        self.law.copper.electrical_power_w(s[0], v_mps)
    }
    fn fastest_time_constant_s(&self) -> f64 {
        self.law.time_constant_s
    }
}

/// The generator model a scenario's load selects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeneratorModel {
    /// 3-phase resistive load (dq).
    Linear(LinearLoad),
    /// Diode bridge into C || R (phase frame).
    DiodeBridge(DiodeBridge),
    /// No load.
    Open(OpenCircuit),
    /// The active converter of the closed loop.
    Active(ActiveConverter),
}

impl GeneratorModel {
    /// The machine of `config/wec.toml` with a scenario's load.
    pub fn new(params: &GeneratorParams, load: &Load) -> Self {
        let pmlg = Pmlg::new(params);
        match *load {
            Load::Linear { resistance_ohm } => Self::Linear(LinearLoad::new(pmlg, resistance_ohm)),
            Load::DiodeBridge {
                capacitance_f,
                resistance_ohm,
            } => Self::DiodeBridge(DiodeBridge::new(pmlg, capacitance_f, resistance_ohm)),
            Load::Open => Self::Open(OpenCircuit),
        }
    }

    fn as_dyn(&self) -> &dyn Generator {
        match self {
            Self::Linear(g) => g,
            Self::DiodeBridge(g) => g,
            Self::Open(g) => g,
            Self::Active(g) => g,
        }
    }
}

impl Generator for GeneratorModel {
    fn derivative(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> ElectricalState {
        self.as_dyn().derivative(s, z_m, v_mps)
    }
    fn force_n(&self, s: &ElectricalState, z_m: f64, v_mps: f64) -> f64 {
        self.as_dyn().force_n(s, z_m, v_mps)
    }
    fn load_power_w(&self, s: &ElectricalState, v_mps: f64) -> f64 {
        self.as_dyn().load_power_w(s, v_mps)
    }
    fn constrain(&self, s: &mut ElectricalState) {
        self.as_dyn().constrain(s)
    }
    fn fastest_time_constant_s(&self) -> f64 {
        self.as_dyn().fastest_time_constant_s()
    }
}

/// Integrates a generator alone with a prescribed motion z(t) = z0 + v t (RK4, step h), calling
/// `each(t, state)` after every step. For tests and checks of the electrical models.
pub fn drive_at_constant_velocity<G: Generator>(
    gen_model: &G,
    v_mps: f64,
    duration_s: f64,
    h_s: f64,
    mut each: impl FnMut(f64, &ElectricalState),
) -> ElectricalState {
    let mut s = [0.0; 2];
    let steps = (duration_s / h_s).round() as u64;
    let add = |a: &ElectricalState, k: &ElectricalState, c: f64| [a[0] + c * k[0], a[1] + c * k[1]];
    for n in 0..steps {
        let t = n as f64 * h_s;
        let z = |t: f64| v_mps * t;
        let k1 = gen_model.derivative(&s, z(t), v_mps);
        let k2 = gen_model.derivative(&add(&s, &k1, 0.5 * h_s), z(t + 0.5 * h_s), v_mps);
        let k3 = gen_model.derivative(&add(&s, &k2, 0.5 * h_s), z(t + 0.5 * h_s), v_mps);
        let k4 = gen_model.derivative(&add(&s, &k3, h_s), z(t + h_s), v_mps);
        for j in 0..2 {
            s[j] += h_s / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        gen_model.constrain(&mut s);
        each(t + h_s, &s);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use wec_config::WecConfig;

    fn pmlg() -> Pmlg {
        Pmlg::new(&WecConfig::default().generator)
    }

    #[test]
    fn linear_load_settles_at_minus_c_v_and_balances_power() {
        let g = LinearLoad::new(pmlg(), 40.0);
        let p = pmlg();
        let c = 1.5 * (PI / p.pole_pitch_m).powi(2) * p.flux_linkage_wb.powi(2) / (0.29 + 40.0);
        assert!((c - 12_987.0).abs() < 1.0, "c = {c}");
        assert!((g.damping_n_s_per_m() - c).abs() < 1e-6 * c);
        for v in [0.3, 1.0, -1.5, 2.5] {
            let s = drive_at_constant_velocity(&g, v, 0.05, 1e-5, |_, _| {});
            let z = v * 0.05;
            let f = g.force_n(&s, z, v);
            assert!(
                (f + c * v).abs() < 0.01 * c * v.abs(),
                "v = {v}: f_em = {f}, -c v = {}",
                -c * v
            );
            let (i_d, i_q) = (s[0], s[1]);
            let p_load = g.load_power_w(&s, v);
            assert!((p_load - 1.5 * 40.0 * (i_d * i_d + i_q * i_q)).abs() < 1e-9 * p_load);
            // Energy: the mechanical power in equals the copper loss plus the load power
            // (the inductive energy is constant in the steady state).
            let p_mech = -f * v;
            let p_cu = 1.5 * 0.29 * (i_d * i_d + i_q * i_q);
            assert!(
                (p_mech - p_cu - p_load).abs() < 1e-6 * p_mech,
                "v = {v}: {p_mech} vs {}",
                p_cu + p_load
            );
        }
    }

    #[test]
    fn bridge_force_equals_the_dq_force_of_its_phase_currents() {
        let b = DiodeBridge::new(pmlg(), 0.01, 40.0);
        let p = pmlg();
        for (z, v) in [(0.013, 0.7), (0.071, -1.2), (0.33, 2.0), (-0.2, 0.05)] {
            let s = [17.0, 900.0];
            let i_motor = b.phase_currents_a(&s, z, v);
            assert!((i_motor.iter().sum::<f64>()).abs() < 1e-12, "star point");
            let (_, i_q) = p.park(z, i_motor);
            let f_dq = p.force_constant_n_per_a() * i_q;
            let f = b.force_n(&s, z, v);
            assert!((f - f_dq).abs() < 1e-9 * f.abs(), "{f} vs {f_dq}");
            assert!(f * v < 0.0, "opposes the motion");
            // and the power balance with the phase emfs
            let e = p.phase_emfs_v(z, v);
            let p_el: f64 = e.iter().zip(i_motor).map(|(e, i)| e * i).sum();
            assert!((f * v - p_el).abs() < 1e-9 * p_el.abs());
        }
    }

    #[test]
    fn bridge_settles_near_the_six_pulse_voltage_and_opposes_motion() {
        let b = DiodeBridge::new(pmlg(), 0.01, 40.0);
        let p = pmlg();
        for v in [1.0, -0.6, 2.0] {
            let (mut n, mut sum_v, mut sum_i) = (0u64, 0.0, 0.0);
            let mut min_i = f64::MAX;
            let mut worst_fv = f64::MIN;
            let duration = 4.0;
            let h = 2e-5;
            drive_at_constant_velocity(&b, v, duration, h, |t, s| {
                min_i = min_i.min(s[0]);
                let f = b.force_n(s, v * t, v);
                worst_fv = worst_fv.max(f * v);
                // average over the last second (whole electrical periods at these speeds)
                if t > duration - 1.0 {
                    n += 1;
                    sum_v += s[1];
                    sum_i += s[0];
                }
            });
            let (v_dc, i_dc) = (sum_v / n as f64, sum_i / n as f64);
            let ideal = b.six_pulse_voltage_v(v);
            let expected = ideal - 2.0 * p.diode_drop_v - 2.0 * p.stator_resistance_ohm * i_dc;
            assert!(
                (v_dc - expected).abs() < 0.01 * expected,
                "v = {v}: v_dc = {v_dc}, expected {expected} (ideal {ideal})"
            );
            assert!((i_dc - v_dc / 40.0).abs() < 0.01 * i_dc);
            assert!(min_i >= 0.0, "bridge current went negative: {min_i}");
            assert!(worst_fv <= 0.0, "f_em pushed along the motion: {worst_fv}");
            // It damps more than the 40 ohm linear load at the same speed.
            let c_bridge = v_dc * v_dc / 40.0 / (v * v);
            assert!((b.load_power_w(&[i_dc, v_dc], v) - v_dc * v_dc / 40.0).abs() < 1e-9);
            let c_linear = LinearLoad::new(p, 40.0).damping_n_s_per_m();
            assert!(c_bridge > 1.5 * c_linear, "{c_bridge} vs {c_linear}");
        }
    }

    #[test]
    fn bridge_blocks_below_the_dc_voltage() {
        let b = DiodeBridge::new(pmlg(), 0.01, 40.0);
        // Charged link, slow motion: the emf cannot forward-bias the diodes.
        let s = [0.0, 500.0];
        let d = b.derivative(&s, 0.02, 0.1);
        assert_eq!(d[0], 0.0);
        assert!(d[1] < 0.0);
        assert_eq!(b.force_n(&s, 0.02, 0.1), 0.0);
    }
}
