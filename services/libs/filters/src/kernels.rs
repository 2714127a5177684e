//! The few dense loops of the filter step, written so the compiler vectorises them: an axpy has
//! no dependency between its elements, and a dot product keeps four partial sums instead of one
//! chain of additions (floating-point addition is not reassociated for us).

use nalgebra::SMatrix;

/// The heave states [z, v, q_r (4)] that begin every model's state.
const HEAVE: usize = 6;

/// Whether this CPU runs the filter step's AVX2 copy (x86-64 with AVX2 and FMA; checked once,
/// then a cached load). Rust never fuses a multiply and an add on its own, so the wide copy
/// computes exactly what the baseline one does, four lanes at a time instead of two.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn wide_vectors() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// y += a x, element by element.
#[inline(always)]
pub(crate) fn axpy<const N: usize>(y: &mut [f64; N], a: f64, x: &[f64; N]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// The dot product of `a` and `b`, in four interleaved partial sums.
#[inline(always)]
pub(crate) fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    dot_slices(a, b)
}

/// [`dot`] of two slices (as long as the shorter).
#[inline(always)]
pub(crate) fn dot_slices(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..4 {
            acc[j] += x[j] * y[j];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Whether every entry of `a` is finite, without a branch per entry: x * 0 is NaN exactly when
/// x is infinite or NaN, and a NaN stays NaN through the sums (eight of them, so the loop
/// vectorises).
#[inline]
pub(crate) fn all_finite(a: &[f64]) -> bool {
    let mut acc = [0.0f64; 8];
    let chunks = a.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (s, &x) in acc.iter_mut().zip(c) {
            *s += x * 0.0;
        }
    }
    for (s, &x) in acc.iter_mut().zip(rest) {
        *s += x * 0.0;
    }
    acc.iter().sum::<f64>() == 0.0
}

/// Column `k` of a column-major N x N matrix.
#[inline(always)]
pub(crate) fn column<const N: usize>(m: &[f64], k: usize) -> &[f64; N] {
    m[k * N..k * N + N]
        .try_into()
        .expect("a column of N entries")
}

/// P <- F P F^T in place, for a symmetric P and F = [[F_hh, F_ho], [0, I]]: the heave states
/// first (6 of them), whose rows `f` gives, and then states that F leaves as they are (a random
/// walk's f_ex, or the harmonic models' pairs in their turning frame). With P = [[A, G],
/// [G^T, D]] and F_h = [F_hh, F_ho] the heave rows,
///
/// ```text
/// F P F^T = [[T_h F_h^T, T_o], [T_o^T, D]],   T = [T_h, T_o] = F_h P,
/// ```
///
/// 6 N (6 + |ho_rows|) products, `ho_rows` the heave rows where F_ho is not zero; D is not
/// touched.
#[inline(always)]
pub(crate) fn propagate_heave_rows<const N: usize>(
    p: &mut SMatrix<f64, N, N>,
    f: &SMatrix<f64, N, N>,
    ho_rows: &[usize],
) {
    const H: usize = HEAVE;
    // The heave rows of F: F_hh, and the rows of F_ho that are not zero (zero below H).
    let mut fhh = [[0.0; H]; H];
    for (r, row) in fhh.iter_mut().enumerate() {
        for (k, x) in row.iter_mut().enumerate() {
            *x = f[(r, k)];
        }
    }
    let mut fho = [[0.0; N]; H];
    let mut coupled = [false; H];
    for &r in ho_rows {
        coupled[r] = true;
        for k in H..N {
            fho[r][k] = f[(r, k)];
        }
    }
    // T = F_h P (6 x N): row r of T is the sum over k of F_rk times row k of P, which is
    // column k (P is symmetric and stored by columns), so every term is a contiguous axpy.
    let mut t = [[0.0; N]; H];
    {
        let pd = p.as_slice();
        for (r, tr) in t.iter_mut().enumerate() {
            for (k, &a) in fhh[r].iter().enumerate() {
                if a != 0.0 {
                    axpy(tr, a, column(pd, k));
                }
            }
            if coupled[r] {
                for (k, &a) in fho[r].iter().enumerate().skip(H) {
                    axpy(tr, a, column(pd, k));
                }
            }
        }
    }
    // Top-left: T F_h^T (the lower triangle, mirrored); then T_o into the heave rows and,
    // contiguously, the heave columns.
    for i in 0..H {
        let ti: &[f64; H] = t[i][..H].try_into().expect("H heave entries");
        for j in 0..=i {
            let mut v = dot(ti, &fhh[j]);
            if coupled[j] {
                v += dot(&t[i], &fho[j]);
            }
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
    let pd = p.as_mut_slice();
    for (r, tr) in t.iter().enumerate() {
        pd[r * N + H..r * N + N].copy_from_slice(&tr[H..]);
        for col in H..N {
            pd[r + col * N] = tr[col];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check<const N: usize>() {
        let a: [f64; N] = std::array::from_fn(|i| (i as f64 * 0.7).sin());
        let b: [f64; N] = std::array::from_fn(|i| (i as f64 * 1.3).cos());
        let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - want).abs() < 1e-12, "N = {N}");
        let mut y = b;
        axpy(&mut y, 2.5, &a);
        for i in 0..N {
            assert_eq!(y[i], b[i] + 2.5 * a[i]);
        }
    }

    #[test]
    fn all_finite_finds_any_nan_or_infinity() {
        for len in [0usize, 1, 7, 8, 9, 49, 484] {
            let mut a: Vec<f64> = (0..len).map(|i| (i as f64 - 3.0) * 1e300).collect();
            assert!(all_finite(&a), "{len}");
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for at in 0..len {
                    let keep = a[at];
                    a[at] = bad;
                    assert!(!all_finite(&a), "{len} {at} {bad}");
                    a[at] = keep;
                }
            }
        }
    }

    #[test]
    fn dot_and_axpy_equal_the_plain_loops() {
        check::<0>();
        check::<1>();
        check::<3>();
        check::<4>();
        check::<7>();
        check::<24>();
        check::<30>();
    }
}
