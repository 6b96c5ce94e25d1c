//! The per-profile view of a robustness campaign: the runs of each variation profile pooled
//! frame by frame (every run's `poses.csv`), so the p95 and the maximum are over all of the
//! profile's frames, not means of per-run figures. Hazards first ([`crate::score::is_hazardous`]):
//! they are what a guidance filter cannot recover from.

use std::path::Path;

use super::HilOutcome;
use crate::score::{
    FrameRecord, HAZARD_E_Q_DEG, HAZARD_E_T, HAZARD_NEES, Metrics, NeesCovariance, SpeedPlus,
    nees_diagonal, read_poses_csv, score,
};

/// The profile name of the runs rendered without one (a campaign mixing both).
pub const NO_PROFILE: &str = "(none)";

/// One profile's runs and their frames.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileGroup {
    /// Profile name ([`NO_PROFILE`] for the runs without one).
    pub profile: String,
    /// Its runs, in the campaign's order.
    pub runs: Vec<String>,
    /// The frames of those of its runs whose `poses.csv` reads, pooled.
    pub records: Vec<FrameRecord>,
    /// Runs left out of `records`, each with why (`poses.csv` missing or unreadable).
    pub missing: Vec<(String, String)>,
}

impl ProfileGroup {
    /// Runs whose frames are in [`Self::records`].
    pub fn read_runs(&self) -> usize {
        self.runs.len() - self.missing.len()
    }
}

/// The outcomes grouped by profile, in order of first appearance, each run's `poses.csv` read
/// (`OUT/poses.csv`, where its outcome says its folder is).
pub fn profile_groups(outcomes: &[HilOutcome]) -> Vec<ProfileGroup> {
    let mut groups: Vec<ProfileGroup> = Vec::new();
    for o in outcomes {
        let profile = o.variation.as_deref().unwrap_or(NO_PROFILE);
        let k = match groups.iter().position(|g| g.profile == profile) {
            Some(k) => k,
            None => {
                groups.push(ProfileGroup {
                    profile: profile.to_owned(),
                    runs: Vec::new(),
                    records: Vec::new(),
                    missing: Vec::new(),
                });
                groups.len() - 1
            }
        };
        let g = &mut groups[k];
        g.runs.push(o.name.clone());
        let poses = o.out.join("poses.csv");
        match read_poses(&poses) {
            Ok(r) => g.records.extend(r),
            Err(why) => g.missing.push((o.name.clone(), why)),
        }
    }
    groups
}

/// A run's frames, or why not.
fn read_poses(path: &Path) -> Result<Vec<FrameRecord>, String> {
    if !path.is_file() {
        return Err(format!("no {}", path.display()));
    }
    read_poses_csv(path).map_err(|e| e.to_string())
}

/// One profile's row: its frames scored as one run (SPEED+ and range bins play no part).
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileRow {
    /// Profile name.
    pub profile: String,
    /// Runs of the profile.
    pub runs: usize,
    /// The pooled frames' scores (NEES from the diagonal, as `poses.csv` has it); `None` when
    /// no run's `poses.csv` reads.
    pub metrics: Option<Metrics>,
    /// Valid frames without a usable covariance diagonal (no NEES; hazardous only by errors).
    pub no_covariance: u64,
    /// Runs left out, each with why.
    pub missing: Vec<(String, String)>,
}

impl ProfileRow {
    /// The row of `g`.
    pub fn of(g: &ProfileGroup) -> Self {
        let metrics = (g.read_runs() > 0).then(|| {
            let mut m = score(&g.records, SpeedPlus::default(), 0.0);
            m.nees_covariance = NeesCovariance::Diagonal;
            m
        });
        Self {
            profile: g.profile.clone(),
            runs: g.runs.len(),
            metrics,
            no_covariance: g
                .records
                .iter()
                .filter(|r| r.valid && nees_diagonal(r).is_none())
                .count() as u64,
            missing: g.missing.clone(),
        }
    }

    /// The cells after `profile` and `runs`, as the tables show them (`-` where undefined):
    /// frames, hazardous, e_q mean, p95, max (deg), e_t mean, valid %, refined %, NEES mean.
    pub fn cells(&self) -> [String; 9] {
        let Some(m) = &self.metrics else {
            return std::array::from_fn(|_| "-".to_owned());
        };
        let valid = (m.frames > 0).then_some(m.valid_fraction);
        [
            m.frames.to_string(),
            m.hazardous_frames.to_string(),
            num(m.e_q_mean_deg, 3),
            num(m.e_q_p95_deg, 3),
            num(m.e_q_max_deg, 3),
            num(m.e_t_mean, 5),
            opt(valid.map(|f| 100.0 * f), 1),
            opt(m.refined_fraction.map(|f| 100.0 * f), 1),
            opt(m.nees_mean, 2),
        ]
    }

    /// What the row leaves out or cannot say, empty when nothing.
    pub fn note(&self) -> String {
        let mut n = Vec::new();
        if !self.missing.is_empty() {
            let names: Vec<&str> = self.missing.iter().map(|(r, _)| r.as_str()).collect();
            n.push(format!(
                "poses.csv missing or unreadable for {} of {} runs, left out: {}",
                self.missing.len(),
                self.runs,
                names.join(", ")
            ));
        }
        if self.no_covariance > 0 {
            n.push(format!(
                "{} valid frames without a usable covariance (no NEES)",
                self.no_covariance
            ));
        }
        n.join("; ")
    }
}

/// The definition the tables print above their rows.
pub fn hazard_definition() -> String {
    format!(
        "hazardous: published VALID while e_q > {HAZARD_E_Q_DEG} deg, e_t > {HAZARD_E_T} or the \
         pose's NEES (covariance diagonal, 6 dof) > {HAZARD_NEES}"
    )
}

/// Column heads of the per-profile table, after which the note.
pub const PROFILE_COLUMNS: [&str; 11] = [
    "profile",
    "runs",
    "frames",
    "hazardous",
    "e_q mean",
    "e_q p95",
    "e_q max",
    "e_t mean",
    "valid%",
    "refined%",
    "NEES(diag)",
];

/// The per-profile table: a row per profile of `outcomes` (their frames pooled from each run's
/// `poses.csv`), hazards first; e_q in degrees, refined % of the valid frames, NEES the mean
/// of the diagonal NEES (6 when calibrated); `-` where undefined.
pub fn profile_table(outcomes: &[HilOutcome]) -> String {
    let rows: Vec<ProfileRow> = profile_groups(outcomes)
        .iter()
        .map(ProfileRow::of)
        .collect();
    profile_table_of(&rows)
}

/// [`profile_table`] of rows already made.
pub fn profile_table_of(rows: &[ProfileRow]) -> String {
    let width = rows
        .iter()
        .map(|r| r.profile.len())
        .chain([16])
        .max()
        .unwrap_or(16);
    let line = |cells: &[&str]| {
        let mut s = format!("{:<width$} {:>4}", cells[0], cells[1]);
        for (c, w) in cells[2..].iter().zip([6, 9, 9, 9, 9, 9, 7, 8, 10]) {
            s += &format!(" {c:>w$}");
        }
        s
    };
    let mut s = format!(
        "per profile, frames pooled over its runs ({}):\n",
        hazard_definition()
    );
    s += &line(&PROFILE_COLUMNS);
    s += "  note\n";
    for r in rows {
        let cells = r.cells();
        let runs = r.runs.to_string();
        let mut all: Vec<&str> = vec![r.profile.as_str(), runs.as_str()];
        all.extend(cells.iter().map(String::as_str));
        s += &line(&all);
        let note = r.note();
        if !note.is_empty() {
            s += "  ";
            s += &note;
        }
        s += "\n";
    }
    s
}

/// `v` with `prec` decimals, `-` when undefined.
fn num(v: f64, prec: usize) -> String {
    opt(v.is_finite().then_some(v), prec)
}

/// `v` with `prec` decimals, `-` when undefined.
fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |v| format!("{v:.prec$}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::score::{is_hazardous, write_poses_csv};

    use crate::score::test_frame as frame;

    fn outcome(name: &str, variation: Option<&str>, out: &Path) -> HilOutcome {
        crate::hil::test_outcome(name, variation, out)
    }

    #[test]
    fn the_profile_table_pools_frames_per_profile_counts_hazards_and_dashes_the_undefined() {
        let dir = tempfile::tempdir().unwrap();
        let write = |run: &str, recs: &[FrameRecord]| {
            let d = dir.path().join(run);
            std::fs::create_dir_all(&d).unwrap();
            write_poses_csv(&d.join("poses.csv"), recs).unwrap();
            d
        };
        // σ 1° and 10 cm: only the errors can make these hazardous
        let (vr, vt) = (1f64.to_radians().powi(2), 0.01);
        // nominal: two runs of which the second holds the profile's worst frame (so the p95
        // and the max are over the pooled frames, not per run)
        let a: Vec<FrameRecord> = (0..10).map(|k| frame(k, 1.0, 0.0, vr, vt)).collect();
        let mut b: Vec<FrameRecord> = (0..10).map(|k| frame(k, 2.0, 0.0, vr, vt)).collect();
        b[9] = frame(9, 7.0, 0.0, 1.0, vt); // hazardous by e_q, NEES small
        b[8].valid = false; // an invalid frame is never hazardous, and not scored
        b[8].est_t[2] = 9.0;
        // harsh-light: one hazard by e_t (0.12 m at 2 m), one by NEES (0.3° off with σ 1 mrad),
        // one with an infinite variance (no NEES, 0.5° off: not hazardous), one fine
        let mut h: Vec<FrameRecord> = (0..4).map(|k| frame(k, 0.5, 0.0, vr, vt)).collect();
        h[0] = frame(0, 0.0, 0.12, vr, vt);
        h[1] = frame(1, 0.3, 0.0, 1e-6, vt); // (0.3° / 1 mrad)² = 27.4 > 22.5
        h[2].covariance[5][5] = f64::INFINITY;
        assert_eq!(
            h.iter().map(is_hazardous).collect::<Vec<_>>(),
            [true, true, false, false]
        );
        let outcomes = vec![
            outcome("approach-201-nominal", Some("nominal"), &write("a", &a)),
            outcome(
                "approach-201-harsh-light",
                Some("harsh-light"),
                &write("h", &h),
            ),
            outcome("tumble-201-nominal", Some("nominal"), &write("b", &b)),
            // a run whose poses.csv is gone: said, and left out
            outcome(
                "tumble-201-harsh-light",
                Some("harsh-light"),
                &dir.path().join("gone"),
            ),
            // a profile with no readable run: every figure undefined
            outcome(
                "retreat-201-optics",
                Some("optics"),
                &dir.path().join("none"),
            ),
        ];
        let groups = profile_groups(&outcomes);
        assert_eq!(
            groups
                .iter()
                .map(|g| g.profile.as_str())
                .collect::<Vec<_>>(),
            ["nominal", "harsh-light", "optics"]
        );
        assert_eq!(groups[0].records.len(), 20);
        assert_eq!(groups[1].runs.len(), 2);
        assert_eq!(groups[1].read_runs(), 1);
        let rows: Vec<ProfileRow> = groups.iter().map(ProfileRow::of).collect();
        let nominal = rows[0].metrics.as_ref().unwrap();
        assert_eq!((nominal.frames, nominal.valid_frames), (20, 19));
        assert_eq!(nominal.hazardous_frames, 1);
        assert!((nominal.e_q_max_deg - 7.0).abs() < 1e-6);
        // nearest rank over the 19 valid frames: the 19th of 19 (7°) is above the 95 %
        assert!((nominal.e_q_p95_deg - 7.0).abs() < 1e-6, "{nominal:?}");
        let harsh = rows[1].metrics.as_ref().unwrap();
        assert_eq!((harsh.frames, harsh.hazardous_frames), (4, 2));
        assert_eq!(rows[1].no_covariance, 1);
        assert_eq!(rows[2].metrics, None);

        let t = profile_table_of(&rows);
        let lines: Vec<&str> = t.lines().collect();
        assert!(
            lines[0].contains("e_q > 5 deg, e_t > 0.05")
                && lines[0].contains("NEES (covariance diagonal, 6 dof) > 22.5"),
            "{t}"
        );
        let head: Vec<&str> = lines[1].split_whitespace().collect();
        assert_eq!(
            head[..5],
            ["profile", "runs", "frames", "hazardous", "e_q"],
            "hazards come first: {t}"
        );
        let cols = |l: &str| l.split_whitespace().map(str::to_owned).collect::<Vec<_>>();
        let n = cols(lines[2]);
        assert_eq!(n[..4], ["nominal", "2", "20", "1"], "{t}");
        assert_eq!(n[6], "7.000", "{t}");
        // valid 19 of 20; refined: the even seqs, of which frame 8 is invalid: 9 of the 19
        assert_eq!(n[8..10], ["95.0", "47.4"], "{t}");
        let hl = cols(lines[3]);
        assert_eq!(hl[..4], ["harsh-light", "2", "4", "2"], "{t}");
        assert!(
            lines[3].contains(
                "poses.csv missing or unreadable for 1 of 2 runs, left out: tumble-201-harsh-light"
            ) && lines[3].contains("1 valid frames without a usable covariance"),
            "{t}"
        );
        let o = cols(lines[4]);
        assert_eq!(o[..2], ["optics", "1"], "{t}");
        assert!(
            o[2..11].iter().all(|c| c == "-"),
            "never 0 for undefined: {t}"
        );
        assert!(lines[4].contains("retreat-201-optics"), "{t}");
        // the NEES mean is the diagonal one over the frames with a usable covariance
        let nees: Vec<f64> = h.iter().filter_map(nees_diagonal).collect();
        assert_eq!(nees.len(), 3);
        assert_eq!(
            harsh.nees_mean.map(|v| format!("{v:.2}")),
            Some(format!("{:.2}", nees.iter().sum::<f64>() / 3.0))
        );
        // the profile table via the outcomes gives the same
        assert_eq!(profile_table(&outcomes), t);
    }

    #[test]
    fn runs_without_a_profile_are_a_row_of_their_own() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("r");
        std::fs::create_dir_all(&d).unwrap();
        write_poses_csv(&d.join("poses.csv"), &[frame(0, 1.0, 0.0, 1e-4, 1e-4)]).unwrap();
        let outcomes = vec![
            outcome("tumble-3", None, &d),
            outcome("tumble-3-optics", Some("optics"), &d),
        ];
        let rows: Vec<ProfileRow> = profile_groups(&outcomes)
            .iter()
            .map(ProfileRow::of)
            .collect();
        assert_eq!(
            rows.iter().map(|r| r.profile.as_str()).collect::<Vec<_>>(),
            [NO_PROFILE, "optics"]
        );
        // no frame at all (a run that answered nothing): 0 frames, 0 hazards, the rest "-"
        let empty = dir.path().join("e");
        std::fs::create_dir_all(&empty).unwrap();
        write_poses_csv(&empty.join("poses.csv"), &[]).unwrap();
        let row =
            ProfileRow::of(&profile_groups(&[outcome("x-1-nominal", Some("nominal"), &empty)])[0]);
        let cells = row.cells();
        assert_eq!(cells[..2], ["0", "0"]);
        assert!(cells[2..].iter().all(|c| c == "-"), "{cells:?}");
    }
}
