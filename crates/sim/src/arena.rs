//! The arena (docs/simulator.md#one-step): the square [−h, h]², periodic or walled, its minimum-image
//! deltas and the wrapping of positions.

use nalgebra::Vector2;

use crate::config::Boundary;

/// A 2-D vector in arena coordinates (m, m/s or N).
pub type Vec2 = Vector2<f64>;

/// The square arena [−h, h]², periodic or walled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arena {
    pub boundary: Boundary,
    /// Side L.
    pub length: f64,
    /// h = L/2.
    pub half: f64,
}

impl Arena {
    pub fn new(boundary: Boundary, length: f64) -> Self {
        Self {
            boundary,
            length,
            half: 0.5 * length,
        }
    }

    /// `to − from`, with one minimum-image wrap per component on a periodic arena (docs/simulator.md#one-step).
    #[inline]
    pub fn delta(&self, from: Vec2, to: Vec2) -> Vec2 {
        let mut d = to - from;
        if self.boundary == Boundary::Periodic {
            for c in d.iter_mut() {
                if *c > self.half {
                    *c -= self.length;
                } else if *c < -self.half {
                    *c += self.length;
                }
            }
        }
        d
    }

    /// Wraps an absolute position back into [−h, h]² on a periodic arena (one wrap per step is
    /// enough when v·dt is below L; farther positions — configurations with extreme speeds —
    /// take a remainder).
    #[inline]
    pub fn wrap(&self, p: &mut Vec2) {
        if self.boundary == Boundary::Periodic {
            for c in p.iter_mut() {
                if *c < -self.half {
                    *c += self.length;
                } else if *c > self.half {
                    *c -= self.length;
                }
                if !(-self.half..=self.half).contains(c) && c.is_finite() {
                    *c = (*c + self.half).rem_euclid(self.length) - self.half;
                }
            }
        }
    }
}
