use super::*;
use crate::variation::effects::Distortion;

#[test]
fn every_built_in_profile_reads_and_only_nominal_is_empty() {
    for (name, _) in BUILTIN {
        let p = Profile::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(p.name, name, "the file's name matches its file");
        assert_eq!(p.source, "built-in");
        assert_eq!(p.is_nominal(), name == "nominal", "{name}");
    }
    // the files in deploy/variations are what is compiled in
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/variations");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    let mut built_in: Vec<String> = BUILTIN.iter().map(|b| b.0.to_owned()).collect();
    built_in.sort();
    assert_eq!(on_disk, built_in);
    for (name, text) in BUILTIN {
        let file = Profile::load(dir.join(format!("{name}.toml")).to_str().unwrap()).unwrap();
        assert_eq!(file.sha256, crate::hil::sha256_hex(text.as_bytes()));
        assert_eq!(
            file.ranges().collect::<Vec<_>>(),
            Profile::load(name).unwrap().ranges().collect::<Vec<_>>()
        );
    }
}

fn refused(text: &str) -> String {
    Profile::parse(text, "mine", "/p/mine.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_profiles_are_refused_naming_the_file_the_key_and_the_value() {
    let e = refused("[light]\nambient = [0.5, 2.0]\n");
    assert!(
        e.contains("/p/mine.toml") && e.contains("light.ambient") && e.contains("[0.5, 2.0]"),
        "{e}"
    );
    let e = refused("[light]\nambiant = 0.1\n");
    assert!(
        e.contains("light.ambiant") && e.contains("unknown key"),
        "{e}"
    );
    let e = refused("[optics]\nk1 = [0.2, -0.2]\n");
    assert!(e.contains("optics.k1") && e.contains("lo above hi"), "{e}");
    let e = refused("[optics]\nk1 = \"big\"\n");
    assert!(e.contains("optics.k1") && e.contains("\"big\""), "{e}");
    let e = refused("[optics]\nk1 = [1, 2, 3]\n");
    assert!(e.contains("number or [lo, hi]"), "{e}");
    let e = refused("[depth]\nsigma_gain = nan\n");
    assert!(e.contains("depth.sigma_gain") && e.contains("nan"), "{e}");
    let e = refused("flare = 0.3\n");
    assert!(e.contains("flare") && e.contains("unknown key"), "{e}");
    let e = refused("name = \"a b/c\"\n");
    assert!(e.contains("name") && e.contains("a b/c"), "{e}");
    let e = refused("[depth]\nplanes = 100\nplanes_near_m = 5\nplanes_far_m = 2\n");
    assert!(e.contains("planes_near_m"), "{e}");
    let e = refused("[light\n");
    assert!(e.contains("/p/mine.toml"), "{e}");
    let e = Profile::load("no-such-profile").unwrap_err().to_string();
    assert!(
        e.contains("no-such-profile") && e.contains("harsh-light"),
        "{e}"
    );
}

#[test]
fn a_profile_file_is_read_from_its_path_and_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dim.toml");
    std::fs::write(&p, "description = \"dim\"\n[light]\nexposure_ev = -3\n").unwrap();
    let prof = Profile::load(p.to_str().unwrap()).unwrap();
    assert_eq!(prof.name, "dim", "the stem names a profile without `name`");
    assert_eq!(prof.sample(1).get("light.exposure_ev"), Some(-3.0));
    let big = dir.path().join("big.toml");
    std::fs::write(&big, vec![b'#'; (1 << 20) + 10]).unwrap();
    let e = Profile::load(big.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("big.toml") && e.contains("longer than"), "{e}");
}

#[test]
fn samples_are_seeded_inside_their_ranges_and_per_axis_keys_draw_each_axis() {
    let p = Profile::load("miscalibrated").unwrap();
    let a = p.sample(7);
    assert_eq!(a, p.sample(7), "the same seed draws the same values");
    assert_ne!(a.values, p.sample(8).values, "another seed other values");
    let pp = a.axes("calibration.principal_point_px").unwrap();
    assert!(pp[0] != pp[1] && pp[2] == 0.0, "{pp:?}");
    let off = a.axes("calibration.depth_offset_m").unwrap();
    assert!(off.iter().all(|v| v.abs() <= 0.01) && off[0] != off[2]);
    for seed in 0..200 {
        let s = Profile::load("harsh-light").unwrap().sample(seed);
        let phase = s.get("light.sun_phase_deg").unwrap();
        assert!((70.0..=165.0).contains(&phase));
    }
    // a key's draw does not depend on which other keys the profile has
    let one = Profile::parse("[light]\nambient = [0, 0.5]\n", "x", "built-in").unwrap();
    let two = Profile::parse(
        "[light]\nambient = [0, 0.5]\nflare = [0, 1]\n",
        "x",
        "built-in",
    )
    .unwrap();
    assert_eq!(
        one.sample(3).get("light.ambient"),
        two.sample(3).get("light.ambient")
    );
    let meta = p.metadata(&a);
    assert_eq!(meta["variation"], "miscalibrated");
    assert_eq!(meta["variation_sha256"], p.sha256);
    assert!(meta.contains_key("variation.calibration.depth_offset_m.z"));
    assert!(meta.contains_key("variation.calibration.focal_error"));
}

#[test]
fn a_mix_needs_fractions_that_add_up_and_keeps_them() {
    let m = Mix::parse("nominal:0.5,harsh-light:0.25,plenoptic:0.25").unwrap();
    let mut counts = BTreeMap::new();
    for i in 0..4000 {
        *counts.entry(m.pick(5, i).name.clone()).or_insert(0) += 1;
    }
    assert!((1850..2150).contains(&counts["nominal"]), "{counts:?}");
    assert!((880..1120).contains(&counts["plenoptic"]), "{counts:?}");
    assert_eq!(m.pick(5, 17), m.pick(5, 17));
    assert_eq!(Mix::parse("optics").unwrap().parts[0].1, 1.0);
    for (spec, needle) in [
        ("nominal:0.5,optics:0.4", "add up to 0.9"),
        ("nominal,optics:0.5", "needs a fraction"),
        ("nominal:x", "not a number"),
        ("nominal:-1,optics:2", "must be in (0, 1]"),
        ("nominal:0.5,nope:0.5", "nope"),
    ] {
        let e = Mix::parse(spec).unwrap_err().to_string();
        assert!(e.contains(needle), "{spec}: {e}");
    }
}

#[test]
fn distortion_inverts_within_a_thousandth_of_a_pixel() {
    let d = Distortion::of(
        &Profile::parse(
            "[optics]\nk1 = 0.6\nk2 = -3\np1 = 0.002\np2 = -0.002\n",
            "d",
            "built-in",
        )
        .unwrap()
        .sample(0),
    )
    .unwrap();
    let f = 1278.0;
    for (x, y) in [(0.0, 0.0), (0.15, -0.1), (-0.16, 0.11), (0.05, 0.09)] {
        let (xd, yd) = d.apply(x, y);
        let (xi, yi) = d.invert(xd, yd);
        assert!(
            ((xi - x) * f).abs() < 1e-3 && ((yi - y) * f).abs() < 1e-3,
            "({x}, {y}) → ({xd}, {yd}) → ({xi}, {yi})"
        );
    }
    assert!(Distortion::of(&Profile::nominal().sample(0)).is_none());
}
