//! Lane centerlines from boundaries, as the official AV2 API computes them.
//!
//! `ArgoverseStaticMap.get_lane_segment_centerline` calls `compute_midpoint_line` on the two
//! 3D boundaries with `NUM_CENTERLINE_INTERP_PTS = 10` (av2 `geometry/interpolate.py`):
//! each boundary is resampled by `interp_arc` (chordal arc length, *in 3D*, so a sloped
//! boundary is sampled slightly differently than its planar shadow would be), then the two are
//! averaged point by point. A boundary of a single point (cul-de-sac) is handled as the official
//! `compute_mid_pivot_arc` does: the other boundary's raw vertices are averaged with that point.

use crate::map::Point3;

/// Points per centerline, the official `NUM_CENTERLINE_INTERP_PTS`.
pub const NUM_CENTERLINE_INTERP_PTS: usize = 10;

/// Resamples a 3D polyline to `t` points equally spaced in (3D, chordal) arc length from its
/// first to its last vertex, mirroring av2 `interp_arc` step by step (normalised cumulative
/// length, `np.digitize` bins, clamped end bins) so results agree to rounding.
///
/// Where the official code would divide by zero (a zero-length first or last segment, or a
/// polyline of zero total length or one vertex) this returns the coincident vertex instead of
/// NaN. `t == 0` or an empty polyline gives an empty result.
pub fn interp_arc(t: usize, points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let n = points.len();
    if t == 0 || n == 0 {
        return Vec::new();
    }
    let chord: Vec<f64> = points
        .windows(2)
        .map(|w| {
            let d = [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        })
        .collect();
    let total: f64 = chord.iter().sum();
    if n == 1 || total <= 0.0 {
        return vec![points[0]; t];
    }
    let chord: Vec<f64> = chord.iter().map(|c| c / total).collect();
    let mut cumarc = Vec::with_capacity(n);
    cumarc.push(0.0);
    let mut acc = 0.0;
    for c in &chord {
        acc += c;
        cumarc.push(acc);
    }
    // np.linspace(0, 1, t): k * step, with the last value set to exactly 1.
    let step = if t > 1 { 1.0 / (t - 1) as f64 } else { 0.0 };
    (0..t)
        .map(|k| {
            let e = if t > 1 && k == t - 1 {
                1.0
            } else {
                k as f64 * step
            };
            // np.digitize(e, cumarc): i with cumarc[i-1] <= e < cumarc[i].
            let mut bin = cumarc.partition_point(|&c| c <= e);
            if bin == 0 || e <= 0.0 {
                bin = 1;
            }
            if bin >= n || e >= 1.0 {
                bin = n - 1;
            }
            let (a, b) = (points[bin - 1], points[bin]);
            let len = chord[bin - 1];
            // Zero-length end segment: its two vertices coincide, any s gives the same point.
            let s = if len > 0.0 {
                (e - cumarc[bin - 1]) / len
            } else {
                0.0
            };
            [
                a[0] + (b[0] - a[0]) * s,
                a[1] + (b[1] - a[1]) * s,
                a[2] + (b[2] - a[2]) * s,
            ]
        })
        .collect()
}

/// Centerline of a lane from its boundaries: both resampled to [`NUM_CENTERLINE_INTERP_PTS`]
/// points equally spaced by 3D arc length, then averaged (av2 `compute_midpoint_line`); planar
/// part only.
///
/// A one-point boundary follows the official cul-de-sac rule (the point averaged with each
/// vertex of the other boundary, so the result has as many points as that boundary). An empty
/// boundary gives an empty centerline, which [`crate::map::VectorMap::new`] rejects naming the
/// lane; so does a lane whose boundaries both have one point (one-point centerline).
pub fn centerline_from_boundaries(left: &[Point3], right: &[Point3]) -> Vec<[f64; 2]> {
    if left.is_empty() || right.is_empty() {
        return Vec::new();
    }
    let pivot = |single: &Point3, arc: &[Point3]| -> Vec<[f64; 2]> {
        arc.iter()
            .map(|p| [(single.x + p.x) / 2.0, (single.y + p.y) / 2.0])
            .collect()
    };
    if left.len() == 1 {
        return pivot(&left[0], right);
    }
    if right.len() == 1 {
        return pivot(&right[0], left);
    }
    let xyz = |b: &[Point3]| b.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>();
    let l = interp_arc(NUM_CENTERLINE_INTERP_PTS, &xyz(left));
    let r = interp_arc(NUM_CENTERLINE_INTERP_PTS, &xyz(right));
    l.iter()
        .zip(&r)
        .map(|(a, b)| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64, z: f64) -> Point3 {
        Point3 { x, y, z }
    }

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
    }

    #[test]
    fn straight_lane_hand_computed() {
        // Left boundary y = 2 from x = 0 to 9 given by 2 vertices, right y = -2 by 4 uneven
        // vertices: both resample to x = 0, 1, ..., 9, so the centerline is (k, 0).
        let left = [p(0.0, 2.0, 0.0), p(9.0, 2.0, 0.0)];
        let right = [
            p(0.0, -2.0, 0.0),
            p(1.5, -2.0, 0.0),
            p(7.0, -2.0, 0.0),
            p(9.0, -2.0, 0.0),
        ];
        let c = centerline_from_boundaries(&left, &right);
        assert_eq!(c.len(), NUM_CENTERLINE_INTERP_PTS);
        for (k, q) in c.iter().enumerate() {
            assert!(close(*q, [k as f64, 0.0]), "point {k}: {q:?}");
        }
    }

    #[test]
    fn l_shaped_boundary_hand_computed() {
        // Left: (0,0)->(3,0)->(3,6), length 9, 10 points 1 m apart: (0,0),(1,0),(2,0),(3,0),
        // (3,1)...(3,6). Right: the same shifted by (+1, -1). Mean = left + (0.5, -0.5).
        let left = [p(0.0, 0.0, 0.0), p(3.0, 0.0, 0.0), p(3.0, 6.0, 0.0)];
        let right: Vec<Point3> = left.iter().map(|q| p(q.x + 1.0, q.y - 1.0, 0.0)).collect();
        let want = [
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [3.0, 0.0],
            [3.0, 1.0],
            [3.0, 2.0],
            [3.0, 3.0],
            [3.0, 4.0],
            [3.0, 5.0],
            [3.0, 6.0],
        ];
        let c = centerline_from_boundaries(&left, &right);
        for (q, w) in c.iter().zip(want) {
            assert!(close(*q, [w[0] + 0.5, w[1] - 0.5]), "{q:?} vs {w:?}");
        }
    }

    #[test]
    fn arc_length_is_three_dimensional() {
        // First segment climbs: (0,0,0)->(3,0,4) has 3D length 5, then (3,0,4)->(8,0,4) 5 more.
        // The midpoint in 3D arc length is the corner, x = 3 (a planar resampling would put
        // the middle of the 8 m shadow at x = 4).
        let pts = [[0.0, 0.0, 0.0], [3.0, 0.0, 4.0], [8.0, 0.0, 4.0]];
        let r = interp_arc(3, &pts);
        assert!((r[1][0] - 3.0).abs() < 1e-12 && (r[1][2] - 4.0).abs() < 1e-12);
        assert_eq!(r[0], pts[0]);
        assert_eq!(r[2], pts[2]);
    }

    #[test]
    fn cul_de_sac_pivot() {
        let left = [p(0.0, 0.0, 0.0)];
        let right = [p(2.0, 0.0, 0.0), p(2.0, 2.0, 0.0), p(0.0, 2.0, 0.0)];
        let c = centerline_from_boundaries(&left, &right);
        assert_eq!(c, vec![[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        let c = centerline_from_boundaries(&right, &left);
        assert_eq!(c.len(), 3);
    }

    #[test]
    fn degenerate_inputs_never_nan() {
        assert!(centerline_from_boundaries(&[], &[p(0.0, 0.0, 0.0)]).is_empty());
        let dup = [
            [1.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [4.0, 5.0, 0.0],
            [4.0, 5.0, 0.0],
        ];
        let r = interp_arc(5, &dup);
        assert!(r.iter().flatten().all(|v| v.is_finite()));
        assert_eq!(r[0], [1.0, 1.0, 0.0]);
        assert_eq!(r[4], [4.0, 5.0, 0.0]);
        assert_eq!(
            interp_arc(3, &[[2.0, 2.0, 2.0]; 2]),
            vec![[2.0, 2.0, 2.0]; 3]
        );
        assert!(interp_arc(0, &dup).is_empty());
    }
}
