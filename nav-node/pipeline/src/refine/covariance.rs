//! The covariances of the refinement (DESIGN §6): the network's estimate as the prior, from its
//! measured error per camera axis, and the published covariance of a refined pose, from the
//! normal equations at the solution.

use nalgebra::{Matrix6, Vector6};

use crate::config::RefineConfig;

/// The covariance of the network's estimate, the refinement's prior: diagonal, from its
/// measured error per camera axis (`prior_sigma_rot_deg`, `prior_sigma_t_m`).
pub fn network_covariance(c: &RefineConfig) -> [[f64; 6]; 6] {
    let sigma = c
        .prior_sigma_rot_deg
        .map(f64::to_radians)
        .into_iter()
        .chain(c.prior_sigma_t_m);
    let mut cov = [[0.0; 6]; 6];
    for (i, s) in sigma.enumerate() {
        cov[i][i] = s * s;
    }
    cov
}

/// The prior's information in the fit, per parameter: the network's covariance with the
/// rotation `prior_rot_scale` times wider than measured (the published unrefined covariance is
/// not widened).
pub(super) fn prior_information(c: &RefineConfig) -> Vector6<f64> {
    let cov = network_covariance(c);
    let widen = |i: usize| {
        if i < 3 {
            c.prior_rot_scale.powi(2)
        } else {
            1.0
        }
    };
    Vector6::from_fn(|i, _| 1.0 / (cov[i][i] * widen(i)))
}

/// The covariance published with a refined pose: the inverse of the normal equations' `h` at the
/// solution, times `covariance_scale`, with `covariance_floor_rot_deg` /
/// `covariance_floor_t_m` added in quadrature on the diagonal; `None` when `h` is singular or the
/// result is not finite and positive definite (a guidance filter inverts it: such a fit is not
/// published as refined, [`super::RefineOutcome::Degenerate`]).
pub(super) fn refined_covariance(c: &RefineConfig, h: &Matrix6<f64>) -> Option<[[f64; 6]; 6]> {
    let cov = h.try_inverse()?;
    let mut cov: Matrix6<f64> = cov * c.covariance_scale;
    let (fr, ft) = (
        c.covariance_floor_rot_deg.to_radians(),
        c.covariance_floor_t_m,
    );
    for i in 0..6 {
        cov[(i, i)] += if i < 3 { fr * fr } else { ft * ft };
    }
    let mut out = [[0.0; 6]; 6];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            // symmetric by construction; average away rounding
            *v = 0.5 * (cov[(i, j)] + cov[(j, i)]);
        }
    }
    let finite = out.iter().flatten().all(|v| v.is_finite());
    (finite && Matrix6::from_fn(|i, j| out[i][j]).cholesky().is_some()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refined_covariance_is_the_scaled_inverse_with_its_floor_and_symmetric() {
        let c = RefineConfig {
            covariance_scale: 2.0,
            covariance_floor_rot_deg: 0.1,
            covariance_floor_t_m: 0.001,
            ..RefineConfig::default()
        };
        let a = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1);
        let h = a * a.transpose() + Matrix6::from_diagonal_element(4.0);
        let cov = refined_covariance(&c, &h).expect("positive definite");
        let inv = h.try_inverse().unwrap() * 2.0;
        for i in 0..6 {
            for j in 0..6 {
                assert_eq!(cov[i][j].to_bits(), cov[j][i].to_bits());
                let floor = match (i == j, i < 3) {
                    (false, _) => 0.0,
                    (true, true) => 0.1f64.to_radians().powi(2),
                    (true, false) => 1e-6,
                };
                assert!((cov[i][j] - inv[(i, j)] - floor).abs() < 1e-12, "{i} {j}");
            }
        }
        assert!(refined_covariance(&c, &Matrix6::zeros()).is_none());
    }

    /// Normal equations that are not positive definite (an eigenvalue below zero) invert to a
    /// matrix that is not a covariance: it is refused, not published.
    #[test]
    fn an_indefinite_inverse_is_not_published() {
        let c = RefineConfig {
            covariance_floor_rot_deg: 0.0,
            covariance_floor_t_m: 0.0,
            ..RefineConfig::default()
        };
        let mut h = Matrix6::from_diagonal_element(1e4);
        assert!(refined_covariance(&c, &h).is_some());
        h[(2, 2)] = -1e4;
        assert!(
            h.try_inverse().is_some(),
            "invertible, but not positive definite"
        );
        assert!(refined_covariance(&c, &h).is_none());
        h[(2, 2)] = f64::NAN;
        assert!(refined_covariance(&c, &h).is_none());
    }

    #[test]
    fn the_prior_information_widens_the_rotation_only() {
        let c = RefineConfig {
            prior_rot_scale: 3.0,
            ..RefineConfig::default()
        };
        let (info, cov) = (prior_information(&c), network_covariance(&c));
        for i in 0..6 {
            let widen = if i < 3 { 9.0 } else { 1.0 };
            assert!((info[i] * cov[i][i] * widen - 1.0).abs() < 1e-12, "{i}");
        }
    }
}
