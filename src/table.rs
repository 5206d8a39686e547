//! A plain column table: the in-memory form of every tabular file (pulse
//! tables, poses, trajectories, maps), with an optional SI unit per column
//! (e.g. `"N s/J"`), which Parquet files carry in each column's Arrow field
//! metadata. Reading and writing CSV/Parquet is in [`crate::io::table_file`];
//! this type knows nothing of files.

use std::collections::BTreeMap;

/// One column's values.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    F64(Vec<f64>),
    I64(Vec<i64>),
    Str(Vec<String>),
}

impl ColumnData {
    pub fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::I64(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Named columns of equal length, in order, with the units of those that have one.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    names: Vec<String>,
    columns: Vec<ColumnData>,
    units: BTreeMap<String, String>,
}

/// Misuse of a [`Table`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error("column {name:?}: length {found} differs from the table's {expected}")]
    Length { name: String, expected: usize, found: usize },
    #[error("column {name:?} appears twice")]
    Duplicate { name: String },
    #[error("column {name:?}: no such column to give the unit {unit:?}")]
    NoColumn { name: String, unit: String },
}

impl Table {
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of rows (0 for a table without columns).
    pub fn n_rows(&self) -> usize {
        self.columns.first().map_or(0, ColumnData::len)
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    pub fn columns(&self) -> impl Iterator<Item = (&str, &ColumnData)> {
        self.names.iter().map(String::as_str).zip(self.columns.iter())
    }

    /// Append a column; all columns must have the same length.
    pub fn push(&mut self, name: impl Into<String>, data: ColumnData) -> Result<&mut Self, TableError> {
        let name = name.into();
        if self.names.contains(&name) {
            return Err(TableError::Duplicate { name });
        }
        if !self.columns.is_empty() && data.len() != self.n_rows() {
            return Err(TableError::Length { name, expected: self.n_rows(), found: data.len() });
        }
        self.names.push(name);
        self.columns.push(data);
        Ok(self)
    }

    /// Append an f64 column (builder style; panics only on misuse by the caller
    /// at build time, never on data: lengths are the caller's invariant).
    pub fn with_f64(mut self, name: &str, v: Vec<f64>) -> Result<Self, TableError> {
        self.push(name, ColumnData::F64(v))?;
        Ok(self)
    }

    pub fn with_i64(mut self, name: &str, v: Vec<i64>) -> Result<Self, TableError> {
        self.push(name, ColumnData::I64(v))?;
        Ok(self)
    }

    /// Set the unit of column `name` (SI, e.g. `"m"`, `"N s/J"`; `"1"` for
    /// a dimensionless number).
    pub fn set_unit(&mut self, name: &str, unit: impl Into<String>) -> Result<&mut Self, TableError> {
        let unit = unit.into();
        if !self.has(name) {
            return Err(TableError::NoColumn { name: name.to_string(), unit });
        }
        self.units.insert(name.to_string(), unit);
        Ok(self)
    }

    /// Give every column the unit `unit_of` returns for its name (columns
    /// for which it returns `None` keep none).
    pub fn set_units(&mut self, unit_of: impl Fn(&str) -> Option<String>) {
        for name in &self.names {
            if let Some(u) = unit_of(name) {
                self.units.insert(name.clone(), u);
            }
        }
    }

    /// The unit of column `name`, if it has one.
    pub fn unit(&self, name: &str) -> Option<&str> {
        self.units.get(name).map(String::as_str)
    }

    pub fn get(&self, name: &str) -> Option<&ColumnData> {
        self.names.iter().position(|n| n == name).map(|i| &self.columns[i])
    }

    pub fn has(&self, name: &str) -> bool {
        self.get(name).is_some()
    }

    /// An f64 view of a numeric column (integers are converted).
    pub fn f64(&self, name: &str) -> Option<Vec<f64>> {
        match self.get(name)? {
            ColumnData::F64(v) => Some(v.clone()),
            ColumnData::I64(v) => Some(v.iter().map(|x| *x as f64).collect()),
            ColumnData::Str(_) => None,
        }
    }

    /// An i64 view of an integer column (floats with integral values are converted).
    pub fn i64(&self, name: &str) -> Option<Vec<i64>> {
        match self.get(name)? {
            ColumnData::I64(v) => Some(v.clone()),
            ColumnData::F64(v) => v.iter().map(|x| (x.fract() == 0.0 && x.is_finite()).then_some(*x as i64)).collect(),
            ColumnData::Str(_) => None,
        }
    }

    /// A string view of a column (numbers are formatted).
    pub fn str(&self, name: &str) -> Option<Vec<String>> {
        match self.get(name)? {
            ColumnData::Str(v) => Some(v.clone()),
            ColumnData::I64(v) => Some(v.iter().map(|x| x.to_string()).collect()),
            ColumnData::F64(v) => Some(v.iter().map(|x| x.to_string()).collect()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_must_match() {
        let mut t = Table::new();
        t.push("a", ColumnData::F64(vec![1.0, 2.0])).unwrap();
        assert!(matches!(t.push("b", ColumnData::I64(vec![1])), Err(TableError::Length { .. })));
        assert!(matches!(t.push("a", ColumnData::I64(vec![1, 2])), Err(TableError::Duplicate { .. })));
        assert_eq!(t.n_rows(), 2);
        assert_eq!(t.f64("a").unwrap(), vec![1.0, 2.0]);
    }

    #[test]
    fn units_belong_to_existing_columns() {
        let mut t = Table::new().with_f64("r_s_m", vec![0.1]).unwrap().with_i64("flight", vec![1]).unwrap();
        t.set_unit("r_s_m", "m").unwrap();
        assert!(matches!(t.set_unit("r_k_m", "m"), Err(TableError::NoColumn { .. })));
        t.set_units(|n| n.ends_with("_m").then(|| "km".to_string()));
        assert_eq!(t.unit("r_s_m"), Some("km"));
        assert_eq!(t.unit("flight"), None);
    }
}
