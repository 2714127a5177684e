//! Scenarios (docs/model.md section 6): sea state, electrical load, which nonlinear forces act, seeds and
//! duration. The shipped `config/scenarios/s0.toml` ..= `s4.toml` are compiled in, so
//! `--scenario s1` works with no files on disk; any other value is read as a path.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Origin, Validator, parse_toml, read_file};

/// One evaluation scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, e.g. "s1".
    pub name: String,
    /// One line for reports.
    pub description: String,
    /// Default duration of a run.
    pub duration_s: f64,
    /// Whether the PTO friction acts on the plant (S2 switches it off).
    pub friction: bool,
    /// Whether the Morison drag acts on the plant.
    pub drag: bool,
    pub sea: SeaState,
    pub load: Load,
    pub sensors: SensorSeed,
}

/// Irregular long-crested sea, JONSWAP spectrum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeaState {
    /// Significant wave height Hs.
    pub hs_m: f64,
    /// Peak period Tp.
    pub tp_s: f64,
    /// JONSWAP peak enhancement factor gamma.
    pub gamma: f64,
    /// Number of wave components in the superposition.
    pub components: u32,
    /// Lowest component frequency as a multiple of the peak frequency 1/Tp.
    pub f_min_over_fp: f64,
    /// Highest component frequency as a multiple of the peak frequency 1/Tp.
    pub f_max_over_fp: f64,
    /// Seed of the random phases and frequency jitter.
    pub seed: u64,
}

/// The generator's electrical load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Load {
    /// A 3-phase resistive load, R_L per phase (paper's default).
    Linear { resistance_ohm: f64 },
    /// A 3-phase diode bridge into a smoothing capacitor and a resistor.
    DiodeBridge {
        capacitance_f: f64,
        resistance_ohm: f64,
    },
    /// No load: the generator's terminals are open and it exerts no force.
    Open,
}

/// The sensor noise seed (independent of the waves).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSeed {
    /// Seed of the sensor noise.
    pub seed: u64,
}

/// The shipped scenarios, by name.
pub const BUILTIN_SCENARIOS: [(&str, &str); 5] = [
    ("s0", include_str!("../scenarios/s0.toml")),
    ("s1", include_str!("../scenarios/s1.toml")),
    ("s2", include_str!("../scenarios/s2.toml")),
    ("s3", include_str!("../scenarios/s3.toml")),
    ("s4", include_str!("../scenarios/s4.toml")),
];

impl Scenario {
    /// Parses and validates a TOML text.
    pub fn from_toml(text: &str, origin: &Origin) -> Result<Self, ConfigError> {
        let s: Self = parse_toml(text, origin)?;
        s.validate(origin)?;
        Ok(s)
    }

    /// A shipped scenario by name ("s0" ..= "s4").
    pub fn builtin(name: &str) -> Option<Self> {
        let (file, text) = BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == name)?;
        let origin = Origin::Builtin(builtin_path(file));
        // The shipped files are validated by a unit test.
        Self::from_toml(text, &origin).ok()
    }

    /// Every shipped scenario, in order.
    pub fn all_builtin() -> Vec<Self> {
        BUILTIN_SCENARIOS
            .iter()
            .filter_map(|(n, _)| Self::builtin(n))
            .collect()
    }

    /// A built-in name, or else a path to a TOML file.
    pub fn resolve(name_or_path: &str) -> Result<Self, ConfigError> {
        if let Some(s) = Self::builtin(name_or_path) {
            return Ok(s);
        }
        let path = std::path::Path::new(name_or_path);
        if path.exists() {
            let (text, origin) = read_file(path)?;
            return Self::from_toml(&text, &origin);
        }
        Err(ConfigError::UnknownScenario {
            name: name_or_path.to_string(),
            known: BUILTIN_SCENARIOS
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// The scenario as seen by buoy `index` of a farm: the same sea state, load and forces, but
    /// its own waves and sensor noise. Index 0 is the scenario itself; any other index derives
    /// distinct wave and sensor seeds from the scenario's (a SplitMix64 hash of seed and index),
    /// so every buoy of `wec-sim run --wec-count N` is reproducible and different from the others.
    pub fn for_wec(&self, index: u32) -> Scenario {
        let mut s = self.clone();
        if index != 0 {
            s.sea.seed = derive_seed(self.sea.seed, index);
            s.sensors.seed = derive_seed(self.sensors.seed, index);
        }
        s
    }

    /// Checks every rule.
    pub fn validate(&self, origin: &Origin) -> Result<(), ConfigError> {
        let v = Validator { origin };
        v.check(
            !self.name.trim().is_empty(),
            "name",
            "\"\"",
            "must not be empty",
        )?;
        v.positive("duration_s", self.duration_s, "s")?;
        let sea = &self.sea;
        v.positive("sea.hs_m", sea.hs_m, "m")?;
        v.positive("sea.tp_s", sea.tp_s, "s")?;
        v.within("sea.gamma", sea.gamma, 1.0, 10.0, "(dimensionless)")?;
        v.check(
            (16..=100_000).contains(&sea.components),
            "sea.components",
            sea.components,
            "must be an integer within 16 ..= 100000",
        )?;
        v.positive(
            "sea.f_min_over_fp",
            sea.f_min_over_fp,
            "(multiples of 1/Tp)",
        )?;
        v.check(
            sea.f_max_over_fp.is_finite() && sea.f_max_over_fp > sea.f_min_over_fp,
            "sea.f_max_over_fp",
            sea.f_max_over_fp,
            "must be a finite number > sea.f_min_over_fp",
        )?;
        match &self.load {
            Load::Linear { resistance_ohm } => {
                v.positive("load.resistance_ohm", *resistance_ohm, "ohm")?;
            }
            Load::DiodeBridge {
                capacitance_f,
                resistance_ohm,
            } => {
                v.positive("load.capacitance_f", *capacitance_f, "F")?;
                v.positive("load.resistance_ohm", *resistance_ohm, "ohm")?;
            }
            Load::Open => {}
        }
        Ok(())
    }
}

/// SplitMix64 of the seed advanced by `index` golden-ratio increments: distinct, well-mixed seeds.
fn derive_seed(seed: u64, index: u32) -> u64 {
    let mut z = seed.wrapping_add(u64::from(index).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn builtin_path(name: &str) -> &'static str {
    match name {
        "s0" => "config/scenarios/s0.toml",
        "s1" => "config/scenarios/s1.toml",
        "s2" => "config/scenarios/s2.toml",
        "s3" => "config/scenarios/s3.toml",
        _ => "config/scenarios/s4.toml",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn origin() -> Origin {
        Origin::File("s.toml".into())
    }

    #[test]
    fn shipped_scenarios_load_from_disk_and_equal_builtins() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        for (name, _) in BUILTIN_SCENARIOS {
            let path = dir.join(format!("{name}.toml"));
            let disk = Scenario::resolve(path.to_str().unwrap()).unwrap();
            assert_eq!(Some(disk.clone()), Scenario::builtin(name));
            assert_eq!(disk.name, name);
        }
        assert_eq!(Scenario::all_builtin().len(), 5);
    }

    #[test]
    fn paper_scenarios_have_the_paper_settings() {
        let s1 = Scenario::builtin("s1").unwrap();
        assert_eq!((s1.sea.hs_m, s1.sea.tp_s, s1.friction), (3.0, 13.0, true));
        assert!(!Scenario::builtin("s2").unwrap().friction);
        let s4 = Scenario::builtin("s4").unwrap();
        assert!(matches!(s4.load, Load::DiodeBridge { .. }));
        assert_eq!((s4.sea.hs_m, s4.sea.tp_s), (2.75, 7.0));
    }

    fn s1_with(edit: impl Fn(&str) -> String) -> Result<Scenario, ConfigError> {
        Scenario::from_toml(&edit(BUILTIN_SCENARIOS[1].1), &origin())
    }

    #[test]
    fn rejects_non_positive_hs_and_tp() {
        let e = s1_with(|t| t.replace("hs_m = 3.0", "hs_m = 0.0")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.toml: `sea.hs_m` = 0: must be a finite number of m > 0"
        );
        let e = s1_with(|t| t.replace("tp_s = 13.0", "tp_s = -13.0")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.toml: `sea.tp_s` = -13: must be a finite number of s > 0"
        );
    }

    #[test]
    fn rejects_unknown_load_kind_and_keys() {
        let e =
            s1_with(|t| t.replace("kind = \"linear\"", "kind = \"superconducting\"")).unwrap_err();
        assert!(e.to_string().contains("superconducting"), "{e}");
        let e = s1_with(|t| t.replace("resistance_ohm = 40.0", "resistance_ohm = 40.0\nohms = 3"))
            .unwrap_err();
        assert!(e.to_string().contains("unknown field `ohms`"), "{e}");
    }

    #[test]
    fn for_wec_gives_each_buoy_its_own_seeds() {
        let s1 = Scenario::builtin("s1").unwrap();
        assert_eq!(s1.for_wec(0), s1);
        let mut seen = std::collections::HashSet::new();
        for i in 0..1000 {
            let b = s1.for_wec(i);
            assert_eq!(
                (b.sea.hs_m, &b.load, &b.name),
                (s1.sea.hs_m, &s1.load, &s1.name)
            );
            assert!(seen.insert(b.sea.seed), "wave seed of buoy {i} repeats");
            assert!(
                seen.insert(b.sensors.seed),
                "sensor seed of buoy {i} repeats"
            );
        }
        assert_eq!(s1.for_wec(7), s1.for_wec(7));
    }

    #[test]
    fn unknown_scenario_names_the_known_ones() {
        let e = Scenario::resolve("s9").unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown scenario `s9`: not a built-in scenario (s0, s1, s2, s3, s4) and not a file"
        );
    }
}
