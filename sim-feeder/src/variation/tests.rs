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
        assert_eq!(file.sha256, crate::files::sha256_hex(text.as_bytes()));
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

fn sample(text: &str) -> Sample {
    Profile::parse(text, "t", "built-in").unwrap().sample(9)
}

fn small_camera() -> crate::camera::Intrinsics {
    crate::camera::Intrinsics {
        width: 41,
        height: 31,
        fx: 100.0,
        fy: 100.0,
        cx: 20.0,
        cy: 15.0,
    }
}

#[test]
fn vignetting_darkens_the_corners_by_its_amount_and_leaves_the_centre() {
    let k = small_camera();
    let mut img = vec![[0.5f32; 3]; k.pixels()];
    effects::vignette(&mut img, &k, 0.3);
    assert_eq!(img[15 * 41 + 20], [0.5; 3]);
    assert!((img[0][0] - 0.35).abs() < 1e-6, "{:?}", img[0]);
    assert!(img[15 * 41][0] > img[0][0] && img[15 * 41][0] < 0.5);
}

#[test]
fn bloom_spreads_the_light_above_full_scale_and_keeps_the_energy() {
    let k = small_camera();
    let mut img = vec![[0.1f32; 3]; k.pixels()];
    img[15 * 41 + 20] = [20.0; 3];
    let before: f32 = img.iter().map(|c| c[0]).sum();
    let mut scratch = vec![[0.0f32; 3]; k.pixels()];
    effects::bloom(&mut img, &mut scratch, &k, 0.5, 2.0);
    let after: f32 = img.iter().map(|c| c[0]).sum();
    assert!((after - before).abs() < 1e-3 * before, "{before} → {after}");
    assert!(img[15 * 41 + 20][0] < 20.0 && img[15 * 41 + 20][0] > 1.0);
    assert!(img[15 * 41 + 22][0] > 0.2, "the neighbourhood glows");
    // nothing above full scale: nothing changes
    let mut flat = vec![[0.7f32; 3]; k.pixels()];
    effects::bloom(&mut flat, &mut scratch, &k, 0.5, 2.0);
    assert!(flat.iter().all(|c| *c == [0.7; 3]));
}

#[test]
fn motion_blur_smears_along_the_image_motion_over_the_exposure() {
    let k = small_camera();
    let mut img = vec![[0.0f32; 3]; k.pixels()];
    img[15 * 41 + 20] = [1.0; 3];
    let mut out = vec![[0.0f32; 3]; k.pixels()];
    // 0.5 m/s across at 5 m over 0.1 s: 1 cm, 1 px per cm at f = 100 → about 1 px; make it 8 px
    let m = effects::FrameMotion {
        position: nalgebra::Vector3::new(0.0, 0.0, 1.0),
        velocity: nalgebra::Vector3::new(0.8, 0.0, 0.0),
    };
    assert!(effects::motion_blur(&img, &mut out, &k, &m, 0.1));
    let row: Vec<f32> = (0..41).map(|u| out[15 * 41 + u][0]).collect();
    let lit = row.iter().filter(|&&v| v > 1e-4).count();
    assert!((7..=11).contains(&lit), "{lit} pixels lit: {row:?}");
    assert!(out[14 * 41 + 20][0] < 1e-6, "nothing across the motion");
    let total: f32 = out.iter().map(|c| c[0]).sum();
    assert!((total - 1.0).abs() < 0.05, "{total}");
    // standing still: no blur
    let still = effects::FrameMotion {
        velocity: nalgebra::Vector3::zeros(),
        ..m
    };
    assert!(!effects::motion_blur(&img, &mut out, &k, &still, 0.1));
}

#[test]
fn stray_light_comes_from_the_side_of_the_sun_and_only_from_a_sun_in_front() {
    let k = small_camera();
    let mut img = vec![[0.0f32; 3]; k.pixels()];
    // 15° to the right of the boresight, just outside this camera's 23° field
    let sun = nalgebra::Vector3::new(15f64.to_radians().sin(), 0.0, 15f64.to_radians().cos());
    effects::flare(&mut img, &k, &sun, 0.2);
    let (left, right) = (img[15 * 41][0], img[15 * 41 + 40][0]);
    assert!(
        right > left && right > 0.1 && right <= 0.2 + 1e-6,
        "{left} {right}"
    );
    let mut dark = vec![[0.0f32; 3]; k.pixels()];
    effects::flare(&mut dark, &k, &-sun, 0.2);
    assert!(
        dark.iter().all(|c| *c == [0.0; 3]),
        "a sun behind the camera"
    );
}

#[test]
fn depth_errors_bias_scale_and_quantise_to_virtual_depth_planes() {
    let fx = effects::DepthEffects::of(&sample(
        "[depth]\nplanes = 10\nplanes_near_m = 1\nplanes_far_m = 4\nbias_per_m2 = 0.01\n",
    ))
    .unwrap();
    // 1/z in steps of (1 - 1/4) / 10 = 0.075 from 0.25
    for z in [1.1f32, 2.0, 2.7, 3.9] {
        let d = fx.finish(z, z);
        let q = (1.0 / d - 0.25) / 0.075;
        assert!((q - q.round()).abs() < 1e-3, "{z} → {d}");
        assert!((d - (z + 0.01 * z * z)).abs() < 0.075 * d * d, "{z} → {d}");
    }
    assert_eq!(
        fx.finish(9.0, 9.0),
        4.0,
        "beyond the far plane: the far plane"
    );
    assert_eq!(
        fx.finish(0.2, 0.2),
        1.0,
        "nearer than the near plane: the near plane"
    );
    let scale = effects::DepthEffects::of(&sample("[calibration]\ndepth_scale = 0.02\n")).unwrap();
    assert!((scale.finish(2.0, 2.0) - 2.04).abs() < 1e-6);
}

#[test]
fn the_true_camera_has_the_drawn_focal_and_principal_point_errors() {
    let k = small_camera();
    let s = sample("[calibration]\nfocal_error = 0.02\nprincipal_point_px = [-3, 3]\n");
    let t = effects::true_intrinsics(&s, &k, &k);
    assert!((t.fx - 102.0).abs() < 1e-9 && (t.fy - 102.0).abs() < 1e-9);
    let [dx, dy, _] = s.axes("calibration.principal_point_px").unwrap();
    assert!((t.cx - 20.0 - dx).abs() < 1e-9 && (t.cy - 15.0 - dy).abs() < 1e-9);
    assert!(dx.abs() <= 3.0 && dy.abs() <= 3.0 && dx != dy);
    assert_eq!(
        effects::true_intrinsics(&Profile::nominal().sample(1), &k, &k),
        k
    );
}

#[test]
fn the_target_gains_an_appendage_loses_a_part_or_has_one_moved() {
    let base = crate::target::mockup();
    let (m, done) = target::varied_mesh(
        &base,
        &sample("[target]\nappendage = 1\nappendage_length = 2\n"),
    )
    .unwrap();
    assert!(
        m.triangles.len() == base.triangles.len() + 24,
        "a boom and a panel, 12 each"
    );
    assert!(done.iter().any(|(k, _)| k == "appendage"));
    let reach = |m: &crate::mesh::Mesh| {
        m.triangles
            .iter()
            .flat_map(|t| t.p.iter())
            .map(|p| p.x.abs().max(p.y.abs()))
            .fold(0.0, f64::max)
    };
    assert!(reach(&m) > reach(&base) * 1.5, "it reaches out");
    let (m, done) = target::varied_mesh(&base, &sample("[target]\nmissing_part = 1\n")).unwrap();
    assert!(m.triangles.len() < base.triangles.len() && done[0].0 == "missing_part");
    let (m, done) = target::varied_mesh(
        &base,
        &sample("[target]\nmoved_part = 1\nmoved_part_m = 0.01\n"),
    )
    .unwrap();
    assert_eq!(m.triangles.len(), base.triangles.len());
    let moved = m
        .triangles
        .iter()
        .zip(&base.triangles)
        .filter(|(a, b)| (a.p[0] - b.p[0]).norm() > 0.0099)
        .count();
    assert!(moved > 0 && done[0].0 == "moved_part", "{moved}");
    assert!(target::varied_mesh(&base, &Profile::nominal().sample(1)).is_none());
}
