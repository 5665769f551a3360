//! `ferrogym._native`: ferrogym's batch engine inside the Python process.
//!
//! [`NativeBatch`] owns one [`ferrogym::batch::Batch`] and a set of numpy arrays, one per result
//! (observations, rewards, flags, info, images, …), each `num_envs` rows long, made once. Every
//! call steps the engine with the GIL released (other Python threads run meanwhile), then writes
//! its rows into the front of those arrays: the arrays handed to Python are the same objects, at
//! the same addresses, after every call, and are overwritten by the next one (the Python layer,
//! `ferrogym.local`, documents that and offers `copy=True`). Errors come back as Python
//! exceptions: bad input as `ValueError`, a closed batch or a refused state as `RuntimeError`;
//! a panic in Rust as pyo3's `PanicException`. Ctrl-C stops a long step, reset or recv within
//! about one env's step (the engine asks for signals every 20 ms): `KeyboardInterrupt` is raised
//! and the envs that ran in that call must be reset before they step again.
//!
//! [`remote::NativeChannel`] carries the remote client's calls over the Rust gRPC client.

mod remote;

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions, BatchOutput};
use ferrogym::envs::EnvContext;
use ferrogym::frames::{BatchRenderer, FrameRequest};
use ferrogym::Error;
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

/// A ferrogym error as the Python exception a user expects.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::Interrupted(_) => PyRuntimeError::new_err(e.to_string()),
        Error::UnknownEnv { .. }
        | Error::InvalidConfig { .. }
        | Error::PathEscape { .. }
        | Error::ModelFileEscape { .. }
        | Error::InvalidAction(_)
        | Error::InvalidArgument(_) => PyValueError::new_err(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// The result arrays, `num_envs` rows each.
struct Buffers {
    env_ids: Py<PyArray1<u32>>,
    obs: Py<PyArrayDyn<f32>>,
    reward: Py<PyArray1<f32>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    info: Py<PyArray2<f32>>,
    is_first: Py<PyArray1<bool>>,
    has_final: Py<PyArray1<bool>>,
    final_obs: Py<PyArrayDyn<f32>>,
    final_info: Py<PyArray2<f32>>,
    episode_return: Py<PyArray1<f64>>,
    episode_length: Py<PyArray1<u32>>,
    pixels: Option<Py<PyArrayDyn<u8>>>,
    final_pixels: Option<Py<PyArrayDyn<u8>>>,
}

/// One batch of envs stepped in this process.
#[pyclass(module = "ferrogym._native")]
struct NativeBatch {
    batch: Mutex<Option<Batch>>,
    /// Made on the first `render` (an EGL context).
    renderer: Mutex<Option<BatchRenderer>>,
    buffers: Buffers,
    spec_json: String,
    num_envs: usize,
    rows: usize,
    /// Some row of the last call ended its episode (terminated or truncated).
    any_ended: bool,
    /// Some row of the last call holds a finished episode's final observation.
    any_final: bool,
    /// The `KeyboardInterrupt` (or whatever a signal handler raised) that stopped the last call.
    interrupt: Arc<Mutex<Option<PyErr>>>,
}

fn rows_shape(n: usize, tail: &[usize]) -> Vec<usize> {
    let mut shape = vec![n];
    shape.extend_from_slice(tail);
    shape
}

impl NativeBatch {
    fn with_batch<R: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Batch) -> ferrogym::Result<R> + Send,
    ) -> PyResult<R> {
        py.allow_threads(|| {
            let mut guard = self.batch.lock().unwrap_or_else(|e| e.into_inner());
            let batch = guard.as_mut().ok_or_else(|| Error::FailedPrecondition("this env is closed".into()))?;
            f(batch)
        })
        .map_err(|e| match e {
            // The signal handler's own exception (KeyboardInterrupt), as Python raises it.
            Error::Interrupted(_) => {
                self.interrupt.lock().unwrap_or_else(|p| p.into_inner()).take().unwrap_or_else(|| py_err(e))
            }
            e => py_err(e),
        })
    }

    /// Writes the batch's current output rows into the arrays.
    fn publish(&mut self, py: Python<'_>) -> PyResult<usize> {
        let guard = self.batch.lock().unwrap_or_else(|e| e.into_inner());
        let batch = guard.as_ref().ok_or_else(|| PyRuntimeError::new_err("this env is closed"))?;
        let out: &BatchOutput = batch.output();
        let r = out.rows;
        let b = &self.buffers;
        let spec = batch.spec();
        let o = spec.observation.size();
        let k = spec.info.len();
        fill(py, &b.env_ids, &out.env_ids[..r])?;
        fill(py, &b.obs, &out.obs[..r * o])?;
        fill(py, &b.reward, &out.reward[..r])?;
        fill(py, &b.terminated, &out.terminated[..r])?;
        fill(py, &b.truncated, &out.truncated[..r])?;
        fill(py, &b.info, &out.info[..r * k])?;
        fill(py, &b.is_first, &out.is_first[..r])?;
        fill(py, &b.has_final, &out.has_final[..r])?;
        if out.has_final[..r].contains(&true) {
            fill(py, &b.final_obs, &out.final_obs[..r * o])?;
            fill(py, &b.final_info, &out.final_info[..r * k])?;
        }
        fill(py, &b.episode_return, &out.episode_return[..r])?;
        fill(py, &b.episode_length, &out.episode_length[..r])?;
        if let (Some(p), Some(pix)) = (&spec.pixels, &b.pixels) {
            fill(py, pix, &out.pixels[..r * p.size()])?;
            if out.has_final[..r].contains(&true) {
                if let Some(fp) = &b.final_pixels {
                    fill(py, fp, &out.final_pixels[..r * p.size()])?;
                }
            }
        }
        let any_ended = out.terminated[..r].iter().zip(&out.truncated[..r]).any(|(t, u)| *t || *u);
        let any_final = out.has_final[..r].contains(&true);
        drop(guard);
        self.rows = r;
        self.any_ended = any_ended;
        self.any_final = any_final;
        Ok(r)
    }
}

/// Copies `src` into the first elements of the array `dst` (contiguous, made by `new`).
fn fill<T: numpy::Element + Copy, D: numpy::ndarray::Dimension>(
    py: Python<'_>,
    dst: &Py<numpy::PyArray<T, D>>,
    src: &[T],
) -> PyResult<()> {
    let a = dst.bind(py);
    let mut rw = a.try_readwrite()?;
    rw.as_slice_mut()?[..src.len()].copy_from_slice(src);
    Ok(())
}

#[pymethods]
impl NativeBatch {
    /// `NativeBatch(env_id, num_envs, config_json, threads=0, autoreset="next-step", models_dir="models")`.
    #[new]
    #[pyo3(signature = (env_id, num_envs, config_json="{}", threads=0, autoreset="next-step", models_dir="models"))]
    fn new(
        py: Python<'_>,
        env_id: &str,
        num_envs: usize,
        config_json: &str,
        threads: usize,
        autoreset: &str,
        models_dir: &str,
    ) -> PyResult<NativeBatch> {
        let config = ferrogym::envs::config::parse_json(config_json)
            .map_err(|e| PyValueError::new_err(format!("config is not JSON: {e}")))?;
        let autoreset: AutoresetMode = autoreset.parse().map_err(|e: Error| py_err(e))?;
        let dir = PathBuf::from(models_dir);
        let id = env_id.to_string();
        let mut batch = py
            .allow_threads(|| {
                let ctx = EnvContext::new(dir);
                Batch::new(&ctx, &id, &config, num_envs, BatchOptions { threads, autoreset })
            })
            .map_err(py_err)?;
        // Asked by the waiting thread every 20 ms of a call: Python's signal handlers run (in the
        // main thread; elsewhere this is a no-op) and an exception they raise stops the call.
        let interrupt = Arc::new(Mutex::new(None));
        let raised = Arc::clone(&interrupt);
        batch.set_interrupt_check(Some(Arc::new(move || {
            Python::with_gil(|py| match py.check_signals() {
                Ok(()) => false,
                Err(e) => {
                    *raised.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                    true
                }
            })
        })));
        let spec = batch.spec().clone();
        let n = num_envs;
        let obs_shape = rows_shape(n, &spec.observation.shape);
        let k = spec.info.len();
        let pixel_shape = spec.pixels.as_ref().map(|p| rows_shape(n, &[p.height, p.width, p.channels]));
        let buffers = Buffers {
            env_ids: PyArray1::zeros(py, n, false).unbind(),
            obs: PyArrayDyn::zeros(py, obs_shape.clone(), false).unbind(),
            reward: PyArray1::zeros(py, n, false).unbind(),
            terminated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            truncated: PyArray1::from_vec(py, vec![false; n]).unbind(),
            info: PyArray2::zeros(py, [n, k], false).unbind(),
            is_first: PyArray1::from_vec(py, vec![false; n]).unbind(),
            has_final: PyArray1::from_vec(py, vec![false; n]).unbind(),
            final_obs: PyArrayDyn::zeros(py, obs_shape, false).unbind(),
            final_info: PyArray2::zeros(py, [n, k], false).unbind(),
            episode_return: PyArray1::zeros(py, n, false).unbind(),
            episode_length: PyArray1::zeros(py, n, false).unbind(),
            pixels: pixel_shape.clone().map(|s| PyArrayDyn::zeros(py, s, false).unbind()),
            final_pixels: pixel_shape.map(|s| PyArrayDyn::zeros(py, s, false).unbind()),
        };
        let spec_json = serde_json::to_string(&spec).expect("specs serialise");
        Ok(NativeBatch {
            batch: Mutex::new(Some(batch)),
            renderer: Mutex::new(None),
            buffers,
            spec_json,
            num_envs: n,
            rows: 0,
            any_ended: false,
            any_final: false,
            interrupt,
        })
    }

    /// The env spec as JSON (observation, action, info, pixels, control period, …).
    #[getter]
    fn spec_json(&self) -> &str {
        &self.spec_json
    }

    /// Envs in the batch.
    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Rows the last call wrote (the first `rows` rows of every array are valid).
    #[getter]
    fn rows(&self) -> usize {
        self.rows
    }

    /// Some row of the last call ended its episode (what numpy's `any` over the flags says,
    /// without the two calls).
    #[getter]
    fn any_ended(&self) -> bool {
        self.any_ended
    }

    /// Some row of the last call has a final observation (same-step autoreset).
    #[getter]
    fn any_final(&self) -> bool {
        self.any_final
    }

    /// Per row of the last call: "" or why the episode ended (read from the engine when asked,
    /// not on every step).
    #[getter]
    fn end_reasons(&self) -> PyResult<Vec<String>> {
        let guard = self.batch.lock().unwrap_or_else(|e| e.into_inner());
        let batch = guard.as_ref().ok_or_else(|| PyRuntimeError::new_err("this env is closed"))?;
        let out = batch.output();
        Ok(out.end_reason[..out.rows].iter().map(|e| e.map(|e| e.describe()).unwrap_or_default()).collect())
    }

    /// The result arrays, as a dict of name → numpy array (the same objects after every call).
    fn buffers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        let b = &self.buffers;
        d.set_item("env_ids", b.env_ids.bind(py))?;
        d.set_item("obs", b.obs.bind(py))?;
        d.set_item("reward", b.reward.bind(py))?;
        d.set_item("terminated", b.terminated.bind(py))?;
        d.set_item("truncated", b.truncated.bind(py))?;
        d.set_item("info", b.info.bind(py))?;
        d.set_item("is_first", b.is_first.bind(py))?;
        d.set_item("has_final", b.has_final.bind(py))?;
        d.set_item("final_obs", b.final_obs.bind(py))?;
        d.set_item("final_info", b.final_info.bind(py))?;
        d.set_item("episode_return", b.episode_return.bind(py))?;
        d.set_item("episode_length", b.episode_length.bind(py))?;
        if let Some(p) = &b.pixels {
            d.set_item("pixels", p.bind(py))?;
        }
        if let Some(p) = &b.final_pixels {
            d.set_item("final_pixels", p.bind(py))?;
        }
        Ok(d)
    }

    /// Resets `env_ids` (all when None): with `seeds` (one per env reset) or a batch-wide
    /// `seed` (env i gets seed + i), or neither (each env continues its stream). Returns the rows.
    #[pyo3(signature = (env_ids=None, seed=None, seeds=None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        env_ids: Option<Vec<usize>>,
        seed: Option<u64>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<usize> {
        self.with_batch(py, |b| {
            match &seeds {
                Some(s) => b.reset_with_seeds(env_ids.as_deref(), s)?,
                None => b.reset(env_ids.as_deref(), seed)?,
            };
            Ok(())
        })?;
        self.publish(py)
    }

    /// Steps every env with `actions` (float32 [num_envs, action…]). Returns the rows.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArray2<'_, f32>) -> PyResult<usize> {
        let a = actions
            .as_slice()
            .map_err(|_| PyValueError::new_err("actions must be a C-contiguous float32 array"))?
            .to_vec();
        self.with_batch(py, move |b| b.step(&a).map(|_| ()))?;
        self.publish(py)
    }

    /// EnvPool's send: starts `env_ids` stepping with `actions` (one row each); returns at once.
    fn send(&mut self, py: Python<'_>, actions: PyReadonlyArray2<'_, f32>, env_ids: Vec<usize>) -> PyResult<()> {
        let a = actions
            .as_slice()
            .map_err(|_| PyValueError::new_err("actions must be a C-contiguous float32 array"))?
            .to_vec();
        self.with_batch(py, move |b| b.send(&env_ids, &a))
    }

    /// EnvPool's recv: waits for the first `batch_size` envs to finish; returns the rows.
    fn recv(&mut self, py: Python<'_>, batch_size: usize) -> PyResult<usize> {
        self.with_batch(py, |b| b.recv(batch_size).map(|_| ()))?;
        self.publish(py)
    }

    /// Snapshots of `env_ids` (all when None), one bytes object each.
    #[pyo3(signature = (env_ids=None))]
    fn get_state<'py>(&self, py: Python<'py>, env_ids: Option<Vec<usize>>) -> PyResult<Vec<Bound<'py, PyBytes>>> {
        let states = self.with_batch(py, |b| b.get_states(env_ids.as_deref()))?;
        Ok(states.iter().map(|s| PyBytes::new(py, s)).collect())
    }

    /// Restores `env_ids` (all when None) from `snapshots`; returns the rows (the saved ones).
    #[pyo3(signature = (snapshots, env_ids=None))]
    fn set_state(&mut self, py: Python<'_>, snapshots: Vec<Vec<u8>>, env_ids: Option<Vec<usize>>) -> PyResult<usize> {
        self.with_batch(py, |b| {
            let refs: Vec<&[u8]> = snapshots.iter().map(Vec::as_slice).collect();
            b.set_states(env_ids.as_deref(), &refs).map(|_| ())
        })?;
        self.publish(py)
    }

    /// Frames of `env_ids` (all when None) from `camera` ("" for the env's default), uint8
    /// [rows, height, width, 3], top row first, with the env's markers.
    #[pyo3(signature = (env_ids=None, camera="", width=320, height=240))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        env_ids: Option<Vec<usize>>,
        camera: &str,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray4<u8>>> {
        let req = FrameRequest {
            camera: (!camera.is_empty()).then(|| camera.to_string()),
            width,
            height,
            ..FrameRequest::default()
        };
        let frames = py
            .allow_threads(|| {
                let guard = self.batch.lock().unwrap_or_else(|e| e.into_inner());
                let batch = guard.as_ref().ok_or_else(|| Error::FailedPrecondition("this env is closed".into()))?;
                let ids = env_ids.clone().unwrap_or_else(|| (0..batch.num_envs()).collect());
                let mut renderer = self.renderer.lock().unwrap_or_else(|e| e.into_inner());
                if renderer.is_none() {
                    *renderer = Some(BatchRenderer::new()?);
                }
                renderer.as_mut().expect("made above").render(batch, &ids, &req)
            })
            .map_err(py_err)?;
        let array = PyArray1::from_vec(py, frames.rgb);
        array.reshape([frames.rows, frames.height, frames.width, 3])
    }

    /// Ends the batch (its threads and envs); later calls raise RuntimeError.
    fn close(&mut self, py: Python<'_>) {
        let batch = self.batch.lock().unwrap_or_else(|e| e.into_inner()).take();
        py.allow_threads(move || drop(batch));
    }

    /// True once closed.
    #[getter]
    fn closed(&self) -> bool {
        self.batch.lock().unwrap_or_else(|e| e.into_inner()).is_none()
    }

    fn __repr__(&self) -> String {
        format!("NativeBatch(num_envs={}, rows={})", self.num_envs, self.rows)
    }
}

/// The MuJoCo version the engine runs.
#[pyfunction]
fn mujoco_version() -> String {
    ferrogym::mujoco::version_string()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativeBatch>()?;
    m.add_class::<remote::NativeChannel>()?;
    m.add("RpcError", m.py().get_type::<remote::RpcError>())?;
    m.add_function(wrap_pyfunction!(mujoco_version, m)?)?;
    Ok(())
}
