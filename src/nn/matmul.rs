//! A bounds-checked, single-threaded matrix product over strided views of slices, on top of
//! the `gemm` crate (the one candle itself uses on the CPU).
//!
//! The fused LSTM and dense layers multiply sub-matrices of larger buffers: the rows of one time
//! step inside a `(batch * time, 4 * units)` buffer, or a matrix read transposed. A [`View`] names such a
//! sub-matrix by its shape and its row and column strides, so a transpose is just swapped
//! strides and nothing is copied. `gemm::gemm` takes raw pointers; [`matmul`] checks every
//! view against its slice first, which is what makes the call sound.
//!
//! Small products (the book's 30-unit layers on a batch of one or two) skip `gemm`, whose
//! set-up took longer than the arithmetic, for plain loops over the checked views (see
//! [`matmul`] for which).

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

/// The largest right-hand side, in elements, that [`matmul`] multiplies with plain loops when
/// it is read row by row.
const SMALL_RHS: usize = 2048;

/// The largest product, in multiply-adds, that [`matmul`] computes as plain dot products.
const SMALL_DOTS: usize = 1024;

/// `dst = lhs @ rhs`, or `dst += lhs @ rhs` when `accumulate`, on one thread.
///
/// A row-major `rhs` of at most [`SMALL_RHS`] elements (a small layer's weights, whatever the
/// batch) is multiplied with plain loops: the choice does not depend on the number of rows,
/// so each row of the result is the same, to the bit, whether it is computed alone or in a
/// batch (a batched evaluation scores exactly what one episode after another does). Other
/// products of at most [`SMALL_DOTS`] multiply-adds are plain dot products; the rest go to
/// `gemm`.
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
    let (m, n, k) = (dst.rows, dst.cols, lhs.cols);
    if (rhs.col_stride == 1 && k * n <= SMALL_RHS) || m * n * k <= SMALL_DOTS {
        small_matmul(dst, lhs, rhs, accumulate);
        return;
    }
    // `gemm` computes dst := alpha * dst + beta * lhs @ rhs, reading dst only when asked.
    let (alpha, beta) = (T::one(), T::one());
    // SAFETY: the three views were checked against their slices when built, so every element
    // gemm reads or writes is in bounds; `dst` is borrowed mutably, so it overlaps neither
    // operand, and its elements are distinct (row stride >= columns). `T` is a `Scalar`, so f32 or
    // f64, which gemm supports, and it runs on this thread only.
    unsafe {
        gemm::gemm(
            dst.rows,
            dst.cols,
            lhs.cols,
            dst.data.as_mut_ptr(),
            dst.col_stride as isize,
            dst.row_stride as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.col_stride as isize,
            lhs.row_stride as isize,
            rhs.data.as_ptr(),
            rhs.col_stride as isize,
            rhs.row_stride as isize,
            alpha,
            beta,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// [`matmul`] as plain loops, for small products. With `rhs` and `dst` in row-major order
/// (the forward pass `x W`, the weight gradient `x^T dz`) each row of `dst` gathers rows of
/// `rhs` scaled by one element of `lhs`, an inner loop over contiguous slices that the compiler
/// vectorises; otherwise (`dz W^T`) each element is a dot product.
fn small_matmul<T: Scalar>(
    dst: ViewMut<'_, T>,
    lhs: View<'_, T>,
    rhs: View<'_, T>,
    accumulate: bool,
) {
    let (m, n, k) = (dst.rows, dst.cols, lhs.cols);
    let at = |v: &View<'_, T>, r: usize, c: usize| v.data[r * v.row_stride + c * v.col_stride];
    if rhs.col_stride == 1 {
        for r in 0..m {
            let out = &mut dst.data[r * dst.row_stride..][..n];
            if !accumulate {
                out.fill(T::zero());
            }
            for j in 0..k {
                let a = at(&lhs, r, j);
                let row = &rhs.data[j * rhs.row_stride..][..n];
                for (o, &b) in out.iter_mut().zip(row) {
                    *o += a * b;
                }
            }
        }
    } else {
        for r in 0..m {
            for c in 0..n {
                let mut sum = T::zero();
                for j in 0..k {
                    sum += at(&lhs, r, j) * at(&rhs, j, c);
                }
                let o = &mut dst.data[r * dst.row_stride + c];
                *o = if accumulate { *o + sum } else { sum };
            }
        }
    }
}
