//! Lane centerlines from boundaries, as the official AV2 API computes them.

use crate::map::Point3;

/// Centerline of a lane from its boundaries: both resampled to the same number of points
/// equally spaced by arc length, then averaged (av2 `compute_midpoint_line`).
pub fn centerline_from_boundaries(left: &[Point3], right: &[Point3]) -> Vec<[f64; 2]> {
    let _ = (left, right);
    todo!("centerline")
}
