//! tract reproduces the golden vectors recorded by onnxruntime at export, for every model file.

use nav_pipeline::inference::Stage;
use nav_pipeline::manifest::Manifest;

mod common;

use common::manifest;

#[test]
fn tract_matches_the_golden_vectors_of_every_model_file() {
    let m = manifest();
    for (name, spec) in &m.files {
        let name: &'static str = Box::leak(name.clone().into_boxed_str());
        let mut stage = Stage::load(name, &m, spec).unwrap();
        let mut npz =
            ndarray_npy::NpzReader::new(std::fs::File::open(m.resolve(&spec.golden)).unwrap())
                .unwrap();
        for (i, t) in spec.inputs.iter().enumerate() {
            let a: ndarray::ArrayD<f32> = npz.by_name(&t.name).unwrap();
            assert_eq!(a.shape(), &t.shape[..], "{name}: golden input {}", t.name);
            stage.input_mut(i).copy_from_slice(a.as_slice().unwrap());
        }
        let mut outs: Vec<Vec<f32>> = spec
            .outputs
            .iter()
            .map(|t| vec![0.0; t.shape.iter().product()])
            .collect();
        let mut views: Vec<&mut [f32]> = outs.iter_mut().map(|v| v.as_mut_slice()).collect();
        stage.run(&mut views).unwrap();
        for (t, got) in spec.outputs.iter().zip(&outs) {
            let want: ndarray::ArrayD<f32> = npz.by_name(&t.name).unwrap();
            let want = want.as_slice().unwrap();
            let worst = got
                .iter()
                .zip(want)
                .map(|(g, w)| (g - w).abs() / (1e-3 + w.abs()))
                .fold(0.0f32, f32::max);
            assert!(
                worst < 1e-3,
                "{name}: output {} differs from onnxruntime by {worst:e} (relative)",
                t.name
            );
        }
    }
}

#[test]
fn a_tampered_model_file_is_refused_by_name() {
    let m = manifest();
    let dir = tempfile::tempdir().unwrap();
    for f in m.files.values() {
        std::fs::copy(m.resolve(&f.file), dir.path().join(&f.file)).unwrap();
    }
    std::fs::copy(&m.path, dir.path().join("manifest.toml")).unwrap();
    let mut bytes = std::fs::read(dir.path().join("depth.onnx")).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0xFF;
    std::fs::write(dir.path().join("depth.onnx"), bytes).unwrap();
    let e = Manifest::load(&dir.path().join("manifest.toml"))
        .unwrap()
        .verify_files()
        .unwrap_err()
        .to_string();
    assert!(e.contains("depth.onnx") && e.contains("sha256"), "{e}");
    std::fs::copy(m.resolve("depth.onnx"), dir.path().join("depth.onnx")).unwrap();
    std::fs::remove_file(dir.path().join("rgb.onnx")).unwrap();
    let e = Manifest::load(&dir.path().join("manifest.toml"))
        .unwrap()
        .verify_files()
        .unwrap_err()
        .to_string();
    assert!(e.contains("rgb.onnx") && e.contains("not found"), "{e}");
}

#[test]
fn a_manifest_shape_that_the_onnx_file_does_not_declare_is_refused() {
    // the manifest's input shape replaces the file's when the model is loaded: a manifest edited
    // (or generated) for another resolution must not run the file at a shape it was not made for
    let m = manifest();
    let dir = tempfile::tempdir().unwrap();
    for f in m.files.values() {
        std::fs::copy(m.resolve(&f.file), dir.path().join(&f.file)).unwrap();
    }
    if let Some(t) = &m.target {
        std::fs::copy(m.resolve(&t.file), dir.path().join(&t.file)).unwrap();
    }
    let text = std::fs::read_to_string(&m.path)
        .unwrap()
        .replace("shape = [1, 3, 140, 202]", "shape = [1, 3, 140, 204]")
        .replace("image = [281, 405]", "image = [281, 409]");
    std::fs::write(dir.path().join("manifest.toml"), text).unwrap();
    let edited = Manifest::load(&dir.path().join("manifest.toml")).unwrap();
    let e = nav_pipeline::inference::Stage::load("rgb", &edited, &edited.files["rgb"])
        .map(drop)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("rgb.onnx") && e.contains("declared [1, 3, 140, 202]") && e.contains("204"),
        "{e}"
    );
    // the committed manifest agrees with its files
    nav_pipeline::inference::Stage::load("rgb", &m, &m.files["rgb"]).unwrap();
}
