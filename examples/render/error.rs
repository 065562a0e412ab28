//! The example's error type: every failure says what it was about, and maps to an exit code.

use crate::cli::UsageError;
use std::fmt;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug)]
pub enum RenderError {
    /// The command line is wrong (exit 2).
    Usage(UsageError),
    /// A flag of the contract whose pass does not exist yet (exit 3).
    NotImplemented {
        flag: &'static str,
    },
    /// The scene or camera cannot be used.
    Scene(String),
    Gltf(layered_ao::scene::gltf_io::GltfError),
    Gpu(layered_ao::vk::VkError),
    Peel(layered_ao::peel::PeelError),
    Image(layered_ao::image_io::ImageIoError),
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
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
            RenderError::NotImplemented { .. } => ExitCode::from(3),
            _ => ExitCode::FAILURE,
        }
    }
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::Usage(e) => write!(f, "{e} (run with --help for the flags)"),
            RenderError::NotImplemented { flag } => write!(
                f,
                "{flag} is not implemented yet (the AO passes and the ground truth come later; \
                 this build only peels the G-buffer)"
            ),
            RenderError::Scene(m) => f.write_str(m),
            RenderError::Gltf(e) => write!(f, "{e}"),
            RenderError::Gpu(e) => write!(f, "{e}"),
            RenderError::Peel(e) => write!(f, "{e}"),
            RenderError::Image(e) => write!(f, "{e}"),
            RenderError::Io { path, source } => write!(f, "{}: {source}", path.display()),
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
    /// A [`RenderError::Usage`] from a message.
    pub fn usage(message: String) -> Self {
        RenderError::Usage(UsageError(message))
    }
}

impl From<UsageError> for RenderError {
    fn from(e: UsageError) -> Self {
        RenderError::Usage(e)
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
impl From<layered_ao::image_io::ImageIoError> for RenderError {
    fn from(e: layered_ao::image_io::ImageIoError) -> Self {
        RenderError::Image(e)
    }
}
