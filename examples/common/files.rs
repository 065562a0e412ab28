//! Writing the examples' JSON and CSV files, with errors that name the file.

use serde::Serialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// A file that could not be written, and why.
#[derive(Debug)]
pub struct FileError {
    pub path: PathBuf,
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot write {}: {}", self.path.display(), self.source)
    }
}

impl std::error::Error for FileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(self.source.as_ref())
    }
}

fn error(path: &Path, source: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> FileError {
    FileError {
        path: path.to_path_buf(),
        source: source.into(),
    }
}

/// `value` as pretty-printed JSON (non-finite numbers become `null`), with a final newline.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<(), FileError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| error(path, e))?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| error(path, e))
}

/// One CSV row per item; the header is the row type's field names.
pub fn write_csv<R: Serialize>(path: &Path, rows: impl IntoIterator<Item = R>) -> Result<(), FileError> {
    let mut writer = csv::Writer::from_path(path).map_err(|e| error(path, e))?;
    for row in rows {
        writer.serialize(row).map_err(|e| error(path, e))?;
    }
    writer.flush().map_err(|e| error(path, e))
}
