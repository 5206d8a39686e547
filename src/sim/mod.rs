//! Flight simulation: quasi-continuous (Eq. (3)/(4)) and pulsed 3D flight, and
//! the paper's studies built on them.
pub mod studies;
