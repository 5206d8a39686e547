//! [`Pulse`]: the one per-pulse record of the pipeline, generic over the
//! value type — [`Measured`] (value and 1σ) in ingest, `f64` (the exact
//! truth) in the simulators — and over a detail type for what only one of
//! them knows (ingest's segment-fit quality and error correlations,
//! [`FitDetail`]; the simulator's state just before the pulse).
//!
//! [`to_table`] writes ingest's records as the pulse table, in the
//! contract's column order (see [`super::columns`]).

use std::collections::BTreeMap;

use super::columns::{
    COEFFICIENT_COLUMNS, CORR_PREV_SUFFIX, ERR_SUFFIX, Field, GeometryColumn, IMPULSE_COLUMNS, MEASURED_COLUMNS,
    POSITION_COLUMNS,
};
use crate::table::{ColumnData, Table};

/// A value and its 1σ error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measured {
    pub value: f64,
    pub err: f64,
}

impl Measured {
    pub fn new(value: f64, err: f64) -> Self {
        Measured { value, err }
    }
}

/// The pose of the craft at a pulse, in the beam frame: the inclination θ
/// and its azimuth φ, the plane-of-inclination offsets r_s, r_k
/// (`docs/conventions.md`: the craft leans towards −s) and the x/y
/// projections θx, θy, r_x, r_y.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Geometry<V> {
    pub theta_rad: V,
    pub phi_rad: V,
    pub r_s_m: V,
    pub r_k_m: V,
    pub theta_x_rad: V,
    pub theta_y_rad: V,
    pub r_x_m: V,
    pub r_y_m: V,
}

impl<V: Copy> Geometry<V> {
    /// The value of one column.
    pub fn get(&self, c: GeometryColumn) -> V {
        match c {
            GeometryColumn::Theta => self.theta_rad,
            GeometryColumn::Phi => self.phi_rad,
            GeometryColumn::RS => self.r_s_m,
            GeometryColumn::RK => self.r_k_m,
            GeometryColumn::ThetaX => self.theta_x_rad,
            GeometryColumn::ThetaY => self.theta_y_rad,
            GeometryColumn::RX => self.r_x_m,
            GeometryColumn::RY => self.r_y_m,
        }
    }

    /// Every column mapped through `f`.
    pub fn map<W>(&self, f: impl Fn(V) -> W) -> Geometry<W> {
        Geometry {
            theta_rad: f(self.theta_rad),
            phi_rad: f(self.phi_rad),
            r_s_m: f(self.r_s_m),
            r_k_m: f(self.r_k_m),
            theta_x_rad: f(self.theta_x_rad),
            theta_y_rad: f(self.theta_y_rad),
            r_x_m: f(self.r_x_m),
            r_y_m: f(self.r_y_m),
        }
    }
}

/// The nine coupling coefficients of one pulse (paper Eqs. (1), (2)):
/// c_m in N·s/J, c_L in N·m·s/J, the signs of `docs/conventions.md`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[allow(non_snake_case)]
pub struct Coefficients<V> {
    pub c_m_x: V,
    pub c_m_y: V,
    pub c_m_z: V,
    pub c_m_s: V,
    pub c_m_k: V,
    pub c_L_x: V,
    pub c_L_y: V,
    pub c_L_s: V,
    pub c_L_k: V,
}

impl<V: Copy> Coefficients<V> {
    /// Built field by field.
    pub fn from_fn(f: impl Fn(Field) -> V) -> Self {
        Coefficients {
            c_m_x: f(Field::CmX),
            c_m_y: f(Field::CmY),
            c_m_z: f(Field::CmZ),
            c_m_s: f(Field::CmS),
            c_m_k: f(Field::CmK),
            c_L_x: f(Field::ClX),
            c_L_y: f(Field::ClY),
            c_L_s: f(Field::ClS),
            c_L_k: f(Field::ClK),
        }
    }

    /// The value of one field.
    pub fn get(&self, field: Field) -> V {
        match field {
            Field::CmX => self.c_m_x,
            Field::CmY => self.c_m_y,
            Field::CmZ => self.c_m_z,
            Field::CmS => self.c_m_s,
            Field::CmK => self.c_m_k,
            Field::ClX => self.c_L_x,
            Field::ClY => self.c_L_y,
            Field::ClS => self.c_L_s,
            Field::ClK => self.c_L_k,
        }
    }

    /// Every field mapped through `f`.
    pub fn map<W: Copy>(&self, f: impl Fn(V) -> W) -> Coefficients<W> {
        Coefficients::from_fn(|field| f(self.get(field)))
    }

    /// The nine values in column order ([`Field::ALL`]).
    pub fn to_array(&self) -> [V; 9] {
        Field::ALL.map(|field| self.get(field))
    }
}

/// One laser pulse: when, how much energy, where the craft was and how it
/// was inclined, the impulses it gave, and the coupling coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pulse<V, D = ()> {
    /// Flight number.
    pub flight: u32,
    /// Pulse number within the flight, 1-based, in time order.
    pub pulse: u32,
    /// Pulse time, s.
    pub t_s: V,
    /// Pulse energy E_L, J.
    pub energy_j: f64,
    /// Centre of mass at the pulse time, m.
    pub position_m: [V; 3],
    pub geometry: Geometry<V>,
    /// Δp, N·s (Eq. (1)).
    pub dp_n_s: [V; 3],
    /// ΔL about the centre of mass, N·m·s (Eq. (2)).
    pub dl_n_m_s: [V; 3],
    pub coefficients: Coefficients<V>,
    /// What only the producer of the record knows.
    pub detail: D,
}

/// What ingest knows of a pulse beyond its values: how the two segment
/// fits around it went, and how its errors correlate with the previous
/// pulse's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FitDetail {
    /// Error correlation of each coefficient (order of [`Field::ALL`]) with
    /// the previous pulse of the flight, when that pulse was kept (they
    /// share a segment); 0 otherwise.
    pub corr_prev: [f64; 9],
    pub n_frames_before: usize,
    pub n_frames_after: usize,
    pub rms_before_m: f64,
    pub rms_after_m: f64,
    pub rms_before_rad: f64,
    pub rms_after_rad: f64,
    /// The joint covariance of the pulse's Cartesian measurement vector
    /// ([`super::joint`]), where ingest derived it.
    pub joint: Option<super::joint::JointCov>,
}

/// Ingest's per-pulse record: values with 1σ errors and the fit detail.
pub type MeasuredPulse = Pulse<Measured, FitDetail>;

impl<V: Copy, D> Pulse<V, D> {
    /// A measured column by name: geometry, coefficients, position, impulses
    /// or `t_s` (the columns that carry an `_err` column).
    fn measured(&self, name: &str) -> Option<V> {
        if let Some(g) = GeometryColumn::from_column(name) {
            return Some(self.geometry.get(g));
        }
        if let Some(f) = Field::from_column(name) {
            return Some(self.coefficients.get(f));
        }
        if let Some(i) = POSITION_COLUMNS.iter().position(|c| *c == name) {
            return Some(self.position_m[i]);
        }
        match IMPULSE_COLUMNS.iter().position(|c| *c == name) {
            Some(i) if i < 3 => Some(self.dp_n_s[i]),
            Some(i) => Some(self.dl_n_m_s[i - 3]),
            None => (name == "t_s").then_some(self.t_s),
        }
    }
}

fn push(t: &mut Table, name: &str, data: ColumnData) {
    // Every column is built from the same slice of records: equal lengths and
    // distinct names hold by construction.
    t.push(name, data).expect("pulse table columns are built with equal lengths and distinct names");
}

/// The pulse table of ingest's records: `flight, pulse, t_s, energy_J, x_m,
/// y_m, z_m`, the geometry and coefficient columns ([`MEASURED_COLUMNS`]),
/// their `_err` columns, the coefficients' `_corr_prev` columns, the impulses
/// ([`IMPULSE_COLUMNS`]), their `_err` and `x_m_err`, `y_m_err`, `z_m_err`,
/// `t_s_err`, and the quality columns
/// ([`super::columns::QUALITY_COLUMNS`]), then, when every record carries
/// one, the joint covariance columns ([`super::joint`]).
pub fn to_table(records: &[MeasuredPulse]) -> Table {
    let mut t = Table::new();
    let column = |name: &str, part: fn(Measured) -> f64| {
        ColumnData::F64(
            records
                .iter()
                .map(|r| part(r.measured(name).expect("the contract's measured columns are known")))
                .collect(),
        )
    };
    let values = |name: &str| column(name, |m| m.value);
    let errs = |name: &str| column(name, |m| m.err);
    let ints = |f: fn(&MeasuredPulse) -> i64| ColumnData::I64(records.iter().map(f).collect());
    let floats = |f: fn(&MeasuredPulse) -> f64| ColumnData::F64(records.iter().map(f).collect());
    push(&mut t, "flight", ints(|r| i64::from(r.flight)));
    push(&mut t, "pulse", ints(|r| i64::from(r.pulse)));
    push(&mut t, "t_s", values("t_s"));
    push(&mut t, "energy_J", floats(|r| r.energy_j));
    for name in POSITION_COLUMNS {
        push(&mut t, name, values(name));
    }
    for name in MEASURED_COLUMNS {
        push(&mut t, name, values(name));
    }
    for name in MEASURED_COLUMNS {
        push(&mut t, &format!("{name}{ERR_SUFFIX}"), errs(name));
    }
    for (c, name) in COEFFICIENT_COLUMNS.iter().enumerate() {
        push(
            &mut t,
            &format!("{name}{CORR_PREV_SUFFIX}"),
            ColumnData::F64(records.iter().map(|r| r.detail.corr_prev[c]).collect()),
        );
    }
    for name in IMPULSE_COLUMNS {
        push(&mut t, name, values(name));
    }
    for name in IMPULSE_COLUMNS.iter().chain(&POSITION_COLUMNS).chain(&["t_s"]) {
        push(&mut t, &format!("{name}{ERR_SUFFIX}"), errs(name));
    }
    push(&mut t, "n_frames_before", ints(|r| r.detail.n_frames_before as i64));
    push(&mut t, "n_frames_after", ints(|r| r.detail.n_frames_after as i64));
    push(&mut t, "rms_before_m", floats(|r| r.detail.rms_before_m));
    push(&mut t, "rms_after_m", floats(|r| r.detail.rms_after_m));
    push(&mut t, "rms_before_rad", floats(|r| r.detail.rms_before_rad));
    push(&mut t, "rms_after_rad", floats(|r| r.detail.rms_after_rad));
    if let Some(joint) = records.iter().map(|r| r.detail.joint).collect::<Option<Vec<_>>>()
        && !joint.is_empty()
    {
        use super::joint::{N_FRAME, N_JOINT, cov_column, cov_prev_column, frame_column};
        for a in 0..N_JOINT {
            for b in a..N_JOINT {
                push(&mut t, &cov_column(a, b), ColumnData::F64(joint.iter().map(|j| j.cov[a][b]).collect()));
            }
        }
        for a in 0..N_JOINT {
            for b in 0..N_JOINT {
                push(&mut t, &cov_prev_column(a, b), ColumnData::F64(joint.iter().map(|j| j.cov_prev[a][b]).collect()));
            }
        }
        for a in 0..N_JOINT {
            for f in 0..N_FRAME {
                push(&mut t, &frame_column(a, f), ColumnData::F64(joint.iter().map(|j| j.frame[a][f]).collect()));
            }
        }
    }
    t.set_units(super::columns::unit);
    t
}

/// [`to_table`] with a `flight_label` column, the flights' names
/// (`labels`, e.g. a campaign folder's trial folders; a flight without one
/// is named by its number), when there are labels: pulses.parquet.
pub fn to_labelled_table(records: &[MeasuredPulse], labels: &BTreeMap<u32, String>) -> Table {
    let mut t = to_table(records);
    if !labels.is_empty() {
        let label = |f: u32| labels.get(&f).cloned().unwrap_or_else(|| f.to_string());
        push(&mut t, "flight_label", ColumnData::Str(records.iter().map(|p| label(p.flight)).collect()));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::super::columns::{GEOMETRY_COLUMNS, QUALITY_COLUMNS};
    use super::*;

    #[test]
    fn every_column_of_a_record_lands_under_its_name() {
        let mut r = MeasuredPulse { flight: 3, pulse: 2, energy_j: 100.0, ..Default::default() };
        let mut k = 0.0;
        let mut next = || {
            k += 1.0;
            Measured::new(k, k / 10.0)
        };
        r.t_s = next();
        r.position_m = [next(), next(), next()];
        r.geometry = Geometry {
            theta_rad: next(),
            phi_rad: next(),
            r_s_m: next(),
            r_k_m: next(),
            theta_x_rad: next(),
            theta_y_rad: next(),
            r_x_m: next(),
            r_y_m: next(),
        };
        r.dp_n_s = [next(), next(), next()];
        r.dl_n_m_s = [next(), next(), next()];
        r.coefficients = Coefficients::from_fn(|f| Measured::new(100.0 + f.index() as f64, 0.5));
        r.detail.corr_prev[Field::ClS.index()] = -0.5;
        let t = to_table(&[r]);
        assert_eq!(t.f64("t_s").unwrap(), [1.0]);
        assert_eq!(t.f64("z_m_err").unwrap(), [0.4]);
        assert_eq!(t.f64("theta_rad").unwrap(), [5.0]);
        assert_eq!(t.f64("r_y_m_err").unwrap(), [1.2]);
        assert_eq!(t.f64("dL_z_Nms").unwrap(), [18.0]);
        assert_eq!(t.f64("c_L_k").unwrap(), [108.0]);
        assert_eq!(t.f64("c_L_s_corr_prev").unwrap(), [-0.5]);
        assert_eq!(t.i64("flight").unwrap(), [3]);
        for name in GEOMETRY_COLUMNS.iter().chain(&COEFFICIENT_COLUMNS).chain(&QUALITY_COLUMNS) {
            assert!(t.has(name), "{name}");
        }
        assert_eq!(t.names().len(), 7 + 17 * 2 + 9 + 6 * 2 + 4 + 6);
        // Every column carries its unit, the joint covariance's too.
        r.detail.joint = Some(super::super::joint::JointCov::default());
        let t = to_table(&[r]);
        for name in t.names() {
            assert!(t.unit(name).is_some(), "{name} has no unit");
        }
        assert_eq!(t.unit("c_m_s"), Some("N s/J"));
        assert_eq!(t.unit("cov__c_L_x__c_L_y"), Some("(N m s/J)^2"));
    }

    /// The fit's view of the records holds each record's fit inputs under
    /// the contract's names (flight as a number); the labelled table (the
    /// file) has every column and names each flight, by its number where it
    /// has no label.
    #[test]
    fn records_make_the_fits_table_and_the_labelled_file() {
        use super::super::table::PulseTable;
        let rec = |flight: u32, c: f64| {
            let mut r = MeasuredPulse { flight, pulse: 1, energy_j: 90.0 + c, ..Default::default() };
            r.coefficients.c_L_k = Measured::new(c, c / 4.0);
            r.dp_n_s[0] = Measured::new(-c, 0.5);
            r
        };
        let records = [rec(2, 1.0), rec(5, 3.0)];
        let p = PulseTable::from_records("ingest", &records);
        assert_eq!((p.source(), p.n_rows()), ("ingest", 2));
        assert_eq!(p.get("flight"), Some(&[2.0, 5.0][..]));
        assert_eq!(p.get("c_L_k"), Some(&[1.0, 3.0][..]));
        assert_eq!(p.get("c_L_k_err"), Some(&[0.25, 0.75][..]));
        assert_eq!(p.get("energy_J"), Some(&[91.0, 93.0][..]));
        // The impulses and the labels are no fit input: only the file has them.
        assert!(p.get("dp_x_Ns").is_none() && p.get("flight_label").is_none());
        let labels: BTreeMap<u32, String> = [(2, "trial_a".to_string())].into();
        let t = to_labelled_table(&records, &labels);
        assert_eq!(t.str("flight_label").unwrap(), ["trial_a", "5"]);
        assert_eq!(t.f64("dp_x_Ns").unwrap(), [-1.0, -3.0]);
        assert!(to_labelled_table(&records, &BTreeMap::new()).str("flight_label").is_none());
    }

    /// The joint covariance and the frame sensitivity go out as columns and
    /// come back through [`PulseTable::joint_cov`] entry by entry; a table
    /// of records without them has none of their columns.
    #[test]
    fn the_joint_model_round_trips_through_the_table() {
        use super::super::joint::{JointCov, N_FRAME, N_JOINT, is_joint_column};
        use super::super::table::PulseTable;
        let mut j = JointCov::default();
        for a in 0..N_JOINT {
            for b in 0..N_JOINT {
                j.cov[a][b] = 1.0 + (a.min(b) * 8 + a.max(b)) as f64;
                j.cov_prev[a][b] = -((a * 8 + b) as f64);
            }
            for f in 0..N_FRAME {
                j.frame[a][f] = 0.25 * (a * 4 + f) as f64 - 3.0;
            }
        }
        let mut r = MeasuredPulse::default();
        let plain = to_table(&[r, r]);
        assert!(!plain.names().iter().any(|n| is_joint_column(n)));
        r.detail.joint = Some(j);
        let t = to_table(&[r, r]);
        assert_eq!(t.names().iter().filter(|n| is_joint_column(n)).count(), 36 + 64 + 32);
        let pt = PulseTable::from_table("t", &t).unwrap();
        assert_eq!(pt.joint_cov(1), Some(j));
    }
}
