//! `cotransport.Scene`: a scene parsed, validated and edited by field path.

use crate::law::{python_laws, use_python_law};
use bevy::prelude::*;
use cotransport::scene::Scene as RustScene;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::PathBuf;
/// A scene: parsed, validated, editable by field path.
#[pyclass(name = "Scene", module = "cotransport._core", from_py_object)]
#[derive(Clone)]
pub(crate) struct Scene {
    pub(crate) inner: RustScene,
}

pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Walks `segments` of a JSON tree (object keys, list indexes; `*` for every list item).
pub(crate) fn set_json(
    tree: &mut serde_json::Value,
    segments: &[&str],
    value: &serde_json::Value,
    path: &str,
) -> Result<(), String> {
    let Some((head, rest)) = segments.split_first() else {
        *tree = value.clone();
        return Ok(());
    };
    match tree {
        serde_json::Value::Object(map) => match map.get_mut(*head) {
            Some(child) => set_json(child, rest, value, path),
            None => Err(format!(
                "{path}: no field '{head}' (fields: {})",
                map.keys().cloned().collect::<Vec<_>>().join(", ")
            )),
        },
        serde_json::Value::Array(items) if *head == "*" => {
            items.iter_mut().try_for_each(|item| set_json(item, rest, value, path))
        }
        serde_json::Value::Array(items) => {
            let n = items.len();
            let child = head.parse::<usize>().ok().and_then(|i| items.get_mut(i));
            match child {
                Some(child) => set_json(child, rest, value, path),
                None => Err(format!("{path}: '{head}' is not an index of a list of {n}")),
            }
        }
        _ => Err(format!("{path}: '{head}' goes below a value")),
    }
}

#[pymethods]
impl Scene {
    /// Reads, parses and validates a scene file (RON).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Scene> {
        RustScene::load_with(&path, None, &python_laws()).map(|inner| Scene { inner }).map_err(value_error)
    }

    /// Parses and validates a scene from RON text.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn from_str(text: &str, name: &str) -> PyResult<Scene> {
        RustScene::parse(text, name, None, &python_laws()).map(|inner| Scene { inner }).map_err(value_error)
    }

    /// The embedded default scene (the paper's Sec. VI-A).
    #[staticmethod]
    fn default() -> Scene {
        let mut inner = RustScene::embedded_default();
        inner.custom_laws = python_laws();
        Scene { inner }
    }

    /// The scene as RON text.
    fn to_ron(&self) -> String {
        self.inner.to_ron()
    }

    /// The scene as JSON text (the same fields as the RON).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(value_error)
    }

    /// Sets the field at a dotted path (`load.mass`, `robots.2.attach`, `robots.*.mass`) to a
    /// value given as JSON text, then validates: an invalid value is a ValueError with the
    /// command line's message and field path, and the scene is left as it was.
    fn set_json(&mut self, path: &str, value: &str) -> PyResult<()> {
        let value: serde_json::Value = serde_json::from_str(value).map_err(value_error)?;
        let mut tree = serde_json::to_value(&self.inner).map_err(value_error)?;
        let segments: Vec<&str> = path.split('.').collect();
        set_json(&mut tree, &segments, &value, path).map_err(PyValueError::new_err)?;
        let scene: RustScene = serde_json::from_value(tree).map_err(|e| value_error(format!("{path}: {e}")))?;
        // Through the RON text, as a file would be: the same validation and messages.
        let checked = RustScene::parse(&scene.to_ron(), &self.inner.name, None, &python_laws()).map_err(value_error)?;
        self.inner = checked;
        Ok(())
    }

    /// The scene's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The number of robots.
    #[getter]
    fn robots(&self) -> usize {
        self.inner.robots.len()
    }

    /// Steps in the scene's duration.
    #[getter]
    fn duration_steps(&self) -> u64 {
        self.inner.duration_steps()
    }

    /// Step length, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.sim.dt
    }

    /// `"PointMass"` or `"DiffDrive"`.
    #[getter]
    fn robot_kind(&self) -> &'static str {
        self.inner.robot_kind().name()
    }

    /// Makes the team run a Python controller (`Simulation(scene, controller=fn)`).
    fn use_python_controller(&mut self) {
        use_python_law(&mut self.inner);
    }

    fn __repr__(&self) -> String {
        format!("Scene({:?}, {} robots)", self.inner.name, self.inner.robots.len())
    }
}
