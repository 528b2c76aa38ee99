//! The per-step vector-matrix products of an LSTM in f32, with AVX2 and FMA: forward for a
//! batch of one or two, backward for one row.
//!
//! Each step multiplies the state of each batch row by the recurrent kernel `R` (`n x G`, 225
//! KiB for 120 units): `z += h R` going forward, `dh = dz R^T` going back. Such a product
//! reads every element of `R` once and does one multiply-add with it per batch row, so it is
//! bound by the bandwidth from the L2 cache; `gemm` (tuned for matrix-matrix products) took
//! 1.5 to 1.9 times as long as these kernels:
//!
//! - `z += h R` reads `R` packed into blocks of up to 48 columns, each block's rows
//!   contiguous ([`PackedColumns`]), keeps a block of `z` in six 8-lane accumulators per batch
//!   row and adds `h[k] * R[k, block]` for every row `k`; with two batch rows each element of
//!   `R` is loaded once for both;
//! - `dh = dz R^T` takes 8 rows of `R` at a time, each against the same 8 lanes of `dz`, in
//!   eight accumulators summed horizontally at the end.
//!
//! Several independent accumulators hide the latency of the multiply-adds; more do not help
//! (twelve, two blocks at a time forward or twelve rows back, timed against these in one
//! process for 120 x 480: 3.94 against 3.99 µs forward, 5.58 against 4.63 µs back): both
//! kernels stream `R` at about 57 GB/s, the L2 cache's bandwidth. (16-lane AVX-512
//! versions of both kernels ran 0.76 times as long in isolation on this project's Skylake-SP
//! Xeon, but the whole training step took 1.01 to 1.16 times as long with them, alternating
//! the two in one process; the likely cause is that this core lowers its clock while it runs
//! 512-bit multiply-adds.) Where the CPU lacks AVX2 or FMA, [`PackedColumns::new`] and
//! [`vec_mat_t`] say so, and the caller falls back to `gemm`.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// The recurrent kernel `R` (`n x g`, row-major) laid out for [`add_vec_mat`] and
/// [`add_two_vecs_mat`]: its column blocks one after the other, each block's `n` rows
/// contiguous. A kernel working on one block then reads memory in order, instead of jumping
/// `g` columns from one row of `R` to the next: 1.5 to 1.6 times as fast on this project's
/// machine, for a copy of `R` made once per pass over a sequence and read at every step.
#[derive(Debug)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) struct PackedColumns {
    data: Vec<f32>,
    /// `(first column, width, offset in data)` of each block.
    blocks: Vec<(usize, usize, usize)>,
    n: usize,
    g: usize,
}

/// The widths of the column blocks for `g` columns: 48 (six 8-lane accumulators per row, so
/// that two rows fit in the 16 registers with their loads), then 32, 16 and 8, then what is
/// left (an odd number of units), one column at a time.
#[cfg(target_arch = "x86_64")]
fn block_widths(g: usize) -> Vec<usize> {
    let mut widths = vec![48; g / 48];
    let mut left = g % 48;
    for w in [32, 16, 8] {
        if left >= w {
            widths.push(w);
            left -= w;
        }
    }
    if left > 0 {
        widths.push(left);
    }
    widths
}

impl PackedColumns {
    /// `r` packed, or `None` where AVX2 and FMA are missing (the caller uses `gemm`).
    pub(super) fn new(r: &[f32], n: usize, g: usize) -> Option<Self> {
        assert_eq!(
            r.len(),
            n * g,
            "recurrent kernel: {} values for {n}x{g}",
            r.len()
        );
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            let mut data = Vec::with_capacity(n * g);
            let mut blocks = Vec::new();
            let mut c0 = 0;
            for width in block_widths(g) {
                blocks.push((c0, width, data.len()));
                for row in r.chunks_exact(g) {
                    data.extend_from_slice(&row[c0..c0 + width]);
                }
                c0 += width;
            }
            return Some(Self { data, blocks, n, g });
        }
        None
    }
}

/// `z += h R` for `h` of length `n`, `R` packed (`n x g`) and `z` of length `g`.
pub(super) fn add_vec_mat(z: &mut [f32], h: &[f32], r: &PackedColumns) {
    assert!(
        h.len() == r.n && z.len() == r.g,
        "vector-matrix product: {} inputs and {} outputs for R of {}x{}",
        h.len(),
        z.len(),
        r.n,
        r.g
    );
    // SAFETY: `PackedColumns::new` found AVX2 and FMA; the lengths were checked, and every
    // block lies inside `z` and `r.data` by construction.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        for &(c0, width, offset) in &r.blocks {
            let (zp, panel) = (z.as_mut_ptr().add(c0), r.data.as_ptr().add(offset));
            match width {
                48 => add_columns::<6>(zp, h, panel),
                32 => add_columns::<4>(zp, h, panel),
                16 => add_columns::<2>(zp, h, panel),
                8 => add_columns::<1>(zp, h, panel),
                _ => add_columns_one_by_one(&mut z[c0..c0 + width], h, &r.data[offset..]),
            }
        }
    }
}

/// [`add_vec_mat`] for two rows at once, `z0 += h0 R` and `z1 += h1 R`, reading `R` once for
/// both (a batch of two: the book's `V(s)` and `V(s')`). Each row's sums are those
/// [`add_vec_mat`] computes, to the bit: every column is summed over the rows of `R` in the
/// same order.
pub(super) fn add_two_vecs_mat(
    [z0, z1]: [&mut [f32]; 2],
    [h0, h1]: [&[f32]; 2],
    r: &PackedColumns,
) {
    assert!(
        h0.len() == r.n && h1.len() == r.n && z0.len() == r.g && z1.len() == r.g,
        "vector-matrix product: rows of {} and {} inputs, {} and {} outputs, for R of {}x{}",
        h0.len(),
        h1.len(),
        z0.len(),
        z1.len(),
        r.n,
        r.g
    );
    // SAFETY: as in `add_vec_mat`.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        for &(c0, width, offset) in &r.blocks {
            let zp = [z0.as_mut_ptr().add(c0), z1.as_mut_ptr().add(c0)];
            let panel = r.data.as_ptr().add(offset);
            match width {
                48 => add_columns_two::<6>(zp, [h0, h1], panel),
                32 => add_columns_two::<4>(zp, [h0, h1], panel),
                16 => add_columns_two::<2>(zp, [h0, h1], panel),
                8 => add_columns_two::<1>(zp, [h0, h1], panel),
                _ => {
                    let panel = &r.data[offset..];
                    add_columns_one_by_one(&mut z0[c0..c0 + width], h0, panel);
                    add_columns_one_by_one(&mut z1[c0..c0 + width], h1, panel);
                }
            }
        }
    }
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

/// `z[0 .. 8V] += h P` for a packed block `P` (`n x 8V`, rows contiguous), with `V`
/// accumulators.
///
/// Safety: AVX2 and FMA are available; `z` has `8V` elements and `panel` `h.len() * 8V`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_columns<const V: usize>(z: *mut f32, h: &[f32], panel: *const f32) {
    let mut acc = [_mm256_setzero_ps(); V];
    for (q, a) in acc.iter_mut().enumerate() {
        *a = _mm256_loadu_ps(z.add(8 * q));
    }
    for (k, &hk) in h.iter().enumerate() {
        let hk = _mm256_set1_ps(hk);
        let row = panel.add(k * 8 * V);
        for (q, a) in acc.iter_mut().enumerate() {
            *a = _mm256_fmadd_ps(hk, _mm256_loadu_ps(row.add(8 * q)), *a);
        }
    }
    for (q, a) in acc.iter().enumerate() {
        _mm256_storeu_ps(z.add(8 * q), *a);
    }
}

/// [`add_columns`] for two rows, with `2V` accumulators and one load of each element of the
/// block for both.
///
/// Safety: as [`add_columns`], for both rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_columns_two<const V: usize>(
    [z0, z1]: [*mut f32; 2],
    [h0, h1]: [&[f32]; 2],
    panel: *const f32,
) {
    let mut acc0 = [_mm256_setzero_ps(); V];
    let mut acc1 = [_mm256_setzero_ps(); V];
    for q in 0..V {
        acc0[q] = _mm256_loadu_ps(z0.add(8 * q));
        acc1[q] = _mm256_loadu_ps(z1.add(8 * q));
    }
    for (k, (&a, &b)) in h0.iter().zip(h1).enumerate() {
        let (a, b) = (_mm256_set1_ps(a), _mm256_set1_ps(b));
        let row = panel.add(k * 8 * V);
        for q in 0..V {
            let w = _mm256_loadu_ps(row.add(8 * q));
            acc0[q] = _mm256_fmadd_ps(a, w, acc0[q]);
            acc1[q] = _mm256_fmadd_ps(b, w, acc1[q]);
        }
    }
    for q in 0..V {
        _mm256_storeu_ps(z0.add(8 * q), acc0[q]);
        _mm256_storeu_ps(z1.add(8 * q), acc1[q]);
    }
}

/// `z += h P` for a packed block of fewer than 8 columns, one column at a time (an odd
/// number of units leaves one).
#[cfg(target_arch = "x86_64")]
fn add_columns_one_by_one(z: &mut [f32], h: &[f32], panel: &[f32]) {
    let width = z.len();
    for (c, z) in z.iter_mut().enumerate() {
        *z += h
            .iter()
            .enumerate()
            .map(|(k, &hk)| hk * panel[k * width + c])
            .sum::<f32>();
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

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_kernels_sum_in_the_documented_order_to_the_bit() {
        // Written out one lane at a time: `z += h R` as one multiply-add chain per column over
        // the rows of R (where the columns come in whole 8-lane blocks), and `dh = dz R^T` as
        // eight lane sums over the columns, added pairwise, plus the tail. However many
        // blocks or rows a kernel takes at once, every output is this sum.
        for (n, g) in [(120, 480), (100, 400), (13, 96), (25, 200), (7, 36)] {
            let (h, r, dz) = (data(n, 0.37), data(n * g, 0.11), data(g, 0.7));
            let Some(packed) = PackedColumns::new(&r, n, g) else {
                return;
            };
            if g % 8 == 0 {
                let mut z = data(g, 0.05);
                let mut expected = z.clone();
                for (c, e) in expected.iter_mut().enumerate() {
                    for k in 0..n {
                        *e = h[k].mul_add(r[k * g + c], *e);
                    }
                }
                add_vec_mat(&mut z, &h, &packed);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&z), bits(&expected), "{n}x{g}");
            }
            let mut dh = vec![0.0; n];
            assert!(vec_mat_t(&mut dh, &dz, &r));
            for (k, got) in dh.iter().enumerate() {
                let row = &r[k * g..(k + 1) * g];
                let whole = g / 8 * 8;
                let mut lanes = [0.0f32; 8];
                for j in (0..whole).step_by(8) {
                    for (l, lane) in lanes.iter_mut().enumerate() {
                        *lane = dz[j + l].mul_add(row[j + l], *lane);
                    }
                }
                let halves: Vec<f32> = (0..4).map(|l| lanes[l] + lanes[l + 4]).collect();
                let pairs = [halves[0] + halves[2], halves[1] + halves[3]];
                let tail: f32 = dz[whole..]
                    .iter()
                    .zip(&row[whole..])
                    .map(|(d, r)| d * r)
                    .sum();
                let want = (pairs[0] + pairs[1]) + tail;
                assert_eq!(got.to_bits(), want.to_bits(), "{n}x{g} row {k}");
            }
        }
    }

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
            (13, 52),
            (29, 116),
            (7, 80),
            (11, 44),
        ] {
            let (h, r, dz) = (data(n, 0.37), data(n * g, 0.11), data(g, 0.7));
            let mut z = data(g, 0.05);
            let mut expected = z.clone();
            for k in 0..n {
                for c in 0..g {
                    expected[c] += h[k] * r[k * g + c];
                }
            }
            let Some(packed) = PackedColumns::new(&r, n, g) else {
                return; // no AVX2 here: the caller uses gemm, tested through the layer
            };
            add_vec_mat(&mut z, &h, &packed);
            for (a, b) in z.iter().zip(&expected) {
                assert!((a - b).abs() < 1e-4, "{n}x{g}: {a} vs {b}");
            }
            // Two rows at once give each row's single-row sums, to the bit.
            let (h1, mut z0, mut z1) = (data(n, 0.53), data(g, 0.05), data(g, 0.21));
            let (mut alone0, mut alone1) = (z0.clone(), z1.clone());
            add_vec_mat(&mut alone0, &h, &packed);
            add_vec_mat(&mut alone1, &h1, &packed);
            add_two_vecs_mat([&mut z0, &mut z1], [&h, &h1], &packed);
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
