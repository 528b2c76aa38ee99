//! Conversions between values given row after row and candle tensors, used by every
//! actor-critic: [`values_of`] reads a tensor out as f64 values, [`rows_tensor`] builds a
//! `(rows, row_size)` tensor of any dtype from them.

use candle_core::{CpuStorage, DType, Device, Result, Storage, Tensor};

/// The entries of an f32 or f64 tensor as f64 values, row after row.
///
/// A contiguous tensor on the CPU is read straight from its storage; `flatten_all` and
/// `to_vec1` would build two tensors first, and this is on every hot path (values, losses'
/// backward passes).
pub fn values_of(t: &Tensor) -> Result<Vec<f64>> {
    {
        let (storage, layout) = t.storage_and_layout();
        if let (Storage::Cpu(cpu), Some((start, end))) = (&*storage, layout.contiguous_offsets()) {
            match cpu {
                CpuStorage::F32(xs) => {
                    return Ok(xs[start..end].iter().map(|&x| f64::from(x)).collect())
                }
                CpuStorage::F64(xs) => return Ok(xs[start..end].to_vec()),
                _ => {}
            }
        }
    }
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
