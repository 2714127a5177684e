//! `wec-soak --series 1,10,100,1000`: one soak per WEC count, then how the CPU of the
//! estimator, the publisher and the probe grows with the count: a table, `series.json` and
//! `cpu-vs-count.png` (log count axis) in `--out`.

use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use crate::report::Report;

/// One count's run, as the series figure and table use it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CountPoint {
    /// WECs of the run.
    pub wecs: u32,
    /// The run passed (nothing lost, every process to the end).
    pub passed: bool,
    /// Samples lost.
    pub lost: u64,
    /// Samples sent.
    pub sent: u64,
    /// End-to-end p50, us.
    pub e2e_p50_us: f64,
    /// End-to-end p99, us.
    pub e2e_p99_us: f64,
    /// End-to-end p99.9, us.
    pub e2e_p999_us: f64,
    /// Mean CPU of the estimator, % of one core (NaN if not measured).
    pub estimator_cpu_pct: f64,
    /// Mean CPU of the publisher, % of one core.
    pub publisher_cpu_pct: f64,
    /// Mean CPU of the probe, % of one core.
    pub probe_cpu_pct: f64,
    /// Load average (1 min) at the run's start and end.
    pub load: (f64, f64),
}

impl CountPoint {
    /// The point of one run's report.
    pub fn of(report: &Report) -> Self {
        let cpu = |p: &Option<crate::procstat::ProcSummary>| {
            p.as_ref().map_or(f64::NAN, |p| p.cpu_avg_pct)
        };
        Self {
            wecs: report.config.wecs,
            passed: report.passed,
            lost: report.lost,
            sent: report.sent,
            e2e_p50_us: report.e2e_us.p50,
            e2e_p99_us: report.e2e_us.p99,
            e2e_p999_us: report.e2e_us.p999,
            estimator_cpu_pct: cpu(&report.processes.estimator),
            publisher_cpu_pct: cpu(&report.processes.publisher),
            probe_cpu_pct: cpu(&report.processes.probe),
            load: (report.machine.load_start, report.machine.load_end),
        }
    }
}

/// The series as a table, one row per count.
pub fn table(points: &[CountPoint]) -> String {
    let mut out = String::from(
        "| WECs | result | lost | e2e p50 us | e2e p99 us | e2e p99.9 us | estimator CPU % | publisher CPU % | probe CPU % | load |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        out.push_str(&format!(
            "| {} | {} | {} of {} | {:.0} | {:.0} | {:.0} | {:.1} | {:.1} | {:.1} | {:.2} -> {:.2} |\n",
            p.wecs,
            if p.passed { "pass" } else { "FAIL" },
            p.lost,
            p.sent,
            p.e2e_p50_us,
            p.e2e_p99_us,
            p.e2e_p999_us,
            p.estimator_cpu_pct,
            p.publisher_cpu_pct,
            p.probe_cpu_pct,
            p.load.0,
            p.load.1
        ));
    }
    out
}

/// A line of the figure: process, colour, its CPU in a point.
type Line = (&'static str, RGBColor, fn(&CountPoint) -> f64);

/// Draws the CPU of each process against the WEC count (log axis) into `path`.
pub fn draw(points: &[CountPoint], title: &str, path: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        !points.is_empty(),
        "a CPU-vs-count figure needs at least one run"
    );
    draw_inner(points, title, path).map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))
}

fn draw_inner(
    points: &[CountPoint],
    title: &str,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    wec_figures::init()?;
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let n_max = points.iter().map(|p| p.wecs).max().unwrap_or(1).max(2) as f64;
    let cpu_max = points
        .iter()
        .flat_map(|p| [p.estimator_cpu_pct, p.publisher_cpu_pct, p.probe_cpu_pct])
        .filter(|c| c.is_finite())
        .fold(10.0, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (wec_figures::FONT, 18))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d((0.8f64..n_max * 1.25).log_scale(), 0f64..cpu_max * 1.15)?;
    chart
        .configure_mesh()
        .x_desc("WECs in one daemon (log scale)")
        .y_desc("mean CPU, % of one core")
        .draw()?;
    let lines: [Line; 3] = [
        ("estimator", RED, |p| p.estimator_cpu_pct),
        ("publisher", BLUE, |p| p.publisher_cpu_pct),
        ("probe", GREEN, |p| p.probe_cpu_pct),
    ];
    for (label, color, value) in lines {
        let pts: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (f64::from(p.wecs), value(p)))
            .filter(|(_, c)| c.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        chart.draw_series(
            pts.iter()
                .map(|&(x, y)| Circle::new((x, y), 4, color.filled())),
        )?;
    }
    // A failed run (lost samples, a process that did not keep up) is marked with a cross.
    chart.draw_series(
        points
            .iter()
            .filter(|p| !p.passed && p.estimator_cpu_pct.is_finite())
            .map(|p| {
                Cross::new(
                    (f64::from(p.wecs), p.estimator_cpu_pct),
                    8,
                    BLACK.stroke_width(2),
                )
            }),
    )?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(wecs: u32, est: f64, passed: bool) -> CountPoint {
        CountPoint {
            wecs,
            passed,
            lost: 0,
            sent: u64::from(wecs) * 1000,
            e2e_p50_us: 100.0,
            e2e_p99_us: 1000.0,
            e2e_p999_us: 5000.0,
            estimator_cpu_pct: est,
            publisher_cpu_pct: est / 2.0,
            probe_cpu_pct: f64::NAN,
            load: (1.0, 1.5),
        }
    }

    #[test]
    fn the_figure_is_drawn_and_an_empty_series_is_refused() {
        let dir = std::env::temp_dir().join(format!("wec-soak-series-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cpu-vs-count.png");
        let points = [
            point(1, 4.0, true),
            point(100, 40.0, true),
            point(1000, 90.0, false),
        ];
        draw(&points, "test", &path).unwrap();
        let png = std::fs::read(&path).unwrap();
        assert_eq!(&png[1..4], b"PNG", "a PNG file");
        assert!(
            png.len() > 10_000,
            "a figure, not an empty canvas: {} bytes",
            png.len()
        );
        assert!(draw(&[], "test", &dir.join("empty.png")).is_err());
        let t = table(&points);
        assert_eq!(t.lines().count(), 2 + points.len(), "{t}");
        assert!(
            t.contains("| 1000 | FAIL |") && t.contains("| 100 | pass |"),
            "{t}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
