//! The paper's results (Jama et al., section 4; docs/model.md section 6): the scores of its EKF
//! and KF in S1..S4, where the paper printed one, and the "ours (paper's)" cell every table of
//! the project prints.

use wec_messages::FilterKind;

/// The paper's scores of one filter in one scenario, percent; `None` where the paper is blank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperScores {
    /// NMSE of f_ex.
    pub nmse_fex: Option<f64>,
    /// NMSE of v.
    pub nmse_v: Option<f64>,
    /// IED.
    pub ied: Option<f64>,
}

/// One row of the paper's table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Scenario name, e.g. "s1".
    pub scenario: &'static str,
    /// The EKF's scores.
    pub ekf: PaperScores,
    /// The KF's scores.
    pub kf: PaperScores,
}

const fn row(scenario: &'static str, ekf: [Option<f64>; 3], kf: [Option<f64>; 3]) -> PaperRow {
    PaperRow {
        scenario,
        ekf: PaperScores {
            nmse_fex: ekf[0],
            nmse_v: ekf[1],
            ied: ekf[2],
        },
        kf: PaperScores {
            nmse_fex: kf[0],
            nmse_v: kf[1],
            ied: kf[2],
        },
    }
}

/// The paper's table: S2 has no NMSE of v, S3 and S4 none either, S4 no KF (docs/model.md section 6).
pub const PAPER: [PaperRow; 4] = [
    row(
        "s1",
        [Some(93.91), Some(98.67), Some(24.68)],
        [Some(86.01), Some(97.52), Some(69.68)],
    ),
    row(
        "s2",
        [Some(96.93), None, Some(9.97)],
        [Some(94.38), None, Some(51.48)],
    ),
    row(
        "s3",
        [Some(87.88), None, Some(18.59)],
        [Some(69.34), None, Some(63.10)],
    ),
    row("s4", [Some(88.73), None, Some(8.68)], [None, None, None]),
];

/// The paper's scores of `filter` in scenario `name`, if the paper has the scenario.
pub fn paper(name: &str, filter: FilterKind) -> Option<PaperScores> {
    PAPER
        .iter()
        .find(|r| r.scenario == name)
        .map(|r| match filter {
            FilterKind::Ekf => r.ekf,
            FilterKind::Kf => r.kf,
        })
}

/// "S1" for "s1".
pub fn label(name: &str) -> String {
    name.to_uppercase()
}

/// "97.41 (93.91)": ours and the paper's in parentheses ("-" where the paper is blank).
pub fn cell(ours: f64, paper: Option<f64>) -> String {
    match paper {
        Some(p) => format!("{ours:6.2} ({p:5.2})"),
        None => format!("{ours:6.2} (  -  )"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_values_as_printed_in_the_paper() {
        let s1 = paper("s1", FilterKind::Ekf).unwrap();
        assert_eq!(
            (s1.nmse_fex, s1.nmse_v, s1.ied),
            (Some(93.91), Some(98.67), Some(24.68))
        );
        assert_eq!(paper("s2", FilterKind::Ekf).unwrap().nmse_v, None);
        assert_eq!(paper("s2", FilterKind::Kf).unwrap().ied, Some(51.48));
        assert_eq!(paper("s4", FilterKind::Kf).unwrap().nmse_fex, None);
        assert_eq!(paper("s0", FilterKind::Ekf), None);
        assert_eq!(cell(97.414, Some(93.91)), " 97.41 (93.91)");
        assert_eq!(cell(-9.0, None), " -9.00 (  -  )");
    }
}
