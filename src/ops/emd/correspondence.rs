//! Precomputed correspondences, as in the paper: the exact EMD matching between a template
//! (undeformed) and its ground truth, computed once, cached on disk, and reused as a fixed
//! matching by the training loss.

use std::path::Path;

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::assignment::check_permutation;
use super::exact::emd_exact;
use crate::geometry::Vec3;
use crate::{Error, Result};

/// A fixed bijection template point `i` -> target point `matching[i]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EmdCorrespondence {
    matching: Vec<usize>,
}

impl EmdCorrespondence {
    /// The exact EMD matching ([`emd_exact`]) from `template` to `target`.
    pub fn compute(template: &[Vec3], target: &[Vec3]) -> Result<Self> {
        Ok(EmdCorrespondence { matching: emd_exact(template, target)?.matching })
    }

    /// Wraps a matching; fails unless it is a permutation of `0..len`.
    pub fn from_matching(matching: Vec<usize>) -> Result<Self> {
        if matching.is_empty() {
            return Err(Error::shape("EmdCorrespondence", "empty matching"));
        }
        check_permutation("EmdCorrespondence", &matching, matching.len())?;
        Ok(EmdCorrespondence { matching })
    }

    /// `matching[i]`: the target point matched to template point `i`.
    pub fn matching(&self) -> &[usize] {
        &self.matching
    }

    /// Number of pairs (points of either cloud).
    pub fn len(&self) -> usize {
        self.matching.len()
    }

    /// Always false: a correspondence has at least one pair.
    pub fn is_empty(&self) -> bool {
        self.matching.is_empty()
    }

    /// Writes the matching as a 1-D `.npy` of int64 (`<i8`), atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let indices: Vec<i64> = self.matching.iter().map(|&j| j as i64).collect();
        crate::io::write_npy_i64(path, &[indices.len()], &indices)
    }

    /// Reads a matching written by [`save`](Self::save) (a 1-D int64 `.npy` holding a
    /// permutation).
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let npy = crate::io::read_npy_i64(path)?;
        if npy.shape.len() != 1 {
            return Err(Error::format(path, format!("expected a 1-D matching, got shape {:?}", npy.shape)));
        }
        let matching = npy.data.iter().map(|&j| usize::try_from(j).unwrap_or(usize::MAX)).collect();
        Self::from_matching(matching).map_err(|e| e.in_file(path))
    }

    /// The cached matching at `path` if present, else computes it and writes it there.
    /// A cached matching of another size is an error (delete the file to recompute).
    pub fn load_or_compute(path: impl AsRef<Path>, template: &[Vec3], target: &[Vec3]) -> Result<Self> {
        let path = path.as_ref();
        if path.exists() {
            let c = Self::load(path)?;
            if c.len() != template.len() || c.len() != target.len() {
                return Err(Error::format(
                    path,
                    format!(
                        "cached matching has {} pairs but the clouds have {} and {} points; delete it to recompute",
                        c.len(),
                        template.len(),
                        target.len()
                    ),
                ));
            }
            return Ok(c);
        }
        let c = Self::compute(template, target)?;
        c.save(path)?;
        Ok(c)
    }

    /// Stacks one correspondence per batch item into the index tensor [`emd_loss`](super::emd_loss) takes.
    ///
    /// # Shapes
    /// - output: `[B, N]` with `B = items.len()`, `N` the common length
    pub fn batch_tensor(items: &[EmdCorrespondence], device: &Device) -> Result<Tensor<2, Int>> {
        let Some(first) = items.first() else {
            return Err(Error::shape("EmdCorrespondence::batch_tensor", "no correspondences to stack"));
        };
        let n = first.len();
        if let Some(k) = items.iter().position(|c| c.len() != n) {
            return Err(Error::shape(
                "EmdCorrespondence::batch_tensor",
                format!("item {k} has {} pairs, item 0 has {n}", items[k].len()),
            ));
        }
        let flat: Vec<i64> = items.iter().flat_map(|c| c.matching.iter().map(|&j| j as i64)).collect();
        Ok(Tensor::from_data(TensorData::new(flat, [items.len(), n]), device))
    }
}

#[cfg(test)]
mod tests {
    use super::super::reference::*;
    use super::*;
    use crate::ops::BatchReduction;

    #[test]
    fn computes_the_refdata_assignment() {
        let (n, sum_ref) = REF_SUMS[0];
        let x = ref_points(&format!("emd_{n}_x.npy"));
        let y = ref_points(&format!("emd_{n}_y.npy"));
        let c = EmdCorrespondence::compute(&x, &y).unwrap();
        assert!(is_permutation(c.matching()));
        assert!((matching_cost(&x, &y, c.matching()) - sum_ref).abs() <= 1e-6 * sum_ref);
    }

    #[test]
    fn save_load_round_trip_as_int64_npy() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/corr.npy");
        let c = EmdCorrespondence::compute(&random_cloud(40, 1), &random_cloud(40, 2)).unwrap();
        c.save(&path).unwrap();
        // Read it back independently: a 1-D little-endian int64 array.
        let bytes = std::fs::read(&path).unwrap();
        let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
        assert_eq!(npy.shape(), &[40]);
        assert_eq!(npy.dtype(), npyz::DType::Plain("<i8".parse().unwrap()));
        let raw: Vec<i64> = npy.into_vec().unwrap();
        assert_eq!(raw, c.matching().iter().map(|&j| j as i64).collect::<Vec<_>>());
        assert_eq!(EmdCorrespondence::load(&path).unwrap(), c);
    }

    #[test]
    fn load_or_compute_uses_the_cache() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.npy");
        let (x, y) = (random_cloud(30, 3), random_cloud(30, 4));
        let computed = EmdCorrespondence::load_or_compute(&path, &x, &y).unwrap();
        assert!(path.exists());
        assert_eq!(computed, EmdCorrespondence::compute(&x, &y).unwrap());
        // A different (valid) file in its place is what comes back: it is read, not recomputed.
        let reversed = EmdCorrespondence::from_matching((0..30).rev().collect()).unwrap();
        reversed.save(&path).unwrap();
        assert_eq!(EmdCorrespondence::load_or_compute(&path, &x, &y).unwrap(), reversed);
        let e = EmdCorrespondence::load_or_compute(&path, &x[..20], &y[..20]).unwrap_err().to_string();
        assert!(e.contains("c.npy") && e.contains("30 pairs"), "{e}");
    }

    #[test]
    fn bad_files_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let garbage = dir.path().join("garbage.npy");
        std::fs::write(&garbage, b"not numpy").unwrap();
        let e = EmdCorrespondence::load(&garbage).unwrap_err().to_string();
        assert!(e.contains("garbage.npy"), "{e}");
        let repeat = dir.path().join("repeat.npy");
        npyz::to_file_1d(&repeat, vec![0i64, 1, 1]).unwrap();
        let e = EmdCorrespondence::load(&repeat).unwrap_err().to_string();
        assert!(e.contains("repeat.npy") && e.contains("permutation"), "{e}");
        let negative = dir.path().join("negative.npy");
        npyz::to_file_1d(&negative, vec![0i64, -1]).unwrap();
        assert!(EmdCorrespondence::load(&negative).unwrap_err().to_string().contains("out of range"));
        let floats = dir.path().join("floats.npy");
        npyz::to_file_1d(&floats, vec![0.0f32, 1.0]).unwrap();
        assert!(EmdCorrespondence::load(&floats).unwrap_err().to_string().contains("floats.npy"));
        let missing = dir.path().join("missing.npy");
        assert!(EmdCorrespondence::load(&missing).unwrap_err().to_string().contains("missing.npy"));
        assert!(EmdCorrespondence::from_matching(vec![]).is_err());
    }

    /// The paper's training setup: the loss with the cached matching, evaluated on the
    /// undeformed template, is the exact EMD.
    #[test]
    fn fixed_matching_loss_is_the_exact_emd() {
        #[allow(deprecated)]
        let d = Device::ndarray();
        let items: Vec<(Vec<Vec3>, Vec<Vec3>)> =
            (0..2).map(|k| (random_cloud(50, 70 + k), random_cloud(50, 80 + k))).collect();
        let corr: Vec<EmdCorrespondence> =
            items.iter().map(|(t, g)| EmdCorrespondence::compute(t, g).unwrap()).collect();
        let m = EmdCorrespondence::batch_tensor(&corr, &d).unwrap();
        assert_eq!(m.dims(), [2, 50]);
        let stack = |f: fn(&(Vec<Vec3>, Vec<Vec3>)) -> &Vec<Vec3>| {
            let v: Vec<f32> = items.iter().flat_map(|it| f(it).iter().flatten().copied()).collect();
            Tensor::<3>::from_data(TensorData::new(v, [2, 50, 3]), &d)
        };
        let loss = super::super::emd_loss(stack(|it| &it.0), stack(|it| &it.1), m, BatchReduction::None).unwrap();
        let v = loss.try_into_vec_as::<f64>().unwrap();
        for (k, (t, g)) in items.iter().enumerate() {
            let (_, optimum) = hungarian(t, g);
            assert!((v[k] - optimum / 50.0).abs() < 1e-5, "{} vs {}", v[k], optimum / 50.0);
        }
        let short = EmdCorrespondence::from_matching(vec![0, 1]).unwrap();
        assert!(EmdCorrespondence::batch_tensor(&[corr[0].clone(), short], &d).is_err());
        assert!(EmdCorrespondence::batch_tensor(&[], &d).is_err());
    }
}
