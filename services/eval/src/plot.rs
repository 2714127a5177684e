//! The figures (like the paper's Figs. 3 to 7): true against estimated f_ex and v over a 60 s
//! window, the EKF and the KF on one figure, two panels (f_ex in kN above, v in m/s below).
//!
//! Drawn with plotters' `BitMapBackend`; text uses the system's sans-serif font through
//! fontconfig (fonts-dejavu-core and libfontconfig are enough).

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use wec_config::FilterKind;

use crate::run::Trace;

/// Figure size, pixels.
pub const SIZE_PX: (u32, u32) = (1400, 900);
/// At most this many points per line (the window is decimated evenly).
pub const MAX_POINTS: usize = 6000;

/// A figure that could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot draw the figure: {message}", path.display())]
pub struct PlotError {
    /// The file.
    pub path: PathBuf,
    /// What plotters reported.
    pub message: String,
}

const TRUE_COLOR: RGBColor = RGBColor(0, 0, 0);
const EKF_COLOR: RGBColor = RGBColor(214, 39, 40);
const KF_COLOR: RGBColor = RGBColor(31, 119, 180);

fn style(filter: Option<FilterKind>) -> (&'static str, RGBColor) {
    match filter {
        Some(FilterKind::Ekf) => ("EKF", EKF_COLOR),
        Some(FilterKind::Kf) => ("KF", KF_COLOR),
        None => ("estimate", RGBColor(100, 100, 100)),
    }
}

/// The y range of a panel: the truth's range with a margin, widened to the estimates' but to no
/// more than half the truth's span beyond it (an estimate still converging does not squash the
/// plot; its line is clipped).
fn y_range(truth: &[f64], estimates: &[&[f64]]) -> (f64, f64) {
    let finite = |x: &&f64| x.is_finite();
    let (lo, hi) = truth
        .iter()
        .filter(finite)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (-1.0, 1.0) };
    let span = (hi - lo).max(1e-9);
    let (mut elo, mut ehi) = (lo, hi);
    for e in estimates {
        for &x in e.iter().filter(finite) {
            elo = elo.min(x);
            ehi = ehi.max(x);
        }
    }
    let lo = elo.max(lo - 0.5 * span);
    let hi = ehi.min(hi + 0.5 * span);
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

fn points(t: &[f64], y: &[f64], scale: f64, (lo, hi): (f64, f64)) -> Vec<(f64, f64)> {
    let step = t.len().div_ceil(MAX_POINTS).max(1);
    t.iter()
        .zip(y)
        .step_by(step)
        .map(|(&t, &y)| (t, (y * scale).clamp(lo, hi)))
        .collect()
}

/// A tick label without a negative zero ("-0.0").
fn tick(y: f64, precision: usize) -> String {
    let s = format!("{y:.precision$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

type Panel<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn panel(
    area: &Panel<'_>,
    caption: &str,
    y_desc: &str,
    trace: &Trace,
    scale: f64,
    truth: &[f64],
    series: &[(Option<FilterKind>, &[f64])],
) -> Result<(), String> {
    let t = &trace.t_s;
    let (t0, t1) = match (t.first(), t.last()) {
        (Some(a), Some(b)) if b > a => (*a, *b),
        _ => return Err("no samples in the figure's window".into()),
    };
    let est: Vec<&[f64]> = series.iter().map(|(_, s)| *s).collect();
    let (lo, hi) = y_range(truth, &est);
    let (lo, hi) = (lo * scale, hi * scale);
    // Enough decimals to tell the tick labels apart.
    let precision = if hi - lo >= 20.0 { 0 } else { 1 };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (wec_figures::FONT, 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(t0..t1, lo..hi)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| tick(*y, precision))
        .y_desc(y_desc)
        .label_style((wec_figures::FONT, 16))
        .axis_desc_style((wec_figures::FONT, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    // The KF first, the EKF over it.
    for (filter, y) in series.iter().rev() {
        let (name, color) = style(*filter);
        chart
            .draw_series(LineSeries::new(
                points(t, y, scale, (lo, hi)),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
            });
    }
    // The truth last, on top of the (noisier) estimates.
    chart
        .draw_series(LineSeries::new(
            points(t, truth, scale, (lo, hi)),
            TRUE_COLOR.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?
        .label("true (plant)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], TRUE_COLOR.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((wec_figures::FONT, 16))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// Draws the figure of one scenario to `path` (PNG), titled `title`.
pub fn figure(path: &Path, title: &str, trace: &Trace) -> Result<(), PlotError> {
    draw(path, title, trace).map_err(|message| PlotError {
        path: path.to_path_buf(),
        message,
    })
}

fn draw(path: &Path, title: &str, trace: &Trace) -> Result<(), String> {
    wec_figures::init().map_err(|e| e.to_string())?;
    let root = BitMapBackend::new(path, SIZE_PX).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, (wec_figures::FONT, 26))
        .map_err(|e| e.to_string())?;
    let panels = root.split_evenly((2, 1));
    let f_ex: Vec<(Option<FilterKind>, &[f64])> = trace
        .estimated
        .iter()
        .map(|e| (e.filter, e.f_ex_n.as_slice()))
        .collect();
    let v: Vec<(Option<FilterKind>, &[f64])> = trace
        .estimated
        .iter()
        .map(|e| (e.filter, e.v_mps.as_slice()))
        .collect();
    panel(
        &panels[0],
        "wave excitation force f_ex",
        "f_ex (kN)",
        trace,
        1e-3,
        &trace.f_ex_n,
        &f_ex,
    )?;
    panel(
        &panels[1],
        "heave velocity v",
        "v (m/s)",
        trace,
        1.0,
        &trace.v_mps,
        &v,
    )?;
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::EstimatedTrace;

    #[test]
    fn ticks_have_no_negative_zero() {
        assert_eq!(tick(-0.04, 1), "0.0");
        assert_eq!(tick(-0.06, 1), "-0.1");
        assert_eq!(tick(-120.0, 0), "-120");
    }

    #[test]
    fn y_range_ignores_a_wild_estimate() {
        let (lo, hi) = y_range(&[-1.0, 1.0], &[&[-100.0, 0.5]]);
        // Clamped to half the truth's span below it, then a 5 % margin.
        assert!(
            (lo + 2.15).abs() < 1e-12 && (hi - 1.15).abs() < 1e-12,
            "{lo} {hi}"
        );
    }

    #[test]
    fn figure_renders() {
        let t: Vec<f64> = (0..20_000).map(|k| 300.0 + k as f64 * 0.003).collect();
        let f: Vec<f64> = t.iter().map(|t| 2e5 * (0.5 * t).sin()).collect();
        let v: Vec<f64> = t.iter().map(|t| 0.8 * (0.5 * t).cos()).collect();
        let est = |filter, g: f64| EstimatedTrace {
            filter: Some(filter),
            f_ex_n: f.iter().map(|x| g * x).collect(),
            v_mps: v.iter().map(|x| g * x).collect(),
        };
        let trace = Trace {
            estimated: vec![est(FilterKind::Ekf, 0.95), est(FilterKind::Kf, 0.8)],
            t_s: t,
            f_ex_n: f,
            v_mps: v,
        };
        let path = std::env::temp_dir().join(format!("wec-eval-fig-{}.png", std::process::id()));
        figure(&path, "S1: test figure, t = 300..360 s", &trace).unwrap();
        let size = std::fs::metadata(&path).unwrap().len();
        // A blank 1400x900 PNG compresses to a few kB; axes, text and four lines take more.
        assert!(size > 30_000, "{} bytes", size);
        std::fs::remove_file(path).unwrap();
    }
}
