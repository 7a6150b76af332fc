//! Which runtime executes the ONNX graph. ort talks to one `OrtApi` per process: either tract
//! (pure Rust, built in, works everywhere) or ONNX Runtime's `libonnxruntime.so` loaded at run
//! time — from a path, `ORT_DYLIB_PATH`, or the PyPI `onnxruntime` wheel found automatically.
//! The first model loaded in a process fixes the backend.

use std::ffi::CStr;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use serde::{Deserialize, Serialize};

use crate::DepthError;

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// ONNX Runtime when its library is found (about ten times faster on CPU), else tract.
    #[default]
    Auto,
    /// tract through ort-tract: no shared library, CPU only; works everywhere.
    Tract,
    /// ONNX Runtime, loaded dynamically.
    Onnxruntime,
}

impl Backend {
    pub fn as_str(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Tract => "tract",
            Backend::Onnxruntime => "onnxruntime",
        }
    }
}

impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Backend::Auto),
            "tract" => Ok(Backend::Tract),
            "onnxruntime" | "ort" => Ok(Backend::Onnxruntime),
            other => Err(format!("unknown depth backend '{other}' (auto, tract or onnxruntime)")),
        }
    }
}

/// ONNX Runtime execution providers navid can ask for (CPU is always there as the fallback
/// inside ONNX Runtime; a requested GPU provider that cannot start is an error).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum ExecutionProvider {
    #[default]
    Cpu,
    Cuda,
    Tensorrt,
}

#[derive(Clone, Debug, PartialEq, Default)]
pub struct RuntimeOptions {
    pub backend: Backend,
    /// libonnxruntime.so to load; `None`: ORT_DYLIB_PATH, then the Python onnxruntime package.
    pub onnxruntime_library: Option<PathBuf>,
    pub execution_provider: ExecutionProvider,
    /// Intra-op threads (ONNX Runtime; 0: its default).
    pub threads: usize,
    /// Let ONNX Runtime's intra-op threads busy-wait for work between inferences (its own
    /// default). Off here: spinning saves little per frame and takes a core from the other
    /// nodes on a small robot computer (`navid bench pipeline`).
    pub spin_threads: bool,
}

/// The backend this process runs, with its one environment (tract allows only one per process).
static ACTIVE: OnceLock<ActiveBackend> = OnceLock::new();
static INIT: Mutex<()> = Mutex::new(());

/// The backend a process runs once [`activate`]d.
pub struct ActiveBackend {
    /// Tract or Onnxruntime (never Auto).
    pub backend: Backend,
    /// In words, with the library's version and path for ONNX Runtime.
    pub description: String,
    pub environment: ort::environment::Environment,
}

/// `options.backend` made concrete, with the library to load for ONNX Runtime: `Auto` is ONNX
/// Runtime when its library is given or found, else tract.
fn resolve(options: &RuntimeOptions) -> Result<(Backend, Option<PathBuf>), DepthError> {
    let library = || options.onnxruntime_library.clone().map(Ok).unwrap_or_else(find_onnxruntime);
    match options.backend {
        Backend::Tract => Ok((Backend::Tract, None)),
        Backend::Onnxruntime => Ok((Backend::Onnxruntime, Some(library().map_err(DepthError::Backend)?))),
        Backend::Auto => Ok(match library() {
            Ok(path) => (Backend::Onnxruntime, Some(path)),
            Err(_) => (Backend::Tract, None),
        }),
    }
}

/// Make `options.backend` the process's backend (idempotent). `Auto` takes the one already
/// running, or picks ONNX Runtime when its library is found, else tract.
pub fn activate(options: &RuntimeOptions) -> Result<&'static ActiveBackend, DepthError> {
    let _guard = INIT.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(active) = ACTIVE.get() {
        if options.backend != Backend::Auto && active.backend != options.backend {
            return Err(DepthError::Backend(format!(
                "this process already runs the {} backend; one process uses one backend",
                active.backend.as_str()
            )));
        }
        return Ok(active);
    }
    let (backend, library) = resolve(options)?;
    let description = match library {
        Some(path) => activate_onnxruntime(&path)?,
        None => activate_tract()?,
    };
    let environment = ort::init().with_name("navid_depth").build().map_err(|e| DepthError::Backend(e.to_string()))?;
    Ok(ACTIVE.get_or_init(|| ActiveBackend { backend, description, environment }))
}

#[cfg(feature = "tract")]
fn activate_tract() -> Result<String, DepthError> {
    ort::set_api(ort_tract::api());
    Ok("tract (ort-tract, pure Rust)".into())
}

#[cfg(not(feature = "tract"))]
fn activate_tract() -> Result<String, DepthError> {
    Err(DepthError::Backend("this build has no tract backend (cargo feature `tract`)".into()))
}

fn activate_onnxruntime(path: &Path) -> Result<String, DepthError> {
    // SAFETY: loading a shared library runs its initialisers; libonnxruntime's are benign. The
    // library stays loaded for the life of the process (ort keeps function pointers into it).
    let lib = unsafe { libloading::Library::new(path) }
        .map_err(|e| DepthError::Backend(format!("cannot load {}: {e}", path.display())))?;
    let (api, version) = unsafe {
        let get_base: libloading::Symbol<unsafe extern "system" fn() -> *const ort::sys::OrtApiBase> = lib
            .get(b"OrtGetApiBase")
            .map_err(|_| DepthError::Backend(format!("{} is not ONNX Runtime (no OrtGetApiBase)", path.display())))?;
        let base = get_base();
        if base.is_null() {
            return Err(DepthError::Backend(format!("{}: OrtGetApiBase returned nothing", path.display())));
        }
        let version = CStr::from_ptr(((*base).GetVersionString)()).to_string_lossy().into_owned();
        let api = ((*base).GetApi)(ort::sys::ORT_API_VERSION);
        if api.is_null() {
            return Err(DepthError::Backend(format!(
                "ONNX Runtime {version} at {} does not offer API version {} (needs 1.{} or newer)",
                path.display(),
                ort::sys::ORT_API_VERSION,
                ort::sys::ORT_API_VERSION
            )));
        }
        ((*api).clone(), version)
    };
    std::mem::forget(lib);
    ort::set_api(api);
    Ok(format!("ONNX Runtime {version} ({})", path.display()))
}

/// libonnxruntime.so: ORT_DYLIB_PATH, else the `onnxruntime` Python package (site-packages of
/// the usual prefixes, then whatever `python3` imports).
pub fn find_onnxruntime() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        return Ok(PathBuf::from(p));
    }
    let mut package_dirs: Vec<PathBuf> = Vec::new();
    let mut prefixes: Vec<PathBuf> = vec!["/usr/local/lib".into(), "/usr/lib".into()];
    if let Some(v) = std::env::var_os("VIRTUAL_ENV") {
        prefixes.insert(0, PathBuf::from(v).join("lib"));
    }
    if let Some(h) = std::env::var_os("HOME") {
        prefixes.push(PathBuf::from(h).join(".local/lib"));
    }
    for prefix in &prefixes {
        for python in read_dir_sorted(prefix).into_iter().filter(|p| file_name_starts(p, "python3")) {
            for sub in ["site-packages", "dist-packages"] {
                package_dirs.push(python.join(sub).join("onnxruntime"));
            }
        }
    }
    if let Some(dir) = python_package_dir() {
        package_dirs.push(dir);
    }
    for dir in &package_dirs {
        if let Some(lib) =
            read_dir_sorted(&dir.join("capi")).into_iter().find(|p| file_name_starts(p, "libonnxruntime.so"))
        {
            return Ok(lib);
        }
    }
    Err("no libonnxruntime.so found: `pip install onnxruntime` (or onnxruntime-gpu), or set ORT_DYLIB_PATH \
         or the onnxruntime_library parameter"
        .into())
}

fn python_package_dir() -> Option<PathBuf> {
    let out = std::process::Command::new("python3")
        .args(["-c", "import onnxruntime, os; print(os.path.dirname(onnxruntime.__file__))"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    let line = String::from_utf8(out.stdout).ok()?;
    let line = line.trim();
    (out.status.success() && !line.is_empty()).then(|| PathBuf::from(line))
}

fn read_dir_sorted(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(dir).map(|r| r.flatten().map(|e| e.path()).collect()).unwrap_or_default();
    v.sort();
    v
}

fn file_name_starts(p: &Path, prefix: &str) -> bool {
    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix))
}
