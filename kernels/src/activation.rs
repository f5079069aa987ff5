//! Elementwise activation gradients, vectorized (the main crate's dev profile would leave the
//! select scalar).

use rayon::prelude::*;

/// Values per task: large enough that the threads' start-up does not dominate small tensors.
const CHUNK: usize = 1 << 14;

/// `grad * (x >= 0 ? 1 : slope)`, the input gradient of LeakyReLU (1 at x = 0, as burn's).
///
/// # Panics
/// When `x` and `grad` differ in length.
pub fn leaky_relu_input_grad(x: &[f32], grad: &[f32], slope: f32) -> Vec<f32> {
    assert_eq!(x.len(), grad.len(), "leaky_relu_input_grad: x and grad lengths");
    let mut out = vec![0.0f32; x.len()];
    out.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK))
        .zip(grad.par_chunks(CHUNK))
        .for_each(|((out, x), grad)| scale_run(out, x, grad, slope));
    out
}

/// One task's share. A function of its own, with the slope by value: inside the closure LLVM
/// would reload the slope through its captured reference after every store and leave the loop
/// scalar.
#[inline(never)]
fn scale_run(out: &mut [f32], x: &[f32], grad: &[f32], slope: f32) {
    let n = out.len();
    let (x, grad) = (&x[..n], &grad[..n]);
    for i in 0..n {
        out[i] = grad[i] * if x[i] >= 0.0 { 1.0 } else { slope };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_the_negative_side_only() {
        let x: Vec<f32> = (0..CHUNK + 37).map(|i| (i % 7) as f32 - 3.0).collect();
        let grad: Vec<f32> = (0..x.len()).map(|i| i as f32 * 0.5).collect();
        let out = leaky_relu_input_grad(&x, &grad, 0.2);
        for ((o, x), g) in out.iter().zip(&x).zip(&grad) {
            let want = if *x < 0.0 { 0.2 * g } else { *g };
            assert_eq!(*o, want, "x = {x}");
        }
    }
}
