//! The `sim-feeder` command line: renders from trajectories, imports folders, and refuses bad
//! input with an error naming the file, line and value (and a non-zero exit code, no panic).

use std::path::Path;
use std::process::{Command, Output};

fn sim_feeder(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sim-feeder"))
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn refused(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(1),
        "expected exit code 1, stderr: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

const CSV_HEAD: &str = "t_s,x,y,z,qw,qx,qy,qz\n";

#[test]
fn trajectory_csv_renders_with_background_and_sun_options() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("traj.csv");
    let rows: String = (0..5)
        .map(|i| {
            format!(
                "{},0.01,-0.02,{},0.9238795,0,0.3826834,0\n",
                i as f64 * 0.2,
                2.0 - 0.01 * i as f64
            )
        })
        .collect();
    std::fs::write(&csv, format!("{CSV_HEAD}{rows}")).unwrap();
    let out = dir.path().join("traj.mcap");
    let o = sim_feeder(&[
        "render",
        "--trajectory",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--background",
        "earth",
        "--sun",
        "0,-1,-0.2",
        "--blur-px",
        "0.7",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info = sim_feeder(&["info", out.to_str().unwrap(), "--verify"]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success(), "{}", stderr(&info));
    for n in [
        "frames     5",
        "source     trajectory `traj`",
        "background earth",
        "rate       5 Hz",
        "verified   5 frames, 5 with truth",
    ] {
        assert!(text.contains(n), "`{n}` not in:\n{text}");
    }
    // rendering again refuses to overwrite
    let again = sim_feeder(&[
        "render",
        "--trajectory",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(&again, &["traj.mcap", "already exists"]);
}

#[test]
fn malformed_trajectories_are_refused_by_file_line_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "nocol.csv",
            "t_s,x,y,z,qw,qx,qy\n0,0,0,2,1,0,0\n",
            vec!["nocol.csv", "missing column `qz`"],
        ),
        (
            "nan.csv",
            "t_s,x,y,z,qw,qx,qy,qz\n0,0,0,NaN,1,0,0,0\n",
            vec!["nan.csv", "line 2", "`z` = NaN"],
        ),
        (
            "norm.csv",
            "t_s,x,y,z,qw,qx,qy,qz\n0,0,0,2,1,1,0,0\n",
            vec!["norm.csv", "line 2", "norm 1.414214"],
        ),
        (
            "time.csv",
            "t_s,x,y,z,qw,qx,qy,qz\n1,0,0,2,1,0,0,0\n0.5,0,0,2,1,0,0,0\n",
            vec!["time.csv", "line 3", "t_s = 0.5"],
        ),
    ];
    for (name, text, needles) in cases {
        let csv = dir.path().join(name);
        std::fs::write(&csv, text).unwrap();
        let out = dir.path().join(format!("{name}.mcap"));
        let o = sim_feeder(&[
            "render",
            "--trajectory",
            csv.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        refused(&o, &needles);
        assert!(!out.exists(), "{name}: no output file after an error");
    }
}

#[test]
fn missing_mesh_and_bad_recordings_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.mcap");
    let o = sim_feeder(&[
        "render",
        "--scenario",
        "approach",
        "--seed",
        "1",
        "--frames",
        "2",
        "--mesh",
        "/nonexistent/sat.obj",
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(&o, &["/nonexistent/sat.obj", "not found"]);
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, [0u8; 100]).unwrap();
    refused(
        &sim_feeder(&["info", junk.to_str().unwrap()]),
        &["junk.mcap", "MCAP magic"],
    );
    refused(
        &sim_feeder(&["replay", junk.to_str().unwrap(), "--pace", "max"]),
        &["junk.mcap"],
    );
}

fn write_png(path: &Path, w: u32, h: u32, seed: u8) {
    let data: Vec<u8> = (0..w * h * 3)
        .map(|i| (i as u8).wrapping_mul(31).wrapping_add(seed))
        .collect();
    image::save_buffer(path, &data, w, h, image::ExtendedColorType::Rgb8).unwrap();
}

#[test]
fn a_folder_of_images_depth_and_poses_imports_into_a_recording() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("capture");
    std::fs::create_dir(&d).unwrap();
    let mut csv = String::from("t_s,x,y,z,qw,qx,qy,qz,rgb,depth\n");
    for i in 0..3 {
        write_png(&d.join(format!("f{i}.png")), 64, 48, i);
        let mut depth = ndarray::Array2::<f32>::from_elem((24, 32), 2.0 + i as f32 * 0.1);
        depth[[0, 0]] = f32::NAN; // converted to 0 (no depth) and counted
        ndarray_npy::write_npy(d.join(format!("d{i}.npy")), &depth).unwrap();
        csv += &format!("{},0,0,2,1,0,0,0,f{i}.png,d{i}.npy\n", i as f64 * 0.1);
    }
    std::fs::write(d.join("poses.csv"), csv).unwrap();
    std::fs::write(d.join("camera.toml"), "hfov_deg = 30.0\n").unwrap();
    let out = dir.path().join("imported.mcap");
    let o = sim_feeder(&[
        "import",
        d.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("imported 3 frames (64x48, depth 32x24)") && text.contains("3 non-finite"),
        "{text}"
    );
    let rec = sim_feeder::recording::Recording::open(&out).unwrap();
    assert!((rec.camera().rgb.hfov_deg() - 30.0).abs() < 1e-9);
    let frames: Vec<_> = rec.frames().unwrap().map(Result::unwrap).collect();
    assert_eq!(frames.len(), 3);
    let png = image::open(d.join("f1.png")).unwrap().to_rgb8();
    assert_eq!(frames[1].rgb, png.as_raw().as_slice());
    let depth = frames[2].depth();
    assert_eq!(depth[0], 0.0);
    assert!((depth[1] - 2.2).abs() < 1e-6);

    // a depth map of another size is refused by name
    ndarray_npy::write_npy(d.join("d2.npy"), &ndarray::Array2::<f32>::zeros((10, 10))).unwrap();
    let o = sim_feeder(&[
        "import",
        d.to_str().unwrap(),
        "--out",
        dir.path().join("x.mcap").to_str().unwrap(),
    ]);
    refused(&o, &["d2.npy", "10x10", "32x24"]);
    // a poses file without the file columns
    std::fs::write(d.join("poses.csv"), format!("{CSV_HEAD}0,0,0,2,1,0,0,0\n")).unwrap();
    let o = sim_feeder(&[
        "import",
        d.to_str().unwrap(),
        "--out",
        dir.path().join("y.mcap").to_str().unwrap(),
    ]);
    refused(&o, &["poses.csv", "missing column `rgb`"]);
}

#[test]
fn target_model_writes_the_mockup_and_a_scaled_obj_and_refuses_to_overwrite() {
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::{DefaultElement, Property};

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("target.ply");
    let o = sim_feeder(&["target-model", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(line.lines().count(), 1, "{line}");
    for needle in ["jason1-mockup", "vertices", "faces", "bounding box", " m\n"] {
        assert!(line.contains(needle), "`{needle}` not in: {line}");
    }
    assert!(!dir.path().join("target.ply.partial").exists());
    let first = std::fs::read(&out).unwrap();
    refused(
        &sim_feeder(&["target-model", "--out", out.to_str().unwrap()]),
        &["target.ply", "already exists", "--force"],
    );
    let o = sim_feeder(&["target-model", "--out", out.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&out).unwrap(),
        first,
        "a second write differs"
    );

    // a cube of 200 mm side in millimetres, one quad a face (OBJ faces are triangulated)
    let obj = dir.path().join("cube.obj");
    std::fs::write(
        &obj,
        "v -100 -100 -100\nv 100 -100 -100\nv 100 100 -100\nv -100 100 -100\n\
         v -100 -100 100\nv 100 -100 100\nv 100 100 100\nv -100 100 100\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\nf 1 5 8 4\n",
    )
    .unwrap();
    let cube = dir.path().join("cube.ply");
    let o = sim_feeder(&[
        "target-model",
        "--mesh",
        obj.to_str().unwrap(),
        "--mesh-scale",
        "0.001",
        "--out",
        cube.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        line.contains("cube.obj") && line.contains("24 vertices, 12 faces"),
        "{line}"
    );
    assert!(
        line.contains("x [-0.1000, 0.1000] y [-0.1000, 0.1000] z [-0.1000, 0.1000] m"),
        "{line}"
    );
    let ply = Parser::<DefaultElement>::new()
        .read_ply(&mut std::fs::File::open(&cube).unwrap())
        .unwrap();
    assert_eq!(
        ply.header.comments,
        ["nav target model cube.obj; metres; target frame R (DESIGN 4); scale 0.001"]
    );
    let verts = &ply.payload["vertex"];
    assert_eq!((verts.len(), ply.payload["face"].len()), (24, 12));
    for v in verts {
        for k in ["x", "y", "z"] {
            let Some(Property::Float(c)) = v.get(k) else {
                panic!("{k}: {v:?}")
            };
            assert!((c.abs() - 0.1).abs() < 1e-7, "{k} = {c}");
        }
    }

    refused(
        &sim_feeder(&[
            "target-model",
            "--mesh",
            obj.to_str().unwrap(),
            "--mesh-scale",
            "0",
            "--out",
            dir.path().join("neg.ply").to_str().unwrap(),
        ]),
        &["mesh scale 0 is not a positive"],
    );
    refused(
        &sim_feeder(&[
            "target-model",
            "--mesh",
            "/nonexistent/sat.obj",
            "--out",
            dir.path().join("x.ply").to_str().unwrap(),
        ]),
        &["/nonexistent/sat.obj", "not found"],
    );
    refused(
        &sim_feeder(&[
            "target-model",
            "--out",
            dir.path().join("target.obj").to_str().unwrap(),
        ]),
        &["target.obj", ".ply"],
    );
}

const POSES_V1: &str = "seq,t_ns,mode,valid,est_x,est_y,est_z,est_qw,est_qx,est_qy,est_qz,\
                        true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,latency_us";

fn score_json(poses: &Path) -> (serde_json::Value, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_sim-feeder"))
        .arg("score")
        .arg(poses)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // stdout is the metrics alone, JSON
    (serde_json::from_slice(&o.stdout).unwrap(), stderr(&o))
}

#[test]
fn score_takes_the_nees_from_the_diagonal_and_reads_old_poses_files() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("poses.csv");
    // frame 0: refined, 1 cm off in x with 1 cm² variance (NEES 1); frame 1: not refined, 2 mrad
    // about z with 1 mrad² (NEES 4); frame 2: invalid (∞ variance; not scored); frame 3: valid
    // with an unknown covariance (NaN; left out of the NEES)
    let h = 0.001f64; // half of 2 mrad
    std::fs::write(
        &p,
        format!(
            "{POSES_V1},refined,cov_rx,cov_ry,cov_rz,cov_tx,cov_ty,cov_tz\n\
             0,0,TRACKING,1,0.01,0,2,1,0,0,0,0,0,2,1,0,0,0,900,1,1,1,1,0.0001,1,1\n\
             1,1,TRACKING,1,0,0,2,{},0,0,{},0,0,2,1,0,0,0,900,0,1,1,0.000001,1,1,1\n\
             2,2,LOST,0,0,0,0,1,0,0,0,0,0,2,1,0,0,0,900,0,inf,inf,inf,inf,inf,inf\n\
             3,3,TRACKING,1,0,0,2,1,0,0,0,0,0,2,1,0,0,0,900,0,NaN,NaN,NaN,NaN,NaN,NaN\n",
            h.cos(),
            h.sin()
        ),
    )
    .unwrap();
    let (m, err) = score_json(&p);
    assert_eq!(
        (m["frames"].clone(), m["valid_frames"].clone()),
        (4.into(), 3.into())
    );
    assert_eq!(m["refined_frames"], 1);
    assert!((m["refined_fraction"].as_f64().unwrap() - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!(m["nees_frames"], 2);
    assert!((m["nees_mean"].as_f64().unwrap() - 2.5).abs() < 1e-6, "{m}");
    assert_eq!(m["nees_inside_95"], 1.0);
    assert_eq!(m["nees_covariance"], "diagonal");
    assert!(
        err.contains("diagonal only") && err.contains("2 of 3 valid frames"),
        "{err}"
    );

    // a file from before the refinement: scored as ever, not refined, NEES undefined (null)
    std::fs::write(
        &p,
        format!("{POSES_V1}\n0,0,TRACKING,1,0.01,0,2,1,0,0,0,0,0,2,1,0,0,0,900\n"),
    )
    .unwrap();
    let (m, err) = score_json(&p);
    assert!(
        (m["e_t_mean"].as_f64().unwrap() - 0.005).abs() < 1e-12,
        "{m}"
    );
    assert_eq!(
        (m["refined_frames"].clone(), m["refined_fraction"].clone()),
        (0.into(), 0.0.into())
    );
    assert!(
        m["nees_mean"].is_null() && m["nees_inside_95"].is_null(),
        "{m}"
    );
    assert_eq!(m["nees_frames"], 0);
    assert!(err.contains("undefined (null)"), "{err}");
}

#[test]
fn hil_takes_the_refinement_criteria_as_flags_and_in_criteria_files() {
    let dir = tempfile::tempdir().unwrap();
    let help = sim_feeder(&["hil", "--help"]);
    let text = String::from_utf8_lossy(&help.stdout);
    assert!(
        text.contains("--min-refined-fraction") && text.contains("--max-nees-mean"),
        "{text}"
    );
    // the flags parse: what stops this run is the missing recording
    let out = dir.path().join("run");
    let o = sim_feeder(&[
        "hil",
        "--recording",
        "/nonexistent/r.mcap",
        "--attach",
        "--min-refined-fraction",
        "0.9",
        "--max-nees-mean",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(&o, &["/nonexistent/r.mcap"]);
    // a value that is no number is a usage error (clap's exit code 2)
    let o = sim_feeder(&[
        "hil",
        "--recording",
        "/nonexistent/r.mcap",
        "--attach",
        "--max-nees-mean",
        "many",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--max-nees-mean") && stderr(&o).contains("'many'"),
        "{}",
        stderr(&o)
    );
    // a criteria file with the keys reads; a wrong value is named
    let c = dir.path().join("criteria.toml");
    std::fs::write(&c, "min_refined_fraction = 0.9\nmax_nees_mean = 8.0\n").unwrap();
    let args = |c: &Path| {
        sim_feeder(&[
            "hil",
            "--recording",
            "/nonexistent/r.mcap",
            "--attach",
            "--criteria",
            c.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    refused(&args(&c), &["/nonexistent/r.mcap"]);
    std::fs::write(&c, "max_nees_mean = \"eight\"\n").unwrap();
    refused(&args(&c), &["criteria.toml", "max_nees_mean"]);
}

#[test]
#[allow(unsafe_code)] // kill(2)
fn an_interrupted_render_leaves_neither_the_file_nor_its_partial() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.mcap");
    let partial = dir.path().join("long.mcap.partial");
    let child = Command::new(env!("CARGO_BIN_EXE_sim-feeder"))
        .args(["--quiet", "render", "--scenario", "tumble", "--seed", "1"])
        .args(["--frames", "100000", "--threads", "1", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !partial.exists() {
        assert!(start.elapsed().as_secs() < 60, "no partial file");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    // SAFETY: kill(2) on our own child's pid
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted after") && err.contains("long.mcap"),
        "{err}"
    );
    assert!(!out.exists() && !partial.exists());
}

#[test]
fn render_draws_a_scenario_in_your_envelope_with_your_camera_and_records_both() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let env = dir.path().join("envelope.toml");
    let text = std::fs::read_to_string(root.join("deploy/envelopes/default.toml"))
        .unwrap()
        .replace("range_m = [1.4, 2.6]", "range_m = [2.0, 3.0]")
        .replace("beta_deg = [-15.0, 15.0]", "beta_deg = [0.0, 10.0]");
    std::fs::write(&env, text).unwrap();
    let cam = dir.path().join("camera.toml");
    std::fs::write(
        &cam,
        "[rgb]\nwidth = 200\nheight = 150\nhfov_deg = 16.0\n[depth]\nwidth = 100\nheight = 75\n\
         sigma_per_m2 = 0.003\n",
    )
    .unwrap();
    let out = dir.path().join("own.mcap");
    let args = |out: &Path, env: &Path| {
        vec![
            "render".to_owned(),
            "--scenario".into(),
            "tumble".into(),
            "--seed".into(),
            "3".into(),
            "--frames".into(),
            "6".into(),
            "--camera".into(),
            cam.display().to_string(),
            "--envelope".into(),
            env.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let a = args(&out, &env);
    let o = sim_feeder(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = sim_feeder::recording::Recording::open(&out).unwrap();
    assert_eq!(rec.camera().rgb.width, 200);
    assert_eq!(rec.camera().depth.height, 75);
    let extra = &rec.info().extra;
    let e = sim_feeder::envelope::Envelope::from_metadata(extra).expect("the envelope recorded");
    assert_eq!((e.range_m, e.beta_deg), ([2.0, 3.0], [0.0, 10.0]));
    assert_eq!(extra["envelope_sha256"].len(), 64);
    assert_eq!(extra["camera_sha256"].len(), 64);
    assert_eq!(extra["depth_sigma_per_m2"], "0.003");
    for f in rec.frames().unwrap() {
        let t = f.unwrap().truth.unwrap().translation;
        assert!((2.0..=3.0).contains(&t.z), "{t:?}");
    }

    // an envelope where the target leaves this camera's image: refused, nothing written
    let near = dir.path().join("near.toml");
    std::fs::write(
        &near,
        std::fs::read_to_string(&env)
            .unwrap()
            .replace("range_m = [2.0, 3.0]", "range_m = [0.9, 3.0]"),
    )
    .unwrap();
    let out2 = dir.path().join("near.mcap");
    let a = args(&out2, &near);
    let o = sim_feeder(&a.iter().map(String::as_str).collect::<Vec<_>>());
    refused(&o, &["near.toml", "range_m min 0.9 m", "leaves the"]);
    assert!(!out2.exists());
    // a camera flag beside a camera file is a contradiction
    let o = sim_feeder(&[
        "render",
        "--scenario",
        "tumble",
        "--seed",
        "1",
        "--camera",
        cam.to_str().unwrap(),
        "--hfov-deg",
        "20",
        "--out",
        out2.to_str().unwrap(),
    ]);
    refused(&o, &["--hfov-deg", "--camera"]);
}

#[test]
fn variation_profiles_are_listed_and_bad_ones_refused_by_file_key_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let o = sim_feeder(&["variations"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let list = String::from_utf8_lossy(&o.stdout);
    for name in [
        "nominal",
        "harsh-light",
        "plenoptic",
        "optics",
        "model-error",
        "miscalibrated",
    ] {
        assert!(list.contains(name), "{name} not in {list}");
    }
    let o = sim_feeder(&["variations", "optics", "--seed", "4"]);
    let shown = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && shown.contains("optics.k1") && shown.contains("drawn with seed 4"),
        "{shown}"
    );
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[optics]\ndefocus_px = [1.0, 99.0]\n").unwrap();
    let out = dir.path().join("x.mcap");
    let args = |v: &str| {
        vec![
            "render".to_owned(),
            "--scenario".into(),
            "approach".into(),
            "--seed".into(),
            "1".into(),
            "--frames".into(),
            "2".into(),
            "--variation".into(),
            v.to_owned(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let run = |v: &str| {
        let a = args(v);
        sim_feeder(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    refused(
        &run(bad.to_str().unwrap()),
        &["bad.toml", "optics.defocus_px", "[1.0, 99.0]"],
    );
    refused(&run("sunny"), &["sunny", "not a built-in profile"]);
    assert!(!out.exists(), "nothing written for a refused profile");
    let o = run("plenoptic");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("variation plenoptic"));
    let o = sim_feeder(&["info", out.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(
        info.contains("variation") && info.contains("plenoptic"),
        "{info}"
    );
    // a dataset mix whose fractions do not add up is refused before anything is written
    let ds = dir.path().join("ds");
    refused(
        &sim_feeder(&[
            "dataset",
            "--out",
            ds.to_str().unwrap(),
            "--singles",
            "2",
            "--sequences",
            "0",
            "--variation",
            "nominal:0.5,optics:0.2",
        ]),
        &["--variation", "add up to 0.7"],
    );
    assert!(!ds.exists());
}

#[test]
fn hil_variation_is_refused_with_a_recording_a_campaign_or_an_unknown_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let out = out.to_str().unwrap();
    // `hil SOURCE --variation V --attach --out OUT`
    let hil = |source: &[&str], variation: &str| {
        let mut args = vec!["hil"];
        args.extend_from_slice(source);
        args.extend(["--variation", variation, "--attach", "--out", out]);
        sim_feeder(&args)
    };
    let scenario = ["--scenario", "approach", "--seed", "201"];
    refused(
        &hil(&["--recording", "r.mcap"], "harsh-light"),
        &[
            "--variation harsh-light",
            "a recording is replayed as it is",
        ],
    );
    refused(
        &hil(&scenario, "harsh-lite"),
        &["--variation", "`harsh-lite`", "not a built-in profile"],
    );
    let bad = dir.path().join("dim.toml");
    std::fs::write(&bad, "[light]\nexposure_ev = 99.0\n").unwrap();
    refused(
        &hil(&scenario, bad.to_str().unwrap()),
        &["dim.toml", "light.exposure_ev", "99"],
    );
    // a campaign names its profiles itself; a bad one is named with the file and the run
    let c = dir.path().join("c.toml");
    std::fs::write(
        &c,
        "[[run]]\nscenario = \"tumble\"\nseeds = [201]\nvariations = [\"optics\", \"optix\"]\n",
    )
    .unwrap();
    let c = c.to_str().unwrap();
    refused(
        &hil(&["--campaign", c], "optics"),
        &["--variation optics", "variations = [...]"],
    );
    let o = sim_feeder(&["hil", "--campaign", c, "--attach", "--out", out]);
    refused(&o, &["c.toml", "run 1", "`optix`"]);
    assert!(!Path::new(out).exists(), "nothing written");
}
