//! The walled channel: two rough (or planar) surfaces bounding the flow along y (MODEL.md "Walls and channel").
//!
//! The lower surface is y_s(x) = t_w + A·p(x/λ) with p ∈ [0, 1]; the upper one is its mirror image
//! L_y − y_s(x). The troughs (p = 0) sit where the planar surface would be and the ridges protrude into the
//! channel. Everything here is plain geometry of the (x, y) cross-section; the surfaces are uniform along z.
//!
//! The nearest surface point is found exactly for the piecewise-linear profiles (planar, sawtooth, square
//! well: distances to segments, vertical flanks included) and to round-off for the sinusoid (sampling, then
//! a ternary search on the squared distance around the best sample).

/// The shape p(u) of one wavelength of the surface, u = x/λ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topology {
    /// p = 0.
    Planar,
    /// p = (1 − cos 2πu)/2.
    Sinusoid,
    /// p = frac(u): a ramp rising over the wavelength, then a vertical drop.
    Sawtooth,
    /// p = 1 for frac(u) < ½, else 0: square ridges and wells of equal width.
    Square,
}

impl Topology {
    /// p(u) ∈ [0, 1].
    #[inline]
    pub fn shape(self, u: f64) -> f64 {
        let f = u - u.floor();
        match self {
            Topology::Planar => 0.0,
            Topology::Sinusoid => 0.5 * (1.0 - (std::f64::consts::TAU * u).cos()),
            Topology::Sawtooth => f,
            Topology::Square => {
                if f < 0.5 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }

    /// The mean of p over a wavelength (so the channel's free volume is exact).
    pub fn mean_shape(self) -> f64 {
        match self {
            Topology::Planar => 0.0,
            _ => 0.5,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Topology::Planar => "planar",
            Topology::Sinusoid => "sinusoid",
            Topology::Sawtooth => "sawtooth",
            Topology::Square => "square",
        }
    }
}

/// Which of the two walls.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Lower,
    Upper,
}

/// The nearest point of a surface to a query point, in the (x, y) cross-section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub side: Side,
    /// Unsigned distance from the query point to the surface.
    pub distance: f64,
    /// The surface point (x may lie outside [0, L_x): it is the image nearest the query).
    pub point: [f64; 2],
}

/// The two surfaces of a channel in a box of height `ly`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Channel {
    pub topology: Topology,
    /// Ridge height A above the troughs (0 for planar).
    pub amplitude: f64,
    /// Wavelength λ along x (irrelevant for planar).
    pub wavelength: f64,
    /// Wall thickness t_w behind the surface: the troughs sit at y = t_w.
    pub thickness: f64,
    /// Box height L_y; the upper surface is L_y − y_s(x).
    pub ly: f64,
}

/// Samples per wavelength of the sinusoid before the refinement.
const SINE_SAMPLES: usize = 64;

impl Channel {
    /// y_s(x), the lower surface.
    #[inline]
    pub fn lower_surface(&self, x: f64) -> f64 {
        self.thickness + self.amplitude * self.topology.shape(x / self.wavelength)
    }

    /// The height of the ridges' tops above y = 0: no wall lies above it (below L_y minus it).
    pub fn ridge_top(&self) -> f64 {
        self.thickness + self.amplitude
    }

    /// The smallest vertical opening of the channel, between opposite ridge tops.
    pub fn narrowest_gap(&self) -> f64 {
        self.ly - 2.0 * self.ridge_top()
    }

    /// The mean vertical opening: the free volume is this times L_x·L_z.
    pub fn mean_gap(&self) -> f64 {
        self.ly - 2.0 * (self.thickness + self.amplitude * self.topology.mean_shape())
    }

    /// The vertical clearance of (x, y): its distance along y to the nearer surface, positive inside the
    /// channel and negative inside a wall.
    #[inline]
    pub fn vertical_clearance(&self, x: f64, y: f64) -> f64 {
        let h = self.lower_surface(x);
        (y - h).min(self.ly - h - y)
    }

    #[inline]
    pub fn in_channel(&self, x: f64, y: f64) -> bool {
        self.vertical_clearance(x, y) > 0.0
    }

    /// The nearest point of either surface to (x, y).
    pub fn nearest(&self, x: f64, y: f64) -> SurfacePoint {
        let lower = self.nearest_on_lower(x, y);
        let mut upper = self.nearest_on_lower(x, self.ly - y);
        upper.point[1] = self.ly - upper.point[1];
        upper.side = Side::Upper;
        if upper.distance < lower.distance {
            upper
        } else {
            lower
        }
    }

    /// Every surface point, on either wall, at which the distance from (x, y) is locally smallest and below
    /// `reach`: one per face for the piecewise-linear shapes (segments, flanks included), one per local minimum
    /// along the sinusoid, one per wall for planar. A sphere in a concave corner touches two faces at once; an
    /// overlap energy summed over these points, unlike one of the nearest point alone, is smooth there.
    pub fn points_within(&self, x: f64, y: f64, reach: f64) -> Vec<SurfacePoint> {
        let mut out = Vec::new();
        for side in [Side::Lower, Side::Upper] {
            let yl = if side == Side::Lower { y } else { self.ly - y };
            // Only a surface within `reach` vertically of the ridge tops can be within reach.
            if yl > self.ridge_top() + reach {
                continue;
            }
            let mut found: Vec<(f64, [f64; 2])> = Vec::new();
            match self.topology {
                Topology::Planar => found.push(((yl - self.thickness).abs(), [x, self.thickness])),
                Topology::Sawtooth | Topology::Square => {
                    self.polyline_segments(x, reach, |a, b| {
                        let (d, q) = segment_distance([x, yl], a, b);
                        // A vertex shared by two segments is one point.
                        if d < reach && !found.iter().any(|(_, f)| *f == q) {
                            found.push((d, q));
                        }
                    });
                }
                Topology::Sinusoid => self.sinusoid_minima(x, yl, reach, &mut found),
            }
            for (distance, mut point) in found {
                if side == Side::Upper {
                    point[1] = self.ly - point[1];
                }
                out.push(SurfacePoint {
                    side,
                    distance,
                    point,
                });
            }
        }
        out
    }

    /// Calls `f` with every segment of the lower polyline within `reach` of x along x.
    fn polyline_segments(&self, x: f64, reach: f64, mut f: impl FnMut([f64; 2], [f64; 2])) {
        let (l, t, a) = (self.wavelength, self.thickness, self.amplitude);
        let first = ((x - reach) / l).floor() as i64 - 1;
        let last = ((x + reach) / l).floor() as i64 + 1;
        for k in first..=last {
            let x0 = k as f64 * l;
            let vertices: &[[f64; 2]] = match self.topology {
                Topology::Sawtooth => &[[x0, t], [x0 + l, t + a], [x0 + l, t]],
                _ => &[
                    [x0, t],
                    [x0, t + a],
                    [x0 + 0.5 * l, t + a],
                    [x0 + 0.5 * l, t],
                    [x0 + l, t],
                ],
            };
            for seg in vertices.windows(2) {
                f(seg[0], seg[1]);
            }
        }
    }

    /// The local minima of the distance from (x, y) to the lower sinusoid that are below `reach`.
    fn sinusoid_minima(&self, x: f64, y: f64, reach: f64, out: &mut Vec<(f64, [f64; 2])>) {
        let d2 = |s: f64| (s - x).powi(2) + (self.lower_surface(s) - y).powi(2);
        let step = self.wavelength / SINE_SAMPLES as f64;
        let n = (reach / step).ceil() as i64 + 2;
        let samples: Vec<f64> = (-n..=n).map(|k| d2(x + k as f64 * step)).collect();
        for k in 1..samples.len() - 1 {
            if samples[k] <= samples[k - 1] && samples[k] < samples[k + 1] {
                let s = refine_minimum(&d2, x + (k as i64 - n) as f64 * step, step);
                let d = d2(s).sqrt();
                if d < reach {
                    out.push((d, [s, self.lower_surface(s)]));
                }
            }
        }
    }

    /// The nearest point of the lower surface to (x, y), from either side of it.
    pub fn nearest_on_lower(&self, x: f64, y: f64) -> SurfacePoint {
        // The vertical distance bounds the true one, so only surface points within it along x can be nearer.
        let bound = (y - self.lower_surface(x)).abs();
        let (distance, point) = match self.topology {
            Topology::Planar => (bound, [x, self.thickness]),
            Topology::Sinusoid => self.nearest_on_sinusoid(x, y, bound),
            Topology::Sawtooth | Topology::Square => self.nearest_on_polyline(x, y, bound),
        };
        SurfacePoint {
            side: Side::Lower,
            distance,
            point,
        }
    }

    fn nearest_on_polyline(&self, x: f64, y: f64, bound: f64) -> (f64, [f64; 2]) {
        let mut best = (f64::INFINITY, [x, y]);
        self.polyline_segments(x, bound, |a, b| {
            let (d, q) = segment_distance([x, y], a, b);
            if d < best.0 {
                best = (d, q);
            }
        });
        best
    }

    fn nearest_on_sinusoid(&self, x: f64, y: f64, bound: f64) -> (f64, [f64; 2]) {
        let d2 = |s: f64| (s - x).powi(2) + (self.lower_surface(s) - y).powi(2);
        let step = self.wavelength / SINE_SAMPLES as f64;
        let n = (bound / step).ceil() as i64 + 1;
        let mut best = x;
        for k in -n..=n {
            let s = x + k as f64 * step;
            if d2(s) < d2(best) {
                best = s;
            }
        }
        let s = refine_minimum(&d2, best, step);
        (d2(s).sqrt(), [s, self.lower_surface(s)])
    }
}

/// Ternary search for the minimum of `f` within `step` of `guess`: the squared distance to the sinusoid is
/// unimodal within one sample spacing of a minimum at the sampling resolution. 60 rounds narrow the bracket by
/// (2/3)^60 ≈ 3e-11 to below 1e-12 r_c; the distance, quadratic in the error at a minimum, is exact to round-off.
fn refine_minimum(f: &impl Fn(f64) -> f64, guess: f64, step: f64) -> f64 {
    let (mut lo, mut hi) = (guess - step, guess + step);
    for _ in 0..60 {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if f(m1) < f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    0.5 * (lo + hi)
}

/// Distance from `p` to the segment a–b, and the nearest point.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2]) {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let len2 = ex * ex + ey * ey;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ex, a[1] + t * ey];
    (((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt(), q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(topology: Topology) -> Channel {
        Channel {
            topology,
            amplitude: if topology == Topology::Planar {
                0.0
            } else {
                2.5
            },
            wavelength: 5.0,
            thickness: 1.0,
            ly: 20.0,
        }
    }

    /// The surface as a dense set of points, vertical flanks included, for brute-force distances.
    fn dense_surface(c: &Channel, x: f64) -> Vec<[f64; 2]> {
        let mut pts = Vec::new();
        let n = 20_000;
        for k in 0..=n {
            let s = x - 6.0 + 12.0 * k as f64 / n as f64;
            pts.push([s, c.lower_surface(s)]);
        }
        // Flanks of the discontinuous profiles: at every multiple of λ (and λ/2 for square wells).
        let offsets: &[f64] = match c.topology {
            Topology::Sawtooth => &[0.0],
            Topology::Square => &[0.0, 0.5],
            _ => &[],
        };
        let lo = ((x - 6.0) / c.wavelength).floor() as i64;
        for k in lo..=lo + 4 {
            for &off in offsets {
                let s = (k as f64 + off) * c.wavelength;
                for m in 0..=1000 {
                    pts.push([s, c.thickness + c.amplitude * m as f64 / 1000.0]);
                }
            }
        }
        pts
    }

    #[test]
    fn shapes_match_the_model() {
        let t = Topology::Sinusoid;
        assert_eq!(t.shape(0.0), 0.0);
        assert!((t.shape(0.5) - 1.0).abs() < 1e-15);
        assert!((Topology::Sawtooth.shape(1.25) - 0.25).abs() < 1e-15);
        assert_eq!(Topology::Square.shape(0.25), 1.0);
        assert_eq!(Topology::Square.shape(0.75), 0.0);
        assert_eq!(Topology::Square.shape(-0.25), 0.0);
        assert_eq!(Topology::Planar.shape(0.3), 0.0);
    }

    #[test]
    fn mean_shape_is_the_average_over_a_wavelength() {
        for t in [
            Topology::Planar,
            Topology::Sinusoid,
            Topology::Sawtooth,
            Topology::Square,
        ] {
            let n = 100_000;
            let mean = (0..n)
                .map(|k| t.shape((k as f64 + 0.5) / n as f64))
                .sum::<f64>()
                / n as f64;
            assert!((mean - t.mean_shape()).abs() < 1e-6, "{t:?}: {mean}");
        }
    }

    #[test]
    fn nearest_point_matches_brute_force_on_both_sides_of_every_surface() {
        for topology in [
            Topology::Planar,
            Topology::Sinusoid,
            Topology::Sawtooth,
            Topology::Square,
        ] {
            let c = channel(topology);
            for (x, y) in [
                (0.3, 1.4),
                (2.49, 3.0),
                (2.51, 3.2),
                (4.9, 0.5),
                (5.2, 2.0),
                (-1.3, 4.5),
                (7.7, 1.9),
                (1.25, 3.6),
            ] {
                let got = c.nearest_on_lower(x, y);
                let brute = dense_surface(&c, x)
                    .iter()
                    .map(|q| ((q[0] - x).powi(2) + (q[1] - y).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min);
                // The dense set is spaced 6e-4 along x (2.5e-3 on flanks): the brute force is an upper bound
                // within that spacing of the truth.
                assert!(
                    got.distance <= brute + 1e-9 && got.distance > brute - 3e-3,
                    "{topology:?} at ({x}, {y}): {} vs brute force {brute}",
                    got.distance
                );
                let dq = ((got.point[0] - x).powi(2) + (got.point[1] - y).powi(2)).sqrt();
                assert!((dq - got.distance).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_upper_wall_mirrors_the_lower_one() {
        let c = channel(Topology::Sawtooth);
        let lower = c.nearest(1.7, 2.9);
        let upper = c.nearest(1.7, c.ly - 2.9);
        assert_eq!(lower.side, Side::Lower);
        assert_eq!(upper.side, Side::Upper);
        // Equal up to the rounding of ly − (ly − y).
        assert!((lower.distance - upper.distance).abs() < 1e-12);
        assert!((upper.point[1] - (c.ly - lower.point[1])).abs() < 1e-12);
    }

    #[test]
    fn clearance_is_positive_exactly_in_the_channel() {
        let c = channel(Topology::Square);
        assert!(c.in_channel(1.0, 3.6)); // above a ridge (top at 3.5)
        assert!(!c.in_channel(1.0, 3.4)); // inside the ridge
        assert!(c.in_channel(3.0, 1.1)); // in a well (bottom at 1)
        assert!(!c.in_channel(3.0, 20.0 - 0.9)); // inside the upper wall's well floor
        assert!((c.vertical_clearance(3.0, 10.0) - 9.0).abs() < 1e-12);
        assert_eq!(c.narrowest_gap(), 13.0);
        assert_eq!(c.mean_gap(), 15.5);
    }
}
