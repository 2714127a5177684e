//! The accuracy targets (EKF, default configuration, 630 s records scored after 30 s):
//!
//! - NMSE of f_ex at least the paper's EKF in every scenario S1..S4, and at least 97 in S1 and
//!   S2; NMSE of v at least 99 in S1..S4;
//! - |IED| below the paper's EKF value in every scenario S1..S4;
//! - the EKF better than the KF in NMSE of f_ex and in |IED| in every scenario with friction;
//! - the EKF's forecast of f_ex in S1: NMSE at least 90 at 1 s and 65 at 2 s ahead
//!   ([`FORECAST_TARGETS`]).
//!
//! [`checks`] evaluates those that apply to the scenarios of a run.

use serde::Serialize;
use wec_config::FilterKind;

use crate::run::ScenarioRun;
use crate::table::{label, paper};

/// The scenarios the targets cover.
pub const TARGET_SCENARIOS: [&str; 4] = ["s1", "s2", "s3", "s4"];
/// Scenarios whose EKF NMSE of f_ex must reach [`MIN_NMSE_FEX_S1_S2`].
pub const HIGH_NMSE_SCENARIOS: [&str; 2] = ["s1", "s2"];
/// EKF NMSE of f_ex at least this in S1 and S2, percent.
pub const MIN_NMSE_FEX_S1_S2: f64 = 97.0;
/// EKF NMSE of v at least this in S1..S4, percent.
pub const MIN_NMSE_V: f64 = 99.0;

/// The forecast targets: (scenario, horizon s, minimum EKF forecast NMSE of f_ex, percent).
pub const FORECAST_TARGETS: [(&str, f64, f64); 2] = [("s1", 1.0, 90.0), ("s1", 2.0, 65.0)];

/// One target in one scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// Scenario name, e.g. "s1".
    pub scenario: String,
    /// The rule, e.g. "EKF NMSE of f_ex >= 97".
    pub rule: String,
    /// The comparison with the numbers, e.g. "97.41 >= 97.00".
    pub detail: String,
    /// Whether the target is met.
    pub pass: bool,
}

/// The checks that apply to the scenarios of `runs` (those named s1..s4).
pub fn checks(runs: &[ScenarioRun]) -> Vec<Check> {
    let mut out = Vec::new();
    for run in runs {
        let name = run.scenario.name.as_str();
        if !TARGET_SCENARIOS.contains(&name) {
            continue;
        }
        let (Some(ekf), Some(paper_ekf)) =
            (run.filter(FilterKind::Ekf), paper(name, FilterKind::Ekf))
        else {
            continue;
        };
        let e = &ekf.scores;
        let mut check = |rule: String, detail: String, pass: bool| {
            out.push(Check {
                scenario: name.to_string(),
                rule,
                detail,
                pass,
            });
        };
        if let Some(p) = paper_ekf.nmse_fex {
            check(
                format!("EKF NMSE of f_ex >= the paper's EKF ({p:.2})"),
                format!("{:.2} >= {p:.2}", e.nmse_fex),
                e.nmse_fex >= p,
            );
        }
        if HIGH_NMSE_SCENARIOS.contains(&name) {
            check(
                format!("EKF NMSE of f_ex >= {MIN_NMSE_FEX_S1_S2:.0}"),
                format!("{:.2} >= {MIN_NMSE_FEX_S1_S2:.2}", e.nmse_fex),
                e.nmse_fex >= MIN_NMSE_FEX_S1_S2,
            );
        }
        check(
            format!("EKF NMSE of v >= {MIN_NMSE_V:.0}"),
            format!("{:.2} >= {MIN_NMSE_V:.2}", e.nmse_v),
            e.nmse_v >= MIN_NMSE_V,
        );
        if let Some(p) = paper_ekf.ied {
            check(
                format!("|EKF IED| < the paper's EKF IED ({p:.2})"),
                format!("|{:.2}| < {p:.2}", e.ied),
                e.ied.abs() < p,
            );
        }
        if run.scenario.friction
            && let Some(kf) = run.filter(FilterKind::Kf)
        {
            let k = &kf.scores;
            check(
                "EKF NMSE of f_ex > KF NMSE of f_ex (friction)".into(),
                format!("{:.2} > {:.2}", e.nmse_fex, k.nmse_fex),
                e.nmse_fex > k.nmse_fex,
            );
            check(
                "|EKF IED| < |KF IED| (friction)".into(),
                format!("|{:.2}| < |{:.2}|", e.ied, k.ied),
                e.ied.abs() < k.ied.abs(),
            );
        }
        let forecast = run.forecasts.iter().find(|f| f.filter == FilterKind::Ekf);
        for (scenario, h, min) in FORECAST_TARGETS {
            if let Some(sc) = forecast
                .and_then(|f| f.at(h))
                .filter(|sc| scenario == name && (sc.horizon_s - h).abs() < 1e-9)
            {
                check(
                    format!("EKF forecast NMSE of f_ex {h} s ahead >= {min:.0}"),
                    format!(
                        "{:.2} >= {min:.2} (naive: {:.2})",
                        sc.nmse_fex, sc.naive_nmse_fex
                    ),
                    sc.nmse_fex >= min,
                );
            }
        }
    }
    out
}

/// The target scenarios a run did not include.
pub fn missing_scenarios(runs: &[ScenarioRun]) -> Vec<String> {
    TARGET_SCENARIOS
        .iter()
        .filter(|n| !runs.iter().any(|r| r.scenario.name == **n))
        .map(|n| label(n))
        .collect()
}

/// One line per check: "PASS S1: EKF NMSE of f_ex >= 97: 97.41 >= 97.00".
pub fn text(checks: &[Check]) -> String {
    let mut out = String::new();
    for c in checks {
        out.push_str(&format!(
            "{} {}: {}: {}\n",
            if c.pass { "PASS" } else { "FAIL" },
            label(&c.scenario),
            c.rule,
            c.detail
        ));
    }
    out
}
