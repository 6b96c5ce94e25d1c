//! Trajectories: timed relative poses, and their CSV form (DESIGN §9).
//!
//! CSV header `t_s,x,y,z,qw,qx,qy,qz`, one row per frame: time in seconds of the trajectory's
//! timebase (strictly increasing), t in metres and the Hamilton quaternion (w, x, y, z) of R,
//! both as in DESIGN §4. Extra columns are allowed and ignored (the import format adds some).

use std::path::{Path, PathBuf};

use crate::pose::Pose;

/// Columns a trajectory CSV must have.
pub const TRAJECTORY_COLUMNS: [&str; 8] = ["t_s", "x", "y", "z", "qw", "qx", "qy", "qz"];

/// Largest accepted deviation of ‖q‖ from 1 (rows within it are renormalised).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Nearest accepted target range, m (the renderer clips closer geometry).
pub const MIN_RANGE_M: f64 = 0.2;

/// One pose at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySample {
    /// Time, s, trajectory timebase.
    pub t_s: f64,
    /// Relative pose.
    pub pose: Pose,
}

impl TrajectorySample {
    /// Exposure time in nanoseconds (the frame's `t_ns`).
    pub fn t_ns(&self) -> u64 {
        seconds_to_ns(self.t_s)
    }
}

/// The largest time a trajectory row may have, s: what u64 nanoseconds hold.
pub const MAX_T_S: f64 = u64::MAX as f64 / 1e9;

/// Seconds (≥ 0, ≤ [`MAX_T_S`]: rows are checked when read) to whole nanoseconds, rounded.
pub fn seconds_to_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

/// A sequence of poses with strictly increasing times.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Samples in time order.
    pub samples: Vec<TrajectorySample>,
}

/// Why a trajectory CSV was refused. Every variant names the file; row errors name the line
/// (1 is the header) and the offending value.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// The file could not be read or written.
    #[error("trajectory {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The CSV itself is malformed (ragged rows, bad UTF-8).
    #[error("trajectory {path}: line {line}: {message}")]
    Csv {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Cause.
        message: String,
    },
    /// A required column is absent from the header.
    #[error("trajectory {path}: missing column `{column}` (header has: {found})")]
    MissingColumn {
        /// File.
        path: PathBuf,
        /// Column.
        column: &'static str,
        /// The header as found.
        found: String,
    },
    /// A cell is not a number.
    #[error("trajectory {path}: line {line}: column `{column}` = {value:?} is not a number")]
    Parse {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Column.
        column: &'static str,
        /// Cell text.
        value: String,
    },
    /// A cell is NaN or infinite.
    #[error("trajectory {path}: line {line}: column `{column}` = {value} is not finite")]
    NotFinite {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Column.
        column: &'static str,
        /// Value.
        value: f64,
    },
    /// The quaternion is not of unit length.
    #[error(
        "trajectory {path}: line {line}: quaternion ({qw}, {qx}, {qy}, {qz}) has norm {norm:.6}, not 1 (tolerance {QUATERNION_NORM_TOLERANCE})"
    )]
    NotUnit {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Components.
        qw: f64,
        /// Components.
        qx: f64,
        /// Components.
        qy: f64,
        /// Components.
        qz: f64,
        /// Its norm.
        norm: f64,
    },
    /// Time does not increase.
    #[error(
        "trajectory {path}: line {line}: t_s = {t_s} is not after the previous row's {previous}"
    )]
    TimeNotIncreasing {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// This row's time.
        t_s: f64,
        /// Previous row's time.
        previous: f64,
    },
    /// Time does not fit the frames' u64 nanoseconds (about 584 years).
    #[error(
        "trajectory {path}: line {line}: t_s = {t_s:?} does not fit a frame time (u64 nanoseconds: at most {MAX_T_S:.0} s)"
    )]
    TimeTooLarge {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Value.
        t_s: f64,
    },
    /// Time is negative.
    #[error("trajectory {path}: line {line}: t_s = {t_s} is negative")]
    NegativeTime {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Value.
        t_s: f64,
    },
    /// The target is behind or too close to the camera.
    #[error(
        "trajectory {path}: line {line}: z = {z} m puts the target closer than {MIN_RANGE_M} m or behind the camera"
    )]
    BehindCamera {
        /// File.
        path: PathBuf,
        /// Line.
        line: u64,
        /// Value.
        z: f64,
    },
    /// No rows.
    #[error("trajectory {0}: no rows after the header")]
    Empty(PathBuf),
}

/// Column indices of the trajectory fields in a CSV header.
#[derive(Debug, Clone, Copy)]
pub struct TrajectoryColumns([usize; 8]);

impl TrajectoryColumns {
    /// Finds the required columns in `header`.
    pub fn find(path: &Path, header: &csv::StringRecord) -> Result<Self, TrajectoryError> {
        let mut idx = [0usize; 8];
        for (slot, name) in idx.iter_mut().zip(TRAJECTORY_COLUMNS) {
            *slot = header
                .iter()
                .position(|h| h.trim() == name)
                .ok_or_else(|| TrajectoryError::MissingColumn {
                    path: path.to_owned(),
                    column: name,
                    found: header.iter().collect::<Vec<_>>().join(","),
                })?;
        }
        Ok(Self(idx))
    }

    /// Parses and checks one row (not the time order, which needs the previous row).
    pub fn parse(
        &self,
        path: &Path,
        line: u64,
        row: &csv::StringRecord,
    ) -> Result<TrajectorySample, TrajectoryError> {
        let mut v = [0.0f64; 8];
        for (k, (&col, name)) in self.0.iter().zip(TRAJECTORY_COLUMNS).enumerate() {
            let text = row.get(col).unwrap_or("").trim();
            let x: f64 = text.parse().map_err(|_| TrajectoryError::Parse {
                path: path.to_owned(),
                line,
                column: name,
                value: text.to_owned(),
            })?;
            if !x.is_finite() {
                return Err(TrajectoryError::NotFinite {
                    path: path.to_owned(),
                    line,
                    column: name,
                    value: x,
                });
            }
            v[k] = x;
        }
        let [t_s, x, y, z, qw, qx, qy, qz] = v;
        if t_s < 0.0 {
            return Err(TrajectoryError::NegativeTime {
                path: path.to_owned(),
                line,
                t_s,
            });
        }
        // u64::MAX as f64 is 2^64, one past the largest u64: the cast would saturate
        if t_s * 1e9 >= u64::MAX as f64 {
            return Err(TrajectoryError::TimeTooLarge {
                path: path.to_owned(),
                line,
                t_s,
            });
        }
        let norm = (qw * qw + qx * qx + qy * qy + qz * qz).sqrt();
        if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(TrajectoryError::NotUnit {
                path: path.to_owned(),
                line,
                qw,
                qx,
                qy,
                qz,
                norm,
            });
        }
        if z < MIN_RANGE_M {
            return Err(TrajectoryError::BehindCamera {
                path: path.to_owned(),
                line,
                z,
            });
        }
        Ok(TrajectorySample {
            t_s,
            pose: Pose::from_wxyz([qw, qx, qy, qz], [x, y, z]),
        })
    }
}

/// Checks that `t_s` follows `previous`.
pub fn check_time_order(
    path: &Path,
    line: u64,
    t_s: f64,
    previous: Option<f64>,
) -> Result<(), TrajectoryError> {
    // compared as the frames will carry them: two rows within half a nanosecond would make two
    // frames at the same time
    match previous {
        Some(p) if seconds_to_ns(t_s) <= seconds_to_ns(p) => {
            Err(TrajectoryError::TimeNotIncreasing {
                path: path.to_owned(),
                line,
                t_s,
                previous: p,
            })
        }
        _ => Ok(()),
    }
}

/// Opens a CSV reader on `path` with its header.
pub fn csv_reader(
    path: &Path,
) -> Result<(csv::Reader<std::fs::File>, csv::StringRecord), TrajectoryError> {
    let file = std::fs::File::open(path).map_err(|source| TrajectoryError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file);
    let header = reader.headers().map_err(|e| csv_error(path, &e))?.clone();
    Ok((reader, header))
}

/// Maps a csv crate error to [`TrajectoryError::Csv`] with its line.
pub fn csv_error(path: &Path, e: &csv::Error) -> TrajectoryError {
    if let csv::ErrorKind::Io(io) = e.kind() {
        return TrajectoryError::Io {
            path: path.to_owned(),
            source: std::io::Error::new(io.kind(), io.to_string()),
        };
    }
    TrajectoryError::Csv {
        path: path.to_owned(),
        line: e.position().map(|p| p.line()).unwrap_or(0),
        message: e.to_string(),
    }
}

impl Trajectory {
    /// Reads and validates a trajectory CSV.
    pub fn read_csv(path: &Path) -> Result<Self, TrajectoryError> {
        let (mut reader, header) = csv_reader(path)?;
        let cols = TrajectoryColumns::find(path, &header)?;
        let mut samples = Vec::new();
        let mut previous = None;
        for row in reader.records() {
            let row = row.map_err(|e| csv_error(path, &e))?;
            let line = row.position().map(|p| p.line()).unwrap_or(0);
            let s = cols.parse(path, line, &row)?;
            check_time_order(path, line, s.t_s, previous)?;
            previous = Some(s.t_s);
            samples.push(s);
        }
        if samples.is_empty() {
            return Err(TrajectoryError::Empty(path.to_owned()));
        }
        Ok(Self { samples })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::{envelope_attitude, rotation_angle_between};
    use nalgebra::Vector3;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// Writes `traj` as a trajectory CSV (full precision, so reading it back gives the same
    /// poses).
    fn write_csv(traj: &Trajectory, path: &Path) {
        let mut w = csv::Writer::from_path(path).unwrap();
        w.write_record(TRAJECTORY_COLUMNS).unwrap();
        for s in &traj.samples {
            let t = s.pose.translation;
            let [qw, qx, qy, qz] = s.pose.wxyz();
            w.write_record([s.t_s, t.x, t.y, t.z, qw, qx, qy, qz].map(|v| v.to_string()))
                .unwrap();
        }
        w.flush().unwrap();
    }

    #[test]
    fn csv_round_trip_keeps_every_pose() {
        let dir = tempfile::tempdir().unwrap();
        let traj = Trajectory {
            samples: (0..20)
                .map(|i| TrajectorySample {
                    t_s: i as f64 * 0.1,
                    pose: Pose::new(
                        envelope_attitude(i as f64 * 0.3, 0.1, -0.05),
                        Vector3::new(0.01 * i as f64, -0.02, 2.0 - 0.01 * i as f64),
                    ),
                })
                .collect(),
        };
        let path = dir.path().join("t.csv");
        write_csv(&traj, &path);
        let back = Trajectory::read_csv(&path).unwrap();
        assert_eq!(back.len(), 20);
        for (a, b) in traj.samples.iter().zip(&back.samples) {
            assert_eq!(a.t_s, b.t_s);
            assert_eq!(a.pose.translation, b.pose.translation);
            assert!(rotation_angle_between(&a.pose.rotation, &b.pose.rotation) < 1e-12);
        }
    }

    #[test]
    fn bad_rows_are_named_by_file_line_and_value() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let head = "t_s,x,y,z,qw,qx,qy,qz\n";
        let ok = "0.0,0,0,2,1,0,0,0\n";
        let cases = [
            (
                "missing.csv",
                "t_s,x,y,z,qw,qx,qy\n0,0,0,2,1,0,0\n".to_string(),
                "missing column `qz`",
            ),
            (
                "nan.csv",
                format!("{head}{ok}0.1,NaN,0,2,1,0,0,0\n"),
                "line 3: column `x` = NaN is not finite",
            ),
            (
                "text.csv",
                format!("{head}{ok}0.1,abc,0,2,1,0,0,0\n"),
                "line 3: column `x` = \"abc\" is not a number",
            ),
            (
                "unit.csv",
                format!("{head}{ok}0.1,0,0,2,0.9,0,0,0\n"),
                "line 3: quaternion (0.9, 0, 0, 0) has norm 0.900000",
            ),
            (
                "back.csv",
                format!("{head}{ok}0.2,0,0,2,1,0,0,0\n0.1,0,0,2,1,0,0,0\n"),
                "line 4: t_s = 0.1 is not after the previous row's 0.2",
            ),
            (
                "same.csv",
                format!("{head}{ok}{ok}"),
                "line 3: t_s = 0 is not after",
            ),
            (
                "huge.csv",
                format!("{head}{ok}1e308,0,0,2,1,0,0,0\n"),
                "line 3: t_s = 1e308 does not fit a frame time",
            ),
            (
                "late.csv",
                format!("{head}{ok}20000000000,0,0,2,1,0,0,0\n"),
                "line 3: t_s = 20000000000.0 does not fit a frame time",
            ),
            (
                "tie.csv",
                format!("{head}{ok}0.0000000001,0,0,2,1,0,0,0\n"),
                "line 3: t_s = 0.0000000001 is not after",
            ),
            (
                "behind.csv",
                format!("{head}0,0,0,-1,1,0,0,0\n"),
                "line 2: z = -1 m",
            ),
            ("empty.csv", head.to_string(), "no rows after the header"),
            ("ragged.csv", format!("{head}0,0,0\n"), "line 2"),
        ];
        for (name, text, expect) in cases {
            let p = write(d, name, &text);
            let e = Trajectory::read_csv(&p).unwrap_err().to_string();
            assert!(
                e.contains(name),
                "{name}: error does not name the file: {e}"
            );
            assert!(e.contains(expect), "{name}: expected `{expect}` in `{e}`");
        }
        let e = Trajectory::read_csv(&d.join("absent.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("absent.csv"), "{e}");
    }

    #[test]
    fn near_unit_quaternions_are_renormalised_and_extra_columns_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "ok.csv",
            "note,t_s,x,y,z,qw,qx,qy,qz\na,0,0,0,2,1.0004,0,0,0\n",
        );
        let t = Trajectory::read_csv(&p).unwrap();
        assert!((t.samples[0].pose.wxyz()[0] - 1.0).abs() < 1e-12);
    }
}
