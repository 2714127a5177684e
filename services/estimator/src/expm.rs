//! The matrix exponential of a small static matrix, by scaling and squaring of a Taylor series
//! (Moler and Van Loan, "Nineteen dubious ways...", method 3 with squaring): A is scaled by 2^-s
//! until its 1-norm is at most 1/2, the series of exp(A / 2^s) is summed to 20 terms (the
//! remainder is below 1e-25 relative), and the result is squared s times.

use nalgebra::SMatrix;

/// Largest 1-norm of the scaled matrix.
const SCALED_NORM_MAX: f64 = 0.5;
/// Taylor terms summed: 0.5^21 / 21! < 1e-25.
const TAYLOR_TERMS: u32 = 20;

/// The 1-norm (largest absolute column sum).
pub fn one_norm<const N: usize>(a: &SMatrix<f64, N, N>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// exp(A). A matrix with a non-finite entry gives a matrix of NaN.
pub fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let norm = one_norm(a);
    if !norm.is_finite() {
        return SMatrix::from_element(f64::NAN);
    }
    let squarings = if norm > SCALED_NORM_MAX {
        // 2^-s norm <= 1/2; s is small for any matrix a filter meets (Ts ||A|| < 1).
        (norm / SCALED_NORM_MAX).log2().ceil().clamp(0.0, 1023.0) as i32
    } else {
        0
    };
    let scaled = a * 2f64.powi(-squarings);
    let mut term = SMatrix::<f64, N, N>::identity();
    let mut sum = term;
    for k in 1..=TAYLOR_TERMS {
        term = term * scaled / f64::from(k);
        sum += term;
    }
    for _ in 0..squarings {
        sum = sum * sum;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix3};

    #[test]
    fn rotation_generator_gives_rotation() {
        // exp([[0, -t], [t, 0]]) = [[cos t, -sin t], [sin t, cos t]], also with squarings.
        for t in [0.0, 1e-3, 0.3, 2.0, 40.0] {
            let e = expm(&Matrix2::new(0.0, -t, t, 0.0));
            let want = Matrix2::new(t.cos(), -t.sin(), t.sin(), t.cos());
            assert!(
                (e - want).abs().max() < 1e-12 * (1.0 + t),
                "t={t}: {e} vs {want}"
            );
        }
    }

    #[test]
    fn nilpotent_and_diagonal() {
        // A strictly upper-triangular matrix: the series terminates.
        let a = Matrix3::new(0.0, 2.0, 3.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0);
        let want = Matrix3::identity() + a + a * a / 2.0;
        assert!((expm(&a) - want).abs().max() < 1e-13);
        let d = Matrix3::from_diagonal(&nalgebra::Vector3::new(-5.0, 0.1, 3.0));
        let e = expm(&d);
        for (i, x) in [-5.0f64, 0.1, 3.0].iter().enumerate() {
            assert!((e[(i, i)] - x.exp()).abs() < 1e-13 * x.exp());
        }
    }

    #[test]
    fn non_finite_input_gives_nan() {
        let a = Matrix2::new(0.0, f64::INFINITY, 0.0, 0.0);
        assert!(expm(&a).iter().all(|x| x.is_nan()));
    }
}
