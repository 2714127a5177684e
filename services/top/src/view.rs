//! Drawing a [`Model`] with ratatui: header, the table of estimators, the selected WEC's
//! charts, the footer. Pure: everything comes from the model and the time `now_ns`, so a test
//! renders into ratatui's `TestBackend` and reads the buffer as text ([`buffer_text`]).

use ratatui::Frame;
use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Borders, Cell, Chart, Dataset, GraphType, LegendPosition, Paragraph,
    Row as TableRow, Table, TableState, Wrap,
};
use wec_messages::FilterKind;

use crate::model::{Model, Source, WecSeries, format_age};

/// The marker at the start of a row with a problem (also visible in plain text).
pub const PROBLEM_MARKER: char = '!';
/// The marker at the start of the selected WEC's rows.
pub const SELECTED_MARKER: char = '>';
/// Lines the charts get in a snapshot whose height is not given.
pub const SNAPSHOT_CHART_LINES: u16 = 24;

const HEADER: [&str; 15] = [
    "", "WEC", "FILT", "RATE Hz", "RECEIVED", "REJECTED", "GATED", "GAP-FILL", "RESETS", "STALE",
    "P50 us", "P99 us", "HB AGE", "SAMPLE", "PROBLEMS",
];

const WIDTHS: [Constraint; 15] = [
    Constraint::Length(2),
    Constraint::Length(4),
    Constraint::Length(4),
    Constraint::Length(8),
    Constraint::Length(10),
    Constraint::Length(8),
    Constraint::Length(7),
    Constraint::Length(8),
    Constraint::Length(6),
    Constraint::Length(5),
    Constraint::Length(7),
    Constraint::Length(7),
    Constraint::Length(6),
    Constraint::Length(6),
    Constraint::Min(8),
];

/// The height of a snapshot of `model` when `--height` is not given: header, the whole table,
/// the charts, the footer.
pub fn snapshot_height(model: &Model) -> u16 {
    1 + table_lines(model) + SNAPSHOT_CHART_LINES + 1
}

fn table_lines(model: &Model) -> u16 {
    if model.row_count() == 0 {
        5
    } else {
        model.row_count().min(1000) as u16 + 3
    }
}

/// Draws the whole view.
pub fn render(frame: &mut Frame, model: &Model, now_ns: u64) {
    let area = frame.area();
    let body = area.height.saturating_sub(2);
    let table_h = table_lines(model).min((body * 3 / 5).max(5)).min(body);
    let [header, table, charts, footer] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(table_h),
        Constraint::Min(0),
        Constraint::Length(1),
    ])
    .areas(area);
    render_header(frame, header, model, now_ns);
    if model.row_count() == 0 {
        render_empty(frame, table, model);
    } else {
        render_table(frame, table, model, now_ns);
    }
    render_charts(frame, charts, model);
    render_footer(frame, footer, model);
}

fn render_header(frame: &mut Frame, area: Rect, model: &Model, now_ns: u64) {
    let w = model.watch();
    let filters: Vec<&str> = w.filters.iter().map(|k| k.as_str()).collect();
    let problems = model.problem_rows(now_ns);
    let problem_style = if problems > 0 {
        Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
    } else {
        Style::new()
    };
    let line = Line::from(vec![
        Span::styled("wec-top", Style::new().add_modifier(Modifier::BOLD)),
        Span::raw(format!(
            " | prefix {} | watching WECs {} {} | {} WECs, {} estimators, ",
            w.prefix,
            w.wecs,
            filters.join(","),
            model.wec_ids().len(),
            model.row_count(),
        )),
        Span::styled(format!("{problems} with problems"), problem_style),
        Span::raw(format!(" | refresh {} ms", w.refresh_ms)),
    ]);
    frame.render_widget(Paragraph::new(line), area);
}

fn render_empty(frame: &mut Frame, area: Rect, model: &Model) {
    let w = model.watch();
    let filters: Vec<&str> = w.filters.iter().map(|k| k.as_str()).collect();
    let text = format!(
        "No estimator heartbeat yet in deployment `{}` (WECs {}, filters {}; {} status topics \
         found). Waiting: start wec-estimator, or check --prefix.",
        w.prefix,
        w.wecs,
        filters.join(","),
        model.discovered
    );
    let p = Paragraph::new(text)
        .wrap(Wrap { trim: true })
        .block(Block::new().borders(Borders::ALL).title(" estimators "));
    frame.render_widget(p, area);
}

fn render_table(frame: &mut Frame, area: Rect, model: &Model, now_ns: u64) {
    let selected = model.selected();
    let mut state = TableState::default();
    let mut rows = Vec::with_capacity(model.row_count());
    for (i, (&(id, kind), row)) in model.rows().enumerate() {
        let s = &row.status;
        let problems = row.problems(now_ns);
        let is_selected = selected == Some(id);
        if is_selected && state.selected().is_none() {
            state.select(Some(i));
        }
        let marker = format!(
            "{}{}",
            if is_selected { SELECTED_MARKER } else { ' ' },
            if problems.is_empty() {
                ' '
            } else {
                PROBLEM_MARKER
            }
        );
        let mut notes: Vec<String> = problems.iter().map(ToString::to_string).collect();
        if row.converging() {
            notes.push("converging".into());
        }
        let us = |ns: u64| format!("{:.1}", ns as f64 * 1e-3);
        let cells = [
            marker,
            id.to_string(),
            kind.as_str().to_string(),
            format!("{:.1}", s.input_rate_hz),
            s.received.to_string(),
            s.rejected.to_string(),
            s.gated.to_string(),
            s.gap_filled.to_string(),
            s.resets.to_string(),
            if s.flags & wec_messages::STATUS_STALE_INPUT != 0 {
                "yes".into()
            } else {
                "-".into()
            },
            us(s.proc_p50_ns),
            us(s.proc_p99_ns),
            format_age(row.heartbeat_age_ns(now_ns)),
            row.sample_age_ns(now_ns)
                .map_or_else(|| "never".into(), format_age),
            notes.join(" "),
        ];
        let mut style = Style::new();
        if !problems.is_empty() {
            style = style.fg(Color::Red).add_modifier(Modifier::BOLD);
        }
        if is_selected {
            style = style.add_modifier(Modifier::REVERSED);
        }
        rows.push(TableRow::new(cells.map(Cell::from)).style(style));
    }
    let table = Table::new(rows, WIDTHS)
        .header(
            TableRow::new(HEADER.map(Cell::from)).style(Style::new().add_modifier(Modifier::BOLD)),
        )
        .block(Block::new().borders(Borders::ALL).title(" estimators "));
    frame.render_stateful_widget(table, area, &mut state);
}

fn source_color(source: Source) -> Color {
    match source {
        Source::Filter(FilterKind::Ekf) => Color::Cyan,
        Source::Filter(FilterKind::Kf) => Color::Yellow,
        Source::Truth => Color::Gray,
    }
}

fn render_charts(frame: &mut Frame, area: Rect, model: &Model) {
    if area.height < 3 {
        return;
    }
    let Some(id) = model.selected() else {
        return;
    };
    let window_s = model.watch().window_ns as f64 * 1e-9;
    let truth = if model.truth_available {
        "with truth"
    } else {
        "no truth topic"
    };
    let series = model.series(id).filter(|s| s.last_t_ns().is_some());
    let Some(series) = series else {
        let filters: Vec<&str> = model.filters_of(id).iter().map(|k| k.as_str()).collect();
        let p = Paragraph::new(format!(
            "waiting for the estimates of WEC {id} ({}; {truth})",
            filters.join(", ")
        ))
        .block(
            Block::new()
                .borders(Borders::ALL)
                .title(format!(" WEC {id}: f_ex and v, last {window_s:.0} s ")),
        );
        frame.render_widget(p, area);
        return;
    };
    let [top, bottom] =
        Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(area);
    let title_fex = format!(" WEC {id}: f_ex [kN], last {window_s:.0} s ({truth}) ");
    let title_v = format!(" WEC {id}: v [m/s], last {window_s:.0} s ");
    render_chart(frame, top, model, series, true, title_fex);
    render_chart(frame, bottom, model, series, false, title_v);
}

fn render_chart(
    frame: &mut Frame,
    area: Rect,
    model: &Model,
    series: &WecSeries,
    f_ex: bool,
    title: String,
) {
    let to = series.last_t_ns().unwrap_or(0);
    // the window ends at the latest sample; until it is full it starts at the first
    let from = to
        .saturating_sub(model.watch().window_ns)
        .max(series.first_t_ns().unwrap_or(0));
    // braille: two dots per column; the y axis labels take about 10 columns
    let columns = usize::from(area.width.saturating_sub(12)).max(1) * 2;
    let (map, scale) = if f_ex {
        (&series.f_ex, 1e-3)
    } else {
        (&series.v, 1.0)
    };
    let data: Vec<(Source, Vec<(f64, f64)>)> = map
        .iter()
        .map(|(&src, s)| {
            let mut pts = s.decimated(from, to, columns);
            for p in &mut pts {
                p.1 *= scale;
            }
            (src, pts)
        })
        .collect();
    let (mut lo, mut hi) = data
        .iter()
        .flat_map(|(_, p)| p.iter().map(|&(_, y)| y))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    let (lo, hi) = (lo - pad, hi + pad);
    let (x0, x1) = (from as f64 * 1e-9, to as f64 * 1e-9);
    let datasets = data
        .iter()
        .map(|(src, pts)| {
            Dataset::default()
                .name(src.label())
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(source_color(*src)))
                .data(pts)
        })
        .collect();
    let fmt_y = |y: f64| {
        if f_ex {
            format!("{y:.1}")
        } else {
            format!("{y:.3}")
        }
    };
    let chart = Chart::new(datasets)
        .block(Block::new().borders(Borders::ALL).title(title))
        .legend_position(Some(LegendPosition::TopLeft))
        .hidden_legend_constraints((Constraint::Ratio(1, 4), Constraint::Ratio(1, 1)))
        .x_axis(Axis::default().bounds([x0, x1.max(x0 + 1e-3)]).labels([
            format!("t={x0:.1}s"),
            format!("{:.1}", (x0 + x1) / 2.0),
            format!("{x1:.1}s"),
        ]))
        .y_axis(Axis::default().bounds([lo, hi]).labels([
            fmt_y(lo),
            fmt_y((lo + hi) / 2.0),
            fmt_y(hi),
        ]));
    frame.render_widget(chart, area);
}

fn render_footer(frame: &mut Frame, area: Rect, model: &Model) {
    let mut spans = vec![Span::styled(
        "Up/Down j/k: select WEC  Home/End: first/last  q Esc Ctrl-C: quit",
        Style::new().fg(Color::DarkGray),
    )];
    if let Some(n) = &model.notice {
        spans.push(Span::raw("  "));
        spans.push(Span::styled(n.clone(), Style::new().fg(Color::Yellow)));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), area);
}

/// The text of a buffer, one line per row, trailing spaces removed.
pub fn buffer_text(buffer: &Buffer) -> String {
    let area = buffer.area;
    let mut out = String::new();
    for y in area.top()..area.bottom() {
        let mut line = String::new();
        for x in area.left()..area.right() {
            line.push_str(buffer[(x, y)].symbol());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

/// Renders `model` into a `width` x `height` buffer (`height` default: [`snapshot_height`])
/// and returns it as text.
pub fn render_text(model: &Model, now_ns: u64, width: u16, height: Option<u16>) -> String {
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    let height = height.unwrap_or_else(|| snapshot_height(model));
    let mut terminal = Terminal::new(TestBackend::new(width, height)).expect("test backend");
    terminal
        .draw(|f| render(f, model, now_ns))
        .expect("drawing into memory");
    buffer_text(terminal.backend().buffer())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::WecSet;
    use crate::model::Watch;
    use wec_messages::{Estimate, EstimatorStatus, PlantTruth, STATUS_STALE_INPUT};

    const S: u64 = 1_000_000_000;

    fn model() -> Model {
        Model::new(Watch {
            prefix: "wec_test_".into(),
            wecs: WecSet::Count(16),
            filters: FilterKind::ALL.to_vec(),
            window_ns: 20 * S,
            refresh_ms: 250,
        })
    }

    fn status(id: u32, kind: FilterKind, received: u64) -> EstimatorStatus {
        EstimatorStatus {
            send_time_ns: 100 * S,
            uptime_ns: 50 * S,
            received,
            used: received,
            input_rate_hz: 1000.0,
            proc_p50_ns: 2_500,
            proc_p99_ns: 9_000,
            last_sample_age_ns: 1_000_000,
            wec_id: id,
            filter_kind: kind.as_u32(),
            wait_mode: 1,
            ..Default::default()
        }
    }

    fn line_of<'a>(text: &'a str, start: &str) -> &'a str {
        text.lines()
            .find(|l| {
                l.trim_start_matches(['│', ' ', '>', '!'])
                    .starts_with(start)
            })
            .unwrap_or_else(|| panic!("no line starting with {start:?} in\n{text}"))
    }

    /// The row of WEC `id` and filter `kind`: the line whose first two columns are them.
    fn row_of<'a>(text: &'a str, id: u32, kind: &str) -> &'a str {
        text.lines()
            .find(|l| {
                let cols: Vec<&str> = l
                    .trim_start_matches('│')
                    .trim_start_matches(['>', '!', ' '])
                    .split_whitespace()
                    .collect();
                cols.len() > 2 && cols[0] == id.to_string() && cols[1] == kind
            })
            .unwrap_or_else(|| panic!("no row for WEC {id} {kind} in\n{text}"))
    }

    #[test]
    fn empty_deployment() {
        let m = model();
        let text = render_text(&m, 100 * S, 120, Some(20));
        assert!(text.contains("No estimator heartbeat yet"), "{text}");
        assert!(text.contains("wec_test_"), "{text}");
        assert!(text.contains("0 WECs, 0 estimators"), "{text}");
        assert!(!text.contains("WEC 0:"), "no chart: {text}");
    }

    #[test]
    fn rows_markers_and_chart() {
        let mut m = model();
        m.on_status(status(0, FilterKind::Ekf, 5000));
        m.on_status(status(0, FilterKind::Kf, 5000));
        let mut stale = status(1, FilterKind::Ekf, 777);
        stale.flags = STATUS_STALE_INPUT;
        m.on_status(stale);
        m.on_status(status(2, FilterKind::Ekf, 4242));
        for i in 0..5000u64 {
            let t = i * 1_000_000;
            let x = i as f64 * 1e-3;
            for kind in FilterKind::ALL {
                m.on_estimate(&Estimate {
                    sample_time_ns: t,
                    f_ex_n: 1e5 * x.sin(),
                    v_mps: 0.5 * x.cos(),
                    wec_id: 0,
                    filter_kind: kind.as_u32(),
                    ..Default::default()
                });
            }
            m.on_truth(&PlantTruth {
                sample_time_ns: t,
                f_ex_n: 1.1e5 * x.sin(),
                v_mps: 0.5 * x.cos(),
                wec_id: 0,
                ..Default::default()
            });
        }
        m.truth_available = true;
        let text = render_text(&m, 100 * S + S / 2, 130, None);
        // rows present, with their counters
        assert!(row_of(&text, 0, "ekf").contains("5000"), "{text}");
        assert!(row_of(&text, 0, "kf").contains("5000"), "{text}");
        assert!(row_of(&text, 2, "ekf").contains("4242"), "{text}");
        // the stale WEC is marked, the others are not
        let stale_row = row_of(&text, 1, "ekf");
        assert!(
            stale_row.contains(" !") && stale_row.contains("stale"),
            "{text}"
        );
        assert!(!row_of(&text, 2, "ekf").contains('!'), "{text}");
        // WEC 0 is selected (first seen): marked, and its chart is drawn
        assert!(row_of(&text, 0, "ekf").contains('>'), "{text}");
        assert!(text.contains("WEC 0: f_ex [kN]"), "{text}");
        assert!(text.contains("WEC 0: v [m/s]"), "{text}");
        assert!(text.contains("with truth"), "{text}");
        assert!(text.contains("truth"), "{text}");
        assert!(
            text.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)),
            "braille plot"
        );
        assert!(line_of(&text, "wec-top").contains("3 WECs, 4 estimators, 1 with problems"));

        // select WEC 2: it has no estimates yet
        m.move_selection(2);
        assert_eq!(m.selected(), Some(2));
        let text = render_text(&m, 100 * S + S / 2, 130, None);
        assert!(row_of(&text, 2, "ekf").contains('>'), "{text}");
        assert!(!row_of(&text, 0, "ekf").contains('>'), "{text}");
        assert!(
            text.contains("waiting for the estimates of WEC 2"),
            "{text}"
        );
    }

    #[test]
    fn silent_estimator_is_marked() {
        let mut m = model();
        m.on_status(status(4, FilterKind::Kf, 10));
        let text = render_text(&m, 105 * S, 120, Some(30));
        let row = row_of(&text, 4, "kf");
        assert!(row.contains("!") && row.contains("no-hb 5.0s"), "{text}");
        // a tiny terminal does not panic
        let _ = render_text(&m, 105 * S, 60, Some(10));
    }
}
