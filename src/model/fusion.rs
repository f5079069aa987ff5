use burn::tensor::Tensor;

/// Joins a per-item feature vector (the image code) to a channels-last volume (the coarsest
/// voxel level) by tiling the vector over every cell and concatenating the channels, volume
/// first.
///
/// # Shapes
/// - `volume`: `[B, D, H, W, C]`, `feature`: `[B, F]`
/// - output: `[B, D, H, W, C + F]`; `output[b, .., C + f] = feature[b, f]` at every cell
pub fn fuse_tiled(volume: Tensor<5>, feature: Tensor<2>) -> Tensor<5> {
    let [b, d, h, w, _] = volume.dims();
    let [_, f] = feature.dims();
    let tiled = feature.reshape([b, 1, 1, 1, f]).expand([b, d, h, w, f]);
    Tensor::cat(vec![volume, tiled], 4)
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;

    #[test]
    fn feature_is_tiled_after_the_volume_channels() {
        let device = Device::flex();
        let volume: Vec<f32> = (0..2 * 8).map(|v| v as f32).collect();
        let volume = Tensor::<5>::from_data(TensorData::new(volume, [2, 2, 2, 2, 1]), &device);
        let feature = Tensor::<2>::from_data(TensorData::new(vec![100.0f32, 101.0, 200.0, 201.0], [2, 2]), &device);
        let out = fuse_tiled(volume, feature);
        assert_eq!(out.dims(), [2, 2, 2, 2, 3]);
        let v = out.try_into_vec_as::<f32>().unwrap();
        let mut want = Vec::new();
        for b in 0..2 {
            for i in 0..8 {
                want.push((b * 8 + i) as f32);
                want.extend((0..2).map(|f| 100.0 * (b + 1) as f32 + f as f32));
            }
        }
        assert_eq!(v, want);
    }

    #[test]
    fn gradient_of_the_tiled_feature_sums_over_the_cells() {
        let device = Device::flex().autodiff();
        let volume = Tensor::<5>::zeros([1, 2, 2, 2, 1], &device).require_grad();
        let feature = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 2.0], [1, 2]), &device).require_grad();
        let grads = fuse_tiled(volume.clone(), feature.clone()).sum().backward();
        assert_eq!(feature.grad(&grads).unwrap().try_into_vec_as::<f32>().unwrap(), vec![8.0, 8.0]);
        assert_eq!(volume.grad(&grads).unwrap().try_into_vec_as::<f32>().unwrap(), vec![1.0; 8]);
    }
}
