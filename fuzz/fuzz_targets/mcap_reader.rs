//! Fuzz the MCAP reader: any bytes give tracks or an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fitcoupling::io::mcap::fuzz_mcap_reader(data);
});
