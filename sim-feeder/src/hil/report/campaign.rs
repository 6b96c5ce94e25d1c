//! The campaign report: `report.html` in a campaign's (or merged campaign's) folder. A banner
//! with how many runs passed; when runs have variation profiles, a row per profile (hazards
//! first, frames pooled from the runs' `poses.csv`) and a plot of error against claimed σ per
//! profile; then every run sorted by its worst criterion (a run that could not complete first,
//! then by how far its worst criterion is from its limit), each linking its own report; the
//! per-scenario totals; the criteria. One self-contained file (the plot inline as SVG).

use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

use super::esc;
use super::plots::error_vs_sigma;
use crate::hil::{
    CampaignRecord, CriterionResult, HilOutcome, ProfileRow, profile_groups, summary_table,
};

/// How far a criterion is from failing: value / limit for a maximum, limit / value for a
/// minimum (above 1 fails), +∞ when its metric is undefined.
pub(crate) fn criterion_ratio(c: &CriterionResult) -> f64 {
    if c.undefined.is_some() || c.value.is_nan() {
        return f64::INFINITY;
    }
    let (num, den) = if c.name.starts_with("min_") {
        (c.limit, c.value)
    } else {
        (c.value, c.limit)
    };
    if den == 0.0 {
        if num <= 0.0 { 0.0 } else { f64::INFINITY }
    } else {
        num / den
    }
}

/// A run's worst criterion and its ratio ([`criterion_ratio`]); `None` without criteria.
fn worst(o: &HilOutcome) -> Option<(&CriterionResult, f64)> {
    o.criteria
        .iter()
        .map(|c| (c, criterion_ratio(c)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// The runs in report order: those that could not complete, then the failed, then by the ratio
/// of their worst criterion, worst first, a tie broken by the next worst (every run of a
/// campaign shares its criteria, and one of them is often equally close for all); the
/// campaign's order among equals.
pub(crate) fn sorted_runs(outcomes: &[HilOutcome]) -> Vec<&HilOutcome> {
    let ratios = |o: &HilOutcome| {
        let mut r: Vec<f64> = o.criteria.iter().map(criterion_ratio).collect();
        r.sort_by(|a, b| b.total_cmp(a));
        r
    };
    let mut v: Vec<&HilOutcome> = outcomes.iter().collect();
    v.sort_by(|a, b| {
        let (ra, rb) = (ratios(a), ratios(b));
        let by_ratio = ra
            .iter()
            .zip(&rb)
            .map(|(x, y)| y.total_cmp(x))
            .find(|o| o.is_ne())
            .unwrap_or_else(|| rb.len().cmp(&ra.len()));
        a.error
            .is_none()
            .cmp(&b.error.is_none())
            .then(a.pass.cmp(&b.pass))
            .then(by_ratio)
    });
    v
}

/// `to` relative to the folder `from` when both are under one root (so the folders can be
/// moved together), else `to` as it is.
fn relative(from: &Path, to: &Path) -> PathBuf {
    let abs = |p: &Path| std::path::absolute(p).ok().map(|p| normal(&p));
    let (Some(from), Some(to)) = (abs(from), abs(to)) else {
        return to.to_owned();
    };
    let f: Vec<_> = from.components().collect();
    let t: Vec<_> = to.components().collect();
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return to;
    }
    let mut r = PathBuf::new();
    for _ in common..f.len() {
        r.push("..");
    }
    for c in &t[common..] {
        r.push(c.as_os_str());
    }
    r
}

/// `p` without `.` and with `..` applied.
fn normal(p: &Path) -> PathBuf {
    let mut r = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                r.pop();
            }
            c => r.push(c.as_os_str()),
        }
    }
    r
}

/// A number for the table, `-` when undefined.
fn num(v: f64, prec: usize) -> String {
    if v.is_finite() {
        format!("{v:.prec$}")
    } else {
        "-".into()
    }
}

/// The per-profile table (hazards first) and the plot of error against claimed σ.
fn profiles_section(h: &mut String, os: &[HilOutcome]) {
    let groups = profile_groups(os);
    let _ = write!(
        h,
        "<h2 id=\"profiles\">Per profile, hazards first</h2><p>Each profile's frames pooled over \
         its runs (every run's poses.csv), so p95 and max are over all of them; {}. e_q in \
         degrees; valid % of the frames, refined % of the valid ones; NEES: mean over the valid \
         frames of the NEES from the covariance's diagonal (6 when calibrated); - where \
         undefined.</p><table><tr><th class=\"l\">profile</th><th>runs</th><th>frames</th>\
         <th>hazardous</th><th>e_q mean</th><th>e_q p95</th><th>e_q max</th><th>e_t mean</th>\
         <th>valid %</th><th>refined %</th><th>NEES (diag.)</th><th class=\"l\">note</th></tr>",
        esc(&crate::hil::hazard_definition()),
    );
    for g in &groups {
        let r = ProfileRow::of(g);
        let c = r.cells();
        let hazardous = r.metrics.as_ref().is_some_and(|m| m.hazardous_frames > 0);
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td{}>{}</td>",
            esc(&r.profile),
            r.runs,
            c[0],
            if hazardous { " class=\"haz\"" } else { "" },
            c[1],
        );
        for v in &c[2..] {
            let _ = write!(h, "<td>{v}</td>");
        }
        let _ = write!(h, "<td class=\"l\">{}</td></tr>", esc(&r.note()));
    }
    h.push_str("</table>");
    let series: Vec<(&str, &[crate::score::FrameRecord])> = groups
        .iter()
        .map(|g| (g.profile.as_str(), g.records.as_slice()))
        .collect();
    let _ = write!(
        h,
        "<h3>Error against claimed sigma, per profile</h3><p>Valid frames: the rotation error \
         (deg) against the claimed 1-sigma rotation (the square root of cov_rx + cov_ry + \
         cov_rz), the translation error (m) against the claimed sigma_t (the square root of \
         cov_tx + cov_ty + cov_tz), log-log. On y = x a frame is as far off as the node says \
         it may be; a frame above y = 3x is far outside what its covariance claims.</p><div class=\"plot\" \
         id=\"error-vs-sigma\">{}</div>",
        error_vs_sigma(&series)
    );
}

/// Writes the campaign report of `record` into `dir` (through a `.partial` file); its path.
pub fn write_campaign_report(dir: &Path, record: &CampaignRecord) -> anyhow::Result<PathBuf> {
    let os = &record.outcomes;
    let passed = os.iter().filter(|o| o.pass).count();
    let broken = os.iter().filter(|o| o.error.is_some()).count();
    let pass = passed == os.len() && !os.is_empty();
    let title = format!("HIL campaign {}", record.campaign.display());
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{t}</title><style>\
         body{{font-family:sans-serif;margin:24px;max-width:1100px}}\
         table{{border-collapse:collapse;width:100%}}\
         td,th{{border:1px solid #bbb;padding:3px 6px;text-align:right}} th{{background:#eee}}\
         td.l{{text-align:left}} .banner{{font-size:1.6em;font-weight:bold;padding:12px 16px;\
         border-radius:6px;color:#fff}} .banner.PASS{{background:#1a7f37}} .banner.FAIL{{background:#c62828}}\
         tr.FAIL td{{background:#fdecea}} th.l{{text-align:left}} pre{{font-size:12px;overflow-x:auto}}\
         td.haz{{background:#c62828;color:#fff;font-weight:bold}} .plot svg{{display:block;max-width:100%;height:auto}}\
         </style></head><body><h1>{t}</h1><div class=\"banner {cls}\">{cls}: {passed} of {n} runs \
         passed{broken}</div>",
        t = esc(&title),
        cls = if pass { "PASS" } else { "FAIL" },
        n = os.len(),
        broken = if broken > 0 {
            format!(", {broken} could not complete")
        } else {
            String::new()
        },
    );
    let frames: u64 = os.iter().map(|o| o.metrics.frames).sum();
    let valid: u64 = os.iter().map(|o| o.metrics.valid_frames).sum();
    let worst_eq = os
        .iter()
        .map(|o| o.metrics.e_q_mean_deg)
        .filter(|v| v.is_finite())
        .fold(f64::NAN, f64::max);
    let worst_et = os
        .iter()
        .map(|o| o.metrics.e_t_mean)
        .filter(|v| v.is_finite())
        .fold(f64::NAN, f64::max);
    let _ = write!(
        h,
        "<p><b>{frames}</b> frames, <b>{}</b> % valid; worst run mean e_q <b>{}</b> deg, worst \
         run mean e_t <b>{}</b>. Campaign sha256 <code>{}</code>.</p>",
        num(100.0 * valid as f64 / frames.max(1) as f64, 1),
        num(worst_eq, 3),
        num(worst_et, 5),
        esc(&record.campaign_sha256),
    );
    if !record.merged_from.is_empty() {
        let _ = write!(
            h,
            "<p>Merged from {} shard folder{}: {}.</p>",
            record.merged_from.len(),
            if record.merged_from.len() == 1 {
                ""
            } else {
                "s"
            },
            record
                .merged_from
                .iter()
                .map(|d| format!("<code>{}</code>", esc(&d.display().to_string())))
                .collect::<Vec<_>>()
                .join(", ")
        );
    } else if record.shard[1] > 1 {
        let _ = write!(
            h,
            "<p>Shard {} of {} ({} of the campaign's {} runs); <code>sim-feeder hil merge</code> \
             puts the shards together.</p>",
            record.shard[0],
            record.shard[1],
            os.len(),
            record.runs.len()
        );
    }
    if os.iter().any(|o| o.variation.is_some()) {
        profiles_section(&mut h, os);
    }
    h.push_str(
        "<h2>Runs, worst first</h2><p>Sorted by the run's worst criterion: value / limit for a \
         maximum, limit / value for a minimum (above 1 fails; undefined counts as failed); a \
         tie goes to the next worst criterion. Each run's name links its report.</p><table><tr><th class=\"l\">run</th><th class=\"l\">result</th>\
         <th class=\"l\">worst criterion</th><th>ratio</th><th>frames</th><th>valid %</th><th>e_t</th>\
         <th>e_q deg</th><th>refined %</th><th>NEES</th><th>p99 us</th></tr>",
    );
    for o in sorted_runs(os) {
        let link = relative(dir, &o.out.join("report.html"));
        let m = &o.metrics;
        let (wname, wratio) = match worst(o) {
            Some((c, r)) => (c.failure(), num(r, 2)),
            None => ("no criteria set".to_owned(), "-".to_owned()),
        };
        let result = match &o.error {
            Some(e) => format!("FAIL ({})", esc(e)),
            None if o.pass => "PASS".into(),
            None => "FAIL".into(),
        };
        let _ = write!(
            h,
            "<tr class=\"{cls}\"><td class=\"l\"><a href=\"{href}\">{name}</a></td>\
             <td class=\"l\">{result}</td><td class=\"l\">{wname}</td><td>{wratio}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            m.frames,
            num(100.0 * m.valid_fraction, 1),
            num(m.e_t_mean, 5),
            num(m.e_q_mean_deg, 3),
            m.refined_fraction
                .map_or_else(|| "-".into(), |f| num(100.0 * f, 1)),
            m.nees_mean.map_or_else(|| "-".into(), |v| num(v, 2)),
            num(m.latency_us.p99, 0),
            cls = if o.pass { "PASS" } else { "FAIL" },
            href = esc(&link.display().to_string()).replace('"', "&quot;"),
            name = esc(&o.name),
            wname = esc(&wname),
        );
    }
    h.push_str("</table>");
    let _ = write!(
        h,
        "<h2>Summary, with totals per scenario</h2><pre>{}</pre>",
        esc(&summary_table(os))
    );
    let crit = toml::to_string(&record.criteria).unwrap_or_default();
    if crit.trim().is_empty() {
        h.push_str(
            "<h2>Criteria</h2><p>No criteria set (every run still needs one valid pose).</p>",
        );
    } else {
        let _ = write!(h, "<h2>Criteria</h2><pre>{}</pre>", esc(&crit));
    }
    if os.len() < record.runs.len() {
        let _ = write!(
            h,
            "<p>{} of the campaign's {} runs are in this folder.</p>",
            os.len(),
            record.runs.len()
        );
    }
    h.push_str("<p>Files: campaign.json (every run's metrics and criteria); each run's folder: report.html, poses.csv, metrics.json, run.mcap (the run in Foxglove).</p></body></html>\n");
    let path = dir.join("report.html");
    crate::files::write_whole(&path, h.as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn crit(name: &str, limit: f64, value: f64) -> CriterionResult {
        let pass = if name.starts_with("min_") {
            value >= limit
        } else {
            value <= limit
        };
        CriterionResult {
            name: name.into(),
            limit,
            value,
            pass,
            undefined: None,
        }
    }

    #[test]
    fn a_campaign_with_profiles_shows_their_table_and_plot_before_the_runs() {
        use crate::score::{FrameRecord, RANGE_BIN_M, SpeedPlus, score, write_poses_csv};
        let dir = tempfile::tempdir().unwrap();
        let rec = |seq: u64, dz: f64| crate::score::test_frame(seq, 0.0, dz, 1e-4, 1e-4);
        let mut outcomes = Vec::new();
        for (name, profile, dz) in [
            ("tumble-201-nominal", "nominal", 0.001),
            ("tumble-201-plenoptic", "plenoptic", 0.2),
        ] {
            let out = dir.path().join(name);
            std::fs::create_dir_all(&out).unwrap();
            let recs: Vec<FrameRecord> = (0..5).map(|k| rec(k, dz * (k + 1) as f64)).collect();
            write_poses_csv(&out.join("poses.csv"), &recs).unwrap();
            outcomes.push(HilOutcome {
                name: name.into(),
                variation: Some(profile.into()),
                metrics: score(&recs, SpeedPlus::default(), RANGE_BIN_M),
                criteria: vec![],
                pass: true,
                error: None,
                interrupted: false,
                out,
            });
        }
        let record = CampaignRecord {
            format: crate::hil::CAMPAIGN_RECORD_FORMAT,
            campaign: "robustness.toml".into(),
            campaign_sha256: "00".into(),
            runs: outcomes.iter().map(|o| o.name.clone()).collect(),
            shard: [0, 1],
            criteria: Default::default(),
            faults_sha256: None,
            merged_from: vec![],
            outcomes,
        };
        let path = write_campaign_report(dir.path(), &record).unwrap();
        let html = std::fs::read_to_string(path).unwrap();
        let at = |s: &str| {
            html.find(s)
                .unwrap_or_else(|| panic!("`{s}` not in the report"))
        };
        assert!(at("id=\"profiles\"") < at("Runs, worst first"));
        assert!(at("<th>hazardous</th>") < at("<th>e_q mean</th>"));
        // nominal: 1-5 mm off, none hazardous; plenoptic: 0.2-1.0 m off (e_t 0.1-0.5), all
        assert!(
            html.contains("<td class=\"l\">nominal</td><td>1</td><td>5</td><td>0</td>"),
            "{html}"
        );
        assert!(
            html.contains(
                "<td class=\"l\">plenoptic</td><td>1</td><td>5</td><td class=\"haz\">5</td>"
            ),
            "{html}"
        );
        assert!(html.contains("e_q &gt; 5 deg, e_t &gt; 0.05"));
        let plot = &html[at("id=\"error-vs-sigma\"")..];
        assert!(
            plot.starts_with("id=\"error-vs-sigma\"><svg"),
            "{plot:.200}"
        );
        for needle in [
            "nominal (5 frames)",
            "plenoptic (5 frames)",
            "y = x",
            "y = 3x",
        ] {
            assert!(plot.contains(needle), "`{needle}` not in the plot");
        }
        assert!(!html.contains("<script") && !html.contains("<link") && !html.contains("<img"));
        // without profiles there is neither
        let mut plain = record.clone();
        for o in &mut plain.outcomes {
            o.variation = None;
        }
        let html =
            std::fs::read_to_string(write_campaign_report(dir.path(), &plain).unwrap()).unwrap();
        assert!(!html.contains("id=\"profiles\"") && !html.contains("error-vs-sigma"));
    }

    #[test]
    fn ratios_say_how_far_from_the_limit_in_both_directions() {
        assert_eq!(criterion_ratio(&crit("max_e_q_deg", 2.0, 1.0)), 0.5);
        assert_eq!(criterion_ratio(&crit("min_valid_fraction", 0.9, 0.45)), 2.0);
        assert_eq!(criterion_ratio(&crit("max_deadline_misses", 0.0, 0.0)), 0.0);
        assert_eq!(
            criterion_ratio(&crit("max_deadline_misses", 0.0, 1.0)),
            f64::INFINITY
        );
        let mut u = crit("max_nees_mean", 8.0, f64::NAN);
        u.undefined = Some("no covariance".into());
        assert_eq!(criterion_ratio(&u), f64::INFINITY);
    }

    #[test]
    fn runs_sort_broken_then_failed_then_by_worst_criterion_and_links_are_relative() {
        use crate::score::{RANGE_BIN_M, SpeedPlus, score};
        let m = score(&[], SpeedPlus::default(), RANGE_BIN_M);
        let o = |name: &str, c: Vec<CriterionResult>, error: Option<&str>| HilOutcome {
            name: name.into(),
            variation: None,
            metrics: m.clone(),
            pass: error.is_none() && c.iter().all(|c| c.pass),
            criteria: c,
            error: error.map(Into::into),
            interrupted: false,
            out: PathBuf::from("/data/shard-1").join(name),
        };
        let outcomes = vec![
            o("easy", vec![crit("max_e_q_deg", 2.0, 0.5)], None),
            o("close", vec![crit("max_e_q_deg", 2.0, 1.9)], None),
            o("failed", vec![crit("min_valid_fraction", 0.9, 0.5)], None),
            // the same worst criterion as `easy`, a closer second one
            o(
                "tied",
                vec![crit("max_e_q_deg", 2.0, 0.5), crit("max_e_t", 0.01, 0.004)],
                None,
            ),
            o(
                "tied-easier",
                vec![crit("max_e_q_deg", 2.0, 0.5), crit("max_e_t", 0.01, 0.001)],
                None,
            ),
            o("none", vec![], None),
            o(
                "died",
                vec![crit("max_e_q_deg", 2.0, 0.1)],
                Some("node died"),
            ),
        ];
        let names: Vec<&str> = sorted_runs(&outcomes)
            .iter()
            .map(|o| o.name.as_str())
            .collect();
        assert_eq!(
            names,
            [
                "died",
                "failed",
                "close",
                "tied",
                "tied-easier",
                "easy",
                "none"
            ]
        );
        assert_eq!(
            relative(
                Path::new("/data/merged"),
                Path::new("/data/shard-1/x/report.html")
            ),
            PathBuf::from("../shard-1/x/report.html")
        );
        assert_eq!(
            relative(Path::new("/data"), Path::new("/data/./s/x/report.html")),
            PathBuf::from("s/x/report.html")
        );
    }
}
