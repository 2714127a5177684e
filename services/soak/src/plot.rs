//! `soak.png`: the end-to-end latency over time (per-second p50, p99 and max), its histogram,
//! and each process's resident memory over time.

use std::path::Path;

use plotters::prelude::*;

use crate::report::{Report, SeriesPoint};

/// A line of the latency-over-time panel: name, colour, value.
type Line = (&'static str, RGBColor, fn(&SeriesPoint) -> f64);

const WIDTH: u32 = 1200;
const HEIGHT: u32 = 1200;

fn log_range(lo: f64, hi: f64) -> (f64, f64) {
    let lo = lo.max(0.1);
    let hi = hi.max(lo * 10.0);
    (
        10f64.powf(lo.log10().floor()),
        10f64.powf(hi.log10().ceil()),
    )
}

/// Draws the report's figure into `path`.
pub fn draw(report: &Report, path: &Path) -> anyhow::Result<()> {
    draw_inner(report, path).map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))
}

fn draw_inner(report: &Report, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    wec_figures::init()?;
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!(
        "wec-soak: {} WEC(s) x {} Hz, {:.0} s, wait {}, source {}: lost {}, e2e p50 {:.1} us, p99.9 {:.1} us, max {:.0} us",
        report.config.wecs,
        report.config.rate_hz,
        report.config.duration_s,
        report.config.wait,
        report.config.source,
        report.lost,
        report.e2e_us.p50,
        report.e2e_us.p999,
        report.e2e_us.max,
    );
    let root = root.titled(&title, (wec_figures::FONT, 18))?;
    let panels = root.split_evenly((3, 1));
    latency_panel(&panels[0], report)?;
    histogram_panel(&panels[1], report)?;
    memory_panel(&panels[2], report)?;
    root.present()?;
    Ok(())
}

/// A panel of the figure.
type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// The run's time axis: to the last latency point, at least 1 s.
fn time_span(report: &Report) -> f64 {
    report.series.last().map_or(1.0, |p| p.t_s).max(1.0)
}

/// The end-to-end latency per second: p50, p99 and max over time.
fn latency_panel(area: &Area, report: &Report) -> Result<(), Box<dyn std::error::Error>> {
    let series = &report.series;
    let t_max = time_span(report);
    let y_lo = series
        .iter()
        .filter(|p| p.count > 0)
        .map(|p| p.p50_us)
        .fold(f64::INFINITY, f64::min);
    let y_hi = series.iter().map(|p| p.max_us).fold(0.0, f64::max);
    let (y_lo, y_hi) = log_range(if y_lo.is_finite() { y_lo } else { 1.0 }, y_hi);
    let mut chart = ChartBuilder::on(area)
        .caption(
            "end-to-end latency per second (sensor send to probe receipt)",
            (wec_figures::FONT, 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..t_max, (y_lo..y_hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("time since the publisher started, s")
        .y_desc("latency, us")
        .draw()?;
    let lines: [Line; 3] = [
        ("max", RED, |p| p.max_us),
        ("p99", BLUE, |p| p.p99_us),
        ("p50", GREEN, |p| p.p50_us),
    ];
    for (name, color, value) in lines {
        chart
            .draw_series(LineSeries::new(
                series
                    .iter()
                    .filter(|p| p.count > 0)
                    .map(|p| (p.t_s, value(p).max(y_lo))),
                color.stroke_width(2),
            ))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;

    Ok(())
}

/// The end-to-end latency histogram, with p50, p99.9 and max marked.
fn histogram_panel(area: &Area, report: &Report) -> Result<(), Box<dyn std::error::Error>> {
    let buckets = &report.e2e_histogram;
    let x_lo = buckets.first().map_or(1.0, |b| b.from_us);
    let x_hi = buckets.last().map_or(10.0, |b| b.to_us);
    let (x_lo, x_hi) = log_range(x_lo, x_hi);
    let c_max = buckets.iter().map(|b| b.count).max().unwrap_or(1).max(1) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "end-to-end latency histogram ({} estimates)",
                report.e2e_us.count
            ),
            (wec_figures::FONT, 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d((x_lo..x_hi).log_scale(), (0.5f64..c_max * 2.0).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("latency, us")
        .y_desc("estimates")
        .draw()?;
    chart.draw_series(buckets.iter().filter(|b| b.count > 0).map(|b| {
        Rectangle::new(
            [(b.from_us, 0.5), (b.to_us, b.count as f64)],
            BLUE.mix(0.6).filled(),
        )
    }))?;
    for (name, value, color) in [
        ("p50", report.e2e_us.p50, GREEN),
        ("p99.9", report.e2e_us.p999, MAGENTA),
        ("max", report.e2e_us.max, RED),
    ] {
        if value > 0.0 {
            chart
                .draw_series(LineSeries::new(
                    [(value, 0.5), (value, c_max * 2.0)],
                    color.stroke_width(2),
                ))?
                .label(format!("{name} {value:.1} us"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;

    Ok(())
}

/// Resident memory per process over time.
fn memory_panel(area: &Area, report: &Report) -> Result<(), Box<dyn std::error::Error>> {
    let t_max = time_span(report);
    let rss_max = report
        .process_series
        .iter()
        .flat_map(|(_, pts)| pts.iter().map(|p| p.rss_kb as f64 / 1024.0))
        .fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption(
            "resident memory (VmRSS) per process",
            (wec_figures::FONT, 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..t_max, 0f64..rss_max * 1.1)?;
    chart
        .configure_mesh()
        .x_desc("time since the publisher started, s")
        .y_desc("RSS, MB")
        .draw()?;
    for ((label, points), color) in report.process_series.iter().zip([GREEN, BLUE, RED]) {
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.t_s, p.rss_kb as f64 / 1024.0)),
                color.stroke_width(2),
            ))?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
