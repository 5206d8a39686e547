//! Reading a pulse table (CSV or Parquet) into [`PulseTable`].
//!
//! The columns are those of [`crate::pulses`]; unknown columns are
//! ignored. Errors name the file and, where one is at fault, the column.

use std::path::{Path, PathBuf};

use crate::io::table_file::{TableReadError, read_table};
use crate::pulses::{PulseTable, PulseTableError};

/// Why a pulse table could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PulsesReadError {
    #[error(transparent)]
    Table(#[from] TableReadError),
    #[error(transparent)]
    Columns(#[from] PulseTableError),
    #[error("{path}: the pulse table has no rows")]
    Empty { path: PathBuf },
}

/// Read a pulse table; the format follows the extension (`.parquet`/`.pq`,
/// otherwise CSV with a header). A table without rows is an error.
pub fn read_pulses(path: &Path) -> Result<PulseTable, PulsesReadError> {
    let t = read_table(path)?;
    if t.n_rows() == 0 {
        return Err(PulsesReadError::Empty { path: path.to_path_buf() });
    }
    Ok(PulseTable::from_table(path.display().to_string(), &t)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::table_file::write_table;
    use crate::table::Table;

    #[test]
    fn reads_csv_and_parquet_and_names_problems() {
        let dir = tempfile::tempdir().unwrap();
        let t = Table::new()
            .with_f64("theta_rad", vec![0.01, -0.02, f64::NAN])
            .unwrap()
            .with_f64("c_m_s", vec![1e-7, 2e-7, 3e-7])
            .unwrap()
            .with_i64("pulse", vec![1, 2, 3])
            .unwrap();
        for name in ["p.csv", "p.parquet"] {
            let path = dir.path().join(name);
            write_table(&path, &t).unwrap();
            let p = read_pulses(&path).unwrap();
            assert_eq!(p.n_rows(), 3);
            assert_eq!(p.get("c_m_s").unwrap(), &[1e-7, 2e-7, 3e-7]);
            assert!(p.get("theta_rad").unwrap()[2].is_nan());
            let e = p.column("r_s_m", "plane model").unwrap_err().to_string();
            assert!(e.contains(name) && e.contains("r_s_m"), "{e}");
        }
        let empty = dir.path().join("empty.csv");
        std::fs::write(&empty, "theta_rad,c_m_s\n").unwrap();
        let e = read_pulses(&empty).unwrap_err().to_string();
        assert!(e.contains("empty.csv") && e.contains("no rows"), "{e}");
        let text = dir.path().join("text.csv");
        std::fs::write(&text, "theta_rad,c_m_s\n0.1,abc\n0.2,def\n").unwrap();
        let e = read_pulses(&text).unwrap_err().to_string();
        assert!(e.contains("text.csv") && e.contains("c_m_s") && e.contains("numbers"), "{e}");
    }
}
