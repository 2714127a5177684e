//! The WEC's parameters: floater, drag, friction, radiation, generator, sensors, plant integrator.
//!
//! The built-in default is the shipped `config/wec.toml`, compiled in, so every binary runs with
//! no configuration file and the file and the default can never drift apart.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Origin, Validator, parse_toml, read_file};

/// The whole WEC description (`config/wec.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WecConfig {
    pub floater: Floater,
    pub drag: Drag,
    pub friction: Friction,
    pub radiation: Radiation,
    pub generator: Generator,
    pub sensors: Sensors,
    pub plant: PlantNumerics,
    pub converter: Converter,
    pub stroke: Stroke,
}

/// Rigid-body and hydrostatic parameters of the floater (docs/model.md section 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Floater {
    /// m: floater + translator + tether mass.
    pub mass_kg: f64,
    /// m_inf: heave added mass at infinite frequency.
    pub added_mass_inf_kg: f64,
    /// rho: sea water density.
    pub water_density_kg_per_m3: f64,
    /// A_w: water-plane area, also the drag reference area.
    pub water_plane_area_m2: f64,
    /// S_b: hydrostatic (buoyancy) stiffness.
    pub hydrostatic_stiffness_n_per_m: f64,
    /// S_rs: restoring spring of the power take-off.
    pub pto_spring_n_per_m: f64,
}

impl Floater {
    /// M = m + m_inf, the inertia of the heave equation.
    pub fn total_mass_kg(&self) -> f64 {
        self.mass_kg + self.added_mass_inf_kg
    }

    /// S_b + S_rs, the total restoring stiffness.
    pub fn total_stiffness_n_per_m(&self) -> f64 {
        self.hydrostatic_stiffness_n_per_m + self.pto_spring_n_per_m
    }
}

/// Morison drag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drag {
    /// C_d, dimensionless.
    pub coefficient: f64,
}

/// Coulomb + Stribeck + viscous friction of the power take-off (docs/model.md section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// F_n: normal force.
    pub normal_force_n: f64,
    /// mu_d: dynamic (Coulomb) coefficient.
    pub mu_dynamic: f64,
    /// mu_s: static coefficient (mu_s >= mu_d).
    pub mu_static: f64,
    /// mu_v: viscous coefficient, N s/m.
    pub viscous_n_s_per_m: f64,
    /// v_s: Stribeck velocity.
    pub stribeck_velocity_mps: f64,
    /// The plant's sharp sign, tanh(k v) with k large: regularised only for the integrator.
    pub plant_sharpness_s_per_m: f64,
}

/// The 4th-order radiation state space, dq_r/dt = A_r q_r + B_r v, force C_r q_r.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Radiation {
    /// A_r, row by row; must be 4x4 and stable.
    pub a: Vec<Vec<f64>>,
    /// B_r, 4 entries.
    pub b: Vec<f64>,
    /// C_r, 4 entries, N per unit of q_r.
    pub c: Vec<f64>,
}

/// Permanent-magnet linear generator (docs/model.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Generator {
    /// tau: pole pitch.
    pub pole_pitch_m: f64,
    /// lambda_m: permanent-magnet flux linkage, amplitude invariant.
    pub flux_linkage_wb: f64,
    /// R_s: stator resistance per phase.
    pub stator_resistance_ohm: f64,
    /// L_s: synchronous inductance per phase.
    pub stator_inductance_h: f64,
    /// V_f: forward drop of one bridge diode.
    pub diode_drop_v: f64,
}

/// The active power take-off of the closed loop (docs/model.md section 9.6): a converter whose
/// generator force follows a commanded force through its current loop. Used when the plant runs
/// with the active converter instead of the scenario's passive load (`wec-sim run --pto
/// active`, `wec-eval`'s power table); the paper's evaluation does not use it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Converter {
    /// Time constant of the closed current loop: the force follows its reference through a
    /// first-order lag, df/dt = (f_ref - f) / tau.
    pub current_loop_time_constant_s: f64,
    /// The largest force the generator may exert (either sign); references beyond are clamped.
    pub force_limit_n: f64,
    /// The safe passive damping the converter falls back to when no valid command arrives:
    /// f_ref = -B v from the converter's own velocity measurement.
    pub fallback_damping_n_s_per_m: f64,
    /// Sensor periods without a valid command before the fallback; also the oldest sample (in
    /// periods) a command may be computed from and still be applied.
    pub command_timeout_periods: u32,
}

/// The heave stroke of the power take-off and its end stops (closed-loop plant only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stroke {
    /// |z| beyond which the translator meets its end stops: the stroke constraint.
    pub limit_m: f64,
    /// Stiffness of the end stops, acting on the penetration |z| - limit.
    pub end_stop_stiffness_n_per_m: f64,
    /// Damping of the end stops while in contact.
    pub end_stop_damping_n_s_per_m: f64,
}

/// The two sensors, z (position) and f_em (load cell), and their sampling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// Ts: the sensor period, 100 us ..= 10 ms.
    pub period_s: f64,
    /// Standard deviation of the white noise on z.
    pub z_noise_std_m: f64,
    /// Quantisation step of z (0 = none).
    pub z_quantum_m: f64,
    /// Standard deviation of the white noise on f_em.
    pub f_em_noise_std_n: f64,
}

/// The plant's integrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantNumerics {
    /// RK4 steps per sensor period, at least 10.
    pub substeps: u32,
    /// g, for the deep-water dispersion relation.
    pub gravity_m_per_s2: f64,
}

/// The shipped `config/wec.toml`.
pub const BUILTIN_WEC_TOML: &str = include_str!("../wec.toml");

/// Sensor periods the service supports.
pub const SENSOR_PERIOD_RANGE_S: (f64, f64) = (100e-6, 10e-3);

impl Default for WecConfig {
    fn default() -> Self {
        // The shipped file is validated by a unit test; it cannot fail at run time.
        Self::from_toml(BUILTIN_WEC_TOML, &Origin::Builtin("config/wec.toml"))
            .expect("the shipped config/wec.toml is valid (tested)")
    }
}

impl WecConfig {
    /// Parses and validates a TOML text.
    pub fn from_toml(text: &str, origin: &Origin) -> Result<Self, ConfigError> {
        let cfg: Self = parse_toml(text, origin)?;
        cfg.validate(origin)?;
        Ok(cfg)
    }

    /// Loads and validates a file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let (text, origin) = read_file(path)?;
        Self::from_toml(&text, &origin)
    }

    /// The file if given, else the built-in default.
    pub fn load_or_default(path: Option<&std::path::Path>) -> Result<Self, ConfigError> {
        path.map_or_else(|| Ok(Self::default()), Self::load)
    }

    /// Checks every rule; the error names the first value that breaks one.
    pub fn validate(&self, origin: &Origin) -> Result<(), ConfigError> {
        let v = Validator { origin };
        let f = &self.floater;
        v.positive("floater.mass_kg", f.mass_kg, "kg")?;
        v.non_negative("floater.added_mass_inf_kg", f.added_mass_inf_kg, "kg")?;
        v.positive(
            "floater.water_density_kg_per_m3",
            f.water_density_kg_per_m3,
            "kg/m^3",
        )?;
        v.positive("floater.water_plane_area_m2", f.water_plane_area_m2, "m^2")?;
        v.positive(
            "floater.hydrostatic_stiffness_n_per_m",
            f.hydrostatic_stiffness_n_per_m,
            "N/m",
        )?;
        v.non_negative("floater.pto_spring_n_per_m", f.pto_spring_n_per_m, "N/m")?;
        v.non_negative("drag.coefficient", self.drag.coefficient, "(dimensionless)")?;

        let fr = &self.friction;
        v.non_negative("friction.normal_force_n", fr.normal_force_n, "N")?;
        v.non_negative("friction.mu_dynamic", fr.mu_dynamic, "(dimensionless)")?;
        v.non_negative("friction.mu_static", fr.mu_static, "(dimensionless)")?;
        v.check(
            fr.mu_static >= fr.mu_dynamic,
            "friction.mu_static",
            fr.mu_static,
            "must be >= friction.mu_dynamic",
        )?;
        v.non_negative("friction.viscous_n_s_per_m", fr.viscous_n_s_per_m, "N s/m")?;
        v.positive(
            "friction.stribeck_velocity_mps",
            fr.stribeck_velocity_mps,
            "m/s",
        )?;
        v.positive(
            "friction.plant_sharpness_s_per_m",
            fr.plant_sharpness_s_per_m,
            "s/m",
        )?;

        self.radiation.validate(&v)?;

        let g = &self.generator;
        v.positive("generator.pole_pitch_m", g.pole_pitch_m, "m")?;
        v.positive("generator.flux_linkage_wb", g.flux_linkage_wb, "Wb")?;
        v.non_negative(
            "generator.stator_resistance_ohm",
            g.stator_resistance_ohm,
            "ohm",
        )?;
        v.positive("generator.stator_inductance_h", g.stator_inductance_h, "H")?;
        v.non_negative("generator.diode_drop_v", g.diode_drop_v, "V")?;

        let s = &self.sensors;
        let (lo, hi) = SENSOR_PERIOD_RANGE_S;
        v.within("sensors.period_s", s.period_s, lo, hi, "s")?;
        v.non_negative("sensors.z_noise_std_m", s.z_noise_std_m, "m")?;
        v.non_negative("sensors.z_quantum_m", s.z_quantum_m, "m")?;
        v.non_negative("sensors.f_em_noise_std_n", s.f_em_noise_std_n, "N")?;

        v.check(
            (10..=10_000).contains(&self.plant.substeps),
            "plant.substeps",
            self.plant.substeps,
            "must be an integer within 10 ..= 10000 (RK4 steps per sensor period)",
        )?;
        v.positive(
            "plant.gravity_m_per_s2",
            self.plant.gravity_m_per_s2,
            "m/s^2",
        )?;

        let c = &self.converter;
        v.within(
            "converter.current_loop_time_constant_s",
            c.current_loop_time_constant_s,
            1e-5,
            1.0,
            "s",
        )?;
        v.positive("converter.force_limit_n", c.force_limit_n, "N")?;
        v.non_negative(
            "converter.fallback_damping_n_s_per_m",
            c.fallback_damping_n_s_per_m,
            "N s/m",
        )?;
        v.check(
            (1..=1_000_000).contains(&c.command_timeout_periods),
            "converter.command_timeout_periods",
            c.command_timeout_periods,
            "must be an integer within 1 ..= 1000000 (sensor periods)",
        )?;
        let st = &self.stroke;
        v.positive("stroke.limit_m", st.limit_m, "m")?;
        v.positive(
            "stroke.end_stop_stiffness_n_per_m",
            st.end_stop_stiffness_n_per_m,
            "N/m",
        )?;
        v.non_negative(
            "stroke.end_stop_damping_n_s_per_m",
            st.end_stop_damping_n_s_per_m,
            "N s/m",
        )?;
        Ok(())
    }
}

impl Radiation {
    fn validate(&self, v: &Validator<'_>) -> Result<(), ConfigError> {
        let rows = self.a.len();
        v.check(
            rows == 4,
            "radiation.a",
            format!("{rows} rows"),
            "must be a 4x4 matrix",
        )?;
        for (i, row) in self.a.iter().enumerate() {
            let key = format!("radiation.a[{i}]");
            v.check(
                row.len() == 4,
                &key,
                format!("{} columns", row.len()),
                "must be a 4x4 matrix",
            )?;
            for (j, x) in row.iter().enumerate() {
                v.finite(&format!("radiation.a[{i}][{j}]"), *x)?;
            }
        }
        for (name, vec) in [("radiation.b", &self.b), ("radiation.c", &self.c)] {
            v.check(
                vec.len() == 4,
                name,
                format!("{} entries", vec.len()),
                "must have 4 entries",
            )?;
            for (i, x) in vec.iter().enumerate() {
                v.finite(&format!("{name}[{i}]"), *x)?;
            }
        }
        let a = self.a_matrix();
        let max_re = a
            .complex_eigenvalues()
            .iter()
            .map(|l| l.re)
            .fold(f64::NEG_INFINITY, f64::max);
        v.check(
            max_re < 0.0,
            "radiation.a",
            format!("{:?}", self.a),
            &format!(
                "must be stable (every eigenvalue with a negative real part); the largest real part is {max_re:.4}"
            ),
        )
    }

    /// A_r as a static matrix (valid after validation).
    pub fn a_matrix(&self) -> nalgebra::Matrix4<f64> {
        nalgebra::Matrix4::from_fn(|i, j| {
            self.a.get(i).and_then(|r| r.get(j)).copied().unwrap_or(0.0)
        })
    }

    /// B_r as a static column.
    pub fn b_vector(&self) -> nalgebra::Vector4<f64> {
        nalgebra::Vector4::from_fn(|i, _| self.b.get(i).copied().unwrap_or(0.0))
    }

    /// C_r as a static row.
    pub fn c_row(&self) -> nalgebra::RowVector4<f64> {
        nalgebra::RowVector4::from_fn(|_, j| self.c.get(j).copied().unwrap_or(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn origin() -> Origin {
        Origin::File("test.toml".into())
    }

    fn with(edit: impl Fn(&str) -> String) -> Result<WecConfig, ConfigError> {
        WecConfig::from_toml(&edit(BUILTIN_WEC_TOML), &origin())
    }

    #[test]
    fn shipped_file_equals_default() {
        let from_disk =
            WecConfig::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("wec.toml"))
                .unwrap();
        assert_eq!(from_disk, WecConfig::default());
        assert_eq!(from_disk.floater.mass_kg, 30189.0);
        assert_eq!(from_disk.radiation.a[3], vec![0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn rejects_negative_mass() {
        let e = with(|t| t.replace("mass_kg = 30189.0", "mass_kg = -5.0")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "test.toml: `floater.mass_kg` = -5: must be a finite number of kg > 0"
        );
    }

    #[test]
    fn rejects_non_finite() {
        let e = with(|t| t.replace("mass_kg = 30189.0", "mass_kg = nan")).unwrap_err();
        assert!(e.to_string().contains("`floater.mass_kg` = NaN"), "{e}");
        let e = with(|t| {
            t.replace("S_rs\n", "")
                .replace("pto_spring_n_per_m = 60000.0", "pto_spring_n_per_m = inf")
        })
        .unwrap_err();
        assert!(
            e.to_string().contains("`floater.pto_spring_n_per_m` = inf"),
            "{e}"
        );
    }

    #[test]
    fn rejects_sensor_period_out_of_range() {
        for bad in ["0.00005", "0.02", "0.0", "-0.001"] {
            let e =
                with(|t| t.replace("period_s = 0.001", &format!("period_s = {bad}"))).unwrap_err();
            let s = e.to_string();
            assert!(s.starts_with("test.toml: `sensors.period_s` = "), "{s}");
            assert!(s.contains("within 0.0001 ..= 0.01"), "{s}");
        }
    }

    #[test]
    fn rejects_unstable_radiation() {
        // The paper's misprint: last row [0 0 0 1] gives an eigenvalue at +1.
        let e = with(|t| t.replace("[0.0, 0.0, 1.0, 0.0],\n]", "[0.0, 0.0, 0.0, 1.0],\n]"))
            .unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("`radiation.a`") && s.contains("must be stable"),
            "{s}"
        );
    }

    #[test]
    fn rejects_radiation_not_4x4() {
        let e = with(|t| t.replace("[1.0, 0.0, 0.0, 0.0],\n", "")).unwrap_err();
        assert!(
            e.to_string()
                .contains("`radiation.a` = 3 rows: must be a 4x4 matrix"),
            "{e}"
        );
        let e = with(|t| t.replace("[1.0, 0.0, 0.0, 0.0],\n", "[1.0, 0.0, 0.0],\n")).unwrap_err();
        assert!(
            e.to_string().contains("`radiation.a[1]` = 3 columns"),
            "{e}"
        );
    }

    #[test]
    fn rejects_unknown_key_and_wrong_type() {
        let e = with(|t| t.replace("[drag]\n", "[drag]\ncoeficient = 2.0\n")).unwrap_err();
        let s = e.to_string();
        assert!(
            s.starts_with("test.toml: line ") && s.contains("unknown field `coeficient`"),
            "{s}"
        );
        let e = with(|t| t.replace("substeps = 10", "substeps = \"ten\"")).unwrap_err();
        assert!(e.to_string().contains("invalid type"), "{e}");
    }

    #[test]
    fn rejects_bad_converter_and_stroke() {
        let e = with(|t| t.replace("force_limit_n = 200000.0", "force_limit_n = 0.0")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "test.toml: `converter.force_limit_n` = 0: must be a finite number of N > 0"
        );
        let e = with(|t| {
            t.replace(
                "command_timeout_periods = 20",
                "command_timeout_periods = 0",
            )
        })
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("`converter.command_timeout_periods` = 0: must be an integer"),
            "{e}"
        );
        let e = with(|t| t.replace("limit_m = 1.5", "limit_m = -1.5")).unwrap_err();
        assert!(e.to_string().contains("`stroke.limit_m` = -1.5"), "{e}");
        let c = WecConfig::default();
        assert_eq!(c.converter.force_limit_n, 200_000.0);
        assert_eq!(c.stroke.limit_m, 1.5);
    }

    #[test]
    fn rejects_syntax_error_and_missing_file() {
        let e = with(|t| t.replace("[drag]", "[drag")).unwrap_err();
        assert!(e.to_string().starts_with("test.toml: line "), "{e}");
        let e = WecConfig::load(std::path::Path::new("/nonexistent/wec.toml")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/wec.toml: cannot read"),
            "{e}"
        );
    }
}
