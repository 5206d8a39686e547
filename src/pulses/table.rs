//! [`PulseTable`]: the pulse table as the fit reads it, numeric columns by
//! name (one row per laser pulse, paper Eq. (17), all SI).
//!
//! Only the columns of [`super::columns`] are kept ([`is_known_column`]).
//! Reading CSV/Parquet is [`crate::io::pulse_file`]; this type knows nothing of
//! files except the name it came from, which every error carries.

use std::collections::BTreeMap;

use super::columns::is_known_column;
use super::joint::{JointCov, N_FRAME, N_JOINT, cov_column, cov_prev_column, frame_column};
use crate::table::{ColumnData, Table};

/// Numeric columns of a pulse table, by name.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PulseTable {
    source: String,
    n_rows: usize,
    columns: BTreeMap<String, Vec<f64>>,
}

/// A pulse table that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PulseTableError {
    #[error("{source_name}: missing column {column:?} (needed by {needed_by})")]
    MissingColumn { source_name: String, column: String, needed_by: String },
    #[error("{source_name}: column {column:?}: expected numbers, found text")]
    NotNumeric { source_name: String, column: String },
    #[error("{source_name}: column {column:?} has {found} rows, expected {expected}")]
    Length { source_name: String, column: String, expected: usize, found: usize },
}

impl PulseTable {
    /// An empty table from `source` (a file name, for errors).
    pub fn new(source: impl Into<String>) -> Self {
        PulseTable { source: source.into(), n_rows: 0, columns: BTreeMap::new() }
    }

    /// The pulse-table columns of a generic table. Known columns must be
    /// numeric (`flight` may be text and is then skipped); unknown columns
    /// are ignored.
    pub fn from_table(source: impl Into<String>, t: &Table) -> Result<Self, PulseTableError> {
        let mut p = PulseTable::new(source);
        p.n_rows = t.n_rows();
        for (name, data) in t.columns() {
            if !is_known_column(name) {
                continue;
            }
            match data {
                ColumnData::F64(v) => p = p.with_column(name, v.clone())?,
                ColumnData::I64(v) => p = p.with_column(name, v.iter().map(|x| *x as f64).collect())?,
                // Text flight labels become codes in order of first appearance.
                ColumnData::Str(v) if name == "flight" => {
                    let mut codes: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
                    let col = v
                        .iter()
                        .map(|f| {
                            let next = codes.len();
                            *codes.entry(f.as_str()).or_insert(next) as f64
                        })
                        .collect();
                    p = p.with_column(name, col)?;
                }
                ColumnData::Str(_) => {
                    return Err(PulseTableError::NotNumeric { source_name: p.source, column: name.to_string() });
                }
            }
        }
        Ok(p)
    }

    /// The pulse table of ingest's records ([`super::to_table`]'s columns,
    /// as numbers): what the fit reads when the records never went through
    /// a file.
    pub fn from_records(source: impl Into<String>, records: &[super::MeasuredPulse]) -> Self {
        PulseTable::from_table(source, &super::to_table(records))
            .expect("the records' columns are numeric, of one length, and known to the contract")
    }

    /// Add (or replace) a column; its length must match the table's.
    pub fn with_column(mut self, name: &str, v: Vec<f64>) -> Result<Self, PulseTableError> {
        if self.columns.is_empty() {
            self.n_rows = v.len();
        } else if v.len() != self.n_rows {
            return Err(PulseTableError::Length {
                source_name: self.source,
                column: name.to_string(),
                expected: self.n_rows,
                found: v.len(),
            });
        }
        self.columns.insert(name.to_string(), v);
        Ok(self)
    }

    /// Where the table came from.
    pub fn source(&self) -> &str {
        &self.source
    }

    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    pub fn has(&self, name: &str) -> bool {
        self.columns.contains_key(name)
    }

    /// Column names present.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.columns.keys().map(String::as_str)
    }

    /// A column, or an error naming the file, the column and who needed it.
    pub fn column(&self, name: &str, needed_by: &str) -> Result<&[f64], PulseTableError> {
        self.columns.get(name).map(Vec::as_slice).ok_or_else(|| PulseTableError::MissingColumn {
            source_name: self.source.clone(),
            column: name.to_string(),
            needed_by: needed_by.to_string(),
        })
    }

    /// A column if present.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.columns.get(name).map(Vec::as_slice)
    }

    /// The joint covariance and frame sensitivity of row `row`, when the
    /// table carries every joint-covariance and frame-sensitivity column.
    pub fn joint_cov(&self, row: usize) -> Option<JointCov> {
        let mut j = JointCov::default();
        for a in 0..N_JOINT {
            for b in 0..N_JOINT {
                if a <= b {
                    let v = *self.get(&cov_column(a, b))?.get(row)?;
                    j.cov[a][b] = v;
                    j.cov[b][a] = v;
                }
                j.cov_prev[a][b] = *self.get(&cov_prev_column(a, b))?.get(row)?;
            }
            for f in 0..N_FRAME {
                j.frame[a][f] = *self.get(&frame_column(a, f))?.get(row)?;
            }
        }
        Some(j)
    }

    /// Median of the finite positive `energy_J` values, if any (the laser
    /// pulse energy of the coefficient file's `laser` section).
    pub fn median_energy_j(&self) -> Option<f64> {
        let mut v: Vec<f64> = self.get("energy_J")?.iter().copied().filter(|e| e.is_finite() && *e > 0.0).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_columns_and_errors() {
        let t = Table::new()
            .with_f64("theta_rad", vec![0.1, 0.2])
            .unwrap()
            .with_i64("pulse", vec![1, 2])
            .unwrap()
            .with_f64("other", vec![1.0, 2.0])
            .unwrap()
            .with_f64("energy_J", vec![100.0, 120.0])
            .unwrap();
        let p = PulseTable::from_table("p.csv", &t).unwrap();
        assert_eq!(p.n_rows(), 2);
        assert!(p.has("pulse") && !p.has("other"));
        assert_eq!(p.median_energy_j(), Some(110.0));
        let e = p.column("r_s_m", "plane model").unwrap_err().to_string();
        assert!(e.contains("p.csv") && e.contains("r_s_m") && e.contains("plane model"), "{e}");
        let mut t2 = Table::new();
        t2.push("c_m_s", ColumnData::Str(vec!["a".into()])).unwrap();
        let e = PulseTable::from_table("q.csv", &t2).unwrap_err().to_string();
        assert!(e.contains("q.csv") && e.contains("c_m_s") && e.contains("numbers"), "{e}");
    }

    #[test]
    fn text_flights_are_coded_and_correlation_columns_known() {
        let mut t = Table::new();
        t.push("flight", ColumnData::Str(["A", "A", "B", "A", "C"].map(String::from).to_vec())).unwrap();
        t.push("c_m_s_corr_prev", ColumnData::F64(vec![0.0, -0.5, 0.0, -0.4, 0.0])).unwrap();
        t.push("theta_rad_err", ColumnData::F64(vec![1e-3; 5])).unwrap();
        let p = PulseTable::from_table("f.csv", &t).unwrap();
        assert_eq!(p.get("flight").unwrap(), [0.0, 0.0, 1.0, 0.0, 2.0]);
        assert!(p.has("c_m_s_corr_prev") && p.has("theta_rad_err"));
    }

    #[test]
    fn a_table_round_trips_one_row() {
        let mut t = PulseTable::new("t");
        let mut want = JointCov::default();
        for a in 0..N_JOINT {
            for b in 0..N_JOINT {
                let v = (a * 10 + b) as f64;
                if a <= b {
                    let s = (b * 10 + a) as f64 + v;
                    want.cov[a][b] = s;
                    want.cov[b][a] = s;
                    t = t.with_column(&cov_column(a, b), vec![s]).unwrap();
                }
                want.cov_prev[a][b] = -v;
                t = t.with_column(&cov_prev_column(a, b), vec![-v]).unwrap();
            }
        }
        // Without the frame sensitivity the table does not carry the model.
        assert_eq!(t.joint_cov(0), None);
        for a in 0..N_JOINT {
            for f in 0..N_FRAME {
                let v = 0.5 + (a * 4 + f) as f64;
                want.frame[a][f] = v;
                t = t.with_column(&frame_column(a, f), vec![v]).unwrap();
            }
        }
        assert_eq!(t.joint_cov(0), Some(want));
        assert_eq!(t.joint_cov(1), None);
        assert_eq!(PulseTable::new("e").joint_cov(0), None);
    }
}
