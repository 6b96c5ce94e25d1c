"""Pose conventions (DESIGN section 4) and the scores of DESIGN section 10, in numpy.

pose12 = [r11 r21 r31 r12 r22 r32 r13 r23 r33 tX tY tZ]: R column by column, then t (m).
"""

import numpy as np


def split12(p):
    """[..., 12] -> R [..., 3, 3], t [..., 3]."""
    p = np.asarray(p, dtype=np.float64)
    r = p[..., :9].reshape(p.shape[:-1] + (3, 3))  # rows of this are R's columns
    return np.swapaxes(r, -1, -2), p[..., 9:12]


def join12(r, t):
    """R [..., 3, 3], t [..., 3] -> [..., 12]."""
    cols = np.swapaxes(np.asarray(r), -1, -2).reshape(np.shape(r)[:-2] + (9,))
    return np.concatenate([cols, np.asarray(t)], axis=-1)


def project_so3(r):
    """Nearest rotation (Frobenius) to each 3x3 matrix, via SVD with det +1."""
    u, _, vt = np.linalg.svd(r)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt


def orth_residual(r):
    """||R^T R - I||_F."""
    eye = np.eye(3)
    return np.linalg.norm(np.swapaxes(r, -1, -2) @ r - eye, axis=(-2, -1))


def rotation_error_rad(r_est, r_true):
    """Geodesic angle between rotations."""
    m = np.swapaxes(r_est, -1, -2) @ r_true
    c = (np.trace(m, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def scores(est12, true12):
    """Per-frame e_q (rad, after SO(3) projection), e_t (normalised), raw orthogonality residual."""
    r_raw, t_est = split12(est12)
    r_true, t_true = split12(true12)
    r_est = project_so3(r_raw)
    e_q = rotation_error_rad(r_est, r_true)
    e_t = np.linalg.norm(t_est - t_true, axis=-1) / np.linalg.norm(t_true, axis=-1)
    return e_q, e_t, orth_residual(r_raw), t_est - t_true


def summary(est12, true12, orth_threshold=0.05):
    """The table of the models README: RMSE, drift per axis (root-sum-square), orientation error,
    SPEED score, and how often the raw 3x3 block fails a tight SO(3) check."""
    e_q, e_t, orth, dt = scores(est12, true12)
    return {
        "frames": int(len(e_q)),
        "rmse_m": float(np.sqrt(np.mean(np.sum(dt**2, axis=-1)))),
        "drift_rss_m": [float(v) for v in np.sqrt(np.sum(dt**2, axis=0))],
        "rmse_axis_m": [float(v) for v in np.sqrt(np.mean(dt**2, axis=0))],
        "e_q_mean_deg": float(np.degrees(np.mean(e_q))),
        "e_q_p95_deg": float(np.degrees(np.percentile(e_q, 95))),
        "e_t_mean": float(np.mean(e_t)),
        "speed_score": float(np.mean(e_q + e_t)),
        "so3_fail_fraction": float(np.mean(orth > orth_threshold)),
        "orth_residual_p99": float(np.percentile(orth, 99)),
        "orth_residual_p999": float(np.percentile(orth, 99.9)),
        "det_deviation_p99": float(np.percentile(np.abs(np.linalg.det(split12(est12)[0]) - 1.0), 99)),
        "det_deviation_p999": float(np.percentile(np.abs(np.linalg.det(split12(est12)[0]) - 1.0), 99.9)),
    }
