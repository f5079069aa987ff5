//! Trivariate Bernstein free-form deformation (Sederberg & Parry 1986) on tensors.
//!
//! `p' = B (P + D)`: `B` is the `[N, C]` Bernstein basis of the template points under the
//! template's control lattice ([`FfdLattice`](crate::geometry::FfdLattice), computed on the
//! CPU, once per template), `P` the `[C, 3]` undeformed control points and `D` the `[C, 3]`
//! offsets a network predicts. Conventions (box, control order, extrapolation outside the
//! box) are documented on [`FfdLattice`](crate::geometry::FfdLattice).
//!
//! ```no_run
//! # use deformnet::{geometry::FfdLattice, ops::ffd::FfdBasis};
//! # use burn::tensor::{Device, Tensor};
//! # fn f(template: &[[f32; 3]], mesh_vertices: &[[f32; 3]], dp: Tensor<5>, dev: &Device) -> deformnet::Result<()> {
//! let lattice = FfdLattice::from_points(template, [3, 3, 3])?;
//! let basis = FfdBasis::new(&lattice, template, dev)?;        // once per template
//! let deformed = basis.deform_grid(dp.clone())?;               // [1, N, 3], differentiable in dp
//! let mesh = FfdBasis::new(&lattice, mesh_vertices, dev)?;    // same lattice, other points
//! let deformed_mesh_vertices = mesh.deform_grid(dp)?;
//! # Ok(()) }
//! ```

mod basis;
mod deform;

pub use basis::FfdBasis;
pub use deform::{ffd_deform, ffd_deform_grid, ffd_displace_grid};

#[cfg(test)]
mod tests;
