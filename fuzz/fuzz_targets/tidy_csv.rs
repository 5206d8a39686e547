//! Fuzz the tidy tracks CSV reader (and the DLTdv and laser readers, which
//! share its cell parsing): any bytes give tracks or an error, never a panic.
#![no_main]

use std::path::Path;

use fitcoupling::io::dltdv::{parse_dlt, parse_xypts};
use fitcoupling::io::laser::parse_laser;
use fitcoupling::io::table::TableFormat;
use fitcoupling::io::tracks::{TrackOptions, parse_tidy};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.csv");
    let markers = Some(["A1", "A2", "B1"].iter().map(|s| s.to_string()).collect());
    for opts in [
        TrackOptions::default(),
        TrackOptions { fps: Some(1000.0), markers, n_cameras: Some(2), ..Default::default() },
    ] {
        let _ = parse_tidy(path, data, TableFormat::Csv, &opts);
        let _ = parse_xypts(path, data, &TrackOptions { fps: Some(500.0), ..opts.clone() });
    }
    let _ = parse_laser(path, data, TableFormat::Csv);
    let _ = parse_dlt(path, data);
});
