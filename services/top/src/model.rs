//! What the view shows, without IPC and without rendering: the last heartbeats per WEC and
//! filter, the problems they reveal, the selection, and bounded time series of the selected
//! WEC's estimates and truth. Fed by [`crate::ipc`] (or by a test), drawn by [`crate::view`].

use std::collections::{BTreeMap, VecDeque};
use std::fmt;

use wec_messages::{
    Estimate, EstimatorStatus, FilterKind, PlantTruth, STATUS_CONVERGING, STATUS_RT_DEGRADED,
    STATUS_SHUTTING_DOWN, STATUS_STALE_INPUT,
};

use crate::args::WecSet;

/// A heartbeat older than this marks the row (the estimator sends one per second).
pub const HEARTBEAT_TIMEOUT_NS: u64 = 3_000_000_000;

/// Points kept per series: the chart window at about 2000 points, far more than a terminal
/// is wide (each series is decimated again to the chart's width when drawn).
pub const SERIES_POINTS: usize = 2048;

/// What to watch and how to show it.
#[derive(Debug, Clone)]
pub struct Watch {
    /// The deployment prefix (shown in the header).
    pub prefix: String,
    /// The WEC ids admitted.
    pub wecs: WecSet,
    /// The filters admitted.
    pub filters: Vec<FilterKind>,
    /// The chart's time window in ns.
    pub window_ns: u64,
    /// The refresh period in ms (shown in the header).
    pub refresh_ms: u64,
}

impl Watch {
    /// Whether a topic of WEC `id` and filter `kind` is watched.
    pub fn admits(&self, id: u32, kind: FilterKind) -> bool {
        self.wecs.contains(id) && self.filters.contains(&kind)
    }
}

/// One WEC and filter: its last heartbeat and the one before.
#[derive(Debug, Clone)]
pub struct Row {
    /// The last heartbeat.
    pub status: EstimatorStatus,
    /// The heartbeat before it, if any.
    pub prev: Option<EstimatorStatus>,
    /// Heartbeats received.
    pub heartbeats: u64,
}

/// Something wrong with an estimator, as shown in a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Problem {
    /// The estimator reports stale input (no sensor sample for 10 periods).
    StaleInput,
    /// No heartbeat for longer than [`HEARTBEAT_TIMEOUT_NS`]; the age in ns.
    NoHeartbeat(u64),
    /// Filter resets since the previous heartbeat.
    Resets(u64),
    /// Samples rejected since the previous heartbeat.
    Rejected(u64),
    /// The estimator's real-time setup could not be applied.
    RtDegraded,
    /// The estimator sent its last heartbeat.
    ShuttingDown,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::StaleInput => f.write_str("stale"),
            Problem::NoHeartbeat(age) => write!(f, "no-hb {}", format_age(*age)),
            Problem::Resets(n) => write!(f, "resets+{n}"),
            Problem::Rejected(n) => write!(f, "rej+{n}"),
            Problem::RtDegraded => f.write_str("rt-degraded"),
            Problem::ShuttingDown => f.write_str("stopped"),
        }
    }
}

impl Row {
    /// The problems of this row at monotonic time `now_ns`.
    pub fn problems(&self, now_ns: u64) -> Vec<Problem> {
        let s = &self.status;
        let mut out = Vec::new();
        if s.flags & STATUS_SHUTTING_DOWN != 0 {
            out.push(Problem::ShuttingDown);
        }
        if s.flags & STATUS_STALE_INPUT != 0 {
            out.push(Problem::StaleInput);
        }
        let age = self.heartbeat_age_ns(now_ns);
        if age > HEARTBEAT_TIMEOUT_NS && s.flags & STATUS_SHUTTING_DOWN == 0 {
            out.push(Problem::NoHeartbeat(age));
        }
        if let Some(p) = &self.prev {
            if s.resets > p.resets {
                out.push(Problem::Resets(s.resets - p.resets));
            }
            if s.rejected > p.rejected {
                out.push(Problem::Rejected(s.rejected - p.rejected));
            }
        }
        if s.flags & STATUS_RT_DEGRADED != 0 {
            out.push(Problem::RtDegraded);
        }
        out
    }

    /// Nanoseconds since the last heartbeat was sent (both times are `CLOCK_MONOTONIC`).
    pub fn heartbeat_age_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.status.send_time_ns)
    }

    /// Nanoseconds since the estimator received its last sample, `None` if it never did.
    pub fn sample_age_ns(&self, now_ns: u64) -> Option<u64> {
        match self.status.last_sample_age_ns {
            u64::MAX => None,
            age => Some(age.saturating_add(self.heartbeat_age_ns(now_ns))),
        }
    }

    /// Whether the estimator reports it is still converging (shown, not a problem).
    pub fn converging(&self) -> bool {
        self.status.flags & STATUS_CONVERGING != 0
    }
}

/// `1.2s`, `45s`, `3m`, `2h`.
pub fn format_age(ns: u64) -> String {
    let s = ns as f64 * 1e-9;
    if s < 10.0 {
        format!("{s:.1}s")
    } else if s < 120.0 {
        format!("{s:.0}s")
    } else if s < 7200.0 {
        format!("{:.0}m", s / 60.0)
    } else {
        format!("{:.0}h", s / 3600.0)
    }
}

/// A bounded, time-decimated series: (sample time in ns, value).
#[derive(Debug, Clone)]
pub struct Series {
    points: VecDeque<(u64, f64)>,
    window_ns: u64,
    min_dt_ns: u64,
}

impl Series {
    /// An empty series keeping `window_ns` of history at most [`SERIES_POINTS`] points.
    pub fn new(window_ns: u64) -> Self {
        Self {
            points: VecDeque::with_capacity(SERIES_POINTS + 1),
            window_ns,
            min_dt_ns: window_ns / SERIES_POINTS as u64,
        }
    }

    /// Adds a point; points closer than the decimation step to the last one are skipped, a
    /// time going backwards (a restarted publisher) starts the series again.
    pub fn push(&mut self, t_ns: u64, value: f64) {
        if !value.is_finite() {
            return;
        }
        if let Some(&(last, _)) = self.points.back() {
            if t_ns < last {
                self.points.clear();
            } else if t_ns - last < self.min_dt_ns.max(1) {
                return;
            }
        }
        self.points.push_back((t_ns, value));
        let oldest = t_ns.saturating_sub(self.window_ns);
        while self.points.len() > SERIES_POINTS
            || self.points.front().is_some_and(|&(t, _)| t < oldest)
        {
            self.points.pop_front();
        }
    }

    /// The points, oldest first.
    pub fn points(&self) -> impl ExactSizeIterator<Item = (u64, f64)> + '_ {
        self.points.iter().copied()
    }

    /// The time of the last point.
    pub fn last_t_ns(&self) -> Option<u64> {
        self.points.back().map(|&(t, _)| t)
    }

    /// The time of the first point.
    pub fn first_t_ns(&self) -> Option<u64> {
        self.points.front().map(|&(t, _)| t)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there is no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The points in `[from_ns, to_ns]`, in seconds, decimated to `columns` columns: each
    /// column keeps its first, minimum, maximum and last point (in time order), so peaks stay
    /// visible and the line stays continuous.
    pub fn decimated(&self, from_ns: u64, to_ns: u64, columns: usize) -> Vec<(f64, f64)> {
        let columns = columns.max(1) as u64;
        let span = to_ns.saturating_sub(from_ns).max(1);
        let mut out = Vec::new();
        let mut bucket: Option<u64> = None;
        let mut picks: [(u64, f64); 4] = [(0, 0.0); 4]; // first, min, max, last
        let flush = |picks: &mut [(u64, f64); 4], out: &mut Vec<(f64, f64)>| {
            picks.sort_by_key(|p| p.0);
            let mut last_t = None;
            for &(t, v) in picks.iter() {
                if last_t != Some(t) {
                    out.push((t as f64 * 1e-9, v));
                    last_t = Some(t);
                }
            }
        };
        for (t, v) in self.points() {
            if t < from_ns || t > to_ns {
                continue;
            }
            let b = ((t - from_ns) as u128 * columns as u128 / span as u128) as u64;
            if bucket != Some(b) {
                if bucket.is_some() {
                    flush(&mut picks, &mut out);
                }
                bucket = Some(b);
                picks = [(t, v); 4];
            } else {
                if v < picks[1].1 {
                    picks[1] = (t, v);
                }
                if v > picks[2].1 {
                    picks[2] = (t, v);
                }
                picks[3] = (t, v);
            }
        }
        if bucket.is_some() {
            flush(&mut picks, &mut out);
        }
        out
    }
}

/// Which line of a chart a series is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Source {
    /// The estimate of a filter.
    Filter(FilterKind),
    /// The plant's truth.
    Truth,
}

impl Source {
    /// The legend label.
    pub fn label(self) -> &'static str {
        match self {
            Source::Filter(k) => k.as_str(),
            Source::Truth => "truth",
        }
    }
}

/// The series of one WEC: f_ex and v, per source.
#[derive(Debug, Clone, Default)]
pub struct WecSeries {
    /// f_ex in N per source.
    pub f_ex: BTreeMap<Source, Series>,
    /// v in m/s per source.
    pub v: BTreeMap<Source, Series>,
}

impl WecSeries {
    fn push(&mut self, source: Source, window_ns: u64, t_ns: u64, f_ex: f64, v: f64) {
        self.f_ex
            .entry(source)
            .or_insert_with(|| Series::new(window_ns))
            .push(t_ns, f_ex);
        self.v
            .entry(source)
            .or_insert_with(|| Series::new(window_ns))
            .push(t_ns, v);
    }

    /// The earliest sample time of any series.
    pub fn first_t_ns(&self) -> Option<u64> {
        self.f_ex.values().filter_map(Series::first_t_ns).min()
    }

    /// The latest sample time of any series.
    pub fn last_t_ns(&self) -> Option<u64> {
        self.f_ex.values().filter_map(Series::last_t_ns).max()
    }
}

/// The whole state of the view.
#[derive(Debug, Clone)]
pub struct Model {
    watch: Watch,
    rows: BTreeMap<(u32, FilterKind), Row>,
    selected: Option<u32>,
    series: BTreeMap<u32, WecSeries>,
    /// Status topics found by discovery (shown while no heartbeat has arrived yet).
    pub discovered: usize,
    /// Whether the deployment has a truth topic for the selected WEC.
    pub truth_available: bool,
    /// A note for the footer (a discovery or subscription problem), if any.
    pub notice: Option<String>,
}

impl Model {
    /// An empty model.
    pub fn new(watch: Watch) -> Self {
        Self {
            watch,
            rows: BTreeMap::new(),
            selected: None,
            series: BTreeMap::new(),
            discovered: 0,
            truth_available: false,
            notice: None,
        }
    }

    /// What is watched.
    pub fn watch(&self) -> &Watch {
        &self.watch
    }

    /// Takes a heartbeat. Heartbeats of unwatched WECs or filters, or of unknown filter kinds,
    /// are ignored. The first WEC seen is selected.
    pub fn on_status(&mut self, status: EstimatorStatus) {
        let Some(kind) = status.filter_kind() else {
            return;
        };
        if !self.watch.admits(status.wec_id, kind) {
            return;
        }
        self.rows
            .entry((status.wec_id, kind))
            .and_modify(|row| {
                row.prev = Some(row.status);
                row.status = status;
                row.heartbeats += 1;
            })
            .or_insert(Row {
                status,
                prev: None,
                heartbeats: 1,
            });
        if self.selected.is_none() {
            self.selected = Some(status.wec_id);
        }
    }

    /// Takes an estimate (kept for its WEC's chart).
    pub fn on_estimate(&mut self, e: &Estimate) {
        let Some(kind) = e.filter_kind() else {
            return;
        };
        if !self.watch.admits(e.wec_id, kind) {
            return;
        }
        let window = self.watch.window_ns;
        self.series.entry(e.wec_id).or_default().push(
            Source::Filter(kind),
            window,
            e.sample_time_ns,
            e.f_ex_n,
            e.v_mps,
        );
    }

    /// Takes a truth sample (kept for its WEC's chart).
    pub fn on_truth(&mut self, t: &PlantTruth) {
        if !self.watch.wecs.contains(t.wec_id) {
            return;
        }
        let window = self.watch.window_ns;
        self.series.entry(t.wec_id).or_default().push(
            Source::Truth,
            window,
            t.sample_time_ns,
            t.f_ex_n,
            t.v_mps,
        );
    }

    /// The rows, by WEC id then filter.
    pub fn rows(&self) -> impl Iterator<Item = (&(u32, FilterKind), &Row)> {
        self.rows.iter()
    }

    /// Number of rows.
    pub fn row_count(&self) -> usize {
        self.rows.len()
    }

    /// The WEC ids that have a row, ascending.
    pub fn wec_ids(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self.rows.keys().map(|&(id, _)| id).collect();
        ids.dedup();
        ids
    }

    /// The selected WEC.
    pub fn selected(&self) -> Option<u32> {
        self.selected
    }

    /// Selects WEC `id` (if it has a row).
    pub fn select(&mut self, id: u32) {
        if self.rows.keys().any(|&(w, _)| w == id) {
            self.selected = Some(id);
        }
    }

    /// Moves the selection by `step` WECs (negative: up), clamped to the first and last.
    pub fn move_selection(&mut self, step: i64) {
        let ids = self.wec_ids();
        if ids.is_empty() {
            return;
        }
        let at = self
            .selected
            .and_then(|s| ids.iter().position(|&i| i == s))
            .unwrap_or(0) as i64;
        let to = (at + step).clamp(0, ids.len() as i64 - 1) as usize;
        self.selected = Some(ids[to]);
    }

    /// Selects the first (`false`) or last (`true`) WEC.
    pub fn select_end(&mut self, last: bool) {
        let ids = self.wec_ids();
        self.selected = if last { ids.last() } else { ids.first() }.copied();
    }

    /// The series of WEC `id`, if any estimate or truth arrived.
    pub fn series(&self, id: u32) -> Option<&WecSeries> {
        self.series.get(&id)
    }

    /// The filters with a row for WEC `id`.
    pub fn filters_of(&self, id: u32) -> Vec<FilterKind> {
        self.rows
            .keys()
            .filter(|&&(w, _)| w == id)
            .map(|&(_, k)| k)
            .collect()
    }

    /// Rows with at least one problem at `now_ns`.
    pub fn problem_rows(&self, now_ns: u64) -> usize {
        self.rows
            .values()
            .filter(|r| !r.problems(now_ns).is_empty())
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watch() -> Watch {
        Watch {
            prefix: "wec_".into(),
            wecs: WecSet::Count(16),
            filters: FilterKind::ALL.to_vec(),
            window_ns: 20_000_000_000,
            refresh_ms: 250,
        }
    }

    fn status(id: u32, kind: FilterKind, t_s: u64) -> EstimatorStatus {
        EstimatorStatus {
            send_time_ns: t_s * 1_000_000_000,
            wec_id: id,
            filter_kind: kind.as_u32(),
            received: t_s * 1000,
            last_sample_age_ns: 1_000_000,
            ..Default::default()
        }
    }

    #[test]
    fn problems_follow_the_heartbeats() {
        let mut m = Model::new(watch());
        m.on_status(status(3, FilterKind::Ekf, 10));
        let row = |m: &Model| m.rows().next().unwrap().1.clone();
        assert!(row(&m).problems(10_500_000_000).is_empty());
        assert_eq!(
            row(&m).problems(14_000_000_000),
            vec![Problem::NoHeartbeat(4_000_000_000)]
        );
        let mut s = status(3, FilterKind::Ekf, 11);
        s.resets = 2;
        s.rejected = 5;
        s.flags = STATUS_STALE_INPUT | STATUS_RT_DEGRADED;
        m.on_status(s);
        assert_eq!(
            row(&m).problems(11_000_000_000),
            vec![
                Problem::StaleInput,
                Problem::Resets(2),
                Problem::Rejected(5),
                Problem::RtDegraded
            ]
        );
        let mut s2 = s;
        s2.send_time_ns += 1_000_000_000;
        s2.flags = 0;
        m.on_status(s2);
        assert!(
            row(&m).problems(12_000_000_000).is_empty(),
            "counters flat again"
        );
        assert_eq!(row(&m).heartbeats, 3);
    }

    #[test]
    fn watch_and_selection() {
        let mut w = watch();
        w.filters = vec![FilterKind::Ekf];
        w.wecs = WecSet::Count(4);
        let mut m = Model::new(w);
        m.on_status(status(9, FilterKind::Ekf, 1));
        m.on_status(status(2, FilterKind::Kf, 1));
        assert_eq!(m.row_count(), 0);
        assert_eq!(m.selected(), None);
        for id in [2, 0, 3] {
            m.on_status(status(id, FilterKind::Ekf, 1));
        }
        assert_eq!(m.wec_ids(), vec![0, 2, 3]);
        assert_eq!(m.selected(), Some(2));
        m.move_selection(1);
        assert_eq!(m.selected(), Some(3));
        m.move_selection(1);
        assert_eq!(m.selected(), Some(3));
        m.move_selection(-5);
        assert_eq!(m.selected(), Some(0));
        m.select_end(true);
        assert_eq!(m.selected(), Some(3));
        m.select(1);
        assert_eq!(m.selected(), Some(3), "no row for WEC 1");
    }

    #[test]
    fn series_are_bounded_and_decimated() {
        let window = 10_000_000_000;
        let mut s = Series::new(window);
        // 60 s at 1 kHz
        for i in 0..60_000u64 {
            s.push(i * 1_000_000, (i as f64 * 1e-3).sin());
        }
        assert!(s.len() <= SERIES_POINTS, "{}", s.len());
        let (first, _) = s.points().next().unwrap();
        let last = s.last_t_ns().unwrap();
        assert!(
            last >= 59_990_000_000 && first >= last - window,
            "{first} {last}"
        );
        let d = s.decimated(50_000_000_000, 60_000_000_000, 100);
        assert!(d.len() <= 400 && d.len() >= 100, "{}", d.len());
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
        // a restarted publisher starts again
        s.push(5, 1.0);
        assert_eq!(s.len(), 1);
        s.push(6, f64::NAN);
        assert_eq!(s.len(), 1);
    }

    #[test]
    fn ages() {
        assert_eq!(format_age(1_234_000_000), "1.2s");
        assert_eq!(format_age(45_000_000_000), "45s");
        assert_eq!(format_age(600_000_000_000), "10m");
        let mut r = Row {
            status: status(0, FilterKind::Ekf, 10),
            prev: None,
            heartbeats: 1,
        };
        assert_eq!(r.sample_age_ns(10_500_000_000), Some(501_000_000));
        r.status.last_sample_age_ns = u64::MAX;
        assert_eq!(r.sample_age_ns(10_500_000_000), None);
    }
}
