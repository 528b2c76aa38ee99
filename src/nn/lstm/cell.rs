//! One step of the LSTM cell for one batch row, forward and back: the elementwise part of the
//! fused layer (the equations are in the `op` module's documentation).

use super::element::Element;

/// One step of the cell for one batch row, in one pass over the units: activates the
/// pre-activations `z = [i | f | g | o]` in place and writes `c_t`, `tanh(c_t)` and `h_t`.
/// Every unit does the same arithmetic, so in f32 the loop runs on SIMD lanes: 8-lane AVX2
/// ones where the processor has them (the default x86-64 target allows only SSE2's four).
/// The arithmetic is the same either way, and so are the bits: the compiler never fuses a
/// multiplication and an addition into one FMA on its own.
///
/// Kept out of line: inlined into the loop over batch rows, the loop was vectorised for a
/// batch of one but ran one element at a time for a batch of two (seen in the profile, where
/// it made a batch of two slower than two batches of one). One call per row and step costs
/// nothing against its arithmetic.
#[inline(never)]
pub(super) fn cell_forward<T: Element>(
    z: &mut [T],
    c_prev: &[T],
    c: &mut [T],
    c_tanh: &mut [T],
    h: &mut [T],
) {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the processor supports the features the function is compiled for.
        return unsafe { cell_forward_avx2(z, c_prev, c, c_tanh, h) };
    }
    cell_forward_portable(z, c_prev, c, c_tanh, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn cell_forward_avx2<T: Element>(
    z: &mut [T],
    c_prev: &[T],
    c: &mut [T],
    c_tanh: &mut [T],
    h: &mut [T],
) {
    cell_forward_portable(z, c_prev, c, c_tanh, h)
}

/// The loop of [`cell_forward`], compiled into each of its versions.
#[inline(always)]
fn cell_forward_portable<T: Element>(
    z: &mut [T],
    c_prev: &[T],
    c: &mut [T],
    c_tanh: &mut [T],
    h: &mut [T],
) {
    let n = c.len();
    let (z_i, rest) = z.split_at_mut(n);
    let (z_f, rest) = rest.split_at_mut(n);
    let (z_g, z_o) = rest.split_at_mut(n);
    // Equal lengths up front let the compiler drop the bounds checks in the loop.
    let (z_o, c_prev, c_tanh, h) = (&mut z_o[..n], &c_prev[..n], &mut c_tanh[..n], &mut h[..n]);
    for j in 0..n {
        let i = z_i[j].sigmoid();
        let f = z_f[j].sigmoid();
        let g = z_g[j].tanh();
        let o = z_o[j].sigmoid();
        (z_i[j], z_f[j], z_g[j], z_o[j]) = (i, f, g, o);
        c[j] = f * c_prev[j] + i * g;
        c_tanh[j] = c[j].tanh();
        h[j] = o * c_tanh[j];
    }
}

/// One step back through the cell for one batch row (the equations of the module
/// documentation). `dh` is the total gradient on `h_t`; `dc` comes in as the gradient on
/// `c_t` from step `t + 1` and leaves as the gradient on `c_{t-1}`; `dz` receives `dZ_t`.
/// With AVX2 where the processor has it, as [`cell_forward`].
pub(super) fn cell_backward<T: Element>(
    gates: &[T],
    c_prev: &[T],
    c_tanh: &[T],
    dh: &[T],
    dc: &mut [T],
    dz: &mut [T],
) {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the processor supports the features the function is compiled for.
        return unsafe { cell_backward_avx2(gates, c_prev, c_tanh, dh, dc, dz) };
    }
    cell_backward_portable(gates, c_prev, c_tanh, dh, dc, dz)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn cell_backward_avx2<T: Element>(
    gates: &[T],
    c_prev: &[T],
    c_tanh: &[T],
    dh: &[T],
    dc: &mut [T],
    dz: &mut [T],
) {
    cell_backward_portable(gates, c_prev, c_tanh, dh, dc, dz)
}

/// The loop of [`cell_backward`], compiled into each of its versions.
#[inline(always)]
fn cell_backward_portable<T: Element>(
    gates: &[T],
    c_prev: &[T],
    c_tanh: &[T],
    dh: &[T],
    dc: &mut [T],
    dz: &mut [T],
) {
    let n = dc.len();
    let one = T::one();
    let (i, rest) = gates.split_at(n);
    let (f, rest) = rest.split_at(n);
    let (g, o) = rest.split_at(n);
    let (dz_i, rest) = dz.split_at_mut(n);
    let (dz_f, rest) = rest.split_at_mut(n);
    let (dz_g, dz_o) = rest.split_at_mut(n);
    let (o, c_prev, c_tanh, dh) = (&o[..n], &c_prev[..n], &c_tanh[..n], &dh[..n]);
    for j in 0..n {
        let (i, f, g, o, tc) = (i[j], f[j], g[j], o[j], c_tanh[j]);
        let dc_t = dc[j] + dh[j] * o * (one - tc * tc);
        dz_i[j] = dc_t * g * i * (one - i);
        dz_f[j] = dc_t * c_prev[j] * f * (one - f);
        dz_g[j] = dc_t * i * (one - g * g);
        dz_o[j] = dh[j] * tc * o * (one - o);
        dc[j] = dc_t * f;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_cell_gives_the_portable_cells_bits() {
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            return;
        }
        // 37 units: whole 8-lane blocks and a remainder; pre-activations up to +-12 reach
        // the clamps of exp and tanh.
        let n = 37;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut draw = |len: usize, scale: f32| -> Vec<f32> {
            (0..len).map(|_| rng.random_range(-scale..scale)).collect()
        };
        let (z, c_prev, dh, dc) = (draw(4 * n, 12.0), draw(n, 2.0), draw(n, 1.0), draw(n, 1.0));
        let forward = |avx2: bool| {
            let (mut z, mut c, mut c_tanh, mut h) =
                (z.clone(), vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            if avx2 {
                // SAFETY: checked above.
                unsafe { cell_forward_avx2(&mut z, &c_prev, &mut c, &mut c_tanh, &mut h) };
            } else {
                cell_forward_portable(&mut z, &c_prev, &mut c, &mut c_tanh, &mut h);
            }
            [z, c, c_tanh, h]
        };
        let bits = |vs: &[Vec<f32>]| -> Vec<Vec<u32>> {
            vs.iter()
                .map(|v| v.iter().map(|x| x.to_bits()).collect())
                .collect()
        };
        let (fast, portable) = (forward(true), forward(false));
        assert_eq!(bits(&fast), bits(&portable));
        let [gates, _, c_tanh, _] = portable;
        let backward = |avx2: bool| {
            let (mut dc, mut dz) = (dc.clone(), vec![0.0; 4 * n]);
            if avx2 {
                // SAFETY: checked above.
                unsafe { cell_backward_avx2(&gates, &c_prev, &c_tanh, &dh, &mut dc, &mut dz) };
            } else {
                cell_backward_portable(&gates, &c_prev, &c_tanh, &dh, &mut dc, &mut dz);
            }
            [dc, dz]
        };
        assert_eq!(bits(&backward(true)), bits(&backward(false)));
    }
}
