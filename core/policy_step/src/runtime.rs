//! A loaded, checked model and the engine that runs it: the portable engine
//! (`crate::portable`) for the Acrobotics actor's own graph, or ONNX
//! Runtime, loaded at run time from the library the project's set-up takes
//! from the PyPI onnxruntime wheel (no download at build time).

use crate::{Actor, Inference, RuntimeError, non_finite};
use acro_model::ModelInfo;
use ort::AsPointer;
use ort::memory::Allocator;
use ort::session::builder::GraphOptimizationLevel;
use ort::session::{IoBinding, Session};
use ort::value::Tensor;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A graph tensor must be float32 of shape [batch, width] (batch 1 or dynamic).
fn check_tensor(what: &str, ty: &ort::value::ValueType, width: usize) -> Result<(), String> {
    let (Some(shape), Some(element)) = (ty.tensor_shape(), ty.tensor_type()) else {
        return Err(format!("the graph's {what} is not a tensor"));
    };
    if element != ort::value::TensorElementType::Float32 {
        return Err(format!("the graph's {what} is {element:?}, not float32"));
    }
    let dims: Vec<i64> = shape.iter().copied().collect();
    let ok = dims.len() == 2 && (dims[0] == 1 || dims[0] < 0) && (dims[1] == width as i64 || dims[1] < 0);
    if !ok {
        return Err(format!("the graph's {what} has shape {dims:?}; the metadata's layout needs [batch, {width}]"));
    }
    Ok(())
}

/// Where the set-up script puts the library, for builds from this checkout.
fn default_library() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.cache/onnxruntime/libonnxruntime.so")
}

fn environment() -> Result<&'static ort::environment::Environment, RuntimeError> {
    static ENVIRONMENT: OnceLock<Result<ort::environment::Environment, RuntimeError>> = OnceLock::new();
    ENVIRONMENT
        .get_or_init(|| {
            let candidates: Vec<PathBuf> = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from).into_iter().chain([default_library()]).collect();
            let Some(path) = candidates.iter().find(|p| p.exists()) else {
                return Err(RuntimeError::LibraryMissing { looked: candidates.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ") });
            };
            let load = |e: String| RuntimeError::LibraryLoad { path: path.display().to_string(), reason: e };
            ort::init_from(path).map_err(|e| load(e.to_string()))?.with_name("acrobotics").build().map_err(|e| load(e.to_string()))
        })
        .as_ref()
        .map_err(|e| match e {
            RuntimeError::LibraryMissing { looked } => RuntimeError::LibraryMissing { looked: looked.clone() },
            other => RuntimeError::LibraryLoad { path: String::new(), reason: other.to_string() },
        })
}

/// The graph's input and output, allocated once and bound to the session, so
/// that a tick writes the observation in place and runs without allocating.
struct BoundTensors {
    binding: IoBinding,
    obs: Tensor<f32>,
    actions: Tensor<f32>,
}

impl BoundTensors {
    fn new(session: &Session, width: usize) -> ort::Result<BoundTensors> {
        let allocator = Allocator::default();
        let obs = Tensor::<f32>::new(&allocator, [1usize, width])?;
        let mut actions = Tensor::<f32>::new(&allocator, [1usize, 12])?;
        let mut binding = session.create_binding()?;
        // An owned CPU tensor is bound as itself (no copy): writes to its
        // buffer are what the next run reads.
        binding.bind_input(acro_model::writer::INPUT, &obs)?;
        binding.bind_output(acro_model::writer::OUTPUT, &mut actions)?;
        Ok(BoundTensors { binding, obs, actions })
    }
}

/// The code that computes the network.
enum Engine {
    OnnxRuntime { session: Session, bound: Box<BoundTensors> },
    Portable(Box<crate::portable::PortableActor>),
}

/// A loaded, checked model ready to run one observation at a time.
pub struct PolicyRuntime {
    engine: Engine,
    /// The model's metadata, checked at load.
    pub info: ModelInfo,
    /// The file it was loaded from.
    pub path: PathBuf,
    /// The network's output of the last `act`, before the clip (for the
    /// saturation report: a raw action past the clip explores nothing).
    pub last_raw: [f64; 12],
}

impl PolicyRuntime {
    /// Loads `path` and refuses it unless its metadata matches `expected`
    /// (layout, joint names and order, default pose, scale, gains, period),
    /// with the default engine ([`Inference::Auto`]).
    pub fn load(path: &Path, expected: &ModelInfo) -> Result<PolicyRuntime, RuntimeError> {
        PolicyRuntime::load_with(path, expected, Inference::Auto)
    }

    /// [`PolicyRuntime::load`] with the engine `inference`.
    pub fn load_with(path: &Path, expected: &ModelInfo, inference: Inference) -> Result<PolicyRuntime, RuntimeError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| RuntimeError::Read { path: shown.clone(), reason: e.to_string() })?;
        let refused = |reason: String| RuntimeError::Refused { path: shown.clone(), reason };
        let props = acro_model::writer::read_metadata(&bytes).map_err(|e| refused(format!("not an ONNX model: {e}")))?;
        let info = ModelInfo::from_props(&props).map_err(|e| refused(e.to_string()))?;
        info.check_against(expected).map_err(|e| refused(e.to_string()))?;
        if let Some(version) = info.upgraded_from() {
            tracing::warn!(
                "{shown}: a format-{version} model, without the keys of format {}: read with today's values (action clip ±{}, feet {:?}, conventions {:?}); re-export it to carry them",
                acro_model::metadata::FORMAT_VERSION,
                info.action_clip,
                info.foot_names,
                info.conventions.values().collect::<Vec<_>>()
            );
        }
        let standard = match inference {
            Inference::Onnxruntime => None,
            Inference::Portable => Some(
                acro_model::read_standard_actor(&bytes, &info)
                    .map_err(|e| refused(format!("the portable engine runs only the Acrobotics actor's graph, and {e}; run it with inference = \"onnxruntime\"")))?,
            ),
            Inference::Auto => acro_model::read_standard_actor(&bytes, &info).inspect_err(|e| tracing::info!("{shown}: not the Acrobotics actor's graph ({e}): ONNX Runtime runs it")).ok(),
        };
        let engine = match standard {
            Some(weights) => Engine::Portable(Box::new(crate::portable::PortableActor::new(&weights, &info).map_err(&refused)?)),
            None => onnxruntime_engine(&bytes, &info, &refused)?,
        };
        let mut runtime = PolicyRuntime { engine, info, path: path.to_path_buf(), last_raw: [0.0; 12] };
        // One inference on a zero observation, so that a graph that cannot
        // run, or gives no finite actions, is refused before the first tick.
        let zeros = vec![0.0f32; runtime.info.layout.size];
        let actions = runtime.infer(&zeros).map_err(|e| refused(format!("one inference on a zero observation failed: {e}")))?;
        if let Some(e) = non_finite(&actions) {
            return Err(refused(format!("on a zero observation: {e}")));
        }
        Ok(runtime)
    }

    /// Which engine computes the network: `portable` or `onnxruntime`.
    pub fn engine(&self) -> Inference {
        match self.engine {
            Engine::Portable(_) => Inference::Portable,
            Engine::OnnxRuntime { .. } => Inference::Onnxruntime,
        }
    }
}

/// An ONNX Runtime session for the graph, checked against the layout.
fn onnxruntime_engine(bytes: &[u8], info: &ModelInfo, refused: &dyn Fn(String) -> RuntimeError) -> Result<Engine, RuntimeError> {
    let env = environment()?;
    // One intra-op thread: a thread per core starves the control loop.
    let session = (|| -> Result<Session, String> {
        let builder = Session::builder(env).map_err(|e| e.to_string())?;
        let builder = builder.with_optimization_level(GraphOptimizationLevel::All).map_err(|e| e.to_string())?;
        let mut builder = builder.with_intra_threads(1).map_err(|e| e.to_string())?;
        builder.commit_from_memory(bytes).map_err(|e| e.to_string())
    })()
    .map_err(|e| refused(format!("ONNX Runtime cannot load it: {e}")))?;
    let inputs: Vec<String> = session.inputs().iter().map(|i| i.name().to_string()).collect();
    let outputs: Vec<String> = session.outputs().iter().map(|o| o.name().to_string()).collect();
    if inputs != [acro_model::writer::INPUT] || outputs != [acro_model::writer::OUTPUT] {
        return Err(refused(format!("inputs {inputs:?} / outputs {outputs:?}, expected [\"obs\"] / [\"actions\"]")));
    }
    // The graph itself, not only its metadata: shapes against the layout...
    check_tensor("input obs", session.inputs()[0].dtype(), info.layout.size).map_err(refused)?;
    check_tensor("output actions", session.outputs()[0].dtype(), 12).map_err(refused)?;
    let bound = BoundTensors::new(&session, info.layout.size).map_err(|e| refused(format!("ONNX Runtime cannot bind its input and output: {e}")))?;
    Ok(Engine::OnnxRuntime { session, bound: Box::new(bound) })
}

impl PolicyRuntime {
    /// Actions for one observation. No Rust heap allocation on the way: the
    /// portable engine's buffers are made at load; for ONNX Runtime the
    /// observation goes into the bound input tensor and the run writes the
    /// bound output tensor (its C++ side keeps its own arena).
    pub fn infer(&mut self, obs: &[f32]) -> Result<[f64; 12], RuntimeError> {
        let inference = |e: ort::Error| RuntimeError::Inference(e.to_string());
        if obs.len() != self.info.layout.size {
            return Err(RuntimeError::Inference(format!("observation has {} values, the model takes {}", obs.len(), self.info.layout.size)));
        }
        let (session, bound) = match &mut self.engine {
            Engine::Portable(actor) => return Ok(actor.infer(obs)),
            Engine::OnnxRuntime { session, bound } => (session, bound),
        };
        let (_, input) = bound.obs.try_extract_tensor_mut::<f32>().map_err(inference)?;
        input.copy_from_slice(obs);
        // `Session::run_binding` would wrap the (already bound) output in a
        // new `SessionOutputs` map each call; the C API's run does not.
        // SAFETY: both pointers come from live objects owned by `self`; the
        // binding's tensors are owned by it and by `self.bound`, and `&mut self`
        // keeps the session from running on another thread meanwhile.
        let status = unsafe { (ort::api().RunWithBinding)(session.ptr().cast_mut(), std::ptr::null(), bound.binding.ptr()) };
        // SAFETY: `status` is what ONNX Runtime just returned (null is success).
        unsafe { ort::Error::result_from_status(status) }.map_err(inference)?;
        let (_, values) = bound.actions.try_extract_tensor::<f32>().map_err(inference)?;
        if values.len() != 12 {
            return Err(RuntimeError::Inference(format!("model produced {} actions", values.len())));
        }
        let mut actions = [0.0; 12];
        for (a, v) in actions.iter_mut().zip(values) {
            *a = *v as f64;
        }
        Ok(actions)
    }

    /// The policy's action for an observation: the network's output clipped
    /// to ± the model's `action_clip`, as in training (the previous-action input gets this
    /// too). Non-finite outputs are an error, not actions: a clamp lets NaN
    /// through, and no target may come from one.
    pub fn act(&mut self, obs: &[f32]) -> Result<[f64; 12], RuntimeError> {
        let actions = self.infer(obs)?;
        if let Some(e) = non_finite(&actions) {
            return Err(e);
        }
        self.last_raw = actions;
        let clip = self.info.action_clip;
        Ok(actions.map(|a| a.clamp(-clip, clip)))
    }

    /// Joint position targets for actions ([`crate::targets`]).
    pub fn targets(&self, actions: &[f64; 12]) -> [f64; 12] {
        crate::targets(&self.info, actions)
    }
}

impl Actor for PolicyRuntime {
    fn info(&self) -> &ModelInfo {
        &self.info
    }

    fn act(&mut self, obs: &[f32]) -> Result<[f64; 12], RuntimeError> {
        PolicyRuntime::act(self, obs)
    }
}
