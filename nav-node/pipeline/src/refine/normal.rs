//! The least-squares bookkeeping every measurement term shares: the robust weight of a
//! normalised residual, the 6×6 normal equations of the pose parameters δ = (ω, v) (DESIGN §5's
//! covariance order), a term's statistics, and the depth term's per-face sums.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// The robust weighting of normalised residuals.
#[derive(Debug, Clone, Copy)]
pub struct Robust {
    /// Huber threshold, σ.
    pub huber: f64,
    /// Outlier threshold, σ (no weight beyond it).
    pub outlier: f64,
}

impl Robust {
    /// Weight of a residual of `z` σ (0 for an outlier).
    pub(super) fn weight(&self, z: f64) -> f64 {
        let a = z.abs();
        if a > self.outlier {
            0.0
        } else if a > self.huber {
            self.huber / a
        } else {
            1.0
        }
    }
}

/// The normal equations H δ = −g and the robust cost.
#[derive(Debug, Clone, Copy)]
pub struct Normal {
    /// JᵀWJ, its upper triangle row by row (H is symmetric: [`Normal::h`] gives it whole).
    upper: [f64; 21],
    /// JᵀWr.
    pub g: Vector6<f64>,
}

impl Normal {
    /// Empty.
    pub fn zero() -> Self {
        Self {
            upper: [0.0; 21],
            g: Vector6::zeros(),
        }
    }

    /// Adds another term's normal equations.
    pub fn merge(&mut self, other: &Normal) {
        for (a, b) in self.upper.iter_mut().zip(&other.upper) {
            *a += b;
        }
        for (a, b) in self.g.iter_mut().zip(other.g.iter()) {
            *a += b;
        }
    }

    /// Adds residual `r` with Jacobian `j` and weight `w` (1/σ² times the robust weight).
    /// Each entry is (jᵢ·jₖ)·w, the operations of the whole outer product `j jᵀ w`, for the
    /// 21 entries on and above the diagonal only: the ones below are the same products (the
    /// same bits), so H is the same matrix for 63 operations a residual instead of 108.
    #[inline]
    pub fn add(&mut self, j: &Vector6<f64>, r: f64, w: f64) {
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                self.upper[k] += j[a] * j[b] * w;
                k += 1;
            }
        }
        self.g += j * (r * w);
    }

    /// Adds the pixels of one depth face of normal `n`, summed in `s` ([`FaceSums`]): the sum
    /// over them of [`Normal::add`] with j = (n × d, −n), its rotation rows left out
    /// (zero) with `translation_only`.
    pub fn add_face(&mut self, n: &Vector3<f64>, s: &FaceSums, translation_only: bool) {
        let mut h = Matrix6::zeros();
        let mut g = Vector6::zeros();
        // translation: Σ w n nᵀ, and −n Σ w r
        h.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(n * n.transpose() * s.w));
        g.fixed_rows_mut::<3>(3).copy_from(&(-n * s.wr));
        if !translation_only {
            // rotation: n × d = N d with N = [n]×, so Σ w (Nd)(Nd)ᵀ = N (Σ w d dᵀ) Nᵀ,
            // Σ w (Nd)(−n)ᵀ = −N (Σ w d) nᵀ and Σ w r N d = N Σ w r d
            let c = n.cross_matrix();
            let q = s.wdd;
            let m = Matrix3::new(q[0], q[1], q[2], q[1], q[3], q[4], q[2], q[4], q[5]);
            let wd = Vector3::from(s.wd);
            let wrd = Vector3::from(s.wrd);
            h.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&(c * m * c.transpose()));
            let cross = -(c * wd) * n.transpose();
            h.fixed_view_mut::<3, 3>(0, 3).copy_from(&cross);
            g.fixed_rows_mut::<3>(0).copy_from(&(c * wrd));
        }
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                self.upper[k] += h[(a, b)];
                k += 1;
            }
        }
        self.g += g;
    }

    /// JᵀWJ.
    pub fn h(&self) -> Matrix6<f64> {
        let mut h = Matrix6::zeros();
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                h[(a, b)] = self.upper[k];
                h[(b, a)] = self.upper[k];
                k += 1;
            }
        }
        h
    }
}

/// What a term measured at one pose.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TermStats {
    /// Measurements tried: depth pixels on the model with a depth value; image edge samples
    /// searched (visible model edge points).
    pub samples: u32,
    /// Residuals within the outlier threshold.
    pub inliers: u32,
    /// Sum of the inliers' squared normalised residuals.
    pub sum_sq: f64,
    /// The depth term's only: valid depth pixels around the model's render that it does not
    /// cover ([`super::depth::unexplained_depth`]), at the end of a refinement (0 before).
    pub unexplained: u32,
}

impl TermStats {
    /// RMS of the inliers' normalised residuals (0 with none).
    pub fn rms(&self) -> f64 {
        if self.inliers == 0 {
            0.0
        } else {
            (self.sum_sq / self.inliers as f64).sqrt()
        }
    }

    /// Whether the pose leaves more than `fraction` of the measured depth around it uncovered:
    /// [`Self::unexplained`] against those pixels and the ones on the model
    /// ([`Self::samples`]), the fit gate's `max_unexplained_fraction`.
    pub fn uncovered_more_than(&self, fraction: f64) -> bool {
        f64::from(self.unexplained) > fraction * f64::from(self.samples + self.unexplained)
    }

    pub(super) fn count(&mut self, z: f64, robust: &Robust) {
        if z.abs() <= robust.outlier {
            self.inliers += 1;
            self.sum_sq += z * z;
        }
    }
}

pub(super) fn jacobian(j_omega: Vector3<f64>, j_v: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(j_omega.x, j_omega.y, j_omega.z, j_v.x, j_v.y, j_v.z)
}

/// One face's share of the depth term, summed over its pixels. Every pixel on a face has the
/// face's normal n, so its Jacobian (n × d, −n), d = P − t with P the model's point on the
/// pixel's ray, is linear in d: the face's normal equations follow from the sums of w, w·r,
/// w·d, w·r·d and w·d·dᵀ ([`Normal::add_face`]). A pixel then costs 14 multiply-adds into
/// these instead of the 27 entries of its own outer product, and each face's sums go into H
/// once.
#[derive(Debug, Clone, Copy, Default)]
pub struct FaceSums {
    /// Σ w.
    pub(super) w: f64,
    /// Σ w r.
    wr: f64,
    /// Σ w d.
    wd: [f64; 3],
    /// Σ w r d.
    wrd: [f64; 3],
    /// Σ w d dᵀ, upper triangle row by row (xx, xy, xz, yy, yz, zz).
    wdd: [f64; 6],
}

impl FaceSums {
    #[inline]
    pub(super) fn add(&mut self, d: &Vector3<f64>, r: f64, w: f64) {
        self.w += w;
        self.wr += w * r;
        let (wd, wrd) = (d * w, d * (w * r));
        for i in 0..3 {
            self.wd[i] += wd[i];
            self.wrd[i] += wrd[i];
        }
        self.wdd[0] += wd.x * d.x;
        self.wdd[1] += wd.x * d.y;
        self.wdd[2] += wd.x * d.z;
        self.wdd[3] += wd.y * d.y;
        self.wdd[4] += wd.y * d.z;
        self.wdd[5] += wd.z * d.z;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A face's pixels summed in [`FaceSums`] give the normal equations of each pixel's own
    /// outer product (to rounding), with and without the rotation rows.
    #[test]
    fn a_face_s_sums_give_the_normal_equations_of_its_pixels() {
        let n = Vector3::new(0.3, -0.5, -0.8).normalize();
        for translation_only in [false, true] {
            let (mut each, mut summed) = (Normal::zero(), Normal::zero());
            let mut sums = FaceSums::default();
            let mut state = 12345u64;
            let mut next = || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            for _ in 0..200 {
                let d = Vector3::new(next() * 0.3, next() * 0.3, next() * 0.1);
                let (r, w) = (next() * 0.02, 1000.0 * (1.0 + next()));
                let j_omega = if translation_only {
                    Vector3::zeros()
                } else {
                    n.cross(&d)
                };
                each.add(&jacobian(j_omega, -n), r, w);
                sums.add(&d, r, w);
            }
            summed.add_face(&n, &sums, translation_only);
            let (a, b) = (each.h(), summed.h());
            let scale = a.norm();
            assert!((a - b).norm() < 1e-12 * scale, "H {a} vs {b}");
            assert!((each.g - summed.g).norm() < 1e-12 * each.g.norm().max(1e-300));
            if translation_only {
                assert_eq!(b.fixed_view::<3, 3>(0, 0).norm(), 0.0);
            }
        }
    }
}
