//! Eq. (18), Eq. (21) and axial coupling models as least-squares problems.
