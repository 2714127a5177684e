//! Scores of an estimate against the plant's truth (docs/model.md section 6), both in percent.
//!
//! The caller chooses the scored span (docs/model.md section 6 scores after an initial transient, e.g. the
//! first 30 s) by slicing the records.

/// Normalised mean square error as MATLAB's `goodnessOfFit(.., 'NMSE')` reports it, in percent
/// (100 is a perfect fit):
/// `100 (1 - sum((x - x_hat)^2) / sum((x - mean(x))^2))`.
///
/// Not finite when the truth is constant or the records are empty.
///
/// # Panics
/// If the records differ in length.
pub fn nmse(truth: &[f64], estimate: &[f64]) -> f64 {
    assert_eq!(
        truth.len(),
        estimate.len(),
        "nmse: the truth and the estimate must have the same length"
    );
    let mean = truth.iter().sum::<f64>() / truth.len() as f64;
    let (err, var) = truth
        .iter()
        .zip(estimate)
        .fold((0.0, 0.0), |(e, v), (&x, &xh)| {
            (e + (x - xh) * (x - xh), v + (x - mean) * (x - mean))
        });
    100.0 * (1.0 - err / var)
}

/// Incident energy drop in percent, `100 (E - E_hat) / E` with `E = Ts sum(f_ex v)` from the
/// truth and `E_hat = Ts sum(f_ex_hat v_hat)` from the estimates (paper eq. 27). Positive when
/// the estimates under-state the incident energy.
///
/// # Panics
/// If the records differ in length.
pub fn ied(f_ex: &[f64], v: &[f64], f_ex_hat: &[f64], v_hat: &[f64], ts_s: f64) -> f64 {
    let n = f_ex.len();
    assert!(
        v.len() == n && f_ex_hat.len() == n && v_hat.len() == n,
        "ied: the four records must have the same length"
    );
    let e = incident_energy_j(f_ex, v, ts_s);
    let e_hat = incident_energy_j(f_ex_hat, v_hat, ts_s);
    100.0 * (e - e_hat) / e
}

/// How much the IED moves per millisecond of lag of `f_ex_hat`, in points of IED per ms: the
/// IED with each `f_ex_hat` one sample later (`f_ex_hat[k-1] v_hat[k]`) minus the IED as
/// scored, both over samples 1.., divided by Ts in ms. Positive: a lag raises the IED.
///
/// For one wave component with v leading f_ex by psi it is about 100 tan(psi) w / 1000 per
/// ms. A floater driven well below its heave resonance (this one's is about 2 rad/s) has psi
/// near 90 degrees, so the IED there hangs on the estimate's phase to a fraction of a
/// milliradian (docs/model.md section 6.1).
///
/// # Panics
/// If the records differ in length.
pub fn ied_per_ms_lag(f_ex: &[f64], v: &[f64], f_ex_hat: &[f64], v_hat: &[f64], ts_s: f64) -> f64 {
    let n = f_ex.len();
    assert!(
        v.len() == n && f_ex_hat.len() == n && v_hat.len() == n,
        "ied_per_ms_lag: the four records must have the same length"
    );
    if n < 2 {
        return f64::NAN;
    }
    let e = incident_energy_j(&f_ex[1..], &v[1..], ts_s);
    let e_hat = incident_energy_j(&f_ex_hat[1..], &v_hat[1..], ts_s);
    let e_lagged = incident_energy_j(&f_ex_hat[..n - 1], &v_hat[1..], ts_s);
    100.0 * (e_hat - e_lagged) / e / (ts_s * 1e3)
}

/// `Ts sum(f_ex v)`, J.
pub fn incident_energy_j(f_ex: &[f64], v: &[f64], ts_s: f64) -> f64 {
    ts_s * f_ex.iter().zip(v).map(|(f, v)| f * v).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nmse_perfect_mean_and_known_value() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(nmse(&x, &x), 100.0);
        // The mean as an estimate scores 0.
        assert!(nmse(&x, &[2.5; 4]).abs() < 1e-12);
        // sum((x - mean)^2) = 5; errors [0.5, 0, 0, -0.5] -> 100 (1 - 0.5 / 5) = 90.
        assert!((nmse(&x, &[0.5, 2.0, 3.0, 4.5]) - 90.0).abs() < 1e-12);
        // Worse than the mean: negative.
        assert!(nmse(&x, &[4.0, 3.0, 2.0, 1.0]) < 0.0);
    }

    #[test]
    fn ied_per_ms_lag_of_one_component() {
        // f = cos(w t), v leading it by psi: lagging f by Ts moves the IED by
        // 100 (cos psi - cos(psi + w Ts)) / cos psi, about 100 tan(psi) w Ts.
        // a whole number of periods, so the records' sums of cos(2 w t + ...) vanish
        let (w, psi, ts) = (2.0 * std::f64::consts::PI / 10.0, 1.4_f64, 1e-3);
        let n = 200_000; // 200 s, 20 periods
        let t = |k: usize| k as f64 * ts;
        let f: Vec<f64> = (0..n).map(|k| 1e5 * (w * t(k)).cos()).collect();
        let v: Vec<f64> = (0..n).map(|k| 0.7 * (w * t(k) + psi).cos()).collect();
        let s = ied_per_ms_lag(&f, &v, &f, &v, ts);
        let want = 100.0 * (psi.cos() - (psi + w * ts).cos()) / psi.cos();
        assert!((s - want).abs() < 0.01 * want, "{s} against {want}");
        assert!((want - 100.0 * psi.tan() * w * ts).abs() < 0.01 * want);
        // the estimate leading instead: the same slope, as the lag is measured from it
        let early: Vec<f64> = (0..n).map(|k| 1e5 * (w * (t(k) + 0.01)).cos()).collect();
        let s2 = ied_per_ms_lag(&f, &v, &early, &v, ts);
        assert!((s2 - s).abs() < 0.05 * s, "{s2} against {s}");
        assert!(ied_per_ms_lag(&f[..1], &v[..1], &f[..1], &v[..1], ts).is_nan());
    }

    #[test]
    fn nmse_of_a_scaled_sine() {
        // x_hat = 0.9 x: 1 - 0.01 sum x^2 / sum x^2 = 99 % for a zero-mean x.
        let x: Vec<f64> = (0..1000).map(|k| (k as f64 * 0.0628318).sin()).collect();
        let xh: Vec<f64> = x.iter().map(|v| 0.9 * v).collect();
        let m = x.iter().sum::<f64>() / 1000.0;
        let want = 100.0
            * (1.0
                - 0.01 * x.iter().map(|v| v * v).sum::<f64>()
                    / x.iter().map(|v| (v - m) * (v - m)).sum::<f64>());
        assert!((nmse(&x, &xh) - want).abs() < 1e-9);
        assert!((want - 99.0).abs() < 0.01);
    }

    #[test]
    #[should_panic(expected = "same length")]
    fn nmse_rejects_different_lengths() {
        nmse(&[1.0, 2.0], &[1.0]);
    }

    #[test]
    fn ied_zero_for_exact_and_signed_for_bias() {
        let f = [1000.0, -500.0, 2000.0];
        let v = [0.5, -0.2, 1.0];
        assert_eq!(ied(&f, &v, &f, &v, 0.001), 0.0);
        // E = 0.001 (500 + 100 + 2000) = 2.6 J.
        assert!((incident_energy_j(&f, &v, 0.001) - 2.6).abs() < 1e-12);
        // Half the force: half the energy, 50 % drop.
        let half: Vec<f64> = f.iter().map(|x| 0.5 * x).collect();
        assert!((ied(&f, &v, &half, &v, 0.001) - 50.0).abs() < 1e-12);
        // Over-stated energy: negative drop.
        let more: Vec<f64> = v.iter().map(|x| 1.2 * x).collect();
        assert!((ied(&f, &v, &f, &more, 0.001) + 20.0).abs() < 1e-9);
    }

    #[test]
    fn ied_does_not_depend_on_ts() {
        let f = [3.0, 1.0, -2.0];
        let v = [1.0, 2.0, 0.5];
        let fh = [2.5, 1.5, -2.0];
        assert!((ied(&f, &v, &fh, &v, 0.001) - ied(&f, &v, &fh, &v, 0.01)).abs() < 1e-9);
    }
}
