//! Write Parquet and MCAP versions of a campaign folder's `tracks.csv`, each
//! in a sub-folder with the sidecars (`DIR/parquet/tracks.parquet`,
//! `DIR/mcap/tracks.mcap` holding the laser log's pulses too), for the
//! memory measurements of docs/performance.md:
//! `cargo run --example tracks_to -- DIR`.

use std::path::Path;

use fitcoupling::io::laser::read_laser;
use fitcoupling::io::mcap::write_mcap;
use fitcoupling::io::table_file::{read_table, write_table};
use fitcoupling::io::tidy_tracks::{TrackOptions, read_tidy};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args().nth(1).ok_or("usage: tracks_to DIR")?;
    convert(Path::new(&dir))
}

/// The conversion, shared with tests/it/flights_stream.rs.
pub fn convert(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let csv = dir.join("tracks.csv");
    for sub in ["parquet", "mcap"] {
        std::fs::create_dir_all(dir.join(sub))?;
        for side in ["craft.json", "dlt.csv", "laser.csv", "lab.json", "cameras.json"] {
            if dir.join(side).is_file() && !(sub == "mcap" && side == "laser.csv") {
                std::fs::copy(dir.join(side), dir.join(sub).join(side))?;
            }
        }
    }
    write_table(&dir.join("parquet/tracks.parquet"), &read_table(&csv)?)?;
    let tracks = read_tidy(&csv, &TrackOptions::default())?.tracks;
    write_mcap(&dir.join("mcap/tracks.mcap"), &tracks, &read_laser(&dir.join("laser.csv"))?)?;
    Ok(())
}
