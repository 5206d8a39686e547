//! `fitcoupling merge`: join the shards of a launch map into one file.

use std::path::PathBuf;
use std::process::ExitCode;

use fitcoupling::io::table_file::{read_table, write_table};
use fitcoupling::sim::studies::map::{from_table, merge_shards, shard_of, to_table};

/// Merge the shards written by `fitcoupling map --shard i/n` (in any order)
/// into one map, identical to a single run; checks that every cell appears
/// exactly once, and names the shards that are missing or given twice (each
/// shard file records its i/n and the map's grid).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Shard files (Parquet or CSV).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Merged map out.
    #[arg(long)]
    pub out: PathBuf,
    /// Heat map out (PNG, or SVG by extension).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let inputs: Vec<&std::path::Path> = a.shards.iter().map(PathBuf::as_path).collect();
    fitcoupling::io::ensure_not_input(&a.out, &inputs)?;
    let mut parts = Vec::with_capacity(a.shards.len());
    for p in &a.shards {
        let t = read_table(p)?;
        let name = p.display().to_string();
        parts.push((name.clone(), from_table(&name, &t)?, shard_of(&name, &t)?));
    }
    let (rows, shape) = merge_shards(parts)?;
    write_table(&a.out, &to_table(&rows))?;
    super::map::finish(&rows, shape, a.plot.as_deref(), &a.out, a.json)
}
