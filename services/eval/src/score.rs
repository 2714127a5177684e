//! Scoring an estimate against the truth (docs/model.md section 6) after an initial transient, the same
//! way for the in-process evaluation and the batch tool: samples are collected from the first one
//! whose time is at least `transient_s` after the first sample's, then scored with
//! `wec_filters::metrics` (NMSE of f_ex, NMSE of v, IED, all in percent).

use serde::Serialize;
use wec_filters::metrics;

/// The three scores of one filter over one record, in percent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scores {
    /// NMSE of the excitation force f_ex (100 is perfect).
    pub nmse_fex: f64,
    /// NMSE of the heave velocity v (100 is perfect).
    pub nmse_v: f64,
    /// Incident energy drop (0 is perfect; positive when the estimate under-states the energy).
    pub ied: f64,
    /// Points of IED per millisecond of lag of the f_ex estimate
    /// (`wec_filters::metrics::ied_per_ms_lag`): how closely the IED hangs on timing.
    pub ied_per_ms_lag: f64,
    /// Samples scored.
    pub samples: usize,
}

/// Collects truth and estimate after the transient.
#[derive(Debug, Clone)]
pub struct Scorer {
    transient_s: f64,
    t0_s: Option<f64>,
    f_ex_n: Vec<f64>,
    v_mps: Vec<f64>,
    f_ex_hat_n: Vec<f64>,
    v_hat_mps: Vec<f64>,
}

impl Scorer {
    /// A scorer that skips the first `transient_s` seconds; `capacity` samples are reserved.
    pub fn new(transient_s: f64, capacity: usize) -> Self {
        Self {
            transient_s,
            t0_s: None,
            f_ex_n: Vec::with_capacity(capacity),
            v_mps: Vec::with_capacity(capacity),
            f_ex_hat_n: Vec::with_capacity(capacity),
            v_hat_mps: Vec::with_capacity(capacity),
        }
    }

    /// Adds one sample at `t_s`: the true f_ex and v, and their estimates.
    pub fn push(&mut self, t_s: f64, f_ex_n: f64, v_mps: f64, f_ex_hat_n: f64, v_hat_mps: f64) {
        let t0 = *self.t0_s.get_or_insert(t_s);
        if t_s - t0 >= self.transient_s {
            self.f_ex_n.push(f_ex_n);
            self.v_mps.push(v_mps);
            self.f_ex_hat_n.push(f_ex_hat_n);
            self.v_hat_mps.push(v_hat_mps);
        }
    }

    /// Samples collected so far (after the transient).
    pub fn len(&self) -> usize {
        self.f_ex_n.len()
    }

    /// Whether no sample was collected.
    pub fn is_empty(&self) -> bool {
        self.f_ex_n.is_empty()
    }

    /// The scores at sensor period `ts_s`; `None` with fewer than two samples after the
    /// transient.
    pub fn scores(&self, ts_s: f64) -> Option<Scores> {
        if self.len() < 2 {
            return None;
        }
        Some(Scores {
            nmse_fex: metrics::nmse(&self.f_ex_n, &self.f_ex_hat_n),
            nmse_v: metrics::nmse(&self.v_mps, &self.v_hat_mps),
            ied: metrics::ied(
                &self.f_ex_n,
                &self.v_mps,
                &self.f_ex_hat_n,
                &self.v_hat_mps,
                ts_s,
            ),
            ied_per_ms_lag: metrics::ied_per_ms_lag(
                &self.f_ex_n,
                &self.v_mps,
                &self.f_ex_hat_n,
                &self.v_hat_mps,
                ts_s,
            ),
            samples: self.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skips_the_transient_from_the_first_sample() {
        let mut s = Scorer::new(1.0, 0);
        for k in 0..300 {
            let t = 100.0 + k as f64 * 0.01; // a record that does not start at 0
            let x = (t * 2.0).sin();
            let bad = if t < 101.0 { 1e6 } else { 0.0 };
            s.push(t, 1000.0 * x, x, 1000.0 * x + bad, x);
        }
        assert_eq!(s.len(), 200);
        let sc = s.scores(0.01).unwrap();
        assert_eq!((sc.nmse_fex, sc.nmse_v, sc.ied), (100.0, 100.0, 0.0));
        assert!(Scorer::new(10.0, 0).scores(0.01).is_none());
    }
}
