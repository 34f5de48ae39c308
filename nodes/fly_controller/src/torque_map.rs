//! The feedforward torque map (`fly_cores::controller::torque_map`: curves, model grid, JSON
//! format) and its file I/O, which stays in the shell: [`MapFile`] loads and saves map files.

use std::path::Path;

pub use fly_cores::controller::torque_map::*;

/// Reading and writing torque map files.
pub trait MapFile: Sized {
    /// Loads a map file; the map's source is the path.
    fn load(path: &Path) -> Result<Self, MapError>;
    /// Writes the map file.
    fn save(&self, path: &Path) -> Result<(), MapError>;
}

impl MapFile for TorqueMap {
    fn load(path: &Path) -> Result<Self, MapError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| MapError::Io {
            path: shown.clone(),
            source,
        })?;
        TorqueMap::from_file_text(&text, &shown)
    }

    fn save(&self, path: &Path) -> Result<(), MapError> {
        std::fs::write(path, self.to_json()).map_err(|source| MapError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}
