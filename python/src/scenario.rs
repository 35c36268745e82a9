//! `mefsim.Scenario`: a scenario file's text, where it was read from and the overrides applied
//! to it, typed and validated by the library exactly as `mefsim run FILE --set KEY=VALUE`
//! does, with the same messages.

use crate::errors::input_error;
use crate::values;
use mefsim::io::config::{Scenario as Config, DEFAULT_SCENARIO};
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

/// A scenario: every key typed and validated.
#[pyclass(name = "Scenario", module = "mefsim._native", from_py_object)]
#[derive(Clone)]
pub struct PyScenario {
    text: String,
    path: PathBuf,
    overrides: Vec<String>,
    config: Config,
}

impl PyScenario {
    fn parse(
        py: Python<'_>,
        text: String,
        path: PathBuf,
        overrides: Vec<String>,
    ) -> PyResult<Self> {
        let config = Config::parse_at(&text, &path, &overrides)
            .map_err(|e| input_error(py, e.to_string()))?;
        Ok(Self {
            text,
            path,
            overrides,
            config,
        })
    }

    /// The typed scenario.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The scenario as a TOML value (the keys that hold a value).
    fn as_value(&self) -> PyResult<toml::Value> {
        toml::Value::try_from(&self.config)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }
}

/// The entry `key` (`section.key`, list entries by index: `stimulus.0.value`) of `root`.
fn lookup<'a>(root: &'a toml::Value, key: &str) -> Result<&'a toml::Value, String> {
    let mut at = root;
    let mut walked = Vec::new();
    for part in key.split('.') {
        let next = match at {
            toml::Value::Table(t) => t.get(part),
            toml::Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
            _ => None,
        };
        at = next.ok_or_else(|| {
            let here = if walked.is_empty() {
                "the scenario".to_string()
            } else {
                format!("`{}`", walked.join("."))
            };
            let known = match at {
                toml::Value::Table(t) => format!(
                    "; {here} has {}",
                    t.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
                toml::Value::Array(a) => format!("; {here} is a list of {} entries", a.len()),
                _ => format!("; {here} is a value"),
            };
            format!("`{key}`: no such key, or not set{known}")
        })?;
        walked.push(part);
    }
    Ok(at)
}

#[pymethods]
impl PyScenario {
    /// Reads a scenario file (relative mesh and fibre files are found beside it; the output
    /// folder name is the file's stem unless `scenario.name` is set).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            input_error(py, format!("{}: cannot read scenario: {e}", path.display()))
        })?;
        Self::parse(py, text, path, Vec::new())
    }

    /// The default scenario (`mefsim config --default`): the paper's parameters, named
    /// `default`.
    #[staticmethod]
    fn default(py: Python<'_>) -> PyResult<Self> {
        Self::parse(
            py,
            DEFAULT_SCENARIO.to_string(),
            "default.toml".into(),
            Vec::new(),
        )
    }

    /// A scenario from TOML text; `path` is where relative files are found and what names
    /// the output folder when `scenario.name` is not set (default `scenario.toml` in the
    /// current folder).
    #[staticmethod]
    #[pyo3(signature = (text, path = None))]
    fn from_toml(py: Python<'_>, text: String, path: Option<PathBuf>) -> PyResult<Self> {
        Self::parse(
            py,
            text,
            path.unwrap_or_else(|| "scenario.toml".into()),
            Vec::new(),
        )
    }

    /// Sets `key` (`section.key`, list entries by index) to `value`, as `--set key=value`
    /// does: the whole scenario is validated again, and an invalid value raises InputError
    /// with the CLI's message and leaves the scenario unchanged.
    fn set(&mut self, py: Python<'_>, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = values::to_toml(value)?;
        let mut overrides = self.overrides.clone();
        overrides.push(format!("{key}={v}"));
        *self = Self::parse(py, self.text.clone(), self.path.clone(), overrides)?;
        Ok(())
    }

    fn __setitem__(&mut self, py: Python<'_>, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set(py, key, value)
    }

    /// The value of `key` (`section.key`, list entries by index; a section as a dict).
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let root = self.as_value()?;
        let v = lookup(&root, key).map_err(PyKeyError::new_err)?;
        values::to_python(py, v)
    }

    fn __contains__(&self, key: &str) -> PyResult<bool> {
        Ok(lookup(&self.as_value()?, key).is_ok())
    }

    /// Every key with a value, as nested dicts.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        values::to_python(py, &self.as_value()?)
    }

    /// The typed scenario as TOML text: `Scenario.from_toml(s.to_toml()) == s`.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.config)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// The output folder name (`scenario.name`, or the file's stem).
    #[getter]
    fn name(&self) -> String {
        self.config.name().to_string()
    }

    /// The model: `electrophysiology`, `mechanics` or `electromechanics`.
    #[getter]
    fn model(&self) -> PyResult<String> {
        Ok(self
            .as_value()?
            .get("scenario")
            .and_then(|s| s.get("model"))
            .and_then(|m| m.as_str())
            .unwrap_or_default()
            .to_string())
    }

    /// The file the scenario was read from (or stands for).
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The `key=value` overrides applied with [`Self::set`], in order (`--set` arguments).
    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.overrides.clone()
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.config == other.config
    }

    fn __repr__(&self) -> String {
        let from = Path::new(&self.path).display();
        match self.overrides.is_empty() {
            true => format!("Scenario({:?} from {from})", self.config.name()),
            false => format!(
                "Scenario({:?} from {from} with {})",
                self.config.name(),
                self.overrides.join(" ")
            ),
        }
    }
}
