//! Cameras as 11-parameter DLT calibrations.
//!
//! u = (L1x+L2y+L3z+L4)/(L9x+L10y+L11z+1),
//! v = (L5x+L6y+L7z+L8)/(L9x+L10y+L11z+1).

use nalgebra::Vector3;

/// One camera's 11 DLT coefficients L1..L11 (index 0..10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dlt(pub [f64; 11]);

impl Dlt {
    /// Project a lab point (m) to pixel coordinates (u, v).
    #[inline]
    pub fn project(&self, p: &Vector3<f64>) -> (f64, f64) {
        let l = &self.0;
        let w = l[8] * p.x + l[9] * p.y + l[10] * p.z + 1.0;
        ((l[0] * p.x + l[1] * p.y + l[2] * p.z + l[3]) / w, (l[4] * p.x + l[5] * p.y + l[6] * p.z + l[7]) / w)
    }
}

/// A calibrated rig: camera j (1-based) is `cameras[j - 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    pub cameras: Vec<Dlt>,
}

impl Rig {
    /// The camera with 1-based number `j`.
    pub fn camera(&self, j: u32) -> Option<&Dlt> {
        (j as usize).checked_sub(1).and_then(|i| self.cameras.get(i))
    }
}
