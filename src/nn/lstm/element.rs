//! The element types the LSTM kernels run on, f32 and f64 ([`Element`]): their gate
//! activations and the vector-matrix products of the recurrence (forward for batches of one
//! and two, backward for one row), with the `gemm` fallbacks of those products.

use super::activation;
use super::gemv::{self, PackedColumns};
use crate::nn::matmul::{matmul, Scalar, View, ViewMut};

/// The recurrent kernel `R` (`n x G`, row-major) of one pass over a sequence, with the f32
/// kernels' packed copy of it where they run (see [`PackedColumns`]).
pub(super) struct Recurrent<'a, T> {
    /// `R` itself.
    pub rows: &'a [T],
    packed: Option<PackedColumns>,
}

impl<'a, T: Element> Recurrent<'a, T> {
    /// `rows`, an `n x g` matrix, prepared for the products of a pass: packed when `pack`
    /// (a batch of one or two, the batches the packed kernels serve).
    pub(super) fn new(rows: &'a [T], n: usize, g: usize, pack: bool) -> Self {
        Self {
            rows,
            packed: if pack { T::pack(rows, n, g) } else { None },
        }
    }
}

/// The element types the kernels run on: f32 and f64.
///
/// For f32 the activations are the vectorisable approximations of the `activation` module,
/// for f64 (the gradient checks) the standard library's functions. The recurrent products of
/// batches of one and two forward, and of one row backward, use the `gemv` kernels in f32 and
/// `gemm` otherwise.
pub(super) trait Element: Scalar {
    /// The logistic function `1 / (1 + exp(-x))`.
    fn sigmoid(self) -> Self;
    /// The hyperbolic tangent.
    fn tanh(self) -> Self;

    /// The packed copy of `r` (`n x g`) the forward kernels read, where they run.
    fn pack(_r: &[Self], _n: usize, _g: usize) -> Option<PackedColumns> {
        None
    }

    /// `z += h R` for a row vector `h` (`n`), `R` (`n x G`) and `z` (`G`).
    fn add_vec_mat(z: &mut [Self], h: &[Self], r: &Recurrent<'_, Self>) {
        gemm_add_vec_mat(z, h, r.rows);
    }

    /// [`add_vec_mat`](Self::add_vec_mat) for two rows at once (a batch of two), each row
    /// getting the sums it would get alone.
    fn add_two_vecs_mat(
        [z0, z1]: [&mut [Self]; 2],
        [h0, h1]: [&[Self]; 2],
        r: &Recurrent<'_, Self>,
    ) {
        Self::add_vec_mat(z0, h0, r);
        Self::add_vec_mat(z1, h1, r);
    }

    /// `dh = dz R^T` for a row vector `dz` (`G`), a row-major `R` (`n x G`) and `dh` (`n`).
    fn vec_mat_t(dh: &mut [Self], dz: &[Self], r: &[Self]) {
        gemm_vec_mat_t(dh, dz, r);
    }
}

/// [`Element::add_vec_mat`] with `gemm`.
fn gemm_add_vec_mat<T: Element>(z: &mut [T], h: &[T], r: &[T]) {
    let (n, g) = (h.len(), z.len());
    matmul(
        ViewMut::rows(z, 1, g, g),
        View::rows(h, 1, n, n),
        View::rows(r, n, g, g),
        true,
    );
}

/// [`Element::vec_mat_t`] with `gemm`.
fn gemm_vec_mat_t<T: Element>(dh: &mut [T], dz: &[T], r: &[T]) {
    let (n, g) = (dh.len(), dz.len());
    matmul(
        ViewMut::rows(dh, 1, n, n),
        View::rows(dz, 1, g, g),
        View::transposed(r, g, n, g),
        false,
    );
}

impl Element for f32 {
    #[inline(always)]
    fn sigmoid(self) -> Self {
        activation::sigmoid(self)
    }

    #[inline(always)]
    fn tanh(self) -> Self {
        activation::tanh(self)
    }

    fn pack(r: &[Self], n: usize, g: usize) -> Option<PackedColumns> {
        PackedColumns::new(r, n, g)
    }

    fn add_vec_mat(z: &mut [Self], h: &[Self], r: &Recurrent<'_, Self>) {
        match &r.packed {
            Some(packed) => gemv::add_vec_mat(z, h, packed),
            None => gemm_add_vec_mat(z, h, r.rows),
        }
    }

    fn add_two_vecs_mat(
        [z0, z1]: [&mut [Self]; 2],
        [h0, h1]: [&[Self]; 2],
        r: &Recurrent<'_, Self>,
    ) {
        match &r.packed {
            Some(packed) => gemv::add_two_vecs_mat([z0, z1], [h0, h1], packed),
            None => {
                gemm_add_vec_mat(z0, h0, r.rows);
                gemm_add_vec_mat(z1, h1, r.rows);
            }
        }
    }

    fn vec_mat_t(dh: &mut [Self], dz: &[Self], r: &[Self]) {
        if !gemv::vec_mat_t(dh, dz, r) {
            gemm_vec_mat_t(dh, dz, r);
        }
    }
}

impl Element for f64 {
    #[inline(always)]
    fn sigmoid(self) -> Self {
        // exp(-x) overflows to inf for very negative x, giving 1 / inf = 0: no NaN.
        1.0 / (1.0 + (-self).exp())
    }

    #[inline(always)]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
}
