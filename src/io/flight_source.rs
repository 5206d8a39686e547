//! What a file read flight by flight provides ([`FlightSource`]), and the
//! counts kept over its flights ([`Counted`]), for [`crate::io::flights`].

use std::path::{Path, PathBuf};

use crate::io::checks::{ReadTracks, TracksError};
use crate::tracks::Tracks;

/// A file read one flight at a time: the next flight's observations, read,
/// checked and sorted (`None` after the last).
pub(crate) trait FlightSource {
    /// The file, named in errors.
    fn path(&self) -> &Path;
    fn next_flight(&mut self) -> Option<Result<ReadTracks, TracksError>>;
}

/// A [`FlightSource`] with the counts of the observations read so far; a
/// flight whose every observation is missing is skipped (as in the whole
/// file), and a file with none kept is empty.
pub(crate) struct Counted {
    source: Box<dyn FlightSource>,
    path: PathBuf,
    pub n_rows: usize,
    pub n_missing: usize,
    kept: usize,
    finished: bool,
}

impl Counted {
    pub(crate) fn new(source: Box<dyn FlightSource>) -> Self {
        let path = source.path().to_path_buf();
        Counted { source, path, n_rows: 0, n_missing: 0, kept: 0, finished: false }
    }
}

impl Iterator for Counted {
    type Item = Result<Tracks, TracksError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.finished {
            return None;
        }
        while let Some(read) = self.source.next_flight() {
            let read = match read {
                Ok(r) => r,
                Err(e) => {
                    self.finished = true;
                    return Some(Err(e));
                }
            };
            self.n_rows += read.n_rows;
            self.n_missing += read.n_missing;
            if read.is_empty() {
                continue;
            }
            self.kept += read.len();
            return Some(Ok(read.tracks));
        }
        self.finished = true;
        (self.kept == 0).then(|| Err(TracksError::Empty { path: self.path.clone() }))
    }
}
