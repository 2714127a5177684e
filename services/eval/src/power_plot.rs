//! The power figure of the closed loop: per scenario, the running mean (over
//! [`RUNNING_MEAN_S`](crate::closed_loop::RUNNING_MEAN_S)) of the electrical power against time
//! for each controller and baseline.

use std::path::Path;

use plotters::prelude::*;

use crate::closed_loop::{PASSIVE_BEST, PowerRun, RUNNING_MEAN_S};
use crate::plot::{PlotError, SIZE_PX};

/// The figure's file name for a scenario: `power_<name>.png`.
pub fn power_figure_file(run: &PowerRun) -> String {
    format!("power_{}.png", crate::report::file_stem(&run.scenario))
}

const COLORS: [RGBColor; 6] = [
    RGBColor(127, 127, 127),
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

/// Draws `run`'s power figure to `path`.
pub fn power_figure(path: &Path, run: &PowerRun) -> Result<(), PlotError> {
    draw(path, run).map_err(|message| PlotError {
        path: path.to_path_buf(),
        message,
    })
}

fn draw(path: &Path, run: &PowerRun) -> Result<(), String> {
    wec_figures::init().map_err(|e| e.to_string())?;
    let root = BitMapBackend::new(path, SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let t1 = run
        .traces
        .iter()
        .flat_map(|(_, p)| p.last().map(|(t, _)| *t))
        .fold(1.0f64, f64::max);
    let (lo, hi) = run
        .traces
        .iter()
        .flat_map(|(_, p)| p.iter().map(|(_, y)| y / 1e3))
        .filter(|y| y.is_finite())
        .fold((0.0f64, 1.0f64), |(a, b), y| (a.min(y), b.max(y)));
    let pad = 0.05 * (hi - lo);
    let title = format!(
        "{}: electrical power of the closed loop, running mean over {RUNNING_MEAN_S:.0} s (complex-conjugate limit {:.0} kW)",
        run.scenario.description,
        run.conjugate_limit_w / 1e3
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (wec_figures::FONT, 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t1, (lo - pad)..(hi + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc("electrical power (kW)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .label_style((wec_figures::FONT, 16))
        .axis_desc_style((wec_figures::FONT, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, (name, points)) in run.traces.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let width = if name == PASSIVE_BEST { 3 } else { 2 };
        let label = run.rows.iter().find(|r| &r.controller == name).map_or_else(
            || name.clone(),
            |r| {
                format!(
                    "{name}: {:.1} kW ({:.2}x passive-best)",
                    r.electrical_power_w / 1e3,
                    r.electrical_vs_passive_best
                )
            },
        );
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|(t, y)| (*t, y / 1e3)),
                color.stroke_width(width),
            ))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(width))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((wec_figures::FONT, 16))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}
