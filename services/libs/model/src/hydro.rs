//! The floater's frequency-domain hydrodynamics (Capytaine BEM table, `config/hydro/`): complex
//! excitation coefficient F(omega), added mass A(omega) and radiation damping B(omega).
//!
//! Sign convention (Capytaine's, exp(-i omega t)): a wave component a cos(omega t + phi) causes the
//! force |F| a cos(omega t + phi - arg F).

use wec_config::{ConfigError, Origin};

/// The shipped table, compiled in.
pub const BUILTIN_HYDRO_CSV: &str =
    include_str!("../../../../config/hydro/cylinder_r2.5_t1.5_capytaine.csv");

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydroRow {
    pub omega_rad_s: f64,
    /// Re F, N per metre of wave amplitude.
    pub fex_re_n_per_m: f64,
    /// Im F, N per metre of wave amplitude.
    pub fex_im_n_per_m: f64,
    pub added_mass_kg: f64,
    pub radiation_damping_n_s_per_m: f64,
}

/// The hydrodynamic table, sorted by omega, linearly interpolated.
#[derive(Debug, Clone, PartialEq)]
pub struct HydroTable {
    rows: Vec<HydroRow>,
}

impl Default for HydroTable {
    fn default() -> Self {
        Self::parse(
            BUILTIN_HYDRO_CSV,
            &Origin::Builtin("config/hydro/cylinder_r2.5_t1.5_capytaine.csv"),
        )
        .expect("the shipped hydrodynamic table is valid (tested)")
    }
}

impl HydroTable {
    /// Reads a table file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let (text, origin) = wec_config::error::read_file(path)?;
        Self::parse(&text, &origin)
    }

    /// Parses the CSV (lines starting with '#' are comments; a header row names the columns).
    pub fn parse(text: &str, origin: &Origin) -> Result<Self, ConfigError> {
        const HEADER: [&str; 7] = [
            "omega_rad_s",
            "fex_re_n_per_m",
            "fex_im_n_per_m",
            "fex_abs_n_per_m",
            "fex_phase_rad",
            "added_mass_kg",
            "radiation_damping_n_s_per_m",
        ];
        let invalid = |line: usize, key: &str, value: &str, rule: &str| ConfigError::Invalid {
            origin: origin.clone(),
            key: format!("line {line}: {key}"),
            value: value.to_string(),
            rule: rule.to_string(),
        };
        let mut rows = Vec::new();
        let mut header_seen = false;
        for (idx, line) in text.lines().enumerate() {
            let n = idx + 1;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if !header_seen {
                if fields != HEADER {
                    return Err(invalid(
                        n,
                        "header",
                        line,
                        &format!("must be `{}`", HEADER.join(",")),
                    ));
                }
                header_seen = true;
                continue;
            }
            if fields.len() != HEADER.len() {
                return Err(invalid(
                    n,
                    "row",
                    line,
                    &format!("must have {} columns", HEADER.len()),
                ));
            }
            let mut vals = [0.0; 7];
            for (k, (f, name)) in fields.iter().zip(HEADER).enumerate() {
                vals[k] = f
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| invalid(n, name, f, "must be a finite number"))?;
            }
            let row = HydroRow {
                omega_rad_s: vals[0],
                fex_re_n_per_m: vals[1],
                fex_im_n_per_m: vals[2],
                added_mass_kg: vals[5],
                radiation_damping_n_s_per_m: vals[6],
            };
            if let Some(prev) = rows.last().map(|r: &HydroRow| r.omega_rad_s)
                && row.omega_rad_s <= prev
            {
                return Err(invalid(
                    n,
                    "omega_rad_s",
                    fields[0],
                    "must increase from row to row",
                ));
            }
            if row.omega_rad_s <= 0.0 {
                return Err(invalid(n, "omega_rad_s", fields[0], "must be > 0"));
            }
            rows.push(row);
        }
        if rows.len() < 2 {
            return Err(invalid(
                text.lines().count(),
                "rows",
                &rows.len().to_string(),
                "need at least 2 rows",
            ));
        }
        Ok(Self { rows })
    }

    /// The rows.
    pub fn rows(&self) -> &[HydroRow] {
        &self.rows
    }

    /// The frequency range covered.
    pub fn omega_range(&self) -> (f64, f64) {
        (
            self.rows[0].omega_rad_s,
            self.rows[self.rows.len() - 1].omega_rad_s,
        )
    }

    fn interpolate(&self, omega: f64, field: impl Fn(&HydroRow) -> f64) -> f64 {
        let rows = &self.rows;
        if omega <= rows[0].omega_rad_s {
            return field(&rows[0]);
        }
        let last = rows.len() - 1;
        if omega >= rows[last].omega_rad_s {
            return field(&rows[last]);
        }
        let i = rows.partition_point(|r| r.omega_rad_s <= omega) - 1;
        let (a, b) = (&rows[i], &rows[i + 1]);
        let t = (omega - a.omega_rad_s) / (b.omega_rad_s - a.omega_rad_s);
        field(a) + t * (field(b) - field(a))
    }

    /// F(omega) as (re, im), N per metre of wave amplitude (held constant outside the table).
    pub fn excitation(&self, omega_rad_s: f64) -> (f64, f64) {
        (
            self.interpolate(omega_rad_s, |r| r.fex_re_n_per_m),
            self.interpolate(omega_rad_s, |r| r.fex_im_n_per_m),
        )
    }

    /// B(omega), N s/m.
    pub fn radiation_damping(&self, omega_rad_s: f64) -> f64 {
        self.interpolate(omega_rad_s, |r| r.radiation_damping_n_s_per_m)
    }

    /// A(omega), kg.
    pub fn added_mass(&self, omega_rad_s: f64) -> f64 {
        self.interpolate(omega_rad_s, |r| r.added_mass_kg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_table_parses_and_has_the_hydrostatic_limit() {
        let t = HydroTable::default();
        assert_eq!(t.rows().len(), 100);
        let (re, im) = t.excitation(0.05);
        // rho g A_w = 1025 * 9.81 * 19.64 = 197.5 kN/m at omega -> 0.
        assert!((re - 196_444.0).abs() < 1.0 && im.abs() < 1.0);
        let disk = HydroTable::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../../config/hydro/cylinder_r2.5_t1.5_capytaine.csv"),
        )
        .unwrap();
        assert_eq!(disk, t);
    }

    #[test]
    fn interpolates_between_rows() {
        let t = HydroTable::default();
        let r = t.rows();
        let mid = 0.5 * (r[10].omega_rad_s + r[11].omega_rad_s);
        let want = 0.5 * (r[10].radiation_damping_n_s_per_m + r[11].radiation_damping_n_s_per_m);
        assert!((t.radiation_damping(mid) - want).abs() < 1e-6);
    }

    #[test]
    fn bad_row_is_named_by_line() {
        let text = BUILTIN_HYDRO_CSV.replacen("0.1000,", "0.1000x,", 1);
        let e = HydroTable::parse(&text, &Origin::File("h.csv".into())).unwrap_err();
        assert_eq!(
            e.to_string(),
            "h.csv: `line 5: omega_rad_s` = 0.1000x: must be a finite number"
        );
    }
}
