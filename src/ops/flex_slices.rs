//! Plain `f32` slices of flex tensors, for the host loops of the backend extensions
//! (`conv::direct`, `activation`).

use burn::backend::flex::FlexTensor;
use burn::tensor::DType;

/// The flex tensor, contiguous, when it holds f32 (the host loops' type); `None` for another dtype.
pub(crate) fn contiguous_f32(t: &FlexTensor) -> Option<FlexTensor> {
    (t.dtype() == DType::F32).then(|| t.to_contiguous())
}

/// The values of a tensor [`contiguous_f32`] returned, without a copy.
pub(crate) fn values(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>().expect("a contiguous f32 tensor")
}
