//! File boundaries: readers and writers for every format fitcoupling speaks.
//!
//! Nothing here computes physics. Outputs are written atomically (a temporary
//! file in the destination folder, then a rename), and inputs are never
//! modified.

pub mod cells;
pub mod checks;
pub mod csv_flights;
pub mod dltdv;
pub mod flight_source;
pub mod flights;
pub mod foxglove;
pub mod fuzz;
pub mod json;
pub mod lab_json;
pub mod laser;
pub mod lens_profiles;
pub mod mcap;
pub mod mcap_flights;
pub mod parquet_flights;
pub mod pulse_file;
pub mod sidecar;
pub mod staged;
pub mod table_file;
pub mod tidy_tracks;
pub mod track_formats;
pub mod trials;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// An I/O failure, with the file it concerns.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: refusing to overwrite an input file")]
    WouldOverwriteInput { path: PathBuf },
    #[error("{path}: is a file: expected a folder (or a path that does not exist yet)")]
    NotAFolder { path: PathBuf },
}

/// Write `bytes` to `path` atomically: write a sibling temporary file, flush
/// it to disk, then rename it over `path`. A reader never sees a partial file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic_with(path, |f| f.write_all(bytes))
}

/// Like [`write_atomic`], for writers that stream into a file.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&mut fs::File) -> std::io::Result<()>) -> Result<(), IoError> {
    let err = |source| IoError::Io { path: path.to_path_buf(), source };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        write(&mut f)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(err)
}

/// Error if `out` is the same file as any of `inputs`.
pub fn ensure_not_input(out: &Path, inputs: &[&Path]) -> Result<(), IoError> {
    let canon = |p: &Path| fs::canonicalize(p).ok();
    if let Some(o) = canon(out)
        && inputs.iter().any(|i| canon(i).as_ref() == Some(&o))
    {
        return Err(IoError::WouldOverwriteInput { path: out.to_path_buf() });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second");
        // No temporary file is left behind.
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn refuses_to_overwrite_input() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("in.csv");
        fs::write(&p, "x").unwrap();
        assert!(ensure_not_input(&p, &[&p]).is_err());
        assert!(ensure_not_input(&dir.path().join("out.csv"), &[&p]).is_ok());
    }
}
