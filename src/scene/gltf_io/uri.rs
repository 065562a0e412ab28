//! Buffer URIs: embedded `data:` URIs and external files, the latter only from the folders
//! [`LoadOptions`] allows.

use std::io::Read;
use std::path::{Path, PathBuf};

use base64::engine::general_purpose::{GeneralPurpose, GeneralPurposeConfig};
use base64::engine::DecodePaddingMode;
use base64::{alphabet, Engine};
use percent_encoding::percent_decode_str;

use super::LoadOptions;

/// Why a URI gave no data.
pub(super) enum UriError {
    /// It resolves outside the folders [`LoadOptions`] allows.
    Outside,
    /// Anything else: a bad `data:` URI, an unsupported scheme, a missing file.
    Unreadable(String),
}

impl From<String> for UriError {
    fn from(reason: String) -> Self {
        UriError::Unreadable(reason)
    }
}

/// Reads a buffer URI: an embedded base64 `data:` URI or a relative file path inside the
/// folders `options` allows. At most `declared` bytes are read from a file.
pub(super) fn read(
    uri: &str,
    base: Option<&Path>,
    declared: u64,
    options: &LoadOptions,
) -> Result<Vec<u8>, UriError> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or_else(|| "data: URI is not base64-encoded".to_string())?;
        return Ok(decode_base64(payload)?);
    }
    // Anything else with a scheme ("http:", "file:", ...) is not fetched.
    let scheme_end = uri.find(':');
    let first_sep = uri.find('/');
    if let Some(colon) = scheme_end {
        if first_sep.is_none_or(|slash| colon < slash) {
            return Err(format!("URI scheme of {uri:?} is not supported").into());
        }
    }
    let base =
        base.ok_or_else(|| format!("external file {uri:?} cannot be resolved: input has no base directory"))?;
    let relative = percent_decode_str(uri)
        .decode_utf8()
        .map_err(|_| format!("URI {uri:?} does not decode to UTF-8"))?;
    let path = resolve_inside(base, Path::new(&*relative), options)?;
    let file = std::fs::File::open(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut data = Vec::new();
    file.take(declared)
        .read_to_end(&mut data)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(data)
}

/// `base/relative`, canonicalised (symbolic links followed), if it lies in `base` or one of
/// the allowed roots. Without extra roots, a path that leaves `base` by its own components
/// (absolute, or more `..` than folders) is refused before the file system is asked, so a
/// refusal says nothing about which files exist.
fn resolve_inside(base: &Path, relative: &Path, options: &LoadOptions) -> Result<PathBuf, UriError> {
    use std::path::Component;
    let joined = base.join(relative);
    if options.allow_paths_outside_asset_dir {
        return Ok(joined);
    }
    if options.allowed_roots.is_empty() {
        let mut depth = 0usize;
        for c in relative.components() {
            match c {
                Component::Normal(_) => depth += 1,
                Component::CurDir => {}
                Component::ParentDir => depth = depth.checked_sub(1).ok_or(UriError::Outside)?,
                Component::RootDir | Component::Prefix(_) => return Err(UriError::Outside),
            }
        }
    }
    let canonical = |p: &Path| p.canonicalize().map_err(|e| format!("{}: {e}", p.display()));
    let target = canonical(&joined)?;
    let inside = std::iter::once(base)
        .chain(options.allowed_roots.iter().map(PathBuf::as_path))
        .filter_map(|root| root.canonicalize().ok())
        .any(|root| target.starts_with(root));
    // The canonical path is the one opened: a link checked above cannot lead elsewhere.
    if inside {
        Ok(target)
    } else {
        Err(UriError::Outside)
    }
}

/// Base64 as glTF writers produce it: the standard alphabet (or the URL-safe one, which a
/// few tools use), padding optional, non-zero trailing bits tolerated, whitespace ignored.
fn decode_base64(payload: &str) -> Result<Vec<u8>, String> {
    const LENIENT: GeneralPurposeConfig = GeneralPurposeConfig::new()
        .with_decode_padding_mode(DecodePaddingMode::Indifferent)
        .with_decode_allow_trailing_bits(true);
    const STANDARD: GeneralPurpose = GeneralPurpose::new(&alphabet::STANDARD, LENIENT);
    const URL_SAFE: GeneralPurpose = GeneralPurpose::new(&alphabet::URL_SAFE, LENIENT);
    let compact: String;
    let payload = if payload.bytes().any(|b| b.is_ascii_whitespace()) {
        compact = payload.chars().filter(|c| !c.is_ascii_whitespace()).collect();
        &compact
    } else {
        payload
    };
    let engine = if payload.contains(['-', '_']) {
        &URL_SAFE
    } else {
        &STANDARD
    };
    engine
        .decode(payload)
        .map_err(|e| format!("data: URI: base64: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_with_and_without_padding() {
        assert_eq!(decode_base64("TWFu").as_deref(), Ok(&b"Man"[..]));
        assert_eq!(decode_base64("TWE=").as_deref(), Ok(&b"Ma"[..]));
        assert_eq!(decode_base64("TWE").as_deref(), Ok(&b"Ma"[..]));
        assert_eq!(decode_base64("TQ==").as_deref(), Ok(&b"M"[..]));
        assert_eq!(decode_base64("TW\nFu ").as_deref(), Ok(&b"Man"[..]));
        assert_eq!(decode_base64("-_8").as_deref(), Ok(&[0xfb, 0xff][..]));
        assert!(decode_base64("TWF*").is_err());
        assert!(decode_base64("T").is_err());
        assert!(decode_base64("TQ==TQ").is_err());
    }

    #[test]
    fn escapes_outside_the_folder_are_refused_without_asking_the_file_system() {
        let strict = LoadOptions::default();
        let base = Path::new("no-such-folder");
        for relative in ["../a.bin", "x/../../a.bin", "/etc/hostname"] {
            assert!(
                matches!(
                    resolve_inside(base, Path::new(relative), &strict),
                    Err(UriError::Outside)
                ),
                "{relative}"
            );
        }
        // Inside, but missing: an ordinary unreadable file, not a refusal.
        assert!(matches!(
            resolve_inside(base, Path::new("x/../a.bin"), &strict),
            Err(UriError::Unreadable(_))
        ));
    }
}
