//! Fuzz the MCAP reader: any bytes give tracks or an error, never a panic.
#![no_main]

use std::path::Path;

use fitcoupling::io::mcap::parse_mcap;
use fitcoupling::io::tracks::TrackOptions;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let opts = TrackOptions { fps: Some(1000.0), n_cameras: Some(2), ..Default::default() };
    let _ = parse_mcap(Path::new("fuzz.mcap"), data, &opts);
    // Also behind a valid magic, so the fuzzer reaches the record parser.
    let mut framed = fitcoupling::io::mcap::MAGIC.to_vec();
    framed.extend_from_slice(data);
    let _ = parse_mcap(Path::new("fuzz.mcap"), &framed, &TrackOptions::default());
});
