//! The framing every cache file shares: magic, format version, the full key, a checksummed
//! payload; atomic writes. The k_A and the directional entries differ only in magic, version,
//! key and payload.
//!
//! ```text
//! magic    8 bytes                 (ends in \r\n: catches text-mode mangling)
//! version  u32
//! key_len  u32, key bytes          (the full key, compared byte for byte)
//! pay_len  u64, checksum u64       (FNV-1a 64 over the payload)
//! payload
//! ```

use super::{CacheError, InvalidReason};
use crate::scene::Fnv1a;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One kind of cache file: its magic and the format version this build reads and writes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Format {
    pub magic: &'static [u8; 8],
    pub version: u32,
}

impl Format {
    /// The whole file for `key` and `payload`.
    pub fn seal(&self, key: &[u8], payload: &[u8]) -> Vec<u8> {
        let mut checksum = Fnv1a::default();
        checksum.write(payload);
        let mut out = Vec::with_capacity(payload.len() + key.len() + 40);
        out.extend_from_slice(self.magic);
        out.extend_from_slice(&self.version.to_le_bytes());
        out.extend_from_slice(&(key.len() as u32).to_le_bytes());
        out.extend_from_slice(key);
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&checksum.finish().to_le_bytes());
        out.extend_from_slice(payload);
        out
    }

    /// The payload of a file sealed for `key`, once magic, version, key and checksum check.
    pub fn open<'a>(&self, bytes: &'a [u8], key: &[u8]) -> Result<&'a [u8], InvalidReason> {
        let mut r = Reader(bytes);
        if r.take(self.magic.len()).map_err(|_| InvalidReason::BadMagic)? != self.magic {
            return Err(InvalidReason::BadMagic);
        }
        let version = r.u32()?;
        if version != self.version {
            return Err(InvalidReason::UnsupportedVersion { found: version });
        }
        let key_len = r.u32()? as usize;
        if r.take(key_len)? != key {
            return Err(InvalidReason::KeyMismatch);
        }
        let payload_len = usize::try_from(r.u64()?).map_err(|_| InvalidReason::Truncated)?;
        let checksum = r.u64()?;
        let payload = r.take(payload_len)?;
        if !r.0.is_empty() {
            return Err(InvalidReason::Malformed("trailing bytes after the payload"));
        }
        let mut h = Fnv1a::default();
        h.write(payload);
        if h.finish() != checksum {
            return Err(InvalidReason::ChecksumMismatch);
        }
        Ok(payload)
    }
}

/// The bytes of the file at `path`: `Ok(None)` when there is none.
pub(crate) fn read(path: &Path) -> Result<Option<Vec<u8>>, InvalidReason> {
    match std::fs::read(path) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(InvalidReason::Unreadable(e.to_string())),
    }
}

/// Writes `bytes` to `dir/file_name` atomically: a temporary file in the same folder, synced,
/// then renamed over the entry, so a reader never sees a half-written file and concurrent
/// writers cannot interleave.
pub(crate) fn write_atomically(dir: &Path, file_name: &str, bytes: &[u8]) -> Result<PathBuf, CacheError> {
    let path = dir.join(file_name);
    let err = |e: std::io::Error| CacheError {
        path: path.clone(),
        message: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(err)?;
    // Unique per process and call, so concurrent writers never share a temporary file.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let tmp = dir.join(format!(".{file_name}.{}.{nanos}.tmp", std::process::id()));
    let written = write_synced(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, &path));
    if let Err(e) = written {
        // Best effort: a stray temporary file is harmless, the error is what matters.
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    Ok(path)
}

fn write_synced(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = std::fs::File::create(path)?;
    f.write_all(bytes)?;
    f.sync_all()
}

/// Appends little-endian values to a payload.
#[derive(Default)]
pub(crate) struct Writer(pub Vec<u8>);

impl Writer {
    pub fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32s(&mut self, v: &[f32]) {
        v.iter().for_each(|&x| self.f32(x));
    }
    pub fn bytes(&mut self, v: &[u8]) {
        self.0.extend_from_slice(v);
    }
}

/// Reads little-endian values off a byte slice; running out is [`InvalidReason::Truncated`].
pub(crate) struct Reader<'a>(pub &'a [u8]);

impl<'a> Reader<'a> {
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], InvalidReason> {
        if self.0.len() < n {
            return Err(InvalidReason::Truncated);
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    pub fn array<const N: usize>(&mut self) -> Result<[u8; N], InvalidReason> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    pub fn u32(&mut self) -> Result<u32, InvalidReason> {
        self.array().map(u32::from_le_bytes)
    }
    pub fn u64(&mut self) -> Result<u64, InvalidReason> {
        self.array().map(u64::from_le_bytes)
    }
    pub fn f32(&mut self) -> Result<f32, InvalidReason> {
        self.array().map(f32::from_le_bytes)
    }
    pub fn f64(&mut self) -> Result<f64, InvalidReason> {
        self.array().map(f64::from_le_bytes)
    }
    pub fn f32s(&mut self, n: usize) -> Result<Vec<f32>, InvalidReason> {
        let bytes = self.take(4 * n)?;
        Ok(bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    /// Whether everything has been read.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}
