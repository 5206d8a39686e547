//! Fuzz entry points: every reader run on arbitrary bytes, the bodies of the
//! cargo-fuzz targets (`fuzz/fuzz_targets/`) and of the seeded mutation
//! tests. Any input must give data or an error, never a panic.

use std::collections::BTreeSet;
use std::path::Path;

use crate::io::mcap::{MAGIC, parse_mcap};
use crate::io::table_file::TableFormat;
use crate::io::tidy_tracks::TrackOptions;

/// Run every CSV reader (tidy tracks, `xypts.csv`, the DLT file, the laser
/// log) on arbitrary bytes, discarding the results: the body of the
/// `tidy_csv` cargo-fuzz target and of the seeded mutation test. Any input
/// must give data or an error, never a panic.
pub fn fuzz_csv_readers(data: &[u8]) {
    let path = Path::new("fuzz.csv");
    let markers: BTreeSet<String> = ["A1", "A2", "B1"].iter().map(|s| s.to_string()).collect();
    let strict = TrackOptions { fps: Some(500.0), markers: Some(markers), n_cameras: Some(2), ..Default::default() };
    for opts in [TrackOptions::default(), strict] {
        let _ = crate::io::tidy_tracks::parse_tidy(path, data, TableFormat::Csv, &opts);
        let _ = crate::io::dltdv::parse_xypts(path, data, &TrackOptions { fps: Some(500.0), ..opts.clone() });
    }
    let _ = crate::io::laser::parse_laser(path, data, TableFormat::Csv);
    let _ = crate::io::dltdv::parse_dlt(path, data);
}

/// Run the MCAP reader on arbitrary bytes, as they are and behind the magic
/// (so that mutations reach the record parser), discarding the results: the
/// body of the `mcap_reader` cargo-fuzz target and of the seeded mutation
/// test. Any input must give data or an error, never a panic.
pub fn fuzz_mcap_reader(data: &[u8]) {
    let opts = TrackOptions { fps: Some(1000.0), n_cameras: Some(2), ..Default::default() };
    let _ = parse_mcap(Path::new("fuzz.mcap"), data, &opts);
    let mut framed = MAGIC.to_vec();
    framed.extend_from_slice(data);
    let _ = parse_mcap(Path::new("fuzz.mcap"), &framed, &TrackOptions::default());
}
