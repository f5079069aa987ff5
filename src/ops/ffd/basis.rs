use burn::tensor::{Device, FloatDType, Tensor, TensorData};

use super::deform::{check_inputs, check_same_device_and_dtype};
use crate::geometry::{FfdLattice, Vec3};
use crate::{Error, Result};

/// The Bernstein basis of a batch of point sets, with their undeformed control points,
/// ready to be deformed by predicted offsets.
///
/// Built once per template (the basis depends only on the template points and their lattice)
/// and reused for every prediction on that template. To deform other points of the same
/// template (a denser cloud, the template mesh's vertices), build their basis with the
/// TEMPLATE's [`FfdLattice`] ([`FfdBasis::new`]), not with a lattice over those points:
/// the offsets are only meaningful relative to the lattice they were predicted for.
///
/// # Shapes
/// - basis: `[B, N, C]`, `C = (l+1)(m+1)(n+1)`; lattice points: `[B, C, 3]`
#[derive(Debug, Clone)]
pub struct FfdBasis {
    basis: Tensor<3>,
    lattice_points: Tensor<3>,
    degree: [usize; 3],
}

impl FfdBasis {
    /// The basis (batch 1) of `points` under `lattice`: the template's lattice for the
    /// template's own points, or for any other point set of the same template.
    pub fn new(lattice: &FfdLattice, points: &[Vec3], device: &Device) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::InvalidArgument("FfdBasis::new: no points to build a basis for".into()));
        }
        let basis = lattice.basis(points)?;
        Self::from_precomputed_batch(&[(*lattice, &basis)], device)
    }

    /// The basis (batch 1) of a template under the lattice over its own bounding box.
    pub fn from_template(points: &[Vec3], degree: [usize; 3], device: &Device) -> Result<Self> {
        Self::new(&FfdLattice::from_points(points, degree)?, points, device)
    }

    /// Templates `[B]` stacked into one batch, each with its own lattice. All must have the
    /// same number of points and the same degree.
    pub fn from_templates(templates: &[&[Vec3]], degree: [usize; 3], device: &Device) -> Result<Self> {
        let mut items = Vec::with_capacity(templates.len());
        for (b, pts) in templates.iter().enumerate() {
            let lattice = FfdLattice::from_points(pts, degree).map_err(|e| match e {
                Error::Geometry(m) => Error::Geometry(format!("FFD template {b}: {m}")),
                other => other,
            })?;
            items.push((lattice, lattice.basis(pts)?));
        }
        let refs: Vec<(FfdLattice, &[f32])> = items.iter().map(|(l, b)| (*l, b.as_slice())).collect();
        Self::from_precomputed_batch(&refs, device)
    }

    /// A batch from bases precomputed on the CPU (by the data pipeline with
    /// [`FfdLattice::basis`]): item `b` is `(lattice_b, basis_b)`, `basis_b` row-major `N x C`.
    /// Every item must have the same `N` and degree.
    pub fn from_precomputed_batch(items: &[(FfdLattice, &[f32])], device: &Device) -> Result<Self> {
        const OP: &str = "FfdBasis::from_precomputed_batch";
        let (first, first_basis) = items.first().ok_or_else(|| Error::shape(OP, "no items: the batch is empty"))?;
        let degree = first.degree;
        let c = first.num_control_points();
        if first_basis.is_empty() || first_basis.len() % c != 0 {
            return Err(Error::shape(
                OP,
                format!(
                    "item 0: basis has {} values, expected a positive multiple of C = {c} (degree {degree:?})",
                    first_basis.len()
                ),
            ));
        }
        let n = first_basis.len() / c;
        let mut basis = Vec::with_capacity(items.len() * n * c);
        let mut lattice_points: Vec<f32> = Vec::with_capacity(items.len() * c * 3);
        for (b, (lattice, rows)) in items.iter().enumerate() {
            if lattice.degree != degree {
                return Err(Error::shape(
                    OP,
                    format!("item {b} has degree {:?}, item 0 has {degree:?}", lattice.degree),
                ));
            }
            if rows.len() != n * c {
                return Err(Error::shape(
                    OP,
                    format!("item {b}: basis has {} values, expected N x C = {n} x {c} like item 0", rows.len()),
                ));
            }
            if let Some(i) = rows.iter().position(|v| !v.is_finite()) {
                return Err(Error::shape(OP, format!("item {b}: basis value {i} is {}", rows[i])));
            }
            basis.extend_from_slice(rows);
            lattice_points.extend(lattice.control_points().iter().flatten());
        }
        let bsz = items.len();
        Ok(FfdBasis {
            basis: Tensor::from_data(TensorData::new(basis, [bsz, n, c]), device),
            lattice_points: Tensor::from_data(TensorData::new(lattice_points, [bsz, c, 3]), device),
            degree,
        })
    }

    /// Wraps tensors built elsewhere, checking that they fit `degree`.
    ///
    /// # Shapes
    /// - `basis`: `[B, N, C]`, `lattice_points`: `[B, C, 3]`, `C = (l+1)(m+1)(n+1)`
    pub fn from_tensors(basis: Tensor<3>, lattice_points: Tensor<3>, degree: [usize; 3]) -> Result<Self> {
        const OP: &str = "FfdBasis::from_tensors";
        let c: usize = degree.iter().map(|d| d + 1).product();
        let [bb, _, cb] = basis.dims();
        let [bl, _, _] = lattice_points.dims();
        if cb != c {
            return Err(Error::shape(
                OP,
                format!("degree {degree:?} has C = {c} control points, basis is {:?}", basis.dims()),
            ));
        }
        if bb != bl {
            return Err(Error::shape(
                OP,
                format!(
                    "basis {:?} and lattice_points {:?} have different batch sizes",
                    basis.dims(),
                    lattice_points.dims()
                ),
            ));
        }
        check_inputs(OP, &basis, &lattice_points, &lattice_points)?;
        Ok(FfdBasis { basis, lattice_points, degree })
    }

    /// Bases concatenated along the batch: same `N`, degree, device and dtype.
    pub fn cat(items: Vec<FfdBasis>) -> Result<Self> {
        const OP: &str = "FfdBasis::cat";
        let first = items.first().ok_or_else(|| Error::shape(OP, "no items: the batch is empty"))?;
        let (degree, n) = (first.degree, first.num_points());
        for (b, item) in items.iter().enumerate() {
            if item.degree != degree || item.num_points() != n {
                return Err(Error::shape(
                    OP,
                    format!(
                        "item {b} has degree {:?} and N = {}, item 0 has degree {degree:?} and N = {n}",
                        item.degree,
                        item.num_points()
                    ),
                ));
            }
            let name = format!("item {b}");
            check_same_device_and_dtype(OP, &[("item 0", &first.basis), (&name, &item.basis)])?;
        }
        let (bases, lattices): (Vec<_>, Vec<_>) = items.into_iter().map(|i| (i.basis, i.lattice_points)).unzip();
        Ok(FfdBasis { basis: Tensor::cat(bases, 0), lattice_points: Tensor::cat(lattices, 0), degree })
    }

    /// Deforms the points by `offsets` `[B, C, 3]` (flattened control order): see [`ffd_deform`](super::ffd_deform).
    ///
    /// # Shapes
    /// - `offsets`: `[B, C, 3]` (batch 1 broadcasts; this basis may also have batch 1)
    /// - output: `[B, N, 3]`
    pub fn deform(&self, offsets: Tensor<3>) -> Result<Tensor<3>> {
        super::ffd_deform(self.basis.clone(), self.lattice_points.clone(), offsets)
    }

    /// Deforms the points by grid-shaped `offsets` (as a 3D decoder outputs them).
    ///
    /// # Shapes
    /// - `offsets`: `[B, l+1, m+1, n+1, 3]` indexed `[b, i, j, k, xyz]`
    /// - output: `[B, N, 3]`
    pub fn deform_grid(&self, offsets: Tensor<5>) -> Result<Tensor<3>> {
        let [b, ni, nj, nk, x] = offsets.dims();
        let want = self.degree.map(|d| d + 1);
        if [ni, nj, nk] != want || x != 3 {
            return Err(Error::shape(
                "FfdBasis::deform_grid",
                format!(
                    "degree {:?} needs offsets [B, {}, {}, {}, 3], got {:?}",
                    self.degree,
                    want[0],
                    want[1],
                    want[2],
                    offsets.dims()
                ),
            ));
        }
        self.deform(offsets.reshape([b, ni * nj * nk, 3]))
    }

    /// The same basis on another device (for example the autodiff device of the offsets).
    pub fn to_device(&self, device: &Device) -> Self {
        FfdBasis {
            basis: self.basis.clone().to_device(device),
            lattice_points: self.lattice_points.clone().to_device(device),
            degree: self.degree,
        }
    }

    /// The same basis in another float dtype (f64 for gradient checks).
    pub fn cast(&self, dtype: FloatDType) -> Self {
        FfdBasis {
            basis: self.basis.clone().cast(dtype),
            lattice_points: self.lattice_points.clone().cast(dtype),
            degree: self.degree,
        }
    }

    /// `[B, N, C]`.
    pub fn basis(&self) -> &Tensor<3> {
        &self.basis
    }

    /// The undeformed control points, `[B, C, 3]`.
    pub fn lattice_points(&self) -> &Tensor<3> {
        &self.lattice_points
    }

    /// The lattice degree `(l, m, n)`.
    pub fn degree(&self) -> [usize; 3] {
        self.degree
    }

    /// B, the items of the basis.
    pub fn batch_size(&self) -> usize {
        self.basis.dims()[0]
    }

    /// N, the points per item.
    pub fn num_points(&self) -> usize {
        self.basis.dims()[1]
    }

    /// C = `(l+1)(m+1)(n+1)`, the control points.
    pub fn num_control_points(&self) -> usize {
        self.basis.dims()[2]
    }
}
