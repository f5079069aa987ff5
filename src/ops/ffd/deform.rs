use burn::tensor::Tensor;

use crate::{Error, Result};

/// Free-form deformation `p' = basis (P + D)`: each output point is the Bernstein-weighted
/// sum of the displaced control points.
///
/// The gradient w.r.t. `offsets` is `basis^T G` for an upstream gradient `G`; burn's
/// autodiff through the batched matmul and the add gives exactly that (checked against
/// independent reference gradients in the tests). Nothing is computed for `basis` or
/// `lattice_points` unless they are tracked.
///
/// # Shapes
/// - `basis`: `[B, N, C]` (or `[1, N, C]`: one template shared by the batch), rows from
///   [`FfdLattice::basis`](crate::geometry::FfdLattice::basis)
/// - `lattice_points`: `[B, C, 3]` (or `[1, C, 3]`), the undeformed control points `P`
/// - `offsets`: `[B, C, 3]` (or `[1, C, 3]`), the control-point offsets `D`
/// - output: `[B, N, 3]`
///
/// `B` is the largest of the three batch sizes; each must be 1 or `B`. The three tensors
/// must share a device (autodiff included) and a float dtype. Values are not read back
/// (that would stall the device): a NaN in `offsets` gives NaN in every point it weights.
pub fn ffd_deform(basis: Tensor<3>, lattice_points: Tensor<3>, offsets: Tensor<3>) -> Result<Tensor<3>> {
    check_inputs("ffd_deform", &basis, &lattice_points, &offsets)?;
    Ok(basis.matmul(lattice_points + offsets))
}

/// [`ffd_deform`] with the offsets as a lattice grid, as a 3D decoder outputs them.
///
/// # Shapes
/// - `basis`: `[B, N, C]`, `lattice_points`: `[B, C, 3]` (batch 1 broadcasts, as in [`ffd_deform`])
/// - `offsets`: `[B, l+1, m+1, n+1, 3]` indexed `[b, i, j, k, xyz]`, flattened to
///   `c = i*(m+1)(n+1) + j*(n+1) + k`; `(l+1)(m+1)(n+1)` must equal `C`
/// - output: `[B, N, 3]`
///
/// Only the product of the lattice sizes can be checked here; [`FfdBasis::deform_grid`](super::FfdBasis::deform_grid)
/// also checks each size against the degree.
pub fn ffd_deform_grid(basis: Tensor<3>, lattice_points: Tensor<3>, offsets: Tensor<5>) -> Result<Tensor<3>> {
    let [b, ni, nj, nk, coords] = offsets.dims();
    if coords != 3 {
        return Err(Error::shape(
            "ffd_deform_grid",
            format!("offsets must be [B, l+1, m+1, n+1, 3], got {:?}", offsets.dims()),
        ));
    }
    let flat = offsets.reshape([b, ni * nj * nk, 3]);
    check_inputs("ffd_deform_grid", &basis, &lattice_points, &flat)?;
    Ok(basis.matmul(lattice_points + flat))
}

/// [`ffd_deform_grid`] for templates whose points are known: `p' = p + basis D`, since
/// `basis P = p` exactly (Bernstein polynomials reproduce linear functions, inside the
/// lattice's box and outside it). The training batches carry the points and the basis but
/// not the lattice, and this form needs one add instead of rebuilding `P`.
///
/// # Shapes
/// - `points`: `[B, N, 3]` the template points the basis rows belong to
/// - `basis`: `[B, N, C]`
/// - `offsets`: `[B, l+1, m+1, n+1, 3]` indexed `[b, i, j, k, xyz]` with `(l+1)(m+1)(n+1) = C`
/// - output: `[B, N, 3]`
pub fn ffd_displace_grid(points: Tensor<3>, basis: Tensor<3>, offsets: Tensor<5>) -> Result<Tensor<3>> {
    const OP: &str = "ffd_displace_grid";
    let [b, ni, nj, nk, coords] = offsets.dims();
    let [bb, n, c] = basis.dims();
    if coords != 3 || points.dims() != [bb, n, 3] || bb != b || ni * nj * nk != c {
        return Err(Error::shape(
            OP,
            format!(
                "expected points [B, N, 3], basis [B, N, C] and offsets [B, l+1, m+1, n+1, 3] with (l+1)(m+1)(n+1) = C; \
                 got points {:?}, basis {:?}, offsets {:?}",
                points.dims(),
                basis.dims(),
                offsets.dims()
            ),
        ));
    }
    let flat = offsets.reshape([b, c, 3]);
    check_same_device_and_dtype(OP, &[("points", &points), ("basis", &basis), ("offsets", &flat)])?;
    Ok(points + basis.matmul(flat))
}

pub(super) fn check_inputs(
    op: &'static str,
    basis: &Tensor<3>,
    lattice_points: &Tensor<3>,
    offsets: &Tensor<3>,
) -> Result<()> {
    let [bb, n, c] = basis.dims();
    let [bl, cl, xl] = lattice_points.dims();
    let [bo, co, xo] = offsets.dims();
    let shapes = || {
        format!("basis {:?}, lattice_points {:?}, offsets {:?}", basis.dims(), lattice_points.dims(), offsets.dims())
    };
    if n == 0 || c == 0 {
        return Err(Error::shape(op, format!("basis must be [B, N, C] with N, C > 0, got {:?}", basis.dims())));
    }
    if xl != 3 || xo != 3 {
        return Err(Error::shape(
            op,
            format!("lattice_points and offsets must be [B, C, 3] (x, y, z), got {}", shapes()),
        ));
    }
    if cl != c || co != c {
        return Err(Error::shape(
            op,
            format!(
                "the basis has C = {c} control points, so lattice_points and offsets must be [B, {c}, 3]; got {}",
                shapes()
            ),
        ));
    }
    let batch = bb.max(bl).max(bo);
    if batch == 0 || [bb, bl, bo].iter().any(|&x| x != 1 && x != batch) {
        return Err(Error::shape(
            op,
            format!("batch sizes must each be 1 or the common batch size B = {batch}, got {}", shapes()),
        ));
    }
    check_same_device_and_dtype(op, &[("basis", basis), ("lattice_points", lattice_points), ("offsets", offsets)])
}

/// All tensors on one device (autodiff included: mixing tracked and untracked devices
/// panics inside burn) and of one dtype (matmul needs it).
pub(super) fn check_same_device_and_dtype(op: &'static str, tensors: &[(&str, &Tensor<3>)]) -> Result<()> {
    let Some((name0, t0)) = tensors.first() else { return Ok(()) };
    let (d0, dtype0) = (t0.device(), t0.dtype());
    for (name, t) in &tensors[1..] {
        let d = t.device();
        if d != d0 || d.is_autodiff() != d0.is_autodiff() {
            return Err(Error::shape(
                op,
                format!(
                    "tensors must share one device: {name0} is on {d0:?} (autodiff {}), {name} on {d:?} (autodiff {}); \
                     move the FfdBasis with to_device",
                    d0.is_autodiff(),
                    d.is_autodiff()
                ),
            ));
        }
        if t.dtype() != dtype0 {
            return Err(Error::shape(
                op,
                format!("tensors must share one float dtype: {name0} is {dtype0:?}, {name} is {:?}", t.dtype()),
            ));
        }
    }
    Ok(())
}
