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
