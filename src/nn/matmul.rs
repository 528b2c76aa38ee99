//! A bounds-checked, single-threaded matrix product over strided views of slices, on top of
//! the `gemm` crate (the one candle itself uses on the CPU).
//!
//! The fused LSTM and dense layers multiply sub-matrices of larger buffers: the rows of one time
//! step inside a `(batch * time, 4 * units)` buffer, or a matrix read transposed. A [`View`] names such a
//! sub-matrix by its shape and its row and column strides, so a transpose is just swapped
//! strides and nothing is copied. `gemm::gemm` takes raw pointers; [`matmul`] checks every
//! view against its slice first, which is what makes the call sound.
//!
//! The fused dense layer calls `gemm` exactly as candle's own matrix product does (same
//! strides, destination not read), so that its results are candle's to the bit.

use candle_core::WithDType;

/// The element types [`matmul`] multiplies: f32 and f64, both of which `gemm` supports.
pub(crate) trait Scalar: WithDType {}

impl Scalar for f32 {}

impl Scalar for f64 {}

/// A read-only `rows x cols` matrix whose element `(r, c)` is `data[r * row_stride + c *
/// col_stride]`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct View<'a, T> {
    data: &'a [T],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

/// A writable `rows x cols` matrix, laid out like a [`View`].
#[derive(Debug)]
pub(crate) struct ViewMut<'a, T> {
    data: &'a mut [T],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

/// Whether every element of a `rows x cols` strided matrix lies inside a slice of `len`.
fn fits(len: usize, rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> bool {
    rows == 0 || cols == 0 || (rows - 1) * row_stride + (cols - 1) * col_stride < len
}

impl<'a, T> View<'a, T> {
    /// The row-major `rows x cols` matrix at the start of `data`, rows `row_stride` apart.
    pub(crate) fn rows(data: &'a [T], rows: usize, cols: usize, row_stride: usize) -> Self {
        Self::strided(data, rows, cols, row_stride, 1)
    }

    /// The transpose of the row-major `cols x rows` matrix at the start of `data`, whose rows
    /// are `row_stride` apart: a `rows x cols` matrix.
    pub(crate) fn transposed(data: &'a [T], rows: usize, cols: usize, row_stride: usize) -> Self {
        Self::strided(data, rows, cols, 1, row_stride)
    }

    fn strided(
        data: &'a [T],
        rows: usize,
        cols: usize,
        row_stride: usize,
        col_stride: usize,
    ) -> Self {
        assert!(
            fits(data.len(), rows, cols, row_stride, col_stride),
            "matrix view {rows}x{cols} (strides {row_stride}, {col_stride}) exceeds its {} elements",
            data.len()
        );
        Self {
            data,
            rows,
            cols,
            row_stride,
            col_stride,
        }
    }
}

impl<'a, T> ViewMut<'a, T> {
    /// The row-major `rows x cols` matrix at the start of `data`, rows `row_stride` apart
    /// (`row_stride >= cols`, so no two elements share memory).
    pub(crate) fn rows(data: &'a mut [T], rows: usize, cols: usize, row_stride: usize) -> Self {
        assert!(
            (rows <= 1 || row_stride >= cols) && fits(data.len(), rows, cols, row_stride, 1),
            "matrix view {rows}x{cols} (row stride {row_stride}) exceeds its {} elements",
            data.len()
        );
        Self {
            data,
            rows,
            cols,
            row_stride,
            col_stride: 1,
        }
    }
}

/// `dst = lhs @ rhs`, or `dst += lhs @ rhs` when `accumulate`, on one thread.
///
/// Panics if the shapes do not chain; the callers derive every shape from validated
/// dimensions, so that would be a bug in this module.
pub(crate) fn matmul<T: Scalar>(
    dst: ViewMut<'_, T>,
    lhs: View<'_, T>,
    rhs: View<'_, T>,
    accumulate: bool,
) {
    assert!(
        dst.rows == lhs.rows && lhs.cols == rhs.rows && dst.cols == rhs.cols,
        "matmul shapes {}x{} = {}x{} @ {}x{}",
        dst.rows,
        dst.cols,
        lhs.rows,
        lhs.cols,
        rhs.rows,
        rhs.cols
    );
    // SAFETY: the three views were checked against their slices when built, so every element
    // gemm reads or writes is in bounds; `dst` is borrowed mutably, so it overlaps neither
    // operand, and its elements are distinct (row stride >= columns).
    unsafe {
        gemm_into(
            dst.data.as_mut_ptr(),
            (dst.row_stride, dst.col_stride),
            lhs,
            rhs,
            accumulate,
        )
    };
}

/// `dst = lhs @ rhs`, or `dst += lhs @ rhs` when `accumulate`, through `gemm` on one thread;
/// `dst` is a `lhs.rows x rhs.cols` matrix with the given (row, column) strides.
///
/// # Safety
///
/// Every element of `dst` at those strides must be valid for writes (and, when
/// `accumulate`, initialised), distinct from the others, and outside both operands.
unsafe fn gemm_into<T: Scalar>(
    dst: *mut T,
    (row_stride, col_stride): (usize, usize),
    lhs: View<'_, T>,
    rhs: View<'_, T>,
    accumulate: bool,
) {
    // `gemm` computes dst := alpha * dst + beta * lhs @ rhs, reading dst only when asked.
    // Without accumulation alpha is zero, as candle's own product passes it.
    let alpha = if accumulate { T::one() } else { T::zero() };
    // SAFETY: the caller vouches for `dst`; the operands are checked views. `T` is a
    // `Scalar`, so f32 or f64, which gemm supports, and it runs on this thread only.
    unsafe {
        gemm::gemm(
            lhs.rows,
            rhs.cols,
            lhs.cols,
            dst,
            col_stride as isize,
            row_stride as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.col_stride as isize,
            lhs.row_stride as isize,
            rhs.data.as_ptr(),
            rhs.col_stride as isize,
            rhs.row_stride as isize,
            alpha,
            T::one(),
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `lhs @ rhs` in a new row-major buffer: what [`matmul`] writes into a zeroed one without
/// accumulating, but `gemm` writes the fresh memory directly, with no zeroing pass first (for
/// the fused dense layer's batches that pass was a twentieth of an A2C update).
pub(crate) fn product<T: Scalar>(lhs: View<'_, T>, rhs: View<'_, T>) -> Vec<T> {
    assert!(
        lhs.cols == rhs.rows,
        "matmul shapes {}x{} @ {}x{}",
        lhs.rows,
        lhs.cols,
        rhs.rows,
        rhs.cols
    );
    let (rows, cols) = (lhs.rows, rhs.cols);
    let mut out = Vec::with_capacity(rows * cols);
    // SAFETY: the destination is the buffer's capacity, `rows * cols` elements in row-major
    // order, borrowed by no one. Without accumulation gemm reads nothing there and writes
    // every element, `lhs @ rhs` (zero when the inner dimension is 0), so the first
    // `rows * cols` elements are initialised when `set_len` marks them so.
    unsafe {
        gemm_into(out.as_mut_ptr(), (cols, 1), lhs, rhs, false);
        out.set_len(rows * cols);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_product_has_the_bits_of_one_written_into_zeros() {
        // Shapes across gemm's kernels (tiles of 16 x 6, a remainder, one row, no inner
        // dimension), with a transposed operand as the fused layers read them.
        let values = |n: usize, seed: f32| -> Vec<f32> {
            (0..n).map(|i| ((i as f32 + seed) * 0.61).sin()).collect()
        };
        for (rows, inner, cols) in [(160, 64, 64), (1, 3, 64), (37, 5, 7), (4, 0, 3)] {
            let lhs_t = values(inner * rows, 0.5);
            let rhs = values(inner * cols, 1.5);
            let lhs = View::transposed(&lhs_t, rows, inner, rows);
            let rhs = View::rows(&rhs, inner, cols, cols);
            let mut zeroed = vec![0.0f32; rows * cols];
            matmul(
                ViewMut::rows(&mut zeroed, rows, cols, cols),
                lhs,
                rhs,
                false,
            );
            assert_eq!(product(lhs, rhs), zeroed, "{rows}x{inner}x{cols}");
        }
    }
}
