//! Where a module traversal is: the dotted parameter path and the struct that owns the field.

/// The path of the parameter a [`ModuleMapper`](burn::module::ModuleMapper) or
/// [`ModuleVisitor`](burn::module::ModuleVisitor) is at (`img.convs.0.weight`), built from
/// their `enter_module` / `exit_module` calls.
#[derive(Debug, Default)]
pub(super) struct ParamPath {
    /// `(field or index, container type)`, outermost first.
    stack: Vec<(String, String)>,
}

impl ParamPath {
    /// Steps into field or index `name` of a `container_type`.
    pub fn enter(&mut self, name: &str, container_type: &str) {
        self.stack.push((name.to_string(), container_type.to_string()));
    }

    /// Steps back out of the innermost field.
    pub fn exit(&mut self) {
        self.stack.pop();
    }

    /// `a.b.c`.
    pub fn path(&self) -> String {
        self.stack.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(".")
    }

    /// The parameter is the `weight` of a burn `Linear`, stored `[in, out]` (PyTorch: `[out, in]`).
    pub fn is_linear_weight(&self) -> bool {
        self.stack.last().is_some_and(|(n, t)| n == "weight" && t == "Struct:Linear")
    }
}
