//! The example's error type: every failure says what it was about, and maps to an exit code.

use crate::common::files::FileError;
use std::fmt;
use std::path::PathBuf;
use std::process::ExitCode;

/// A command-line mistake found after parsing (it needs the scene or another flag to show):
/// the flag, and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UsageError {
    pub flag: &'static str,
    pub problem: String,
}

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.flag, self.problem)
    }
}

#[derive(Debug)]
pub enum RenderError {
    /// The command line is wrong (exit 2).
    Usage(UsageError),
    /// The scene or camera cannot be used.
    Scene(String),
    Gltf(layered_ao::scene::gltf_io::GltfError),
    Gpu(layered_ao::vk::VkError),
    Peel(layered_ao::peel::PeelError),
    Ao(layered_ao::ao::AoError),
    /// The AO pipeline refused the description or a frame.
    Pipeline(layered_ao::pipeline::PipelineError),
    #[cfg(feature = "reference")]
    Reference(layered_ao::reference::ReferenceError),
    /// The AO image and the reference could not be compared.
    #[cfg(feature = "reference")]
    Metrics(layered_ao::reference::MetricsError),
    Image(layered_ao::image_io::ImageIoError),
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A JSON or CSV file could not be written.
    File(FileError),
    /// Validation reported messages; every output was still written.
    Validation {
        count: u64,
        messages: Vec<String>,
    },
}

impl RenderError {
    pub fn exit_code(&self) -> ExitCode {
        match self {
            RenderError::Usage(_) => ExitCode::from(2),
            _ => ExitCode::FAILURE,
        }
    }
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::Usage(e) => write!(f, "{e} (run with --help for the flags)"),
            RenderError::Scene(m) => f.write_str(m),
            RenderError::Gltf(e) => write!(f, "{e}"),
            RenderError::Gpu(e) => write!(f, "{e}"),
            RenderError::Peel(e) => write!(f, "{e}"),
            RenderError::Ao(e) => write!(f, "{e}"),
            RenderError::Pipeline(e) => write!(f, "{e}"),
            #[cfg(feature = "reference")]
            RenderError::Reference(e) => write!(f, "reference: {e}"),
            #[cfg(feature = "reference")]
            RenderError::Metrics(e) => write!(f, "error metrics: {e}"),
            RenderError::Image(e) => write!(f, "{e}"),
            RenderError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            RenderError::File(e) => write!(f, "{e}"),
            RenderError::Validation { count, messages } => {
                write!(f, "validation reported {count} message(s):")?;
                for m in messages {
                    write!(f, "\n  {m}")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for RenderError {}

impl RenderError {
    /// A [`RenderError::Usage`]: `flag` and what is wrong with it.
    pub fn usage(flag: &'static str, problem: String) -> Self {
        RenderError::Usage(UsageError { flag, problem })
    }
}

impl From<UsageError> for RenderError {
    fn from(e: UsageError) -> Self {
        RenderError::Usage(e)
    }
}
impl From<FileError> for RenderError {
    fn from(e: FileError) -> Self {
        RenderError::File(e)
    }
}
impl From<layered_ao::scene::gltf_io::GltfError> for RenderError {
    fn from(e: layered_ao::scene::gltf_io::GltfError) -> Self {
        RenderError::Gltf(e)
    }
}
impl From<layered_ao::vk::VkError> for RenderError {
    fn from(e: layered_ao::vk::VkError) -> Self {
        RenderError::Gpu(e)
    }
}
impl From<layered_ao::peel::PeelError> for RenderError {
    fn from(e: layered_ao::peel::PeelError) -> Self {
        RenderError::Peel(e)
    }
}
impl From<layered_ao::ao::AoError> for RenderError {
    fn from(e: layered_ao::ao::AoError) -> Self {
        RenderError::Ao(e)
    }
}
impl From<layered_ao::pipeline::PipelineError> for RenderError {
    fn from(e: layered_ao::pipeline::PipelineError) -> Self {
        RenderError::Pipeline(e)
    }
}
#[cfg(feature = "reference")]
impl From<layered_ao::reference::ReferenceError> for RenderError {
    fn from(e: layered_ao::reference::ReferenceError) -> Self {
        RenderError::Reference(e)
    }
}
#[cfg(feature = "reference")]
impl From<layered_ao::reference::MetricsError> for RenderError {
    fn from(e: layered_ao::reference::MetricsError) -> Self {
        RenderError::Metrics(e)
    }
}
impl From<layered_ao::image_io::ImageIoError> for RenderError {
    fn from(e: layered_ao::image_io::ImageIoError) -> Self {
        RenderError::Image(e)
    }
}
