//! Clipping polylines to the visible rectangle. plotters does not clip series to the plotting
//! area, so a lane running off the view would be drawn over the axes and the title.

/// An axis-aligned rectangle in map coordinates, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rect {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

impl Rect {
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.x0 && p[0] <= self.x1 && p[1] >= self.y0 && p[1] <= self.y1
    }
}

/// Clips segment `a`-`b` to `r` (Liang-Barsky); `None` when it lies fully outside.
fn clip_segment(a: [f64; 2], b: [f64; 2], r: &Rect) -> Option<([f64; 2], [f64; 2])> {
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-d[0], a[0] - r.x0),
        (d[0], r.x1 - a[0]),
        (-d[1], a[1] - r.y0),
        (d[1], r.y1 - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    let at = |t: f64| [a[0] + t * d[0], a[1] + t * d[1]];
    Some((at(t0), at(t1)))
}

/// The visible pieces of `poly` inside `r`, each with at least 2 points. A single point inside
/// `r` comes back as a one-point piece so markers still show.
pub(crate) fn clip_polyline(poly: &[[f64; 2]], r: &Rect) -> Vec<Vec<[f64; 2]>> {
    if poly.len() == 1 {
        return if r.contains(poly[0]) {
            vec![poly.to_vec()]
        } else {
            Vec::new()
        };
    }
    let mut pieces: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut current: Vec<[f64; 2]> = Vec::new();
    for w in poly.windows(2) {
        match clip_segment(w[0], w[1], r) {
            Some((p, q)) => {
                if current.last() != Some(&p) {
                    if current.len() >= 2 {
                        pieces.push(std::mem::take(&mut current));
                    }
                    current.clear();
                    current.push(p);
                }
                current.push(q);
                // The segment left the rectangle: the next visible part is a new piece.
                if q != w[1] {
                    pieces.push(std::mem::take(&mut current));
                }
            }
            None => {
                if current.len() >= 2 {
                    pieces.push(std::mem::take(&mut current));
                }
                current.clear();
            }
        }
    }
    if current.len() >= 2 {
        pieces.push(current);
    }
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: Rect = Rect {
        x0: 0.0,
        x1: 10.0,
        y0: 0.0,
        y1: 10.0,
    };

    #[test]
    fn inside_polyline_is_unchanged() {
        let p = vec![[1.0, 1.0], [5.0, 5.0], [9.0, 1.0]];
        assert_eq!(clip_polyline(&p, &R), vec![p]);
    }

    #[test]
    fn crossing_segments_are_cut_at_the_border() {
        // Enters at x = 0, leaves at x = 10, re-enters: two pieces.
        let p = vec![[-5.0, 5.0], [15.0, 5.0], [15.0, 8.0], [5.0, 8.0]];
        let c = clip_polyline(&p, &R);
        assert_eq!(
            c,
            vec![vec![[0.0, 5.0], [10.0, 5.0]], vec![[10.0, 8.0], [5.0, 8.0]]]
        );
    }

    #[test]
    fn outside_and_single_points() {
        assert!(clip_polyline(&[[20.0, 20.0], [30.0, 20.0]], &R).is_empty());
        // Passes the corner region without entering.
        assert!(clip_polyline(&[[-1.0, 5.0], [5.0, -1.0]], &R).len() == 1);
        assert!(clip_polyline(&[[-1.0, 0.5], [0.5, -1.0]], &R).is_empty());
        assert_eq!(clip_polyline(&[[2.0, 2.0]], &R), vec![vec![[2.0, 2.0]]]);
        assert!(clip_polyline(&[[-2.0, 2.0]], &R).is_empty());
        assert!(clip_polyline(&[], &R).is_empty());
    }
}
