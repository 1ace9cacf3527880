//! Planar polyline geometry: arc length, resampling, projection. Pure functions on `[f64; 2]`
//! points in metres.

/// Euclidean distance between two points, metres.
///
/// `sqrt(dx² + dy²)`, not `hypot`: glibc's overflow-safe `hypot` was 3% of preprocessing, and
/// map coordinates (|x| < 1e7 m) are nowhere near overflow.
pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// Cumulative arc length at each vertex: `s[0] = 0`, `s[i] = s[i-1] + |p_i - p_{i-1}|`.
pub fn cumulative_lengths(poly: &[[f64; 2]]) -> Vec<f64> {
    let mut out = Vec::with_capacity(poly.len());
    let mut s = 0.0;
    for (i, p) in poly.iter().enumerate() {
        if i > 0 {
            s += dist(poly[i - 1], *p);
        }
        out.push(s);
    }
    out
}

/// Total length of a polyline, metres (0 for fewer than 2 points).
pub fn polyline_length(poly: &[[f64; 2]]) -> f64 {
    poly.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// Point at arc length `s` along `poly`, given its cumulative lengths `cum`. Beyond either end
/// the first or last segment is extended linearly, so callers can sample a little past a lane's
/// ends (proposals start 10 m behind the agent). A polyline of one point (or of zero length)
/// returns that point.
pub fn point_at(poly: &[[f64; 2]], cum: &[f64], s: f64) -> [f64; 2] {
    let n = poly.len();
    match n {
        0 => return [f64::NAN, f64::NAN],
        1 => return poly[0],
        _ => {}
    }
    // Segment index i such that cum[i] <= s < cum[i+1], clamped to the first / last segment.
    let i = match cum.partition_point(|&c| c <= s) {
        0 => 0,
        k => (k - 1).min(n - 2),
    };
    // Skip zero-length segments at the ends so extrapolation has a direction.
    let (mut a, mut b) = (i, i + 1);
    while cum[b] - cum[a] <= 1e-12 {
        if b + 1 < n {
            b += 1;
        } else if a > 0 {
            a -= 1;
        } else {
            return poly[0];
        }
    }
    let t = (s - cum[a]) / (cum[b] - cum[a]);
    [
        poly[a][0] + t * (poly[b][0] - poly[a][0]),
        poly[a][1] + t * (poly[b][1] - poly[a][1]),
    ]
}

/// Resamples `poly` to `n` points equally spaced by arc length from its start to its end, as
/// the Argoverse API's `interp_arc` does. Returns the input's single point repeated when the
/// polyline has zero length.
pub fn resample_by_count(poly: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    if n == 0 || poly.is_empty() {
        return Vec::new();
    }
    let cum = cumulative_lengths(poly);
    let total = *cum.last().unwrap_or(&0.0);
    if n == 1 {
        return vec![poly[0]];
    }
    (0..n)
        .map(|k| point_at(poly, &cum, total * k as f64 / (n - 1) as f64))
        .collect()
}

/// Samples `n` points at `start, start + spacing, ...` metres of arc length along `poly`,
/// extrapolating linearly past either end.
pub fn sample_by_spacing(poly: &[[f64; 2]], start: f64, spacing: f64, n: usize) -> Vec<[f64; 2]> {
    let cum = cumulative_lengths(poly);
    (0..n)
        .map(|k| point_at(poly, &cum, start + spacing * k as f64))
        .collect()
}

/// Where a point projects onto a polyline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the foot point along the polyline, metres.
    pub s: f64,
    /// Distance from the point to the foot point, metres.
    pub distance: f64,
    /// Index of the segment (`poly[i]..poly[i+1]`) holding the foot point.
    pub segment: usize,
    /// Signed lateral offset: positive when the point is left of the driving direction.
    pub lateral: f64,
}

/// Projects `p` onto the closest point of `poly` (at least 2 points; `None` otherwise).
pub fn project(poly: &[[f64; 2]], p: [f64; 2]) -> Option<Projection> {
    if poly.len() < 2 {
        return None;
    }
    let mut best: Option<Projection> = None;
    let mut s0 = 0.0;
    for (i, w) in poly.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let len = len2.sqrt();
        let t = if len2 > 0.0 {
            (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let foot = [a[0] + t * d[0], a[1] + t * d[1]];
        let distance = dist(p, foot);
        if best.is_none_or(|b| distance < b.distance) {
            let cross = d[0] * (p[1] - a[1]) - d[1] * (p[0] - a[0]);
            let lateral = if len > 0.0 { cross / len } else { 0.0 };
            best = Some(Projection {
                s: s0 + t * len,
                distance,
                segment: i,
                lateral,
            });
        }
        s0 += len;
    }
    best
}

/// Direction (radians) of the polyline's tangent at arc length `s`.
pub fn heading_at(poly: &[[f64; 2]], cum: &[f64], s: f64) -> f64 {
    let a = point_at(poly, cum, s - 0.5);
    let b = point_at(poly, cum, s + 0.5);
    (b[1] - a[1]).atan2(b[0] - a[0])
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: [[f64; 2]; 3] = [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]];

    #[test]
    fn lengths_and_points() {
        let cum = cumulative_lengths(&L);
        assert_eq!(cum, vec![0.0, 3.0, 7.0]);
        assert_eq!(polyline_length(&L), 7.0);
        assert_eq!(point_at(&L, &cum, 1.5), [1.5, 0.0]);
        assert_eq!(point_at(&L, &cum, 5.0), [3.0, 2.0]);
        // Extrapolation past both ends follows the end segments.
        assert_eq!(point_at(&L, &cum, -2.0), [-2.0, 0.0]);
        assert_eq!(point_at(&L, &cum, 9.0), [3.0, 6.0]);
    }

    #[test]
    fn resampling_is_equally_spaced() {
        let r = resample_by_count(&L, 8);
        assert_eq!(r.len(), 8);
        for w in r.windows(2) {
            assert!((dist(w[0], w[1]) - 1.0).abs() < 1e-9);
        }
        assert_eq!(r[0], L[0]);
        assert_eq!(r[7], L[2]);
        let s = sample_by_spacing(&L, -1.0, 2.0, 3);
        assert_eq!(s, vec![[-1.0, 0.0], [1.0, 0.0], [3.0, 0.0]]);
    }

    #[test]
    fn projection_sign_and_arc_length() {
        let p = project(&L, [1.0, 1.0]).unwrap();
        assert!((p.s - 1.0).abs() < 1e-12);
        assert!((p.distance - 1.0).abs() < 1e-12);
        assert!(p.lateral > 0.0, "left of +x is positive");
        let q = project(&L, [4.0, 3.0]).unwrap();
        assert_eq!(q.segment, 1);
        assert!((q.s - 6.0).abs() < 1e-12);
        assert!(q.lateral < 0.0);
        assert!(project(&L[..1], [0.0, 0.0]).is_none());
    }

    #[test]
    fn degenerate_polylines_do_not_panic() {
        let one = [[2.0, 2.0]];
        let cum = cumulative_lengths(&one);
        assert_eq!(point_at(&one, &cum, 5.0), [2.0, 2.0]);
        let dup = [[1.0, 1.0], [1.0, 1.0]];
        assert_eq!(resample_by_count(&dup, 3), vec![[1.0, 1.0]; 3]);
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
