//! Fuzz the MCAP reader: any bytes give tracks or an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

/// Panics raised inside third-party parsers (polars, mcap, binrw) are turned
/// into errors by the reader's `guarded` wrapper, as in a normal build; only
/// those are let through. A panic anywhere in fitcoupling's own code aborts,
/// and so counts as a crash.
fn install_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        std::panic::set_hook(Box::new(|info| {
            let third_party = info.location().is_some_and(|l| l.file().contains("/.cargo/registry/"));
            if !third_party {
                eprintln!("{info}");
                std::process::abort();
            }
        }));
    });
}

fuzz_target!(|data: &[u8]| {
    install_hook();
    fitcoupling::io::fuzz::fuzz_mcap_reader(data);
});
