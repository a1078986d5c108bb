//! `insideout` for Python: the simulator, the trainer and the f32 estimator behind a small numpy API.
//!
//! The Python package (`python/insideout/`) re-exports this module (`insideout._native`); its exceptions are the
//! Python classes of `insideout.errors`, raised here with the Rust error's message.

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::buffer::PyBuffer;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyMemoryView, PyString};

use estimator::SensorySet;
use host_sim::signals::TIME_COLUMN;
use host_sim::{BabblingConfig, Movement, PlantPreset, Recording, SensorPreset, SignalTable};
use trainer::evaluate::{evaluate as evaluate_model_on, EvalData, Evaluation};
use trainer::init::Initialisation;
use trainer::lm::{EpochRecord, LmConfig, LmMode};
use trainer::metrics::{ErrorMetrics, MovementReport};
use trainer::model::{F64Network, HostModel};
use trainer::pipeline::{self, DataSource, InputFilterChoice, PipelineError, RequestError, TrainRequest};
use trainer::recorded::{ColumnMap, LogData};

/// The exception classes of `insideout.errors` that Rust errors become.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Blob,
    Data,
    Simulation,
    Training,
}

impl Kind {
    fn class_name(self) -> &'static str {
        match self {
            Kind::Blob => "BlobError",
            Kind::Data => "DataError",
            Kind::Simulation => "SimulationError",
            Kind::Training => "TrainingError",
        }
    }
}

/// A Python exception of `kind` carrying `message`.
fn error(kind: Kind, message: impl std::fmt::Display) -> PyErr {
    let message = message.to_string();
    Python::attach(|py| {
        let class = py
            .import("insideout.errors")
            .and_then(|module| module.getattr(kind.class_name()));
        match class.and_then(|class| class.call1((message.clone(),))) {
            Ok(instance) => PyErr::from_value(instance),
            // The package is not importable (the extension loaded on its own): keep the message.
            Err(_) => pyo3::exceptions::PyRuntimeError::new_err(message),
        }
    })
}

fn value_error(message: impl std::fmt::Display) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(message.to_string())
}

fn type_error(message: impl std::fmt::Display) -> PyErr {
    pyo3::exceptions::PyTypeError::new_err(message.to_string())
}

fn pipeline_error(e: PipelineError) -> PyErr {
    let kind = match &e {
        PipelineError::InvalidRequest(r) => return value_error(r),
        PipelineError::Sim(_) => Kind::Simulation,
        PipelineError::Data(_) | PipelineError::Sensors(_) | PipelineError::Eval(_) => Kind::Data,
        PipelineError::Network(_) | PipelineError::Train(_) => Kind::Training,
        PipelineError::Blob(_) => Kind::Blob,
        _ => Kind::Training,
    };
    error(kind, e)
}

/// Parses one of the closed names (`set="bio"`, `plant="low/1x"`, …), or a ValueError listing the choices.
fn parse_name<T: std::str::FromStr>(what: &str, text: &str, choices: &str) -> PyResult<T> {
    text.parse::<T>()
        .map_err(|_| value_error(format!("{what}={text:?} is not one of: {choices}")))
}

fn parse_set(text: &str) -> PyResult<SensorySet> {
    parse_name("set", text, "all, bio, motor-pos-vel, all-motor")
}

/// `plant` with `plant_effects` (`preset[,key=value…]`, as `insideout --plant-effects`; docs/plant-effects.md).
fn parse_plant_with_effects(plant: &str, plant_effects: &str) -> PyResult<host_sim::PlantParams> {
    let effects = plant_effects
        .parse::<host_sim::PlantEffects>()
        .map_err(|e| value_error(format!("plant_effects={plant_effects:?}: {e}")))?;
    Ok(host_sim::PlantParams {
        effects,
        ..parse_plant(plant)?.params()
    })
}

fn parse_plant(text: &str) -> PyResult<PlantPreset> {
    text.parse::<PlantPreset>().map_err(|_| {
        let tendons: Vec<&str> = host_sim::TendonPreset::ALL.iter().map(|t| t.name()).collect();
        let dampings: Vec<&str> = host_sim::MotorDampingPreset::ALL
            .iter()
            .map(|d| d.name())
            .collect();
        value_error(format!(
            "plant={text:?} is not a tendon preset ({}) and a motor-damping preset ({}) as `low/1x`",
            tendons.join(", "),
            dampings.join(", ")
        ))
    })
}

/// `input_lowpass_ms=`: None or "auto" (the sensors' recipe), "off" or 0, or a time constant in milliseconds.
fn parse_input_lowpass(value: Option<&Bound<'_, PyAny>>) -> PyResult<InputFilterChoice> {
    let Some(value) = value.filter(|v| !v.is_none()) else {
        return Ok(InputFilterChoice::Auto);
    };
    if let Ok(text) = value.extract::<String>() {
        return match text.as_str() {
            "auto" => Ok(InputFilterChoice::Auto),
            "off" => Ok(InputFilterChoice::Off),
            other => Err(value_error(format!(
                "input_lowpass_ms={other:?}: use None or \"auto\", \"off\", or a time constant in ms such as 1.5"
            ))),
        };
    }
    match value.extract::<f64>() {
        Ok(0.0) => Ok(InputFilterChoice::Off),
        Ok(ms) if ms.is_finite() && ms > 0.0 => Ok(InputFilterChoice::TimeConstant(ms * 1e-3)),
        _ => Err(value_error(
            "input_lowpass_ms must be None, \"auto\", \"off\" or a positive number of milliseconds",
        )),
    }
}

fn parse_sensors(text: &str) -> PyResult<SensorPreset> {
    parse_name("sensors", text, "ideal, precise, typical, harsh")
}

fn parse_movement(text: &str) -> PyResult<Movement> {
    parse_name(
        "movement",
        text,
        "angle_sin_stiff_sin, angle_sin_stiff_step, angle_step_stiff_sin, angle_step_stiff_step (or with dashes)",
    )
}

fn parse_mode(text: &str) -> PyResult<LmMode> {
    parse_name("mode", text, "trainlm, fast")
}

fn parse_init(text: &str) -> PyResult<Initialisation> {
    Initialisation::ALL
        .into_iter()
        .find(|i| i.name() == text)
        .ok_or_else(|| value_error(format!("init={text:?} is not one of: uniform, nguyen-widrow")))
}

/// A seed argument (`seed=`, `movement_seed=`, …) as the u64 the simulator and trainer take: a ValueError naming
/// `what` for a negative value or one of 2**64 or more. (Taken as i128 so that pyo3's own conversion, whose
/// OverflowError names no argument, does not see a negative value.)
fn seed_arg(what: &str, value: i128) -> PyResult<u64> {
    u64::try_from(value).map_err(|_| {
        value_error(format!(
            "{what}={value}: a seed is an integer from 0 to 2**64 - 1"
        ))
    })
}

/// The bytes of `data` (`bytes`, `bytearray` or a `memoryview` of bytes), or a TypeError naming `what`.
fn bytes_arg(what: &str, data: &Bound<'_, PyAny>) -> PyResult<Vec<u8>> {
    if let Ok(bytes) = data.cast::<PyBytes>() {
        return Ok(bytes.as_bytes().to_vec());
    }
    if let Ok(array) = data.cast::<PyByteArray>() {
        return Ok(array.to_vec());
    }
    let type_name = || {
        data.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "an unnamed type".to_string())
    };
    if data.is_instance_of::<PyMemoryView>() {
        let buffer = PyBuffer::<u8>::get(data).map_err(|e| {
            type_error(format!(
                "{what} is a memoryview of something other than bytes (format '{}'; cast it with .cast(\"B\")): {e}",
                data.getattr("format")
                    .and_then(|f| f.extract::<String>())
                    .unwrap_or_default()
            ))
        })?;
        return buffer.to_vec(data.py());
    }
    Err(type_error(format!(
        "{what} must be bytes, bytearray or memoryview, not {}",
        type_name()
    )))
}

/// A table as a dict of float64 arrays, in column order.
fn table_to_dict<'py>(py: Python<'py>, table: &SignalTable) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for name in table.names() {
        let values = table.column(name).expect("the table has every name it lists");
        dict.set_item(name, PyArray1::from_slice(py, values))?;
    }
    Ok(dict)
}

fn recording_to_dict<'py>(py: Python<'py>, recording: &Recording) -> PyResult<Bound<'py, PyDict>> {
    table_to_dict(py, &recording.to_table())
}

/// One column of user data as f64: any 1-D array-like numpy can turn into float64 (so integer encoder counts
/// work), finite throughout.
fn column_values(py: Python<'_>, name: &str, value: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let values = column_values_unchecked(py, name, value)?;
    if let Some(row) = values.iter().position(|v| !v.is_finite()) {
        return Err(error(
            Kind::Data,
            format!(
                "column `{name}`, row {row}: {} is not a finite number",
                values[row]
            ),
        ));
    }
    Ok(values)
}

/// User columns (a mapping of names to 1-D arrays) as a table, in the mapping's order.
fn dict_to_table(py: Python<'_>, data: &Bound<'_, PyAny>) -> PyResult<SignalTable> {
    let items = data
        .call_method0("items")
        .map_err(|_| type_error("data must be a mapping of column names to arrays (a dict)"))?;
    let mut columns: Vec<(String, Vec<f64>)> = Vec::new();
    for item in items.try_iter()? {
        let (name, value): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
        let name: String = name
            .extract()
            .map_err(|_| type_error(format!("data has a key that is not a string: {name}")))?;
        let values = column_values(py, &name, &value)?;
        columns.push((name, values));
    }
    SignalTable::from_columns(columns).map_err(|e| error(Kind::Data, e))
}

/// A recorded log: the CSV at `path`, through the column map at `map` if given. Returns the table and the CRC-32 of
/// the file's bytes.
fn read_log(path: &Path, map: Option<&Path>) -> PyResult<(SignalTable, u32)> {
    let bytes =
        std::fs::read(path).map_err(|e| error(Kind::Data, format!("cannot read {}: {e}", path.display())))?;
    let crc32 = estimator::crc32(&bytes);
    let text = String::from_utf8(bytes)
        .map_err(|e| error(Kind::Data, format!("{} is not UTF-8 text: {e}", path.display())))?;
    let mut table = SignalTable::from_csv_text(&text, path).map_err(|e| error(Kind::Data, e))?;
    if let Some(map) = map {
        table = ColumnMap::read(map)
            .and_then(|m| m.apply(map, path, &table))
            .map_err(|e| error(Kind::Data, e))?;
    }
    Ok((table, crc32))
}

/// User data given to `train` or `evaluate`: arrays (`data=`) or a CSV log (`log=`, through `map=`), as a table
/// named by its file (or [`ARRAYS_NAME`]), with the log file's CRC-32. `None` when neither was given.
fn recorded_table(
    py: Python<'_>,
    data: Option<&Bound<'_, PyAny>>,
    log: Option<&Path>,
    map: Option<&Path>,
) -> PyResult<Option<(PathBuf, SignalTable, Option<u32>)>> {
    if data.is_some() && log.is_some() {
        return Err(value_error("give data= (arrays) or log= (a CSV file), not both"));
    }
    if map.is_some() && log.is_none() {
        return Err(value_error("map= applies to a log: give log= too"));
    }
    Ok(match (data, log) {
        (Some(d), _) => Some((PathBuf::from(ARRAYS_NAME), dict_to_table(py, d)?, None)),
        (None, Some(path)) => {
            let (table, crc32) = read_log(path, map)?;
            Some((path.to_path_buf(), table, Some(crc32)))
        }
        (None, None) => None,
    })
}

/// The name user arrays carry in error messages (they have no file).
const ARRAYS_NAME: &str = "<arrays>";

/// A trained or loaded weight blob: the f32 network an MCU runs, its sensory set and its provenance.
#[pyclass(module = "insideout", frozen)]
struct Model {
    blob: Vec<u8>,
    model: HostModel,
}

impl Model {
    fn from_blob(blob: Vec<u8>, origin: &str) -> PyResult<Model> {
        let model: HostModel = estimator::decode(&blob).map_err(|e| {
            error(
                Kind::Blob,
                format!("{origin} is not a valid insideout weight blob: {e}"),
            )
        })?;
        Ok(Model { blob, model })
    }

    /// The CRC-32 the blob ends with (of every byte before it; a CRC over the whole blob is a constant).
    fn stored_crc32(&self) -> u32 {
        let body = self.blob.len().saturating_sub(estimator::blob::CRC_LEN);
        estimator::crc32(&self.blob[..body])
    }

    /// The f32 inputs of every row, in network-input order (row-major), from a 2-D array or a mapping of columns.
    fn inputs_f32(&self, py: Python<'_>, inputs: &Bound<'_, PyAny>) -> PyResult<(Vec<f32>, usize)> {
        let width = self.model.network.inputs();
        let set = self.model.sensory_set;
        if inputs.is_instance_of::<PyDict>() {
            let dict = inputs.cast::<PyDict>()?;
            let mut columns = Vec::with_capacity(width);
            for signal in set.signals() {
                let name = signal.column_name();
                let value = dict.get_item(name)?.ok_or_else(|| {
                    value_error(format!(
                        "the inputs have no column `{name}`, which the {} network reads (it reads {})",
                        set.cli_name(),
                        column_names(set).join(", ")
                    ))
                })?;
                columns.push(column_values_unchecked(py, name, &value)?);
            }
            let rows = columns.iter().map(Vec::len).min().unwrap_or(0);
            if let Some((signal, c)) = set.signals().iter().zip(&columns).find(|(_, c)| c.len() != rows) {
                return Err(value_error(format!(
                    "column `{}` has {} values, the others {rows}",
                    signal.column_name(),
                    c.len()
                )));
            }
            let mut flat = Vec::with_capacity(rows * width);
            for k in 0..rows {
                flat.extend(columns.iter().map(|c| c[k] as f32));
            }
            return Ok((flat, rows));
        }
        let numpy_array = py.import("numpy")?.getattr("ndarray")?;
        if !inputs.is_instance(&numpy_array)? {
            return Err(type_error(format!(
                "estimate takes a 2-D numpy array (rows × {width} inputs: {}) or a dict of those columns, not {}",
                column_names(set).join(", "),
                inputs.get_type().name()?
            )));
        }
        let shape_error = |shape: &[usize]| {
            value_error(format!(
                "estimate takes an array of shape (rows, {width}) for the {} network ({}), not {shape:?}",
                set.cli_name(),
                column_names(set).join(", ")
            ))
        };
        if let Ok(a) = inputs.extract::<PyReadonlyArray2<'_, f32>>() {
            if a.shape()[1] != width {
                return Err(shape_error(a.shape()));
            }
            let rows = a.shape()[0];
            return Ok((a.as_array().iter().copied().collect(), rows));
        }
        if let Ok(a) = inputs.extract::<PyReadonlyArray2<'_, f64>>() {
            if a.shape()[1] != width {
                return Err(shape_error(a.shape()));
            }
            let rows = a.shape()[0];
            return Ok((a.as_array().iter().map(|&v| v as f32).collect(), rows));
        }
        let dtype = inputs.getattr("dtype")?.str()?.to_string();
        let shape: Vec<usize> = inputs.getattr("shape")?.extract()?;
        if shape.len() != 2 {
            return Err(shape_error(&shape));
        }
        Err(type_error(format!(
            "estimate takes float32 or float64 inputs, not {dtype} (convert with .astype(numpy.float32))"
        )))
    }
}

/// A column as f64, non-finite values kept (the estimator names the row of one): any 1-D array-like numpy can turn
/// into float64.
fn column_values_unchecked(py: Python<'_>, name: &str, value: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let numpy = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let array = numpy
        .getattr("asarray")?
        .call((value,), Some(&kwargs))
        .map_err(|e| type_error(format!("column `{name}` is not numeric: {e}")))?;
    let array: PyReadonlyArray1<'_, f64> = array.extract().map_err(|_| {
        let ndim = array
            .getattr("ndim")
            .and_then(|n| n.extract::<usize>())
            .unwrap_or(0);
        value_error(format!(
            "column `{name}` must be one-dimensional (one value per sample), not {ndim}-dimensional"
        ))
    })?;
    Ok(array.as_array().to_vec())
}

fn column_names(set: SensorySet) -> Vec<&'static str> {
    set.signals().iter().map(|s| s.column_name()).collect()
}

/// `Model.estimate`'s result: the f32 joint angles (rad) and the extrapolation flags.
type Estimates<'py> = (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<bool>>);

#[pymethods]
impl Model {
    /// Reads a weight blob file (`insideout train` writes `out/model.postcard`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Model> {
        let blob = std::fs::read(&path).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!(
                "cannot read the weight blob {}: {e}",
                path.display()
            ))
        })?;
        Model::from_blob(blob, &path.display().to_string())
    }

    /// A model from the bytes of a weight blob (`bytes`, `bytearray` or a `memoryview` of bytes).
    #[staticmethod]
    fn from_bytes(data: &Bound<'_, PyAny>) -> PyResult<Model> {
        let blob = bytes_arg("data", data)?;
        let origin = format!("data ({} bytes)", blob.len());
        Model::from_blob(blob, &origin)
    }

    /// Writes the weight blob to `path` (atomically: a temporary file in the same directory, then a rename).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        let file_name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .ok_or_else(|| value_error(format!("{} names no file", path.display())))?;
        let tmp = path.with_file_name(format!(".{file_name}.tmp-{}", std::process::id()));
        let result = std::fs::write(&tmp, &self.blob).and_then(|()| std::fs::rename(&tmp, &path));
        if let Err(e) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(pyo3::exceptions::PyOSError::new_err(format!(
                "cannot write {}: {e}",
                path.display()
            )));
        }
        Ok(())
    }

    /// The weight blob's bytes (what `save` writes and an MCU loads).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.blob)
    }

    /// The sensory set: `all`, `bio`, `motor-pos-vel` or `all-motor`.
    #[getter]
    fn sensory_set(&self) -> &'static str {
        self.model.sensory_set.cli_name()
    }

    /// The input columns, in the order `estimate` reads them.
    #[getter]
    fn inputs(&self) -> Vec<&'static str> {
        column_names(self.model.sensory_set)
    }

    /// Hidden units.
    #[getter]
    fn hidden(&self) -> usize {
        self.model.network.hidden()
    }

    /// The blob's header and provenance as a dict.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.model.provenance;
        let header = estimator::inspect(&self.blob).map_err(|e| error(Kind::Blob, e))?;
        let info = PyDict::new(py);
        info.set_item("format_version", header.format_version)?;
        info.set_item("sensory_set", self.model.sensory_set.cli_name())?;
        info.set_item("inputs", self.inputs())?;
        info.set_item("hidden", header.hidden)?;
        info.set_item("parameters", header.parameter_count())?;
        info.set_item("bytes", header.encoded_len)?;
        info.set_item("crc32", format!("{:08x}", self.stored_crc32()))?;
        info.set_item("seed", p.seed)?;
        info.set_item("babbling_seconds", f64::from(p.babbling_seconds))?;
        info.set_item("plant_preset", p.plant_preset.as_str())?;
        info.set_item("trained_on_log", p.plant_preset.as_str().starts_with("log:"))?;
        info.set_item("training_mse_rad2", f64::from(p.training_mse_rad2))?;
        info.set_item("validation_mse_rad2", f64::from(p.validation_mse_rad2))?;
        info.set_item("test_mse_rad2", f64::from(p.test_mse_rad2))?;
        info.set_item("epochs_run", p.epochs_run)?;
        info.set_item("best_epoch", p.best_epoch)?;
        info.set_item("stop_reason", p.stop_reason.name())?;
        info.set_item("training_mode", p.training_mode)?;
        let (t_min, t_max) = self.model.network.target_range_rad();
        info.set_item("target_range_rad", (f64::from(t_min), f64::from(t_max)))?;
        match &self.model.input_filter {
            Some(f) => {
                let lowpass = PyDict::new(py);
                lowpass.set_item("time_constant_s", f64::from(f.time_constant_s))?;
                lowpass.set_item("sample_period_s", f64::from(f.sample_period_s))?;
                lowpass.set_item("alpha", f64::from(f.alpha))?;
                info.set_item("input_lowpass", lowpass)?;
            }
            None => info.set_item("input_lowpass", py.None())?,
        }
        Ok(info)
    }

    /// The f32 joint-angle estimate of every row: `(joint_angle_rad, extrapolating)`, a float32 and a bool array.
    ///
    /// `inputs` is a 2-D float32/float64 array of shape (rows, len(model.inputs)) or a dict holding the
    /// `model.inputs` columns (as `simulate_babble` returns). float64 values are rounded to float32 first, as an
    /// MCU receives them; every estimate is bit-identical to the `estimator` crate's (the firmware's). A model with
    /// an input low-pass (`info()["input_lowpass"]`) filters the rows in order first, as one stream starting at the
    /// first row, as the MCU does.
    fn estimate<'py>(&self, py: Python<'py>, inputs: &Bound<'py, PyAny>) -> PyResult<Estimates<'py>> {
        let (mut flat, rows) = self.inputs_f32(py, inputs)?;
        let width = self.model.network.inputs();
        let mut filter = self.model.input_filter_state();
        let (angles, flags) = py
            .detach(|| {
                let mut angles = Vec::with_capacity(rows);
                let mut flags = Vec::with_capacity(rows);
                for (k, row) in flat.chunks_exact_mut(width.max(1)).take(rows).enumerate() {
                    filter.apply(row);
                    let e = self.model.estimate(row).map_err(|e| (k, e))?;
                    angles.push(e.joint_angle_rad);
                    flags.push(e.extrapolating);
                }
                Ok::<_, (usize, estimator::EstimateError)>((angles, flags))
            })
            .map_err(|(k, e)| {
                error(
                    Kind::Data,
                    format!("row {k}: {e} (inputs {:?})", &flat[k * width..(k + 1) * width]),
                )
            })?;
        Ok((PyArray1::from_vec(py, angles), PyArray1::from_vec(py, flags)))
    }

    fn __repr__(&self) -> String {
        let p = &self.model.provenance;
        format!(
            "<insideout.Model {} {}-{}-1, seed {}, {} epochs ({}), plant {}>",
            self.model.sensory_set.cli_name(),
            self.model.network.inputs(),
            self.model.network.hidden(),
            p.seed,
            p.epochs_run,
            p.stop_reason.name(),
            p.plant_preset.as_str()
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Model>().is_ok_and(|o| o.get().blob == self.blob)
    }

    fn __hash__(&self) -> u64 {
        u64::from(self.stored_crc32())
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let from_bytes = slf.get_type().getattr("from_bytes")?;
        Ok((from_bytes, (PyBytes::new(slf.py(), &slf.get().blob),)))
    }
}

/// Motor babbling on the simulated plant (SPEC §4), measured by `sensors`: a dict of float64 columns, units in the
/// names (`time_s`, `joint_angle_rad`, `motor1_angle_rad`, `tendon1_tension_n`, …), as `insideout simulate babble`
/// writes them.
#[pyfunction]
#[pyo3(signature = (
    seconds = 15.0, seed = 0, *, plant = "low/1x", sensors = "ideal", sub_steps = 1, plant_effects = "ideal"
))]
fn simulate_babble<'py>(
    py: Python<'py>,
    seconds: f64,
    seed: i128,
    plant: &str,
    sensors: &str,
    sub_steps: u32,
    plant_effects: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let seed = seed_arg("seed", seed)?;
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(value_error(RequestError::BabblingSeconds(seconds)));
    }
    let plant = parse_plant_with_effects(plant, plant_effects)?;
    let sensors = parse_sensors(sensors)?;
    let config = BabblingConfig {
        duration_s: seconds,
        seed,
        plant,
        sub_steps_per_sample: sub_steps,
        ..BabblingConfig::default()
    };
    let recording = py.detach(|| -> Result<Recording, PyErr> {
        let babbling = host_sim::babble(&config).map_err(|e| error(Kind::Simulation, e))?;
        if sensors == SensorPreset::Ideal {
            Ok(babbling.recording)
        } else {
            sensors
                .model()
                .apply(
                    &babbling.recording,
                    trainer::pipeline::Seeds::derive(seed).sensors,
                )
                .map_err(|e| error(Kind::Data, e))
        }
    })?;
    recording_to_dict(py, &recording)
}

/// One test movement (SPEC §3.5) on the simulated plant, its scored window, measured by `sensors` as `evaluate`
/// measures it: a dict of float64 columns like `simulate_babble`'s, plus the reference angle and stiffness.
#[pyfunction]
#[pyo3(signature = (movement, seed = 0, *, plant = "low/1x", sensors = "ideal", plant_effects = "ideal"))]
fn simulate_movement<'py>(
    py: Python<'py>,
    movement: &str,
    seed: i128,
    plant: &str,
    sensors: &str,
    plant_effects: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let seed = seed_arg("seed", seed)?;
    let movement = parse_movement(movement)?;
    let plant = parse_plant_with_effects(plant, plant_effects)?;
    let sensors = parse_sensors(sensors)?;
    let m = py
        .detach(|| pipeline::simulate_test_movement(movement, &plant, seed, sensors))
        .map_err(pipeline_error)?;
    recording_to_dict(py, &m.recording)
}

/// The training curve callback: `progress` is called with a dict per epoch; an exception it raises is re-raised
/// when training ends (training itself runs to its stopping rule).
struct Progress {
    callback: Option<Py<PyAny>>,
    failure: Option<PyErr>,
}

impl Progress {
    fn on_epoch(&mut self, record: &EpochRecord) {
        let Some(callback) = &self.callback else {
            return;
        };
        if self.failure.is_some() {
            return;
        }
        let result = Python::attach(|py| -> PyResult<()> {
            let d = PyDict::new(py);
            d.set_item("epoch", record.epoch)?;
            d.set_item("train_mse_rad2", record.train_mse_rad2)?;
            d.set_item("validation_mse_rad2", record.validation_mse_rad2)?;
            d.set_item("test_mse_rad2", record.test_mse_rad2)?;
            d.set_item("mu", record.mu)?;
            d.set_item("gradient", record.gradient)?;
            callback.call1(py, (d,))?;
            Ok(())
        });
        if let Err(e) = result {
            self.failure = Some(e);
        }
    }
}

/// Trains one network by Levenberg–Marquardt and returns it as a `Model` (its blob decoded as an MCU would).
///
/// The data are simulated babbling (`seconds`, `seed`, `plant`, `sensors`: `insideout train`'s defaults), or user
/// columns in `data` (a dict of 1-D arrays with the simulator's column names: `time_s`, `joint_angle_rad` and the
/// set's inputs; a rate the data lack is derived by the estimator's filter), or a recorded CSV log `log` (read
/// through the column map `map`, JSON or TOML, if given) as `insideout train --data LOG --map MAP`. The seed also
/// fixes the split and the initialisation, so the same arguments give the same blob as the command line.
#[pyfunction]
#[pyo3(signature = (
    *, set = "bio", hidden = 15, seconds = 15.0, seed = 0, plant = "low/1x", sensors = "ideal", mode = "trainlm",
    epochs = 10_000, init = "uniform", sub_steps = 1, data = None, log = None, map = None, threads = None,
    progress = None, input_lowpass_ms = None, plant_effects = "ideal"
))]
#[allow(clippy::too_many_arguments)]
fn train(
    py: Python<'_>,
    set: &str,
    hidden: usize,
    seconds: f64,
    seed: i128,
    plant: &str,
    sensors: &str,
    mode: &str,
    epochs: usize,
    init: &str,
    sub_steps: u32,
    data: Option<Bound<'_, PyAny>>,
    log: Option<PathBuf>,
    map: Option<PathBuf>,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
    input_lowpass_ms: Option<Bound<'_, PyAny>>,
    plant_effects: &str,
) -> PyResult<Model> {
    let seed = seed_arg("seed", seed)?;
    let sensors = parse_sensors(sensors)?;
    let plant = parse_plant_with_effects(plant, plant_effects)?;
    if (data.is_some() || log.is_some()) && !plant.effects.is_ideal() {
        return Err(value_error(
            "plant_effects= changes the simulated plant; recorded data come from a real one",
        ));
    }
    let input_filter = parse_input_lowpass(input_lowpass_ms.as_ref())?;
    if (data.is_some() || log.is_some()) && sensors != SensorPreset::Ideal {
        return Err(value_error(
            "sensors= models the sensors of simulated babbling; recorded data already went through real ones",
        ));
    }
    if threads == Some(0) {
        return Err(value_error(
            "threads=0: use at least 1 thread (or None for all cores)",
        ));
    }
    if let Some(callback) = &progress {
        if !callback.bind(py).is_callable() {
            return Err(type_error(
                "progress must be callable (it is called with a dict per epoch)",
            ));
        }
    }
    let request = TrainRequest {
        sensory_set: parse_set(set)?,
        hidden,
        babbling_seconds: seconds,
        seed,
        plant,
        babbling_sub_steps: sub_steps,
        lm: LmConfig {
            mode: parse_mode(mode)?,
            epochs,
            threads,
            ..LmConfig::default()
        },
        initialisation: parse_init(init)?,
        sensors,
        input_filter,
    };
    request.validate().map_err(value_error)?;
    // User data are read (and checked) while the GIL is held; training runs without it.
    let recorded = match recorded_table(py, data.as_ref(), log.as_deref(), map.as_deref())? {
        // Arrays: the CRC of the CSV the simulator would write for them (the same blob as training on that file).
        Some((path, table, None)) => {
            let bytes = table
                .to_csv_bytes(ARRAYS_NAME)
                .map_err(|e| error(Kind::Data, e))?;
            Some((path, table, estimator::crc32(&bytes)))
        }
        Some((path, table, Some(crc32))) => Some((path, table, crc32)),
        None => None,
    };
    let log_data = match &recorded {
        Some((path, table, crc32)) => {
            let log =
                LogData::from_table(path, request.sensory_set, table).map_err(|e| error(Kind::Data, e))?;
            Some((log, *crc32))
        }
        None => None,
    };
    let mut progress = Progress {
        callback: progress,
        failure: None,
    };
    let trained = py.detach(|| {
        let mut on_epoch = |r: &EpochRecord| progress.on_epoch(r);
        match &log_data {
            Some((log, crc32)) => pipeline::train_on_segments(
                &request,
                &log.inputs,
                &log.joint_angle_rad,
                &log.segments,
                log.sample_period_s,
                DataSource::Log {
                    crc32: *crc32,
                    duration_s: log.duration_s,
                },
                &mut on_epoch,
            ),
            None => pipeline::train_model(&request, &mut on_epoch).map(|(_, trained)| trained),
        }
    });
    if let Some(e) = progress.failure {
        return Err(e);
    }
    let trained = trained.map_err(pipeline_error)?;
    Ok(Model {
        blob: trained.blob,
        model: trained.model,
    })
}

fn metrics_dict<'py>(py: Python<'py>, m: &ErrorMetrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("samples", m.samples)?;
    d.set_item("mae_deg", m.mae_deg)?;
    d.set_item("rmse_deg", m.rmse_deg)?;
    d.set_item("max_abs_deg", m.max_abs_deg)?;
    Ok(d)
}

fn report_dict<'py>(py: Python<'py>, r: &MovementReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("samples", r.samples)?;
    d.set_item("excluded_out_of_bounds", r.excluded_out_of_bounds)?;
    d.set_item("mae_deg", r.mae_deg)?;
    d.set_item("rmse_deg", r.rmse_deg)?;
    d.set_item("max_abs_deg", r.max_abs_deg)?;
    d.set_item("extrapolating_fraction", r.extrapolating_fraction)?;
    match &r.f64 {
        Some(m) => d.set_item("f64", metrics_dict(py, m)?)?,
        None => d.set_item("f64", py.None())?,
    }
    d.set_item("f32_minus_f64_mae_deg", r.f32_minus_f64_mae_deg)?;
    d.set_item("max_abs_f32_f64_difference_deg", r.max_abs_f32_f64_difference_deg)?;
    Ok(d)
}

/// Scores `model` as `insideout evaluate` does: on the four simulated test movements (`movement_seed`, `sensors`,
/// the blob's plant), or on user columns `data` (a dict, as for `train`), or on a CSV log `log` (through `map`).
/// Returns {movement or data name: metrics}, the fields of `insideout evaluate --json`'s `movements`.
#[pyfunction]
#[pyo3(signature = (model, *, movement_seed = 0, sensors = "ideal", data = None, log = None, map = None))]
fn evaluate<'py>(
    py: Python<'py>,
    model: &Model,
    movement_seed: i128,
    sensors: &str,
    data: Option<Bound<'py, PyAny>>,
    log: Option<PathBuf>,
    map: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let movement_seed = seed_arg("movement_seed", movement_seed)?;
    let sensors = parse_sensors(sensors)?;
    let recorded = recorded_table(py, data.as_ref(), log.as_deref(), map.as_deref())?;
    let host = &model.model;
    let f64_network = F64Network::from_network(&host.network);
    let results = PyDict::new(py);
    match recorded {
        Some((path, table, _)) => {
            let name = path.display().to_string();
            let e: Evaluation = py
                .detach(|| {
                    let eval_data = EvalData::from_table(&path, host.sensory_set, &table)?;
                    evaluate_model_on(
                        &host.network,
                        Some(&f64_network),
                        host.input_filter.as_ref(),
                        &eval_data,
                    )
                })
                .map_err(|e| error(Kind::Data, e))?;
            results.set_item(name, report_dict(py, &e.report)?)?;
        }
        None => {
            let plant = pipeline::blob_plant(host).ok_or_else(|| {
                value_error(format!(
                    "the blob's plant `{}` is no simulator preset (trained on a log?): score it on data= or log=",
                    host.provenance.plant_preset.as_str()
                ))
            })?;
            let evaluations = py
                .detach(|| {
                    let movements = pipeline::simulate_test_movements(&plant, movement_seed, sensors)?;
                    pipeline::evaluate_model(host, Some(&f64_network), &movements)
                })
                .map_err(pipeline_error)?;
            for (movement, e) in evaluations {
                results.set_item(movement.name(), report_dict(py, &e.report)?)?;
            }
        }
    }
    Ok(results)
}

/// The samples and scores of one closed-loop run: the CLI CSV's columns (float64 arrays), the tracking error over
/// the scored window (RMS and max |x1 − x1d|, degrees; None if the run ended before it) and why it ended early.
fn loop_run_dict<'py>(py: Python<'py>, run: &host_sim::ClosedLoopRun) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, values) in [
        ("time_s", &run.time_s),
        ("desired_joint_angle_rad", &run.reference_rad),
        ("joint_angle_rad", &run.joint_angle_rad),
        ("estimated_joint_angle_rad", &run.estimated_angle_rad),
        ("fed_back_joint_angle_rad", &run.fed_back_angle_rad),
        ("motor1_torque_nm", &run.torque_nm[0]),
        ("motor2_torque_nm", &run.torque_nm[1]),
        ("tendon1_tension_n", &run.tension_n[0]),
        ("tendon2_tension_n", &run.tension_n[1]),
    ] {
        d.set_item(name, PyArray1::from_slice(py, values))?;
    }
    let tracking = run.tracking_error_deg();
    d.set_item("tracking_rms_deg", tracking.map(|t| t.0))?;
    d.set_item("tracking_max_deg", tracking.map(|t| t.1))?;
    match &run.ended_early {
        Some(end) => {
            let e = PyDict::new(py);
            e.set_item("step", end.step)?;
            e.set_item("time_s", end.time_s)?;
            e.set_item("reason", end.reason.to_string())?;
            d.set_item("ended_early", e)?;
        }
        None => d.set_item("ended_early", py.None())?,
    }
    Ok(d)
}

/// Controls one test movement on `model`'s estimate, as `insideout closed-loop` does (the blob's plant), beside
/// true-state feedback and, when the controller reads the load cells, that controller on the true joint state.
/// `tensions`: "auto" (measured-rates where the set reads the tensions, else model), "measured-rates",
/// "measured" or "model"; `filter`: "auto" (the predictor for the paper's controller, the observer for a portable
/// one), "predictor" or "observer" (`observer_bandwidth_hz` default 10 Hz, or the portable controllers' choice);
/// `controller`: "paper" (the paper's f64 controller)
/// or a portable controller the firmware runs, "fbl", "pd" or "sliding-mode", in `precision` "f32" or "f64".
/// Returns {"feedback", "controller", "sensors", "estimate", "true_state", "same_controller" (None for the paper's
/// controller on model tensions), "extrapolating" (flagged, made), "steps_per_s"}.
#[pyfunction]
#[pyo3(signature = (
    model, movement, *, seconds = None, delay = 1, tensions = "auto", filter = "auto",
    observer_bandwidth_hz = None, sensors = "ideal",
    sensor_seed = 0, movement_seed = 0, torque_limit_nm = host_sim::closed_loop::DEFAULT_TORQUE_LIMIT_NM,
    controller = "paper", precision = "f32"
))]
#[allow(clippy::too_many_arguments)]
fn closed_loop<'py>(
    py: Python<'py>,
    model: &Model,
    movement: &str,
    seconds: Option<f64>,
    delay: u16,
    tensions: &str,
    filter: &str,
    observer_bandwidth_hz: Option<f64>,
    sensors: &str,
    sensor_seed: i128,
    movement_seed: i128,
    torque_limit_nm: f64,
    controller: &str,
    precision: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let sensor_seed = seed_arg("sensor_seed", sensor_seed)?;
    let movement_seed = seed_arg("movement_seed", movement_seed)?;
    use host_sim::{ControllerTensions, JointStateFilter, LoopFeedback};
    let precision = match precision {
        "f32" => host_sim::Precision::F32,
        "f64" => host_sim::Precision::F64,
        other => {
            return Err(value_error(format!(
                "precision={other:?} is not one of: f32, f64"
            )))
        }
    };
    let portable = match controller {
        "paper" => None,
        name => Some(host_sim::control::ControllerKind::from_name(name).ok_or_else(|| {
            value_error(format!(
                "controller={name:?} is not one of: paper, fbl, pd, sliding-mode"
            ))
        })?),
    }
    .map(|kind| host_sim::PortableController {
        settings: host_sim::control::ControlSettings::recommended(kind),
        precision,
    });
    let host = &model.model;
    let movement = parse_movement(movement)?;
    let sensors = parse_sensors(sensors)?;
    if let Some(s) = seconds.filter(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(value_error(format!(
            "seconds={s} must be a positive number of seconds"
        )));
    }
    let recommended = LoopFeedback::recommended(host.sensory_set, delay);
    let tensions = match tensions {
        "auto" => recommended.tensions,
        "measured-rates" => ControllerTensions::MeasuredWithRates,
        "measured" => ControllerTensions::Measured,
        "model" => ControllerTensions::Model,
        other => {
            return Err(value_error(format!(
                "tensions={other:?} is not one of: auto, measured-rates, measured, model"
            )))
        }
    };
    let observer = JointStateFilter::Observer {
        bandwidth_hz: observer_bandwidth_hz.unwrap_or(match portable {
            Some(_) => LoopFeedback::portable_observer_bandwidth_hz(host.sensory_set, sensors),
            None => JointStateFilter::DEFAULT_OBSERVER_BANDWIDTH_HZ,
        }),
    };
    let filter = match (filter, portable) {
        ("auto", Some(_)) | ("observer", _) => observer,
        ("auto", None) | ("predictor", _) => JointStateFilter::Predictor,
        (other, _) => {
            return Err(value_error(format!(
                "filter={other:?} is not one of: auto, predictor, observer"
            )))
        }
    };
    let feedback = LoopFeedback {
        delay_samples: delay,
        filter,
        tensions,
    };
    let plant = pipeline::blob_plant(host).ok_or_else(|| {
        value_error(format!(
            "the blob's plant `{}` is no simulator preset (trained on a log?): there is no plant to control",
            host.provenance.plant_preset.as_str()
        ))
    })?;
    let request = trainer::closed_loop::ClosedLoopRequest {
        movement,
        movement_seed,
        seconds,
        feedback,
        torque_limit_nm,
        sensors,
        sensor_seed,
        controller: portable,
    };
    let comparison = py
        .detach(|| trainer::closed_loop::compare(host, &plant, &request))
        .map_err(|e| match e {
            trainer::closed_loop::ClosedLoopError::Sim(e) => error(Kind::Simulation, e),
            other => value_error(other),
        })?;
    let d = PyDict::new(py);
    d.set_item("feedback", feedback.label())?;
    d.set_item("controller", controller)?;
    d.set_item("sensors", sensors.to_string())?;
    d.set_item("estimate", loop_run_dict(py, &comparison.estimated)?)?;
    d.set_item("true_state", loop_run_dict(py, &comparison.true_state)?)?;
    match &comparison.same_controller {
        Some(run) => d.set_item("same_controller", loop_run_dict(py, run)?)?,
        None => d.set_item("same_controller", py.None())?,
    }
    d.set_item("extrapolating", comparison.extrapolating)?;
    d.set_item("steps_per_s", comparison.steps_per_s)?;
    Ok(d)
}

/// The Python module `insideout._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(simulate_babble, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_movement, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(closed_loop, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("TIME_COLUMN", PyString::new(m.py(), TIME_COLUMN))?;
    m.add("SENSORY_SETS", SensorySet::ALL.map(|s| s.cli_name()).to_vec())?;
    m.add("MOVEMENTS", Movement::ALL.map(|mv| mv.name()).to_vec())?;
    m.add(
        "SENSOR_PRESETS",
        SensorPreset::ALL.map(|s| s.to_string()).to_vec(),
    )?;
    Ok(())
}
