//! Write-then-rename, so that outputs are either complete or absent.

use crate::IoError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary name used while `path` is being written: `.<name>.tmp<pid>` beside it.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// Where an output given as `path` is written. The rule: a symlink is written through (the
/// file it points to is replaced, the link stays, as `>` in a shell does), up to 40 links
/// deep; an existing path that is not a regular file (a directory, a device such as
/// `/dev/stdout`, a FIFO, a socket) is refused, never replaced by a file.
fn output_target(path: &Path) -> Result<PathBuf, IoError> {
    let mut target = path.to_path_buf();
    for _ in 0..40 {
        let meta = match std::fs::symlink_metadata(&target) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(target),
            Err(e) => return Err(IoError::io(path, e)),
        };
        if meta.file_type().is_symlink() {
            let link = std::fs::read_link(&target).map_err(|e| IoError::io(path, e))?;
            target = match target.parent() {
                Some(dir) if link.is_relative() => dir.join(link),
                _ => link,
            };
            continue;
        }
        if !meta.is_file() {
            return Err(IoError::content(
                path,
                "exists and is not a regular file (a directory, device, FIFO or socket); a4t \
                 writes outputs only to regular files or through symlinks to them",
            ));
        }
        return Ok(target);
    }
    Err(IoError::content(path, "more than 40 symlinks deep"))
}

/// Calls `fill` with a temporary file beside `path` (beside the file it links to, for a
/// symlink), then renames it onto that file. On any error the temporary file is removed
/// and `path` is left as it was. See [`output_target`] for symlinks and special files.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), IoError>,
) -> Result<(), IoError> {
    let target = output_target(path)?;
    if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| IoError::io(dir, e))?;
    }
    let tmp = temp_path(&target);
    let result = fill(&tmp)
        .map_err(|e| as_write_error(e, path))
        .and_then(|()| {
            std::fs::rename(&tmp, &target).map_err(|e| IoError::Write {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// An error of the writer of the temporary file, as an error about the output the user
/// named (issue #13: "`.out.png.tmp123`: cannot decode: No space left on device").
fn as_write_error(e: IoError, path: &Path) -> IoError {
    let reason = match e {
        IoError::Io { source, .. } => source.to_string(),
        IoError::Decode { reason, .. }
        | IoError::Content { reason, .. }
        | IoError::Write { reason, .. } => reason,
    };
    IoError::Write {
        path: path.to_path_buf(),
        reason,
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic(path, |tmp| {
        let mut f = std::fs::File::create(tmp).map_err(|e| IoError::io(tmp, e))?;
        f.write_all(bytes).map_err(|e| IoError::io(tmp, e))?;
        f.sync_all().map_err(|e| IoError::io(tmp, e))
    })
}

/// Serialises `value` as pretty JSON into `path`, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), IoError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| IoError::content(path, e))?;
    write_bytes(path, text.as_bytes())
}

/// Reads and parses a JSON file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| IoError::decode(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue #13 item 7: a failing writer's error named the temporary file and said "cannot
    /// decode"; now it names the output the user gave and says "cannot write", and neither
    /// the output nor the temporary file is left behind.
    #[test]
    fn write_errors_name_the_given_path() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out.png");
        let e = write_atomic(&out, |tmp| {
            std::fs::write(tmp, b"half").unwrap();
            Err(IoError::decode(tmp, "No space left on device"))
        })
        .unwrap_err()
        .to_string();
        assert!(e.starts_with(&out.display().to_string()), "{e}");
        assert!(e.contains("cannot write: No space left on device"), "{e}");
        assert!(!e.contains(".out.png.tmp") && !e.contains("decode"), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
