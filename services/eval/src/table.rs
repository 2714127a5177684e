//! The paper's results (Jama et al., section 4; SPEC section 6) and the table that puts our numbers
//! beside them.

pub use wec_filters::paper::{PaperScores, cell, label, paper};

use crate::run::{FILTERS, ScenarioRun};
use crate::score::Scores;

fn metric_cells(s: &Scores, p: Option<PaperScores>) -> [String; 3] {
    [
        cell(s.nmse_fex, p.and_then(|p| p.nmse_fex)),
        cell(s.nmse_v, p.and_then(|p| p.nmse_v)),
        cell(s.ied, p.and_then(|p| p.ied)),
    ]
}

/// The cells of one scenario: EKF then KF, NMSE f_ex, NMSE v, IED.
fn row_cells(run: &ScenarioRun) -> Vec<String> {
    let mut cells = Vec::with_capacity(6);
    for f in FILTERS {
        match run.filter(f) {
            Some(r) => cells.extend(metric_cells(&r.scores, paper(&run.scenario.name, f))),
            None => cells.extend(std::iter::repeat_n(String::from("-"), 3)),
        }
    }
    cells
}

const COLUMNS: [&str; 6] = [
    "EKF NMSE f_ex",
    "EKF NMSE v",
    "EKF IED",
    "KF NMSE f_ex",
    "KF NMSE v",
    "KF IED",
];

/// The table as plain text for a terminal: one line per scenario.
pub fn text_table(runs: &[ScenarioRun]) -> String {
    let w = 14;
    let mut out = String::new();
    out.push_str("percent; ours (paper's)\n");
    out.push_str(&format!("{:<9}", "scenario"));
    for c in COLUMNS {
        out.push_str(&format!(" | {c:<w$}"));
    }
    out.push('\n');
    out.push_str(&"-".repeat(9 + 6 * (w + 3)));
    out.push('\n');
    for run in runs {
        out.push_str(&format!("{:<9}", label(&run.scenario.name)));
        for c in row_cells(run) {
            out.push_str(&format!(" | {c:<w$}"));
        }
        out.push('\n');
    }
    out
}

/// The table in Markdown, with each scenario's description.
pub fn markdown_table(runs: &[ScenarioRun]) -> String {
    let mut out = String::from("| scenario | sea, load, friction |");
    for c in COLUMNS {
        out.push_str(&format!(" {c} |"));
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---:|".repeat(COLUMNS.len()));
    out.push('\n');
    for run in runs {
        let desc = run
            .scenario
            .description
            .split_once(": ")
            .map_or(run.scenario.description.as_str(), |(_, d)| d);
        out.push_str(&format!("| {} | {desc} |", label(&run.scenario.name)));
        for c in row_cells(run) {
            out.push_str(&format!(" {} |", c.trim()));
        }
        out.push('\n');
    }
    out
}
