//! `sim-feeder dataset`: deterministic by seed, independent of the thread count, labels
//! consistent with the conventions of DESIGN §4.

use std::collections::BTreeMap;
use std::path::Path;

use sim_feeder::dataset::{DatasetScene, DatasetSpec, LABEL_COLUMNS, write_dataset};

fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().unwrap() != "manifest.json" {
                out.insert(
                    p.strip_prefix(root).unwrap().display().to_string(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn same_seed_same_files_on_any_thread_count_and_labels_follow_the_conventions() {
    let dir = tempfile::tempdir().unwrap();
    let spec = DatasetSpec {
        singles: 6,
        sequences: 3,
        sequence_length: 4,
        seed: 9,
        ..DatasetSpec::default()
    };
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    assert_eq!(
        write_dataset(&a, &spec, &DatasetScene::default(), 1, false, true).unwrap(),
        18
    );
    write_dataset(&b, &spec, &DatasetScene::default(), 2, false, true).unwrap();
    write_dataset(
        &c,
        &DatasetSpec {
            seed: 10,
            ..spec.clone()
        },
        &DatasetScene::default(),
        2,
        false,
        true,
    )
    .unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert_eq!(
        fa.len(),
        2 * 18 + 1 + 3,
        "rgb + depth per frame, one labels.csv per group"
    );
    assert!(fa == fb, "thread count changed the output");
    assert!(
        fa["singles/rgb/000000.png"] != fc["singles/rgb/000000.png"],
        "the seed must matter"
    );

    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["frames_total"], 18);
    assert_eq!(manifest["spec"]["seed"], 9);
    assert_eq!(manifest["sequences"].as_array().unwrap().len(), 3);
    // a complete dataset is not overwritten unless asked
    assert!(
        write_dataset(&a, &spec, &DatasetScene::default(), 1, false, true)
            .unwrap_err()
            .to_string()
            .contains("manifest.json")
    );

    let mut r = csv::Reader::from_path(a.join("singles/labels.csv")).unwrap();
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>(),
        LABEL_COLUMNS.to_vec()
    );
    let col = |name: &str| LABEL_COLUMNS.iter().position(|c| *c == name).unwrap();
    for row in r.records() {
        let row = row.unwrap();
        let v = |name: &str| row[col(name)].parse::<f64>().unwrap();
        let q = [v("qw"), v("qx"), v("qy"), v("qz")];
        let pose = sim_feeder::pose::Pose::from_wxyz(q, [v("x"), v("y"), v("z")]);
        let h = pose.head12();
        for (k, name) in [
            "r11", "r21", "r31", "r12", "r22", "r32", "r13", "r23", "r33",
        ]
        .iter()
        .enumerate()
        {
            assert!((h[k] - v(name)).abs() < 1e-9, "{name}");
        }
        // SPEED: q_vbs2tango is the quaternion of Rᵀ, r_Vo2To_vbs is t
        assert_eq!((v("q_vbs2tango_w"), v("q_vbs2tango_x")), (q[0], -q[1]));
        assert_eq!(v("r_Vo2To_vbs_z"), v("z"));
        assert!((1.4..=2.6).contains(&v("z")));
        assert!(v("beta_deg").abs() <= 15.0 + 1e-9 && v("gamma_deg").abs() <= 15.0 + 1e-9);
        let depth: ndarray::Array2<f32> =
            ndarray_npy::read_npy(a.join("singles").join(&row[col("depth")])).unwrap();
        assert_eq!(depth.dim(), (141, 203));
        let png = image::open(a.join("singles").join(&row[col("rgb")])).unwrap();
        assert_eq!((png.width(), png.height()), (405, 281));
    }
}

/// A box-wing bus of 0.3 x 0.2 x 0.2 m with one panel to the side and a mast up (asymmetric),
/// in millimetres.
const BUS_OBJ: &str = "v -150 -100 -100\nv 150 -100 -100\nv 150 100 -100\nv -150 100 -100\n\
                       v -150 -100 100\nv 150 -100 100\nv 150 100 100\nv -150 100 100\n\
                       v 150 -5 -60\nv 400 -5 -60\nv 400 5 60\nv 150 5 60\n\
                       v -20 -100 -20\nv 20 -100 -20\nv 20 -250 20\nv -20 -250 20\n\
                       f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 3 4 8 7\nf 2 3 7 6\nf 1 5 8 4\n\
                       f 9 10 11 12\nf 12 11 10 9\nf 13 14 15 16\nf 16 15 14 13\n";

const CAMERA: &str = "name = \"narrow\"\n[rgb]\nwidth = 160\nheight = 120\nhfov_deg = 12.0\n\
                      [depth]\nwidth = 80\nheight = 60\nsigma_per_m2 = 0.002\n";

const ENVELOPE: &str = "range_m = [5.0, 7.0]\nlateral_x_over_z_max = 0.02\nlateral_y_over_z_max = 0.01\n\
                        alpha_deg = [0.0, 90.0]\nbeta_deg = [-5.0, 10.0]\ngamma_deg = [-3.0, 3.0]\n\
                        rate_max_deg_s = 4.0\nspeed_max_m_s = 0.05\nearth_fraction = 0.25\n\
                        sun_min_off_boresight_deg = 40.0\n";

fn own_target(dir: &Path) -> DatasetScene {
    for (name, text) in [
        ("bus.obj", BUS_OBJ),
        ("camera.toml", CAMERA),
        ("envelope.toml", ENVELOPE),
    ] {
        std::fs::write(dir.join(name), text).unwrap();
    }
    DatasetScene {
        mesh: Some((dir.join("bus.obj"), 0.001)),
        camera: Some(dir.join("camera.toml")),
        envelope: Some(dir.join("envelope.toml")),
    }
}

#[test]
fn your_own_target_camera_and_envelope_give_the_same_files_on_any_thread_count_inside_the_envelope()
{
    let dir = tempfile::tempdir().unwrap();
    let scene = own_target(dir.path());
    let spec = DatasetSpec {
        singles: 12,
        sequences: 5,
        sequence_length: 6,
        seed: 4,
        ..DatasetSpec::default()
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    assert_eq!(
        write_dataset(&a, &spec, &scene, 1, false, true).unwrap(),
        42
    );
    write_dataset(&b, &spec, &scene, 2, false, true).unwrap();
    let fa = files(&a);
    assert!(fa == files(&b), "thread count changed the output");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("manifest.json")).unwrap()).unwrap();
    let sha = |p: &Path| {
        use sha2::Digest;
        let d = sha2::Sha256::digest(std::fs::read(p).unwrap());
        d.iter().map(|b| format!("{b:02x}")).collect::<String>()
    };
    assert_eq!(manifest["target"]["name"], "bus.obj");
    assert_eq!(manifest["target"]["scale"], 0.001);
    assert_eq!(
        manifest["target"]["mesh"]["sha256"],
        sha(&dir.path().join("bus.obj"))
    );
    assert_eq!(
        manifest["camera_file"]["sha256"],
        sha(&dir.path().join("camera.toml"))
    );
    assert_eq!(manifest["camera"]["rgb"]["width"], 160);
    assert_eq!(manifest["camera"]["depth"]["height"], 60);
    let fx = manifest["camera"]["rgb"]["fx"].as_f64().unwrap();
    assert!((fx - 80.0 / 6f64.to_radians().tan()).abs() < 1e-9, "{fx}");
    assert_eq!(manifest["depth_sigma_per_m2"], 0.002);
    let env = &manifest["envelope"];
    assert_eq!(env["range_m"], serde_json::json!([5.0, 7.0]));
    assert_eq!(env["beta_deg"], serde_json::json!([-5.0, 10.0]));
    assert_eq!(env["singles_earth_fraction"], 0.25);
    assert_eq!(env["sha256"], sha(&dir.path().join("envelope.toml")));

    // every sampled pose, singles and sequences, inside the envelope file's limits
    let col = |name: &str| LABEL_COLUMNS.iter().position(|c| *c == name).unwrap();
    let mut label_files = vec![a.join("singles/labels.csv")];
    label_files.extend((0..5).map(|j| a.join(format!("sequences/{j:04}/labels.csv"))));
    let mut rows = 0;
    for f in label_files {
        let mut r = csv::Reader::from_path(&f).unwrap();
        for row in r.records() {
            let row = row.unwrap();
            let v = |name: &str| row[col(name)].parse::<f64>().unwrap();
            let z = v("z");
            assert!((5.0..=7.0).contains(&z), "{f:?}: z {z}");
            assert!(v("x").abs() <= 0.02 * z + 1e-12 && v("y").abs() <= 0.01 * z + 1e-12);
            let tol = 1e-6;
            assert!(
                (-tol..=90.0 + tol).contains(&v("alpha_deg")),
                "{}",
                v("alpha_deg")
            );
            assert!((-5.0 - tol..=10.0 + tol).contains(&v("beta_deg")));
            assert!((-3.0 - tol..=3.0 + tol).contains(&v("gamma_deg")));
            let sun = [v("sun_x"), v("sun_y"), v("sun_z")];
            assert!(sun[2] < 40f64.to_radians().cos());
            let png = image::open(f.parent().unwrap().join(&row[col("rgb")])).unwrap();
            assert_eq!((png.width(), png.height()), (160, 120));
            rows += 1;
        }
    }
    assert_eq!(rows, 42);
}

#[test]
fn a_bad_envelope_camera_or_mesh_is_refused_by_name_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let good = own_target(dir.path());
    let spec = DatasetSpec {
        singles: 2,
        sequences: 1,
        sequence_length: 2,
        ..DatasetSpec::default()
    };
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let cases: Vec<(DatasetScene, Vec<&str>)> = vec![
        (
            DatasetScene {
                envelope: Some(write(
                    "swapped.toml",
                    &ENVELOPE.replace("[5.0, 7.0]", "[7.0, 5.0]"),
                )),
                ..good.clone()
            },
            vec!["swapped.toml", "range_m", "min 7 is greater than max 5"],
        ),
        (
            DatasetScene {
                envelope: Some(write(
                    "near.toml",
                    &ENVELOPE.replace("[5.0, 7.0]", "[2.0, 7.0]"),
                )),
                ..good.clone()
            },
            vec!["near.toml", "range_m min 2 m", "corner x = ", "leaves the"],
        ),
        (
            DatasetScene {
                camera: Some(write(
                    "nofov.toml",
                    &CAMERA.replace("hfov_deg = 12.0\n", ""),
                )),
                ..good.clone()
            },
            vec!["nofov.toml", "missing rgb.hfov_deg"],
        ),
        (
            DatasetScene {
                camera: Some(write(
                    "both.toml",
                    &CAMERA.replace("hfov_deg = 12.0\n", "hfov_deg = 12.0\nfx = 700.0\n"),
                )),
                ..good.clone()
            },
            vec!["both.toml", "contradict"],
        ),
        (
            DatasetScene {
                mesh: Some((write("broken.obj", "v 1 2\nf 1 2 9\n"), 1.0)),
                ..good.clone()
            },
            vec!["broken.obj"],
        ),
    ];
    for (scene, needles) in cases {
        let out = dir.path().join("out");
        let e = write_dataset(&out, &spec, &scene, 1, false, true)
            .unwrap_err()
            .to_string();
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
        assert!(!out.exists(), "{e}: something was written");
    }
}

#[test]
fn a_variation_mix_labels_every_frame_with_its_profile_and_keeps_nominal_frames_as_they_were() {
    let dir = tempfile::tempdir().unwrap();
    let nominal = DatasetSpec {
        singles: 8,
        sequences: 2,
        sequence_length: 3,
        seed: 12,
        ..DatasetSpec::default()
    };
    let mixed = DatasetSpec {
        variation: sim_feeder::variation::Mix::parse("nominal:0.5,plenoptic:0.5").unwrap(),
        ..nominal.clone()
    };
    let (a, b) = (dir.path().join("n"), dir.path().join("m"));
    write_dataset(&a, &nominal, &DatasetScene::default(), 2, false, true).unwrap();
    write_dataset(&b, &mixed, &DatasetScene::default(), 2, false, true).unwrap();
    let col = LABEL_COLUMNS
        .iter()
        .position(|c| *c == "variation")
        .unwrap();
    let mut r = csv::Reader::from_path(b.join("singles/labels.csv")).unwrap();
    let mut seen = std::collections::BTreeMap::new();
    for row in r.records() {
        let row = row.unwrap();
        let stem = &row[LABEL_COLUMNS.iter().position(|c| *c == "depth").unwrap()];
        let same = std::fs::read(a.join("singles").join(stem)).unwrap()
            == std::fs::read(b.join("singles").join(stem)).unwrap();
        // a nominal frame of the mix is the frame of the nominal dataset; a plenoptic one is not
        assert_eq!(same, &row[col] == "nominal", "{stem}: {}", &row[col]);
        *seen.entry(row[col].to_owned()).or_insert(0) += 1;
    }
    assert_eq!(seen.len(), 2, "{seen:?}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.join("manifest.json")).unwrap()).unwrap();
    let mix = manifest["spec"]["variation"].as_array().unwrap();
    assert_eq!(mix.len(), 2);
    assert_eq!(mix[1]["profile"], "plenoptic");
    assert_eq!(mix[1]["fraction"], 0.5);
    assert!(mix[1]["sha256"].as_str().unwrap().len() == 64);
    for s in manifest["sequences"].as_array().unwrap() {
        assert!(["nominal", "plenoptic"].contains(&s["variation"].as_str().unwrap()));
    }
}
