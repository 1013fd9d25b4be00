use crate::{AXES, GeometryError};

/// An orthorhombic box, periodic along all three axes, with one corner at the origin.
///
/// Walls (a later stage) bound the channel along y with frozen particles inside this periodic box, so the box
/// itself never needs a non-periodic axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimBox {
    lengths: [f64; 3],
    half: [f64; 3],
}

impl SimBox {
    pub fn new(lengths: [f64; 3]) -> Result<Self, GeometryError> {
        for (axis, &value) in AXES.iter().zip(&lengths) {
            if !(value.is_finite() && value > 0.0) {
                return Err(GeometryError::BadLength { axis: *axis, value });
            }
        }
        Ok(Self {
            lengths,
            half: lengths.map(|l| 0.5 * l),
        })
    }

    pub fn lengths(&self) -> [f64; 3] {
        self.lengths
    }

    pub fn volume(&self) -> f64 {
        self.lengths.iter().product()
    }

    /// The minimum image of a separation `d` along `axis`, valid for |d| < 1.5 L, which holds for any two
    /// wrapped positions. Written without rounding or branches so the pair loop stays vectorisable.
    #[inline(always)]
    pub fn minimum_image(&self, d: f64, axis: usize) -> f64 {
        let l = self.lengths[axis];
        let h = self.half[axis];
        d - l * (((d > h) as i32 - (d < -h) as i32) as f64)
    }

    /// Maps a coordinate into [0, L). A particle moves much less than a box length per step, so one
    /// correction suffices; the second test guards the rounding case x = -tiny, where x + L == L.
    #[inline(always)]
    pub fn wrap(&self, x: f64, axis: usize) -> f64 {
        let l = self.lengths[axis];
        let mut y = x;
        if y >= l {
            y -= l;
        } else if y < 0.0 {
            y += l;
            if y >= l {
                y = 0.0;
            }
        }
        y
    }

    /// Wraps a coordinate that may lie any number of box lengths outside (used on input, not per step).
    pub fn wrap_far(&self, x: f64, axis: usize) -> f64 {
        let l = self.lengths[axis];
        self.wrap(x - l * (x / l).floor(), axis)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_maps_into_half_box() {
        let b = SimBox::new([10.0, 20.0, 5.0]).unwrap();
        assert_eq!(b.minimum_image(6.0, 0), -4.0);
        assert_eq!(b.minimum_image(-6.0, 0), 4.0);
        assert_eq!(b.minimum_image(4.0, 0), 4.0);
        assert_eq!(b.minimum_image(-2.6, 2), 2.4);
        assert_eq!(b.minimum_image(0.0, 1), 0.0);
    }

    #[test]
    fn wrap_stays_in_half_open_interval() {
        let b = SimBox::new([10.0, 10.0, 10.0]).unwrap();
        assert_eq!(b.wrap(10.0, 0), 0.0);
        assert_eq!(b.wrap(-1.0, 0), 9.0);
        let w = b.wrap(-1e-300, 0);
        assert!((0.0..10.0).contains(&w));
        assert_eq!(b.wrap_far(-35.0, 1), 5.0);
    }

    #[test]
    fn rejects_bad_lengths() {
        assert!(matches!(
            SimBox::new([1.0, 0.0, 1.0]),
            Err(GeometryError::BadLength { axis: 'y', .. })
        ));
        assert!(SimBox::new([f64::NAN, 1.0, 1.0]).is_err());
    }
}
