//! The paper's results (Jama et al., section 4; docs/model.md section 6) and the table that puts our numbers
//! beside them.

pub use wec_filters::paper::{PaperScores, cell, label, paper};

use comfy_table::{Cell, CellAlignment, ContentArrangement, Table};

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

/// A table in the project's one text style: Markdown pipes (readable in a terminal, pasted as is
/// into a README), numbers right-aligned.
fn grid(header: &[&str], numeric_from: usize) -> Table {
    let mut t = Table::new();
    t.load_preset(comfy_table::presets::ASCII_MARKDOWN)
        .set_content_arrangement(ContentArrangement::Disabled)
        .set_header(header.iter().map(Cell::new));
    for i in numeric_from..header.len() {
        if let Some(c) = t.column_mut(i) {
            c.set_cell_alignment(CellAlignment::Right);
        }
    }
    t
}

/// The table as text for a terminal: one line per scenario.
pub fn text_table(runs: &[ScenarioRun]) -> String {
    let mut header = vec!["scenario"];
    header.extend(COLUMNS);
    let mut t = grid(&header, 1);
    for run in runs {
        let mut row = vec![label(&run.scenario.name)];
        row.extend(row_cells(run).into_iter().map(|c| c.trim().to_string()));
        t.add_row(row);
    }
    format!("percent; ours (paper's)\n{t}\n")
}

/// The table in Markdown, with each scenario's description.
pub fn markdown_table(runs: &[ScenarioRun]) -> String {
    let mut header = vec!["scenario", "sea, load, friction"];
    header.extend(COLUMNS);
    let mut t = grid(&header, 2);
    for run in runs {
        let desc = run
            .scenario
            .description
            .split_once(": ")
            .map_or(run.scenario.description.as_str(), |(_, d)| d);
        let mut row = vec![label(&run.scenario.name), desc.to_string()];
        row.extend(row_cells(run).into_iter().map(|c| c.trim().to_string()));
        t.add_row(row);
    }
    format!("{t}\n")
}
