//! The per-step vector-matrix products of a batch-of-one LSTM in f32, with AVX2 and FMA.
//!
//! With one batch row, each step multiplies one vector by the recurrent kernel `R` (`n x G`,
//! 225 KiB for 120 units): `z += h R` going forward, `dh = dz R^T` going back. Such a
//! product reads every element of `R` once and does one multiply-add with it, so it is bound
//! by the bandwidth from the L2 cache; `gemm` (tuned for matrix-matrix products) took 1.5 to
//! 1.9 times as long as these kernels, which stream `R` once in its natural row-major order:
//!
//! - `z += h R` keeps a block of up to 64 columns of `z` in eight 8-lane accumulators and adds
//!   `h[k] * R[k, block]` for every row `k`;
//! - `dh = dz R^T` takes 8 rows of `R` at a time, each against the same 8 lanes of `dz`, in
//!   eight accumulators summed horizontally at the end.
//!
//! Several independent accumulators hide the latency of the multiply-adds. (16-lane AVX-512
//! versions of both kernels ran 0.76 times as long in isolation on this project's Skylake-SP
//! Xeon, but the whole training step took 1.01 to 1.16 times as long with them, alternating
//! the two in one process; the likely cause is that this core lowers its clock while it runs
//! 512-bit multiply-adds.) The functions
//! return `false` (and do nothing) where the CPU lacks AVX2 or FMA, and the caller falls back
//! to `gemm`.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// `z += h R` for `h` of length `n`, `R` row-major `n x g` (`r.len() == n * g`) and `z` of
/// length `g`. Returns `false`, leaving `z` alone, where AVX2 and FMA are missing.
pub(super) fn add_vec_mat(z: &mut [f32], h: &[f32], r: &[f32]) -> bool {
    let (n, g) = (h.len(), z.len());
    assert_eq!(r.len(), n * g, "vector-matrix product: R is not {n}x{g}");
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA (checked above); the lengths were checked.
        unsafe { add_vec_mat_avx2(z, h, r) };
        return true;
    }
    false
}

/// [`add_vec_mat`] for two rows at once, `z0 += h0 R` and `z1 += h1 R`, reading `R` once for
/// both (a batch of two: the book's `V(s)` and `V(s')`). Each row's sums are those
/// [`add_vec_mat`] computes, to the bit. Returns `false`, leaving both alone, where AVX2 and
/// FMA are missing.
pub(super) fn add_two_vecs_mat(
    [z0, z1]: [&mut [f32]; 2],
    [h0, h1]: [&[f32]; 2],
    r: &[f32],
) -> bool {
    let (n, g) = (h0.len(), z0.len());
    assert!(
        h1.len() == n && z1.len() == g && r.len() == n * g,
        "vector-matrix product: rows of {} and {} inputs, {} and {} outputs, for R of {}",
        n,
        h1.len(),
        g,
        z1.len(),
        r.len()
    );
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA (checked above); the lengths were checked.
        unsafe { add_two_vecs_mat_avx2([z0, z1], [h0, h1], r) };
        return true;
    }
    false
}

/// `dh = dz R^T` for `dz` of length `g`, `R` row-major `n x g` and `dh` of length `n`.
/// Returns `false`, leaving `dh` alone, where AVX2 and FMA are missing.
pub(super) fn vec_mat_t(dh: &mut [f32], dz: &[f32], r: &[f32]) -> bool {
    let (n, g) = (dh.len(), dz.len());
    assert_eq!(r.len(), n * g, "vector-matrix product: R is not {n}x{g}");
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA (checked above); the lengths were checked.
        unsafe { vec_mat_t_avx2(dh, dz, r) };
        return true;
    }
    false
}

/// `z[c0 .. c0 + 8V] += h R[.., c0 .. c0 + 8V]` with `V` accumulators.
///
/// Safety: AVX2 and FMA are available, `c0 + 8V <= g`, `h.len() * g <= r.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_columns<const V: usize>(z: &mut [f32], h: &[f32], r: &[f32], c0: usize) {
    let g = z.len();
    let (zp, rp) = (z.as_mut_ptr().add(c0), r.as_ptr().add(c0));
    let mut acc = [_mm256_setzero_ps(); V];
    for (q, a) in acc.iter_mut().enumerate() {
        *a = _mm256_loadu_ps(zp.add(8 * q));
    }
    for (k, &hk) in h.iter().enumerate() {
        let hk = _mm256_set1_ps(hk);
        let row = rp.add(k * g);
        for (q, a) in acc.iter_mut().enumerate() {
            *a = _mm256_fmadd_ps(hk, _mm256_loadu_ps(row.add(8 * q)), *a);
        }
    }
    for (q, a) in acc.iter().enumerate() {
        _mm256_storeu_ps(zp.add(8 * q), *a);
    }
}

/// Safety: AVX2 and FMA are available, `r.len() == h.len() * z.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_vec_mat_avx2(z: &mut [f32], h: &[f32], r: &[f32]) {
    let g = z.len();
    let mut c0 = 0;
    while c0 + 64 <= g {
        add_columns::<8>(z, h, r, c0);
        c0 += 64;
    }
    if c0 + 32 <= g {
        add_columns::<4>(z, h, r, c0);
        c0 += 32;
    }
    if c0 + 16 <= g {
        add_columns::<2>(z, h, r, c0);
        c0 += 16;
    }
    if c0 + 8 <= g {
        add_columns::<1>(z, h, r, c0);
        c0 += 8;
    }
    // Fewer than 8 columns left (an odd number of units): one at a time.
    for (c, z) in z.iter_mut().enumerate().skip(c0) {
        *z += h
            .iter()
            .enumerate()
            .map(|(k, &hk)| hk * r[k * g + c])
            .sum::<f32>();
    }
}

/// [`add_columns`] for two rows: `z_b[c0 .. c0 + 8V] += h_b R[.., c0 .. c0 + 8V]`, with
/// `2V` accumulators and one load of each element of `R` for both.
///
/// Safety: AVX2 and FMA are available, `c0 + 8V <= g`, `h_b.len() * g <= r.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_columns_two<const V: usize>(
    [z0, z1]: [&mut [f32]; 2],
    [h0, h1]: [&[f32]; 2],
    r: &[f32],
    c0: usize,
) {
    let g = z0.len();
    let (zp0, zp1, rp) = (
        z0.as_mut_ptr().add(c0),
        z1.as_mut_ptr().add(c0),
        r.as_ptr().add(c0),
    );
    let mut acc0 = [_mm256_setzero_ps(); V];
    let mut acc1 = [_mm256_setzero_ps(); V];
    for q in 0..V {
        acc0[q] = _mm256_loadu_ps(zp0.add(8 * q));
        acc1[q] = _mm256_loadu_ps(zp1.add(8 * q));
    }
    for (k, (&a, &b)) in h0.iter().zip(h1).enumerate() {
        let (a, b) = (_mm256_set1_ps(a), _mm256_set1_ps(b));
        let row = rp.add(k * g);
        for q in 0..V {
            let w = _mm256_loadu_ps(row.add(8 * q));
            acc0[q] = _mm256_fmadd_ps(a, w, acc0[q]);
            acc1[q] = _mm256_fmadd_ps(b, w, acc1[q]);
        }
    }
    for q in 0..V {
        _mm256_storeu_ps(zp0.add(8 * q), acc0[q]);
        _mm256_storeu_ps(zp1.add(8 * q), acc1[q]);
    }
}

/// Safety: AVX2 and FMA are available, `r.len() == h_b.len() * z_b.len()`, the rows of equal
/// lengths.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_two_vecs_mat_avx2([z0, z1]: [&mut [f32]; 2], h: [&[f32]; 2], r: &[f32]) {
    let g = z0.len();
    let mut c0 = 0;
    while c0 + 48 <= g {
        add_columns_two::<6>([&mut *z0, &mut *z1], h, r, c0);
        c0 += 48;
    }
    if c0 + 32 <= g {
        add_columns_two::<4>([&mut *z0, &mut *z1], h, r, c0);
        c0 += 32;
    }
    if c0 + 16 <= g {
        add_columns_two::<2>([&mut *z0, &mut *z1], h, r, c0);
        c0 += 16;
    }
    if c0 + 8 <= g {
        add_columns_two::<1>([&mut *z0, &mut *z1], h, r, c0);
        c0 += 8;
    }
    // The remaining columns as `add_vec_mat_avx2` takes them.
    for (z, h) in [(z0, h[0]), (z1, h[1])] {
        for (c, z) in z.iter_mut().enumerate().skip(c0) {
            *z += h
                .iter()
                .enumerate()
                .map(|(k, &hk)| hk * r[k * g + c])
                .sum::<f32>();
        }
    }
}

/// The sum of the eight lanes of `v`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn sum_lanes(v: __m256) -> f32 {
    let halves = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    let pairs = _mm_add_ps(halves, _mm_movehl_ps(halves, halves));
    _mm_cvtss_f32(_mm_add_ss(pairs, _mm_shuffle_ps(pairs, pairs, 1)))
}

/// `dh[k0 .. k0 + ROWS] = dz . R[k0 .. k0 + ROWS, ..]`.
///
/// Safety: AVX2 and FMA are available, `k0 + ROWS <= dh.len()`,
/// `r.len() == dh.len() * dz.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dot_rows<const ROWS: usize>(dh: &mut [f32], dz: &[f32], r: &[f32], k0: usize) {
    let g = dz.len();
    let (dzp, rp) = (dz.as_ptr(), r.as_ptr().add(k0 * g));
    let mut acc = [_mm256_setzero_ps(); ROWS];
    let mut j = 0;
    while j + 8 <= g {
        let d = _mm256_loadu_ps(dzp.add(j));
        for (q, a) in acc.iter_mut().enumerate() {
            *a = _mm256_fmadd_ps(d, _mm256_loadu_ps(rp.add(q * g + j)), *a);
        }
        j += 8;
    }
    for (q, a) in acc.iter().enumerate() {
        let row = &r[(k0 + q) * g..(k0 + q + 1) * g];
        let tail: f32 = dz[j..].iter().zip(&row[j..]).map(|(d, r)| d * r).sum();
        dh[k0 + q] = sum_lanes(*a) + tail;
    }
}

/// Safety: AVX2 and FMA are available, `r.len() == dh.len() * dz.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn vec_mat_t_avx2(dh: &mut [f32], dz: &[f32], r: &[f32]) {
    let n = dh.len();
    let mut k0 = 0;
    while k0 + 8 <= n {
        dot_rows::<8>(dh, dz, r, k0);
        k0 += 8;
    }
    if k0 + 4 <= n {
        dot_rows::<4>(dh, dz, r, k0);
        k0 += 4;
    }
    while k0 < n {
        dot_rows::<1>(dh, dz, r, k0);
        k0 += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(len: usize, seed: f32) -> Vec<f32> {
        (0..len).map(|i| (i as f32 * seed).sin()).collect()
    }

    #[test]
    fn both_products_match_plain_loops_for_awkward_sizes() {
        // Column counts that exercise every block width and the one-at-a-time tail.
        for (n, g) in [
            (120, 480),
            (100, 400),
            (3, 12),
            (5, 20),
            (1, 4),
            (9, 100),
            (17, 68),
        ] {
            let (h, r, dz) = (data(n, 0.37), data(n * g, 0.11), data(g, 0.7));
            let mut z = data(g, 0.05);
            let mut expected = z.clone();
            for k in 0..n {
                for c in 0..g {
                    expected[c] += h[k] * r[k * g + c];
                }
            }
            if !add_vec_mat(&mut z, &h, &r) {
                return; // no AVX2 here: the caller uses gemm, tested through the layer
            }
            for (a, b) in z.iter().zip(&expected) {
                assert!((a - b).abs() < 1e-4, "{n}x{g}: {a} vs {b}");
            }
            // Two rows at once give each row's single-row sums, to the bit.
            let (h1, mut z0, mut z1) = (data(n, 0.53), data(g, 0.05), data(g, 0.21));
            let (mut alone0, mut alone1) = (z0.clone(), z1.clone());
            assert!(add_vec_mat(&mut alone0, &h, &r) && add_vec_mat(&mut alone1, &h1, &r));
            assert!(add_two_vecs_mat([&mut z0, &mut z1], [&h, &h1], &r));
            assert_eq!((z0, z1), (alone0, alone1), "{n}x{g}");
            let mut dh = vec![0.0; n];
            assert!(vec_mat_t(&mut dh, &dz, &r));
            for (k, got) in dh.iter().enumerate() {
                let want: f32 = (0..g).map(|c| dz[c] * r[k * g + c]).sum();
                assert!(
                    (got - want).abs() < 1e-4,
                    "{n}x{g} row {k}: {got} vs {want}"
                );
            }
        }
    }
}
