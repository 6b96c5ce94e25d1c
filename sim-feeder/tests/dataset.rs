//! `sim-feeder dataset`: deterministic by seed, independent of the thread count, labels
//! consistent with the conventions of DESIGN §4.

use std::collections::BTreeMap;
use std::path::Path;

use sim_feeder::dataset::{DatasetSpec, LABEL_COLUMNS, write_dataset};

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
    assert_eq!(write_dataset(&a, &spec, 1, false, true).unwrap(), 18);
    write_dataset(&b, &spec, 2, false, true).unwrap();
    write_dataset(
        &c,
        &DatasetSpec {
            seed: 10,
            ..spec.clone()
        },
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
        write_dataset(&a, &spec, 1, false, true)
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
