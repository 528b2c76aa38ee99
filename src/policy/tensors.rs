//! Conversions between values given row after row and candle tensors, used by every
//! actor-critic: [`values_of`] reads a tensor out as f64 values, [`rows_tensor`] builds a
//! `(rows, row_size)` tensor of any dtype from them.

use candle_core::{DType, Device, Result, Tensor};

/// The entries of an f32 or f64 tensor as f64 values, row after row.
pub fn values_of(t: &Tensor) -> Result<Vec<f64>> {
    match t.dtype() {
        DType::F32 => Ok(t
            .flatten_all()?
            .to_vec1::<f32>()?
            .into_iter()
            .map(f64::from)
            .collect()),
        _ => t.to_dtype(DType::F64)?.flatten_all()?.to_vec1(),
    }
}

/// A `(rows, row_size)` tensor of `dtype` from values given row after row.
pub fn rows_tensor(
    values: &[f64],
    row_size: usize,
    dtype: DType,
    device: &Device,
) -> Result<Tensor> {
    let shape = (values.len() / row_size, row_size);
    match dtype {
        // One tensor operation instead of two (a conversion): this is on every hot path.
        DType::F32 => {
            let values: Vec<f32> = values.iter().map(|&x| x as f32).collect();
            Tensor::from_vec(values, shape, device)
        }
        dtype => Tensor::from_slice(values, shape, device)?.to_dtype(dtype),
    }
}
