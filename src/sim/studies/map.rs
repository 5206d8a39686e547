//! Launch maps (paper §3.B.3, Fig. 6): flight duration, maximum altitude and
//! drop-off reason over a grid of launch offsets r0 and inclinations θ0.
//!
//! **Determinism.** Cell k of an n_r0 × n_θ0 grid is (i_r0, i_θ0) with
//! k = i_θ0·n_r0 + i_r0. Each cell gets its own seed, a SplitMix64 hash of
//! (seed, k), so a cell's result depends only on the map seed and k — not on
//! the thread count, the scheduling or the shard. Results are collected in
//! index order (rayon's indexed `collect`), so 1 thread, 2 threads and merged
//! shards give the same rows, bit for bit.
//!
//! **Sharding.** Shard i of n (0 ≤ i < n) runs the contiguous cells
//! [⌊i·N/n⌋, ⌊(i+1)·N/n⌋); [`merge`] checks that the shards cover every cell
//! exactly once and restores the index order.
//!
//! **Butterfly effect.** [`butterfly_fraction`] is the fraction of
//! neighbouring cell pairs (horizontal and vertical) whose durations differ by
//! more than 50% of the longer one.

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;
use serde::Serialize;

use super::{DropReason, StudiesError, invalid};
use crate::table::{ColumnData, Table};

/// A linearly spaced axis from `start` to `stop` inclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub start: f64,
    pub stop: f64,
    pub n: usize,
}

impl Axis {
    pub fn new(start: f64, stop: f64, n: usize) -> Result<Self, StudiesError> {
        if !(start.is_finite() && stop.is_finite()) || n == 0 {
            return Err(invalid("axis", "finite A:B and N ≥ 1", format!("{start}:{stop}:{n}")));
        }
        Ok(Axis { start, stop, n })
    }

    /// The i-th value.
    pub fn value(&self, i: usize) -> f64 {
        if self.n <= 1 { self.start } else { self.start + (self.stop - self.start) * i as f64 / (self.n - 1) as f64 }
    }

    pub fn values(&self) -> Vec<f64> {
        (0..self.n).map(|i| self.value(i)).collect()
    }
}

/// The launch grid: r0 along x, θ0 along y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub r0_m: Axis,
    pub theta0_rad: Axis,
}

impl Grid {
    pub fn n_cells(&self) -> usize {
        self.r0_m.n * self.theta0_rad.n
    }

    /// Cell k with its seed.
    pub fn cell(&self, index: usize, map_seed: u64) -> Cell {
        let (i_r0, i_theta0) = (index % self.r0_m.n, index / self.r0_m.n);
        Cell {
            index,
            i_r0,
            i_theta0,
            r0_m: self.r0_m.value(i_r0),
            theta0_rad: self.theta0_rad.value(i_theta0),
            seed: cell_seed(map_seed, index as u64),
        }
    }
}

/// Shard i of n.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole map.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    pub fn new(index: usize, count: usize) -> Result<Self, StudiesError> {
        if count == 0 || index >= count {
            return Err(StudiesError::Shard { index, count });
        }
        Ok(Shard { index, count })
    }

    /// The cells of this shard: [⌊i·N/n⌋, ⌊(i+1)·N/n⌋).
    pub fn range(&self, n_cells: usize) -> Range<usize> {
        let at = |i: usize| ((i as u128 * n_cells as u128) / self.count as u128) as usize;
        at(self.index)..at(self.index + 1)
    }
}

/// SplitMix64 of (seed, index): independent, reproducible per-cell seeds.
pub fn cell_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One launch condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub index: usize,
    pub i_r0: usize,
    pub i_theta0: usize,
    pub r0_m: f64,
    pub theta0_rad: f64,
    pub seed: u64,
}

/// What one flight gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellResult {
    pub duration_s: f64,
    pub max_altitude_m: f64,
    pub pulses: u32,
    pub reason: DropReason,
    /// Drop-off time of the quasi-continuous model for the same launch (NaN
    /// when not computed).
    pub quasi_duration_s: f64,
}

/// A cell and its result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapRow {
    pub cell: Cell,
    pub result: CellResult,
}

/// How to run a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepOptions {
    pub seed: u64,
    /// Worker threads; `None` uses rayon's default (all cores).
    pub threads: Option<usize>,
    pub shard: Shard,
}

/// Run `f` on every cell of this shard, in parallel, results in index order.
/// `progress` is called with the number of finished cells now and then. The
/// first error of any cell (in index order) is returned.
pub fn sweep<F>(
    grid: &Grid,
    opts: &SweepOptions,
    progress: &(dyn Fn(u64) + Sync),
    f: F,
) -> Result<Vec<MapRow>, StudiesError>
where
    F: Fn(&Cell) -> Result<CellResult, StudiesError> + Sync,
{
    sweep_chunks(grid, opts, progress, 8, |cells| cells.iter().map(&f).collect())
}

/// [`sweep`] with `f` called on consecutive runs of up to `chunk` cells (in
/// index order), for work that is faster in batches (such as
/// [`super::pulsed::PulsedMap::cells`]). `f` must return one result per
/// cell. A cell's result does not depend on the chunking, the thread count
/// or the shard, so any of them gives the same file.
pub fn sweep_chunks<F>(
    grid: &Grid,
    opts: &SweepOptions,
    progress: &(dyn Fn(u64) + Sync),
    chunk: usize,
    f: F,
) -> Result<Vec<MapRow>, StudiesError>
where
    F: Fn(&[Cell]) -> Result<Vec<CellResult>, StudiesError> + Sync,
{
    let range = opts.shard.range(grid.n_cells());
    let chunk = chunk.max(1);
    let (start, len) = (range.start, range.end - range.start);
    let n_chunks = len.div_ceil(chunk);
    let done = AtomicU64::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| StudiesError::Pool { message: e.to_string() })?;
    let parts = pool.install(|| {
        (0..n_chunks)
            .into_par_iter()
            .map(|c| {
                let lo = start + c * chunk;
                let hi = (lo + chunk).min(range.end);
                let cells: Vec<Cell> = (lo..hi).map(|k| grid.cell(k, opts.seed)).collect();
                let results = f(&cells)?;
                if results.len() != cells.len() {
                    return Err(StudiesError::Invalid {
                        what: "sweep".into(),
                        expected: format!("{} results for cells {lo}..{hi}", cells.len()),
                        found: results.len().to_string(),
                    });
                }
                let n = (hi - lo) as u64;
                let before = done.fetch_add(n, Ordering::Relaxed);
                if (before + n) / 512 != before / 512 {
                    progress(before + n);
                }
                Ok(cells.into_iter().zip(results).map(|(cell, result)| MapRow { cell, result }).collect::<Vec<_>>())
            })
            .collect::<Result<Vec<Vec<MapRow>>, StudiesError>>()
    })?;
    let rows: Vec<MapRow> = parts.into_iter().flatten().collect();
    progress(rows.len() as u64);
    Ok(rows)
}

/// Fraction of neighbouring cell pairs (right and up neighbours) whose
/// durations differ by more than `threshold` × the longer one. `values` is
/// row-major, `values[iy * nx + ix]`. NaN pairs are skipped.
pub fn butterfly_fraction(nx: usize, ny: usize, values: &[f64], threshold: f64) -> Option<f64> {
    if values.len() != nx * ny {
        return None;
    }
    let (mut pairs, mut jumps) = (0usize, 0usize);
    let mut check = |a: f64, b: f64| {
        if a.is_finite() && b.is_finite() {
            pairs += 1;
            let hi = a.abs().max(b.abs());
            if hi > 0.0 && (a - b).abs() > threshold * hi {
                jumps += 1;
            }
        }
    };
    for iy in 0..ny {
        for ix in 0..nx {
            let v = values[iy * nx + ix];
            if ix + 1 < nx {
                check(v, values[iy * nx + ix + 1]);
            }
            if iy + 1 < ny {
                check(v, values[(iy + 1) * nx + ix]);
            }
        }
    }
    (pairs > 0).then(|| jumps as f64 / pairs as f64)
}

/// Column names of a map table, in order.
pub const COLUMNS: [&str; 10] = [
    "cell",
    "i_r0",
    "i_theta0",
    "r0_m",
    "theta0_rad",
    "duration_s",
    "max_altitude_m",
    "pulses",
    "reason",
    "quasi_duration_s",
];

/// The rows as a table (one row per cell).
pub fn to_table(rows: &[MapRow]) -> Table {
    let f = |g: fn(&MapRow) -> f64| ColumnData::F64(rows.iter().map(g).collect());
    let i = |g: fn(&MapRow) -> i64| ColumnData::I64(rows.iter().map(g).collect());
    let cols = [
        i(|r| r.cell.index as i64),
        i(|r| r.cell.i_r0 as i64),
        i(|r| r.cell.i_theta0 as i64),
        f(|r| r.cell.r0_m),
        f(|r| r.cell.theta0_rad),
        f(|r| r.result.duration_s),
        f(|r| r.result.max_altitude_m),
        i(|r| r.result.pulses as i64),
        ColumnData::Str(rows.iter().map(|r| r.result.reason.as_str().to_string()).collect()),
        f(|r| r.result.quasi_duration_s),
    ];
    let mut t = Table::new();
    for (name, c) in COLUMNS.iter().zip(cols) {
        // Names are distinct and all columns have rows.len() entries.
        let _ = t.push(*name, c);
    }
    t
}

/// Rows back from a table written by [`to_table`]; `what` names the source in
/// errors. The seed column is not stored: cells read back carry seed 0.
pub fn from_table(what: &str, t: &Table) -> Result<Vec<MapRow>, StudiesError> {
    let col_f = |name: &str| t.f64(name).ok_or_else(|| invalid(format!("{what}: column {name}"), "numbers", "absent"));
    let col_i = |name: &str| t.i64(name).ok_or_else(|| invalid(format!("{what}: column {name}"), "integers", "absent"));
    let (cell, ir, it, pulses) = (col_i("cell")?, col_i("i_r0")?, col_i("i_theta0")?, col_i("pulses")?);
    let (r0, th0, dur, alt, qd) = (
        col_f("r0_m")?,
        col_f("theta0_rad")?,
        col_f("duration_s")?,
        col_f("max_altitude_m")?,
        col_f("quasi_duration_s")?,
    );
    let reason = t.str("reason").ok_or_else(|| invalid(format!("{what}: column reason"), "text", "absent"))?;
    let mut rows = Vec::with_capacity(t.n_rows());
    for k in 0..t.n_rows() {
        let nonneg = |name: &str, v: i64| {
            usize::try_from(v)
                .map_err(|_| invalid(format!("{what}: row {k}, column {name}"), "a non-negative integer", v))
        };
        let reason_k = DropReason::parse(&reason[k]).ok_or_else(|| {
            invalid(
                format!("{what}: row {k}, column reason"),
                format!("one of {}", DropReason::ALL.map(|r| r.as_str()).join(", ")),
                &reason[k],
            )
        })?;
        rows.push(MapRow {
            cell: Cell {
                index: nonneg("cell", cell[k])?,
                i_r0: nonneg("i_r0", ir[k])?,
                i_theta0: nonneg("i_theta0", it[k])?,
                r0_m: r0[k],
                theta0_rad: th0[k],
                seed: 0,
            },
            result: CellResult {
                duration_s: dur[k],
                max_altitude_m: alt[k],
                pulses: u32::try_from(pulses[k])
                    .map_err(|_| invalid(format!("{what}: row {k}, column pulses"), "a pulse count", pulses[k]))?,
                reason: reason_k,
                quasi_duration_s: qd[k],
            },
        });
    }
    Ok(rows)
}

/// The grid shape (n_r0, n_θ0) of a complete, merged map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridShape {
    pub n_r0: usize,
    pub n_theta0: usize,
}

/// Merge shards: every cell 0..N exactly once, consistent indices, sorted.
pub fn merge(shards: Vec<Vec<MapRow>>) -> Result<(Vec<MapRow>, GridShape), StudiesError> {
    let mut rows: Vec<MapRow> = shards.into_iter().flatten().collect();
    if rows.is_empty() {
        return Err(StudiesError::Merge { message: "no rows in any shard".into() });
    }
    rows.sort_by_key(|r| r.cell.index);
    let n_r0 = rows.iter().map(|r| r.cell.i_r0).max().unwrap_or(0) + 1;
    let n_theta0 = rows.iter().map(|r| r.cell.i_theta0).max().unwrap_or(0) + 1;
    let n = n_r0 * n_theta0;
    for (k, r) in rows.iter().enumerate() {
        if r.cell.index != k {
            let message = if r.cell.index < k {
                format!("cell {} appears more than once", r.cell.index)
            } else {
                format!("cell {k} is missing (is a shard absent?)")
            };
            return Err(StudiesError::Merge { message });
        }
        if r.cell.i_theta0 * n_r0 + r.cell.i_r0 != k {
            return Err(StudiesError::Merge {
                message: format!(
                    "cell {k}: (i_r0, i_theta0) = ({}, {}) is not cell i_theta0·{n_r0} + i_r0",
                    r.cell.i_r0, r.cell.i_theta0
                ),
            });
        }
    }
    if rows.len() != n {
        return Err(StudiesError::Merge { message: format!("{} rows for a {n_r0}×{n_theta0} grid", rows.len()) });
    }
    Ok((rows, GridShape { n_r0, n_theta0 }))
}

/// Where a shard sits in its map, written beside its rows by `map --shard
/// i/n` (the constant columns [`SHARD_COLUMNS`]) so that [`merge_shards`]
/// can name the shards it lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardOf {
    pub shard: Shard,
    /// The whole map's grid.
    pub shape: GridShape,
}

/// The columns of a shard's place: shard index, shard count, grid size.
pub const SHARD_COLUMNS: [&str; 4] = ["shard", "shards", "n_r0", "n_theta0"];

/// [`to_table`] with the shard's place as constant columns.
pub fn to_shard_table(rows: &[MapRow], of: ShardOf) -> Table {
    let mut t = to_table(rows);
    let values = [of.shard.index, of.shard.count, of.shape.n_r0, of.shape.n_theta0];
    for (name, v) in SHARD_COLUMNS.iter().zip(values) {
        // Distinct names, one value per row.
        let _ = t.push(*name, ColumnData::I64(vec![v as i64; rows.len()]));
    }
    t
}

/// The shard's place from a table of [`to_shard_table`]; `None` for a
/// table without it (a whole map) or without rows.
pub fn shard_of(what: &str, t: &Table) -> Result<Option<ShardOf>, StudiesError> {
    let Some(cols) = SHARD_COLUMNS.iter().map(|c| t.i64(c)).collect::<Option<Vec<Vec<i64>>>>() else {
        return Ok(None);
    };
    let mut v = [0usize; 4];
    for (k, (name, c)) in SHARD_COLUMNS.iter().zip(&cols).enumerate() {
        let Some(&first) = c.first() else { return Ok(None) };
        if let Some(i) = c.iter().position(|x| *x != first) {
            return Err(invalid(format!("{what}: row {i}, column {name}"), format!("{first}, as in row 0"), c[i]));
        }
        v[k] = usize::try_from(first)
            .map_err(|_| invalid(format!("{what}: column {name}"), "a non-negative integer", first))?;
    }
    Ok(Some(ShardOf { shard: Shard::new(v[0], v[1])?, shape: GridShape { n_r0: v[2], n_theta0: v[3] } }))
}

/// [`merge`] of named shards; where they carry their place ([`shard_of`]),
/// shards of different maps, a shard given twice and the shards that are
/// missing are errors that name them (with the cells a missing one holds).
pub fn merge_shards(
    parts: Vec<(String, Vec<MapRow>, Option<ShardOf>)>,
) -> Result<(Vec<MapRow>, GridShape), StudiesError> {
    let placed: Vec<(&str, ShardOf)> = parts.iter().filter_map(|(n, _, s)| s.map(|s| (n.as_str(), s))).collect();
    if let Some(&(first_name, first)) = placed.first() {
        let (n, shape) = (first.shard.count, first.shape);
        let fmt =
            |o: &ShardOf| format!("{}/{} of a {}×{} map", o.shard.index, o.shard.count, o.shape.n_r0, o.shape.n_theta0);
        for (name, o) in &placed {
            if o.shard.count != n || o.shape != shape {
                let message = format!(
                    "{name}: shard {}, but {first_name} is shard {}; expected shards of one map",
                    fmt(o),
                    fmt(&first)
                );
                return Err(StudiesError::Merge { message });
            }
        }
        for k in 0..n {
            let holders: Vec<&str> = placed.iter().filter(|p| p.1.shard.index == k).map(|p| p.0).collect();
            if holders.len() > 1 {
                let message = format!("shard {k}/{n} is given {} times: {}", holders.len(), holders.join(", "));
                return Err(StudiesError::Merge { message });
            }
        }
        let cells = shape.n_r0 * shape.n_theta0;
        let missing: Vec<String> = (0..n)
            .filter(|k| !placed.iter().any(|p| p.1.shard.index == *k))
            .map(|k| {
                let r = Shard { index: k, count: n }.range(cells);
                format!("{k}/{n} (cells {}..{})", r.start, r.end)
            })
            .collect();
        if !missing.is_empty() {
            let given: Vec<String> = placed.iter().map(|(name, o)| format!("{name} ({}/{n})", o.shard.index)).collect();
            let message = format!(
                "missing shard{} {} of the {}×{} map; given {}",
                if missing.len() == 1 { "" } else { "s" },
                missing.join(", "),
                shape.n_r0,
                shape.n_theta0,
                given.join(", ")
            );
            return Err(StudiesError::Merge { message });
        }
    }
    merge(parts.into_iter().map(|p| p.1).collect())
}

/// The summary of a complete map.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapSummary {
    pub n_r0: usize,
    pub n_theta0: usize,
    pub cells: usize,
    pub mean_duration_s: f64,
    pub max_duration_s: f64,
    /// Fraction of neighbouring pairs whose durations differ by > 50%.
    pub butterfly_fraction: Option<f64>,
    /// The same for the quasi-continuous map of the same grid.
    pub quasi_butterfly_fraction: Option<f64>,
    /// Cells per drop-off reason.
    pub reasons: Vec<(String, usize)>,
}

/// The summary of a complete map (`rows` in the grid's order, r0 fastest).
pub fn map_summary(rows: &[MapRow], shape: GridShape) -> MapSummary {
    let dur: Vec<f64> = rows.iter().map(|r| r.result.duration_s).collect();
    let quasi: Vec<f64> = rows.iter().map(|r| r.result.quasi_duration_s).collect();
    let n = dur.len().max(1) as f64;
    let reasons = DropReason::ALL
        .iter()
        .map(|r| (r.as_str().to_string(), rows.iter().filter(|x| x.result.reason == *r).count()))
        .filter(|(_, c)| *c > 0)
        .collect();
    MapSummary {
        n_r0: shape.n_r0,
        n_theta0: shape.n_theta0,
        cells: rows.len(),
        mean_duration_s: dur.iter().sum::<f64>() / n,
        max_duration_s: dur.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        butterfly_fraction: butterfly_fraction(shape.n_r0, shape.n_theta0, &dur, 0.5),
        quasi_butterfly_fraction: if quasi.iter().all(|v| v.is_nan()) {
            None
        } else {
            butterfly_fraction(shape.n_r0, shape.n_theta0, &quasi, 0.5)
        },
        reasons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid { r0_m: Axis::new(-1e-3, 1e-3, 7).unwrap(), theta0_rad: Axis::new(0.0, 0.02, 5).unwrap() }
    }

    /// A stand-in cell function that uses its seed, so scheduling errors show.
    fn f(c: &Cell) -> Result<CellResult, StudiesError> {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(c.seed);
        let noise: f64 = rng.random();
        Ok(CellResult {
            duration_s: c.r0_m.abs() * 1e3 + c.theta0_rad + noise,
            max_altitude_m: noise,
            pulses: (c.index % 7) as u32,
            reason: DropReason::ALL[c.index % 5],
            quasi_duration_s: 2.0 * noise,
        })
    }

    #[test]
    fn shards_partition_the_grid() {
        for n in [1, 2, 3, 7, 35, 40] {
            let mut next = 0;
            for i in 0..n {
                let r = Shard::new(i, n).unwrap().range(35);
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, 35);
        }
        assert!(Shard::new(2, 2).is_err() && Shard::new(0, 0).is_err());
    }

    #[test]
    fn threads_and_shards_give_identical_rows() {
        let g = grid();
        let run =
            |threads, shard| sweep(&g, &SweepOptions { seed: 5, threads: Some(threads), shard }, &|_| {}, f).unwrap();
        let one = run(1, Shard::ALL);
        let two = run(2, Shard::ALL);
        assert_eq!(one, two);
        let shards: Vec<Vec<MapRow>> = (0..3).rev().map(|i| run(2, Shard::new(i, 3).unwrap())).collect();
        let (merged, shape) = merge(shards).unwrap();
        assert_eq!(merged, one);
        assert_eq!(shape, GridShape { n_r0: 7, n_theta0: 5 });
        // A different seed changes the noise.
        let other = sweep(&g, &SweepOptions { seed: 6, threads: Some(1), shard: Shard::ALL }, &|_| {}, f).unwrap();
        assert_ne!(other, one);
    }

    #[test]
    fn merge_reports_gaps_and_duplicates() {
        let g = grid();
        let run =
            |i| sweep(&g, &SweepOptions { seed: 1, threads: Some(1), shard: Shard::new(i, 3).unwrap() }, &|_| {}, f);
        let (a, b, c) = (run(0).unwrap(), run(1).unwrap(), run(2).unwrap());
        let e = merge(vec![a.clone(), c.clone()]).unwrap_err().to_string();
        assert!(e.contains("missing"), "{e}");
        let e = merge(vec![a.clone(), b.clone(), b, c]).unwrap_err().to_string();
        assert!(e.contains("more than once"), "{e}");
    }

    #[test]
    fn merge_names_the_missing_shards() {
        let g = grid();
        let shape = GridShape { n_r0: 7, n_theta0: 5 };
        let part = |i: usize| {
            let shard = Shard::new(i, 4).unwrap();
            let rows = sweep(&g, &SweepOptions { seed: 1, threads: Some(1), shard }, &|_| {}, f).unwrap();
            let t = to_shard_table(&rows, ShardOf { shard, shape });
            let name = format!("s{i}.parquet");
            let of = shard_of(&name, &t).unwrap();
            assert_eq!(of, Some(ShardOf { shard, shape }));
            (name.clone(), from_table(&name, &t).unwrap(), of)
        };
        // The last shard missing: the grid looks smaller from the rows alone, the places say which.
        let e = merge_shards(vec![part(0), part(2), part(1)]).unwrap_err().to_string();
        assert!(e.contains("missing shard 3/4 (cells 26..35) of the 7×5 map"), "{e}");
        assert!(e.contains("s0.parquet (0/4)"), "{e}");
        let e = merge_shards(vec![part(0), part(1), part(1), part(2), part(3)]).unwrap_err().to_string();
        assert!(e.contains("shard 1/4 is given 2 times: s1.parquet, s1.parquet"), "{e}");
        let (rows, got) = merge_shards(vec![part(3), part(1), part(0), part(2)]).unwrap();
        assert_eq!((rows.len(), got), (35, shape));
        // A whole map has no place.
        let whole = sweep(&g, &SweepOptions { seed: 1, threads: Some(1), shard: Shard::ALL }, &|_| {}, f).unwrap();
        assert_eq!(shard_of("m", &to_table(&whole)).unwrap(), None);
    }

    #[test]
    fn table_round_trip() {
        let g = grid();
        let rows = sweep(&g, &SweepOptions { seed: 3, threads: Some(1), shard: Shard::ALL }, &|_| {}, f).unwrap();
        let back = from_table("t", &to_table(&rows)).unwrap();
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!(a.result.duration_s.to_bits(), b.result.duration_s.to_bits());
            assert_eq!((a.cell.index, a.cell.i_r0, a.cell.i_theta0), (b.cell.index, b.cell.i_r0, b.cell.i_theta0));
            assert_eq!(a.result.reason, b.result.reason);
        }
    }

    #[test]
    fn butterfly_counts_big_jumps() {
        // 2×2: durations 1, 1 / 1, 3: pairs (1,1) (1,1) (1,3) (1,3): 2 of 4 jump.
        assert_eq!(butterfly_fraction(2, 2, &[1.0, 1.0, 1.0, 3.0], 0.5), Some(0.5));
        // A smooth ramp never jumps by 50%.
        let v: Vec<f64> = (0..100).map(|k| 10.0 + (k % 10) as f64 * 0.1 + (k / 10) as f64 * 0.1).collect();
        assert_eq!(butterfly_fraction(10, 10, &v, 0.5), Some(0.0));
    }
}
