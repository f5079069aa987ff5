use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Gradients, Tensor, TensorData};

use super::param_path::ParamPath;
use crate::io::{NpyArray, read_npz_f32};
use crate::{Error, Result};

/// A PyTorch `state_dict` as `.npz` (`np.savez(path, **{k: v.numpy() for k, v in sd.items()})`):
/// one float32 array per key, in PyTorch layouts.
///
/// A model names its parameters by a function from the burn path of each parameter
/// (`img.convs.0.weight`) to its PyTorch key (`img.c1.weight`). Burn's `Linear` weight is
/// `[in, out]`, PyTorch's `[out, in]`: it is transposed both ways; every other layout
/// (conv `[out, in, k..]`, transposed conv `[in, out, k..]`, bias) is the same in both.
#[derive(Debug, Clone)]
pub struct TorchStateDict {
    /// The file the arrays came from, named in every error.
    source: PathBuf,
    arrays: Vec<(String, NpyArray<f32>)>,
}

impl TorchStateDict {
    /// Reads an `.npz` state dict.
    ///
    /// # Errors
    /// The file's read errors, or [`Error::Format`] for a key that occurs twice.
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        Self::from_arrays(path.as_ref(), read_npz_f32(path.as_ref())?)
    }

    /// Arrays already in memory; `source` names them in errors.
    ///
    /// # Errors
    /// [`Error::Format`] for a key that occurs twice.
    pub fn from_arrays(source: impl Into<PathBuf>, arrays: Vec<(String, NpyArray<f32>)>) -> Result<Self> {
        let source = source.into();
        for (i, (key, _)) in arrays.iter().enumerate() {
            if arrays[..i].iter().any(|(k, _)| k == key) {
                return Err(Error::format(&source, format!("key `{key}` occurs twice")));
            }
        }
        Ok(TorchStateDict { source, arrays })
    }

    /// Every parameter of `module` in PyTorch layout, under its PyTorch key.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a parameter `key_of` has no key for, or
    /// [`Error::Backend`] when a value cannot be read back from the device.
    pub fn from_module<M: Module>(module: &M, key_of: impl Fn(&str) -> Option<String>) -> Result<Self> {
        collect(module, None, key_of)
    }

    /// The gradient of every parameter of `module` in `grads`, in PyTorch layout, under its PyTorch key.
    ///
    /// # Errors
    /// As [`TorchStateDict::from_module`], and [`Error::InvalidArgument`] for a parameter without a gradient.
    pub fn gradients<M: Module>(
        module: &M,
        grads: &Gradients,
        key_of: impl Fn(&str) -> Option<String>,
    ) -> Result<Self> {
        collect(module, Some(grads), key_of)
    }

    /// The file the arrays came from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// `(key, array)` in file order.
    pub fn arrays(&self) -> &[(String, NpyArray<f32>)] {
        &self.arrays
    }

    /// The array under PyTorch key `key`, if any.
    pub fn get(&self, key: &str) -> Option<&NpyArray<f32>> {
        self.arrays.iter().find(|(k, _)| k == key).map(|(_, a)| a)
    }

    /// `module` with every parameter replaced by the array of its PyTorch key (on the
    /// parameter's device, keeping its id and whether it requires a gradient).
    ///
    /// # Errors
    /// [`Error::Format`] naming this dict's file and the key: a parameter whose key is not in
    /// the file or has another shape, or a key of the file that is no parameter of `module`.
    /// The first problem is named, with the number of others.
    pub fn load_into<M: Module>(&self, module: M, key_of: impl Fn(&str) -> Option<String>) -> Result<M> {
        let mut loader = Loader {
            dict: self,
            key_of,
            path: ParamPath::default(),
            used: vec![false; self.arrays.len()],
            problems: vec![],
        };
        let module = module.map(&mut loader);
        let Loader { used, mut problems, .. } = loader;
        problems.extend(
            self.arrays
                .iter()
                .zip(used)
                .filter(|(_, used)| !used)
                .map(|((key, _), _)| format!("unexpected key `{key}`: no parameter of the model has this name")),
        );
        match problems.split_first() {
            None => Ok(module),
            Some((first, [])) => Err(Error::format(&self.source, first.clone())),
            Some((first, rest)) => {
                Err(Error::format(&self.source, format!("{first} (and {} more problems)", rest.len())))
            }
        }
    }
}

/// Row-major `[rows, cols]` to `[cols, rows]`.
fn transpose(data: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    (0..cols).flat_map(|c| (0..rows).map(move |r| data[r * cols + c])).collect()
}

struct Loader<'a, F> {
    dict: &'a TorchStateDict,
    key_of: F,
    path: ParamPath,
    used: Vec<bool>,
    problems: Vec<String>,
}

impl<F: Fn(&str) -> Option<String>> Loader<'_, F> {
    fn tensor_for<const D: usize>(&mut self, param: &Param<Tensor<D>>) -> std::result::Result<Tensor<D>, String> {
        let path = self.path.path();
        let key = (self.key_of)(&path).ok_or_else(|| format!("model parameter `{path}` has no PyTorch key"))?;
        let index = self.dict.arrays.iter().position(|(k, _)| *k == key);
        let index = index.ok_or_else(|| format!("missing key `{key}` (model parameter `{path}`)"))?;
        self.used[index] = true;
        let array = &self.dict.arrays[index].1;
        let shape = param.lazy_shape().to_vec();
        let linear = self.path.is_linear_weight() && shape.len() == 2;
        let torch_shape = if linear { vec![shape[1], shape[0]] } else { shape.clone() };
        if array.shape != torch_shape {
            return Err(format!(
                "key `{key}` has shape {:?}, the model parameter `{path}` needs {torch_shape:?}",
                array.shape
            ));
        }
        let data = if linear { transpose(&array.data, shape[1], shape[0]) } else { array.data.clone() };
        Ok(Tensor::from_data(TensorData::new(data, shape), &param.lazy_device()))
    }
}

impl<F: Fn(&str) -> Option<String>> ModuleMapper for Loader<'_, F> {
    fn enter_module(&mut self, name: &str, container_type: &str) {
        self.path.enter(name, container_type);
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.exit();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        match self.tensor_for(&param) {
            Ok(tensor) => {
                let id = param.id;
                param.transform_for_load(tensor, id)
            }
            Err(problem) => {
                self.problems.push(problem);
                param
            }
        }
    }
}

fn collect<M: Module>(
    module: &M,
    grads: Option<&Gradients>,
    key_of: impl Fn(&str) -> Option<String>,
) -> Result<TorchStateDict> {
    let mut c = Collector { key_of, grads, path: ParamPath::default(), arrays: vec![], error: None };
    module.visit(&mut c);
    match c.error {
        Some(e) => Err(e),
        None => TorchStateDict::from_arrays("(model parameters)", c.arrays),
    }
}

struct Collector<'a, F> {
    key_of: F,
    grads: Option<&'a Gradients>,
    path: ParamPath,
    arrays: Vec<(String, NpyArray<f32>)>,
    error: Option<Error>,
}

impl<F: Fn(&str) -> Option<String>> Collector<'_, F> {
    fn array<const D: usize>(&self, param: &Param<Tensor<D>>) -> Result<(String, NpyArray<f32>)> {
        let path = self.path.path();
        let key = (self.key_of)(&path)
            .ok_or_else(|| Error::InvalidArgument(format!("model parameter `{path}` has no PyTorch key")))?;
        let value = match self.grads {
            None => param.val(),
            Some(grads) => param
                .val()
                .grad(grads)
                .ok_or_else(|| Error::InvalidArgument(format!("model parameter `{path}` has no gradient")))?,
        };
        let shape = value.dims().to_vec();
        let backend = format!("{:?}", value.device());
        let data = value.try_into_vec_as::<f32>().map_err(|e| Error::Backend {
            backend,
            message: format!("reading parameter `{path}` back from the device: {e:?}"),
        })?;
        Ok(if self.path.is_linear_weight() && shape.len() == 2 {
            (key, NpyArray { shape: vec![shape[1], shape[0]], data: transpose(&data, shape[0], shape[1]) })
        } else {
            (key, NpyArray { shape, data })
        })
    }
}

impl<F: Fn(&str) -> Option<String>> ModuleVisitor for Collector<'_, F> {
    fn enter_module(&mut self, name: &str, container_type: &str) {
        self.path.enter(name, container_type);
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.exit();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.error.is_some() {
            return;
        }
        match self.array(param) {
            Ok(a) => self.arrays.push(a),
            Err(e) => self.error = Some(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::Device;

    use super::*;

    #[derive(Module, Debug)]
    struct Tiny {
        fc: Linear,
    }

    fn tiny(device: &Device) -> Tiny {
        Tiny { fc: LinearConfig::new(3, 2).init(device) }
    }

    fn key_of(path: &str) -> Option<String> {
        path.strip_prefix("fc.").map(|rest| format!("layer.{rest}"))
    }

    fn array(shape: &[usize], start: f32) -> NpyArray<f32> {
        let n = shape.iter().product::<usize>();
        NpyArray { shape: shape.to_vec(), data: (0..n).map(|i| start + i as f32).collect() }
    }

    fn dict(arrays: Vec<(&str, NpyArray<f32>)>) -> TorchStateDict {
        TorchStateDict::from_arrays("weights.npz", arrays.into_iter().map(|(k, a)| (k.to_string(), a)).collect())
            .unwrap()
    }

    fn message(e: Error) -> String {
        match e {
            Error::Format { path, message } => {
                assert_eq!(path, PathBuf::from("weights.npz"));
                message
            }
            other => panic!("expected a format error, got {other:?}"),
        }
    }

    #[test]
    fn linear_weight_is_transposed_on_load_and_back() {
        let device = Device::flex();
        let d = dict(vec![("layer.weight", array(&[2, 3], 0.0)), ("layer.bias", array(&[2], 10.0))]);
        let m = d.load_into(tiny(&device), key_of).unwrap();
        // PyTorch y = W x + b with W = [[0, 1, 2], [3, 4, 5]]: x = (1, 0, 0) picks column 0.
        let x = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 0.0, 0.0], [1, 3]), &device);
        assert_eq!(m.fc.forward(x).try_into_vec_as::<f32>().unwrap(), vec![10.0, 14.0]);
        let back = TorchStateDict::from_module(&m, key_of).unwrap();
        assert_eq!(back.get("layer.weight"), d.get("layer.weight"));
        assert_eq!(back.get("layer.bias"), d.get("layer.bias"));
    }

    #[test]
    fn missing_key_is_named() {
        let d = dict(vec![("layer.weight", array(&[2, 3], 0.0))]);
        let m = message(d.load_into(tiny(&Device::flex()), key_of).unwrap_err());
        assert!(m.contains("missing key `layer.bias`"), "{m}");
    }

    #[test]
    fn unexpected_key_is_named() {
        let d = dict(vec![
            ("layer.weight", array(&[2, 3], 0.0)),
            ("layer.bias", array(&[2], 0.0)),
            ("layer.extra", array(&[1], 0.0)),
        ]);
        let m = message(d.load_into(tiny(&Device::flex()), key_of).unwrap_err());
        assert!(m.contains("unexpected key `layer.extra`"), "{m}");
    }

    #[test]
    fn shape_mismatch_is_named_with_both_shapes() {
        // [3, 2] is burn's layout, not PyTorch's.
        let d = dict(vec![("layer.weight", array(&[3, 2], 0.0)), ("layer.bias", array(&[2], 0.0))]);
        let m = message(d.load_into(tiny(&Device::flex()), key_of).unwrap_err());
        assert!(m.contains("key `layer.weight` has shape [3, 2]") && m.contains("needs [2, 3]"), "{m}");
    }

    #[test]
    fn several_problems_are_counted_and_duplicates_refused() {
        let d = dict(vec![("layer.extra", array(&[1], 0.0))]);
        let m = message(d.load_into(tiny(&Device::flex()), key_of).unwrap_err());
        assert!(m.contains("missing key `layer.weight`") && m.contains("(and 2 more problems)"), "{m}");
        let twice = vec![("a".to_string(), array(&[1], 0.0)), ("a".to_string(), array(&[1], 0.0))];
        assert!(message(TorchStateDict::from_arrays("weights.npz", twice).unwrap_err()).contains("`a` occurs twice"));
    }

    #[test]
    fn gradients_come_in_torch_layout() {
        let device = Device::flex().autodiff();
        let m = tiny(&device);
        let x = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 2.0, 3.0], [1, 3]), &device);
        let grads = m.fc.forward(x).sum().backward();
        let g = TorchStateDict::gradients(&m, &grads, key_of).unwrap();
        // d sum(W x + b) / dW[o, i] = x[i].
        assert_eq!(
            g.get("layer.weight").unwrap(),
            &NpyArray { shape: vec![2, 3], data: vec![1.0, 2.0, 3.0, 1.0, 2.0, 3.0] }
        );
        assert_eq!(g.get("layer.bias").unwrap().data, vec![1.0, 1.0]);
    }
}
