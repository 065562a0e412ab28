//! The benchmark's pictures (filled in when the plot and sheet renderer lands).

use crate::sweep::{BoxError, Results};
use std::path::Path;

pub fn write_pictures(_dir: &Path, _results: &Results) -> Result<(), BoxError> {
    Ok(())
}
