//! Reading the CPU storage of candle tensors inside the fused operations (the LSTM and the
//! dense layer), with errors that name the operation and the argument.

use candle_core::{CpuStorage, Error, Layout, Result, Storage, WithDType};

/// The contiguous elements of a CPU storage under `layout`, checked to number `expected`;
/// `op` and `what` name the operation and the argument in errors.
pub(crate) fn cpu_slice<'a, T: WithDType>(
    storage: &'a CpuStorage,
    layout: &Layout,
    expected: usize,
    op: &str,
    what: &str,
) -> Result<&'a [T]> {
    let (start, end) = layout
        .contiguous_offsets()
        .ok_or_else(|| Error::Msg(format!("{op}: the {what} is not contiguous")))?;
    if end - start != expected {
        return Err(Error::Msg(format!(
            "{op}: the {what} has {} elements, expected {expected}",
            end - start
        )));
    }
    Ok(&T::cpu_storage_as_slice(storage)?[start..end])
}

/// [`cpu_slice`] of a tensor's storage (as `Tensor::storage_and_layout` gives it, in a
/// backward pass), which must be on the CPU.
pub(crate) fn storage_slice<'a, T: WithDType>(
    storage: &'a Storage,
    layout: &Layout,
    expected: usize,
    op: &str,
    what: &str,
) -> Result<&'a [T]> {
    match storage {
        Storage::Cpu(cpu) => cpu_slice(cpu, layout, expected, op, what),
        _ => Err(Error::Msg(format!("{op}: the {what} is not on the CPU"))),
    }
}
