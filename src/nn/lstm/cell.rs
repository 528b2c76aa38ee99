//! One step of the LSTM cell for one batch row, forward and back: the elementwise part of the
//! fused layer (the equations are in the `op` module's documentation).

use super::element::Element;

/// One step of the cell for one batch row, in one pass over the units: activates the
/// pre-activations `z = [i | f | g | o]` in place and writes `c_t`, `tanh(c_t)` and `h_t`.
/// Every unit does the same arithmetic, so in f32 the loop runs on SIMD lanes.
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
pub(super) fn cell_backward<T: Element>(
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
