//! The demo's own view of the run: it subscribes to the truth and to each filter's estimates,
//! pairs them by sequence number, and scores them with the project's metrics (NMSE and IED of
//! docs/model.md section 6) after the transient.

use wec_messages::{Estimate, PlantTruth};

/// The truth and one filter's estimates, aligned by sequence number.
#[derive(Debug, Default, Clone)]
pub struct Track {
    /// (seq, f_ex, v) of the truth.
    truth: Vec<(u64, f64, f64)>,
    /// seq -> (f_ex_hat, v_hat), stored densely from the first seq.
    est: Vec<Option<(f64, f64)>>,
    first_seq: Option<u64>,
    /// Last estimate received.
    pub last: Option<Estimate>,
}

impl Track {
    /// Adds an estimate.
    pub fn push_estimate(&mut self, e: &Estimate) {
        let first = *self.first_seq.get_or_insert(e.seq);
        if e.seq < first {
            return;
        }
        let i = (e.seq - first) as usize;
        if self.est.len() <= i {
            self.est.resize(i + 1, None);
        }
        self.est[i] = Some((e.f_ex_n, e.v_mps));
        self.last = Some(*e);
    }

    /// Adds a truth sample.
    pub fn push_truth(&mut self, t: &PlantTruth) {
        self.truth.push((t.seq, t.f_ex_n, t.v_mps));
    }

    fn estimate_at(&self, seq: u64) -> Option<(f64, f64)> {
        let first = self.first_seq?;
        if seq < first {
            return None;
        }
        self.est.get((seq - first) as usize).copied().flatten()
    }

    /// (NMSE f_ex, NMSE v, IED, samples scored) over the samples with seq >= `from_seq` that
    /// have both a truth and an estimate.
    pub fn score(&self, from_seq: u64, ts_s: f64) -> Option<(f64, f64, f64, usize)> {
        let (mut f, mut v, mut fh, mut vh) = (vec![], vec![], vec![], vec![]);
        for &(seq, tf, tv) in self.truth.iter().filter(|t| t.0 >= from_seq) {
            if let Some((ef, ev)) = self.estimate_at(seq) {
                f.push(tf);
                v.push(tv);
                fh.push(ef);
                vh.push(ev);
            }
        }
        if f.len() < 100 {
            return None;
        }
        let m = wec_filters::metrics::nmse(&f, &fh);
        let n = wec_filters::metrics::nmse(&v, &vh);
        let i = wec_filters::metrics::ied(&f, &v, &fh, &vh, ts_s);
        Some((m, n, i, f.len()))
    }

    /// Estimates received.
    pub fn estimates(&self) -> usize {
        self.est.iter().filter(|e| e.is_some()).count()
    }
}

impl Track {
    /// Truth samples received.
    pub fn truth_len(&self) -> usize {
        self.truth.len()
    }
}
