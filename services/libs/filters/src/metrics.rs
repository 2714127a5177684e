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
