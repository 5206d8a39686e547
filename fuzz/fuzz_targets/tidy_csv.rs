//! Fuzz the tidy tracks CSV reader (and the DLTdv, DLT-file and laser
//! readers, which share its cell parsing): any bytes give data or an error,
//! never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fitcoupling::io::tracks::fuzz_csv_readers(data);
});
