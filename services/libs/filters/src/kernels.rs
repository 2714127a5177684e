//! The few dense loops of the filter step, written so the compiler vectorises them: an axpy has
//! no dependency between its elements, and a dot product keeps four partial sums instead of one
//! chain of additions (floating-point addition is not reassociated for us).

use nalgebra::SMatrix;

use crate::{QR, V, Z};

/// The heave states [z, v, q_r (4)] that begin every model's state.
const HEAVE: usize = 6;

/// Whether this CPU runs the filter step's AVX2 copy (x86-64 with AVX2 and FMA; checked once,
/// then a cached load). The wide copy fuses the covariance propagation's multiply-adds
/// ([`axpy`]); otherwise it is the baseline's code, four lanes at a time instead of two, and
/// Rust never reorders or fuses floating-point operations on its own. So it computes what the
/// baseline's fused variant computes, to the last bit, and the unfused x86-64 baseline differs
/// from it by roundings only.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn wide_vectors() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Whether the filter step's baseline copy fuses its multiply-adds: where the baseline target
/// has a fused multiply-add instruction (aarch64; x86-64 built with FMA enabled). Elsewhere a
/// fused multiply-add would be a library call per element, so the baseline multiplies and adds.
pub(crate) const BASELINE_FUSED: bool =
    cfg!(target_arch = "aarch64") || cfg!(target_feature = "fma");

/// y += a x, element by element. With `FUSED`, each element is one fused multiply-add (one
/// rounding instead of two, and one instruction instead of two): the step's copies that run on
/// FMA hardware ([`wide_vectors`], [`BASELINE_FUSED`]).
#[inline(always)]
pub(crate) fn axpy<const FUSED: bool, const N: usize>(y: &mut [f64; N], a: f64, x: &[f64; N]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = if FUSED {
            a.mul_add(*xi, *yi)
        } else {
            *yi + a * xi
        };
    }
}

/// The dot product of two slices (as long as the shorter), in four interleaved partial sums.
#[inline(always)]
pub(crate) fn dot_slices(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    // Chunks as arrays, so no index is checked and the four sums are one vector.
    let ((ca, ra), (cb, rb)) = (a.as_chunks::<4>(), b.as_chunks::<4>());
    for (x, y) in ca.iter().zip(cb) {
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

/// What the covariance propagation knows of F's heave block F_hh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum HeaveBlock {
    /// Any 6 x 6 block (the KF's exact discretisation, e^(A Ts), is dense).
    Dense,
    /// F_hh = I + Ts J of the heave equations (the random-walk EKF): dz/dt = v, so row z is
    /// [1, Ts, 0..], and no radiation state depends on z, so column z is zero below row v.
    FirstOrder,
    /// F = I + Ts J but for row z, which takes the half-step acceleration (the harmonic EKF,
    /// z_k+1 = z_k + Ts v_k + Ts^2/2 dv/dt): row z of F (over every state) is
    /// e_z + h e_v + h F_v with h = Ts / 2, where F_v is row v of F. Column z is zero below
    /// row v. The propagation uses the identity and never reads row z of F.
    HalfStepZ {
        /// Ts / 2, s.
        h: f64,
    },
}

/// P <- F P F^T in place, for a symmetric P and F = [[F_hh, F_ho], [0, I]]: the heave states
/// first (6 of them), whose rows `f` gives, and then states that F leaves as they are (a random
/// walk's f_ex, or the harmonic models' pairs in their turning frame). With P = [[A, G],
/// [G^T, D]] and F_h = [F_hh, F_ho] the heave rows,
///
/// ```text
/// F P F^T = [[T F_h^T, T_o], [T_o^T, D]],   T = [T_h, T_o] = F_h P,
/// ```
///
/// `ho_rows` the heave rows where F_ho is not zero; D is not touched; `heave` what is known of
/// F_hh's zeros. Every product is an
/// axpy over contiguous memory (row r of T from the columns of P, which are its rows; row i of
/// T F_h^T from the columns of F_h), so nothing is summed across vector lanes but the F_ho
/// terms, one dot product per heave row and coupled row.
#[inline(always)]
pub(crate) fn propagate_heave_rows<const FUSED: bool, const N: usize>(
    p: &mut SMatrix<f64, N, N>,
    f: &SMatrix<f64, N, N>,
    ho_rows: &[usize],
    heave: HeaveBlock,
) {
    const H: usize = HEAVE;
    let first_order = heave == HeaveBlock::FirstOrder;
    let half_step_z = match heave {
        HeaveBlock::HalfStepZ { h } => Some(h),
        _ => None,
    };
    let z_free_below_v = first_order || half_step_z.is_some();
    let fd = f.as_slice(); // column-major: F_rk = fd[k N + r]
    // T = F_h P (6 x N): row r of T is the sum over k of F_rk times row k of P, which is
    // column k (P is symmetric and stored by columns).
    let mut t = [[0.0; N]; H];
    {
        let pd = p.as_slice();
        for (r, tr) in t.iter_mut().enumerate() {
            if r == Z && half_step_z.is_some() {
                continue; // from row v below
            }
            for k in 0..H {
                // The structural zeros of a first-order F_hh (row z beyond v; column z in the
                // radiation rows) are skipped, and other zeros where an axpy costs more than
                // the test (N is a constant: the test is compiled out of the short rows).
                if (first_order && r == Z && k > V) || (z_free_below_v && r >= QR && k == Z) {
                    continue;
                }
                let a = fd[k * N + r];
                if N <= 8 || a != 0.0 {
                    axpy::<FUSED, N>(tr, a, column(pd, k));
                }
            }
        }
        for &r in ho_rows {
            for k in H..N {
                axpy::<FUSED, N>(&mut t[r], fd[k * N + r], column(pd, k));
            }
        }
        if let Some(h) = half_step_z {
            // Row z of T = F_z P = P_z + h P_v + h T_v.
            let (tz, rest) = t.split_at_mut(V);
            let tz = &mut tz[Z];
            tz.copy_from_slice(column::<N>(pd, Z));
            axpy::<FUSED, N>(tz, h, column(pd, V));
            axpy::<FUSED, N>(tz, h, &rest[0]);
        }
    }
    // Top-left T F_h^T: row i is the sum over k < H of T_ik times column k of F_hh (the first
    // H entries of column k of F), plus, in the coupled columns j, T_o,i . F_ho,j.
    let mut tl = [[0.0; H]; H];
    for (tli, ti) in tl.iter_mut().zip(&t) {
        for (k, &a) in ti[..H].iter().enumerate() {
            let fk: &[f64; H] = fd[k * N..k * N + H].try_into().expect("H heave entries");
            axpy::<FUSED, H>(tli, a, fk);
        }
    }
    let mut fho = [0.0; N];
    for &j in ho_rows {
        for (k, x) in fho.iter_mut().enumerate().skip(H) {
            *x = fd[k * N + j];
        }
        for (tli, ti) in tl.iter_mut().zip(&t) {
            tli[j] += dot_slices(&ti[H..], &fho[H..]);
        }
    }
    if let Some(h) = half_step_z {
        // Column z of T F_h^T: T_i . F_z = T_iz + h T_iv + h (T F_h^T)_iv.
        for (tli, ti) in tl.iter_mut().zip(&t) {
            tli[Z] = ti[Z] + h * ti[V] + h * tli[V];
        }
    }
    // The lower triangle, mirrored (P stays exactly symmetric); then T_o into the heave rows
    // and, contiguously, the heave columns.
    for i in 0..H {
        for j in 0..=i {
            let v = tl[i][j];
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
        assert!((dot_slices(&a, &b) - want).abs() < 1e-12, "N = {N}");
        let mut y = b;
        axpy::<false, N>(&mut y, 2.5, &a);
        let mut fused = b;
        axpy::<true, N>(&mut fused, 2.5, &a);
        for i in 0..N {
            assert_eq!(y[i], b[i] + 2.5 * a[i]);
            assert_eq!(fused[i], 2.5f64.mul_add(a[i], b[i]));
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
