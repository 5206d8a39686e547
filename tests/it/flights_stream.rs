//! Parquet and MCAP tracks read flight by flight (issue 13, item 9) give
//! what reading the whole file gives: the same tracks, and the same pulse
//! table from the main job.

use std::fs;
use std::path::{Path, PathBuf};

use fitcoupling::campaign::{self, CampaignInputs, CampaignOptions};
use fitcoupling::io::flights::{open_mcap_flights, read_tidy_flights};
use fitcoupling::io::mcap::read_mcap;
use fitcoupling::io::tidy_tracks::{TrackOptions, read_tidy};

#[path = "../../examples/tracks_to.rs"]
#[allow(dead_code)]
mod tracks_to;

/// The first flights of fixtures/hover_a, as CSV, Parquet and MCAP.
fn campaign(dir: &Path, n_flights: u32) -> (PathBuf, PathBuf) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/hover_a");
    for f in ["craft.json", "dlt.csv", "laser.csv"] {
        fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let text = fs::read_to_string(src.join("tracks.csv")).unwrap();
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, l)| *i == 0 || l.split(',').next().unwrap().parse::<u32>().unwrap() <= n_flights)
        .map(|(_, l)| l)
        .collect();
    fs::write(dir.join("tracks.csv"), kept.join("\n") + "\n").unwrap();
    tracks_to::convert(dir).unwrap();
    (dir.join("parquet/tracks.parquet"), dir.join("mcap/tracks.mcap"))
}

#[test]
fn parquet_and_mcap_flights_equal_the_whole_file() {
    let dir = tempfile::tempdir().unwrap();
    let (pq, mcap) = campaign(dir.path(), 4);
    let opts = TrackOptions::default();

    let f = read_tidy_flights(&pq, &opts).unwrap();
    assert!(f.is_streaming());
    assert_eq!(f.n_flights(), Some(4));
    assert_eq!(f.read_all().unwrap(), read_tidy(&pq, &opts).unwrap());

    let (f, pulses) = open_mcap_flights(&mcap, &opts).unwrap();
    assert!(f.is_streaming());
    assert_eq!(f.n_flights(), Some(4));
    let whole = read_mcap(&mcap, &opts).unwrap();
    assert_eq!(pulses, whole.pulses);
    assert_eq!(f.read_all().unwrap(), whole.tracks);

    // The main job: flight by flight (run) and whole (load, run_loaded).
    for tracks in [&pq, &mcap] {
        let inputs = CampaignInputs::beside(tracks);
        // The laser log beside the tracks is the whole fixture's (30 flights): the
        // coverage check would stop the run on the 26 flights it has no tracks for.
        let mut options = CampaignOptions::default();
        options.ingest.allow_unlogged = true;
        let streamed = campaign::run(&inputs, &options).unwrap();
        let loaded = campaign::load(&inputs).unwrap();
        let whole = campaign::run_loaded(loaded, &options, &mut |_| std::ops::ControlFlow::Continue(())).unwrap();
        assert_eq!(streamed.pulse_table(), whole.pulse_table(), "{}", tracks.display());
        assert!(streamed.pulse_table().n_rows() > 0);
    }
}

#[test]
fn unsorted_parquet_and_mcap_are_read_whole_and_errors_are_the_whole_files() {
    use fitcoupling::io::table_file::{read_table, write_table};
    let dir = tempfile::tempdir().unwrap();
    let (pq, mcap) = campaign(dir.path(), 2);
    let opts = TrackOptions::default();
    // Flight 2's rows before flight 1's.
    let t = read_table(&pq).unwrap();
    let n = t.n_rows();
    let first2 = t.i64("flight").unwrap().iter().position(|&f| f == 2).unwrap();
    let order: Vec<usize> = (first2..n).chain(0..first2).collect();
    let unsorted = dir.path().join("parquet/unsorted.parquet");
    let mut u = fitcoupling::table::Table::new();
    for (name, data) in t.columns() {
        use fitcoupling::table::ColumnData;
        let d = match data {
            ColumnData::F64(v) => ColumnData::F64(order.iter().map(|&i| v[i]).collect()),
            ColumnData::I64(v) => ColumnData::I64(order.iter().map(|&i| v[i]).collect()),
            ColumnData::Str(v) => ColumnData::Str(order.iter().map(|&i| v[i].clone()).collect()),
        };
        u.push(name, d).unwrap();
    }
    write_table(&unsorted, &u).unwrap();
    let f = read_tidy_flights(&unsorted, &opts).unwrap();
    assert!(!f.is_streaming());
    assert_eq!(f.read_all().unwrap(), read_tidy(&unsorted, &opts).unwrap());

    // An unknown marker in flight 2: the same error both ways.
    let strict = TrackOptions { markers: Some(["A1".to_string()].into()), ..Default::default() };
    for (f, whole) in [
        (read_tidy_flights(&pq, &strict).unwrap(), read_tidy(&pq, &strict).unwrap_err().to_string()),
        (open_mcap_flights(&mcap, &strict).unwrap().0, read_mcap(&mcap, &strict).unwrap_err().to_string()),
    ] {
        assert!(f.is_streaming());
        assert_eq!(f.read_all().unwrap_err().to_string(), whole);
    }
}

/// The Parquet file of `campaign` written again with row groups of `rows` rows.
fn with_row_groups(pq: &Path, rows: usize) -> PathBuf {
    use polars::prelude::*;
    let mut df = ParquetReader::new(fs::File::open(pq).unwrap()).finish().unwrap();
    let out = pq.with_file_name(format!("groups_{rows}.parquet"));
    ParquetWriter::new(fs::File::create(&out).unwrap()).with_row_group_size(Some(rows)).finish(&mut df).unwrap();
    let mut r = ParquetReader::new(fs::File::open(&out).unwrap());
    assert!(r.get_metadata().unwrap().row_groups.len() > 3, "{rows}");
    out
}

#[test]
fn parquet_flights_across_row_groups_equal_the_whole_file() {
    let dir = tempfile::tempdir().unwrap();
    let (pq, _) = campaign(dir.path(), 4);
    let opts = TrackOptions::default();
    let strict = TrackOptions { markers: Some(["A1".to_string()].into()), ..Default::default() };
    // Row groups smaller than a flight (flights span several) and larger
    // (a row group holds the end of one flight and the start of the next).
    let n = read_tidy(&pq, &opts).unwrap().len();
    for rows in [97, n / 5 + 1] {
        let pq = with_row_groups(&pq, rows);
        let f = read_tidy_flights(&pq, &opts).unwrap();
        assert!(f.is_streaming());
        assert_eq!(f.n_flights(), Some(4));
        assert_eq!(f.read_all().unwrap(), read_tidy(&pq, &opts).unwrap(), "{rows}");
        let f = read_tidy_flights(&pq, &strict).unwrap();
        assert_eq!(f.read_all().unwrap_err().to_string(), read_tidy(&pq, &strict).unwrap_err().to_string());
    }
}
