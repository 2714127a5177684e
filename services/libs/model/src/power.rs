//! What limits the power a sea offers the floater (docs/model.md section 9.3), in the frequency
//! domain, from the hydrodynamic table: the complex-conjugate limit and the power of a passive
//! damper, with and without the generator's copper loss. A sea is given as its components
//! (amplitude a_k, frequency omega_k), the form the plant synthesises it in.

use wec_config::WecConfig;

use crate::hydro::HydroTable;
use crate::pto::CopperLoss;

/// The intrinsic impedance of the floater at omega, `Z_i = B(omega) + i X(omega)` with the
/// reactance `X = omega (m + A(omega)) - (S_b + S_rs) / omega`; returned as (B, X), N s/m.
pub fn intrinsic_impedance(hydro: &HydroTable, cfg: &WecConfig, omega_rad_s: f64) -> (f64, f64) {
    let b = hydro.radiation_damping(omega_rad_s);
    let a = hydro.added_mass(omega_rad_s);
    let x = omega_rad_s * (cfg.floater.mass_kg + a)
        - cfg.floater.total_stiffness_n_per_m() / omega_rad_s;
    (b, x)
}

/// |F(omega)|^2, (N/m)^2.
fn excitation_squared(hydro: &HydroTable, omega_rad_s: f64) -> f64 {
    let (re, im) = hydro.excitation(omega_rad_s);
    re * re + im * im
}

/// The complex-conjugate limit of a sea, `P_cc = sum_k |F(omega_k)|^2 a_k^2 / (8 B(omega_k))`:
/// the most a linear floater can absorb, unconstrained and without losses, W. Components where
/// the table's damping is not positive are skipped (no finite limit is defined there).
pub fn conjugate_limit_w(
    hydro: &HydroTable,
    components: impl IntoIterator<Item = (f64, f64)>,
) -> f64 {
    components
        .into_iter()
        .map(|(a, w)| {
            let b = hydro.radiation_damping(w);
            if b > 0.0 {
                excitation_squared(hydro, w) * a * a / (8.0 * b)
            } else {
                0.0
            }
        })
        .sum()
}

/// The mean power a linear passive damper `f = -B_p v` absorbs from the sea, and the part of it
/// left after the copper loss `k f^2` (`copper` None: no loss): (absorbed, electrical), W.
/// `P = sum_k (1/2) (B_p - k B_p^2) |F a_k|^2 / ((B + B_p)^2 + X^2)`. Linear: no force or stroke
/// limit, no drag or friction.
pub fn passive_power_w(
    hydro: &HydroTable,
    cfg: &WecConfig,
    components: impl IntoIterator<Item = (f64, f64)>,
    damping_n_s_per_m: f64,
    copper: Option<&CopperLoss>,
) -> (f64, f64) {
    let k = copper.map_or(0.0, |c| c.coefficient_w_per_n2);
    let bp = damping_n_s_per_m;
    let (mut absorbed, mut electrical) = (0.0, 0.0);
    for (a, w) in components {
        let (b, x) = intrinsic_impedance(hydro, cfg, w);
        let v2 = excitation_squared(hydro, w) * a * a / ((b + bp) * (b + bp) + x * x);
        absorbed += 0.5 * bp * v2;
        electrical += 0.5 * (bp - k * bp * bp) * v2;
    }
    (absorbed, electrical)
}

/// The damping that maximises [`passive_power_w`]'s electrical power (absorbed power when
/// `copper` is None), searched over 1 kN s/m ..= 10 MN s/m (golden section on log B_p after a
/// coarse scan): (damping, electrical power).
pub fn best_passive_damping(
    hydro: &HydroTable,
    cfg: &WecConfig,
    components: &[(f64, f64)],
    copper: Option<&CopperLoss>,
) -> (f64, f64) {
    let p =
        |log_b: f64| passive_power_w(hydro, cfg, components.iter().copied(), log_b.exp(), copper).1;
    let (lo, hi) = (1e3f64.ln(), 1e7f64.ln());
    let n = 40;
    let mut best = (lo, f64::NEG_INFINITY);
    for i in 0..=n {
        let x = lo + (hi - lo) * i as f64 / n as f64;
        let v = p(x);
        if v > best.1 {
            best = (x, v);
        }
    }
    let step = (hi - lo) / n as f64;
    let (mut a, mut b) = ((best.0 - step).max(lo), (best.0 + step).min(hi));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut pc, mut pd) = (p(c), p(d));
    for _ in 0..40 {
        if pc > pd {
            b = d;
            d = c;
            pd = pc;
            c = b - g * (b - a);
            pc = p(c);
        } else {
            a = c;
            c = d;
            pc = pd;
            d = a + g * (b - a);
            pd = p(d);
        }
    }
    let x = 0.5 * (a + b);
    (x.exp(), p(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_damper_matched_to_the_impedance_absorbs_what_the_theory_says() {
        let (hydro, cfg) = (HydroTable::default(), WecConfig::default());
        let w = 0.9;
        let (b, x) = intrinsic_impedance(&hydro, &cfg, w);
        assert!(
            b > 0.0 && x < 0.0,
            "stiffness dominated below resonance: {b} {x}"
        );
        let comps = [(1.0, w)];
        // At one frequency the best passive damping is |Z_i| and absorbs
        // |F|^2 / (4 (B + |Z_i|)) <= |F|^2 / (8 B) = P_cc.
        let (bp, p) = best_passive_damping(&hydro, &cfg, &comps, None);
        let z = b.hypot(x);
        assert!((bp / z - 1.0).abs() < 1e-3, "{bp} vs |Z_i| = {z}");
        let f2 = {
            let (re, im) = hydro.excitation(w);
            re * re + im * im
        };
        assert!((p - f2 / (4.0 * (b + z))).abs() < 1e-6 * p);
        assert!(p < conjugate_limit_w(&hydro, comps));
        assert!((conjugate_limit_w(&hydro, comps) - f2 / (8.0 * b)).abs() < 1e-9 * f2);
    }

    #[test]
    fn copper_loss_lowers_the_best_damping_and_its_power() {
        let (hydro, cfg) = (HydroTable::default(), WecConfig::default());
        let copper = CopperLoss::new(&cfg.generator);
        let comps: Vec<(f64, f64)> = (0..50).map(|i| (0.2, 0.4 + 0.02 * i as f64)).collect();
        let (b0, p0) = best_passive_damping(&hydro, &cfg, &comps, None);
        let (b1, p1) = best_passive_damping(&hydro, &cfg, &comps, Some(&copper));
        assert!(b1 < b0 && p1 < p0, "{b0} {p0} / {b1} {p1}");
        let (abs, el) = passive_power_w(&hydro, &cfg, comps.iter().copied(), b1, Some(&copper));
        assert!((el - p1).abs() < 1e-9 * p1 && abs > el);
    }
}
