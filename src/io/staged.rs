//! An output folder that appears whole or not at all: every file is written
//! into a hidden staging folder beside it, and [`StagedDir::commit`] moves
//! them into place at the end. A run that fails before the commit (or
//! panics) leaves nothing behind: dropping an uncommitted [`StagedDir`]
//! removes the staging folder, and no folder of the destination is created
//! before the commit.

use std::fs;
use std::path::{Path, PathBuf};

use super::{IoError, write_atomic_with};

/// The staging folder of an output folder (see the module doc).
#[derive(Debug)]
pub struct StagedDir {
    dest: PathBuf,
    stage: PathBuf,
    /// (staged file, destination) of the files that go outside `dest`.
    elsewhere: Vec<(PathBuf, PathBuf)>,
    committed: bool,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
    move |source| IoError::Io { path: path.to_path_buf(), source }
}

impl StagedDir {
    /// Stage the output folder `dest`: `dest` (if it exists) and its nearest
    /// existing ancestor must be folders; the staging folder is made in
    /// that ancestor, so that the commit is a rename on one file system.
    pub fn new(dest: &Path) -> Result<Self, IoError> {
        let dest = if dest.as_os_str().is_empty() { Path::new(".") } else { dest };
        let mut anc = dest;
        let existing = loop {
            match fs::metadata(anc) {
                Ok(m) if m.is_dir() => break anc,
                Ok(_) => return Err(IoError::NotAFolder { path: anc.to_path_buf() }),
                // Not there, or under a file (found as the walk goes up).
                Err(e) if matches!(e.kind(), std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory) => {}
                Err(source) => return Err(IoError::Io { path: anc.to_path_buf(), source }),
            }
            anc = match anc.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
        };
        let name = dest.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
        let stage = existing.join(format!(".{name}.partial-{}", std::process::id()));
        if stage.exists() {
            fs::remove_dir_all(&stage).map_err(io_err(&stage))?;
        }
        fs::create_dir(&stage).map_err(io_err(&stage))?;
        Ok(StagedDir { dest: dest.to_path_buf(), stage, elsewhere: Vec::new(), committed: false })
    }

    /// The destination folder.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// The staging folder: the destination's files are written here until the commit.
    pub fn stage(&self) -> &Path {
        &self.stage
    }

    /// Where to write `name` (a file or folder of the destination) until the commit.
    pub fn path(&self, name: &str) -> PathBuf {
        self.stage.join(name)
    }

    /// Where to write a file whose destination `dest` is outside the folder;
    /// the commit moves it there.
    pub fn path_for(&mut self, dest: &Path) -> PathBuf {
        // The staged name keeps the file name (and so its extension).
        let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let staged = self.stage.join(format!(".elsewhere-{}-{name}", self.elsewhere.len()));
        self.elsewhere.push((staged.clone(), dest.to_path_buf()));
        staged
    }

    /// Move everything into place: the files outside the folder, then the
    /// folder (a rename when it does not exist yet; otherwise each file
    /// replaces its namesake, one folder level deep, and other files stay).
    pub fn commit(mut self) -> Result<(), IoError> {
        for (staged, dest) in std::mem::take(&mut self.elsewhere) {
            move_file(&staged, &dest)?;
        }
        if let Some(parent) = self.dest.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        if !self.dest.exists() {
            fs::rename(&self.stage, &self.dest).map_err(io_err(&self.dest))?;
        } else {
            merge(&self.stage, &self.dest)?;
            fs::remove_dir_all(&self.stage).map_err(io_err(&self.stage))?;
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.stage);
        }
    }
}

/// Move the entries of `from` into the existing folder `to`, recursing
/// into folders that exist in both.
fn merge(from: &Path, to: &Path) -> Result<(), IoError> {
    for entry in fs::read_dir(from).map_err(io_err(from))? {
        let entry = entry.map_err(io_err(from))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if src.is_dir() && dst.is_dir() {
            merge(&src, &dst)?;
        } else {
            fs::rename(&src, &dst).map_err(io_err(&dst))?;
        }
    }
    Ok(())
}

/// Rename `from` to `to`, or copy it there atomically across file systems.
fn move_file(from: &Path, to: &Path) -> Result<(), IoError> {
    if fs::rename(from, to).is_ok() {
        return Ok(());
    }
    write_atomic_with(to, |f| std::io::copy(&mut fs::File::open(from)?, f).map(|_| ()))?;
    let _ = fs::remove_file(from);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn nothing_is_left_without_a_commit() {
        let tmp = tempfile::tempdir().unwrap();
        let dest = tmp.path().join("a/b/out");
        {
            let s = StagedDir::new(&dest).unwrap();
            fs::write(s.path("report.md"), "x").unwrap();
        }
        assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
    }

    #[test]
    fn a_commit_creates_the_folder_or_replaces_its_files() {
        let tmp = tempfile::tempdir().unwrap();
        let dest = tmp.path().join("a/out");
        let mut s = StagedDir::new(&dest).unwrap();
        fs::write(s.path("report.md"), "one").unwrap();
        let replay = tmp.path().join("replay.mcap");
        fs::write(s.path_for(&replay), "mcap").unwrap();
        s.commit().unwrap();
        assert_eq!(names(&dest), ["report.md"]);
        assert_eq!(fs::read_to_string(&replay).unwrap(), "mcap");
        assert_eq!(names(tmp.path()), ["a", "replay.mcap"]);

        // A second run into the same folder: its files replace the first's, others stay.
        fs::write(dest.join("notes.txt"), "mine").unwrap();
        let s = StagedDir::new(&dest).unwrap();
        fs::write(s.path("report.md"), "two").unwrap();
        fs::create_dir(s.path("figures")).unwrap();
        fs::write(s.path("figures").join("f.svg"), "figure").unwrap();
        s.commit().unwrap();
        assert_eq!(names(&dest), ["figures", "notes.txt", "report.md"]);
        assert_eq!(fs::read_to_string(dest.join("report.md")).unwrap(), "two");
        assert_eq!(names(&tmp.path().join("a")), ["out"]);
    }

    #[test]
    fn a_file_in_the_way_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("f");
        fs::write(&file, "x").unwrap();
        for dest in [file.clone(), file.join("out")] {
            match StagedDir::new(&dest) {
                Err(IoError::NotAFolder { path }) => assert_eq!(path, file),
                other => panic!("expected NotAFolder, got {other:?}"),
            }
        }
    }
}
