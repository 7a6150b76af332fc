//! Where nodes find their data files (models).

use std::path::{Path, PathBuf};

/// A relative path from the working directory, else from $NAVID_HOME (where navid is installed).
pub fn resolve_data_path(path: &str) -> PathBuf {
    let p = Path::new(path);
    if p.is_absolute() || p.exists() {
        return p.to_path_buf();
    }
    match std::env::var_os("NAVID_HOME") {
        Some(home) if Path::new(&home).join(p).exists() => Path::new(&home).join(p),
        _ => p.to_path_buf(),
    }
}
