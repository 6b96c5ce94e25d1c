//! The placement: what a render of the placed model shows, and the same bits as placing per face.

use super::*;

#[test]
fn a_closed_model_drawn_without_its_back_faces_shows_the_same_pixels() {
    let model = cuboid(0.07, 0.05, 0.04);
    assert!(model.closed.iter().all(|c| *c));
    let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
    let (r, t) = truth();
    for (deg, m) in [(0.0, 0.0), (20.0, 0.03), (75.0, 0.1)] {
        let (r, t) = perturbed(&r, &t, deg, m);
        refiner.placed.place(&refiner.model, &r, &t);
        let (mut all, mut culled) = (Raster::new(k()), Raster::new(k()));
        all.render(k(), &refiner.placed.faces_cam, None);
        culled.render(k(), &refiner.placed.faces_cam, Some(&refiner.placed.drawn));
        let (mut drawn, mut front_pixels) = (0, 0);
        for y in 0..H {
            for x in 0..W {
                let f = all.face_at(x as i64, y as i64);
                drawn += usize::from(f != raster::NO_FACE);
                front_pixels +=
                    usize::from(f != raster::NO_FACE && refiner.placed.front[f as usize]);
                assert_eq!(
                    (culled.face_at(x as i64, y as i64), culled.depth_at(x, y)),
                    (f, all.depth_at(x, y)),
                    "pixel {x}, {y} at {deg}°"
                );
            }
        }
        assert!(
            drawn > 1000 && drawn == front_pixels,
            "{drawn} {front_pixels}"
        );
    }
}

#[test]
fn placing_each_distinct_vertex_once_gives_every_face_and_edge_the_same_bits() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/flight/target.ply");
    let model = TargetModel::load(&path, 25.0).unwrap();
    let (faces, edges) = (model.faces.clone(), model.edges.clone());
    let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
    // the corners the faces share are placed once, not once a face
    assert!(
        refiner.placed.distinct_vertices() < faces.len(),
        "{} distinct vertices for {} faces",
        refiner.placed.distinct_vertices(),
        faces.len()
    );
    let r = Rotation3::from_euler_angles(0.3, -1.1, 2.4);
    let t = Vector3::new(0.04, -0.03, 1.7);
    refiner.placed.place(&refiner.model, &r, &t);
    for (i, f) in faces.iter().enumerate() {
        for (c, p) in f.iter().enumerate() {
            let placed = r * p + t;
            assert_eq!(
                refiner.placed.faces_cam[i][c].map(f64::to_bits),
                placed.map(f64::to_bits),
                "face {i} corner {c}"
            );
        }
    }
    for (i, e) in edges.iter().enumerate() {
        assert_eq!(
            refiner.placed.ends_cam[i].map(|p| p.map(f64::to_bits)),
            [r * e.a + t, r * e.b + t].map(|p| p.map(f64::to_bits)),
            "edge {i}"
        );
    }
}

#[test]
fn the_flight_target_drawn_without_hidden_faces_shows_the_same_surface() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/flight/target.ply");
    let model = TargetModel::load(&path, 25.0).unwrap();
    // the bus, panels and instruments are closed parts; one open part is always drawn
    let closed = model.closed.iter().filter(|c| **c).count();
    assert!(
        closed > model.faces.len() * 9 / 10,
        "{closed} of {}",
        model.faces.len()
    );
    assert!(closed < model.faces.len());
    let mut refiner = Refiner::new(cfg(true, true), model, GRIDS);
    for i in 0..12 {
        let a = i as f64;
        let r = Rotation3::from_euler_angles(0.5 * a, 1.3 * a, 0.7 * a);
        let t = Vector3::new(0.02 * (a - 6.0), 0.01 * (3.0 - a), 1.5 + 0.1 * a);
        refiner.placed.place(&refiner.model, &r, &t);
        let (mut all, mut culled) = (Raster::new(k()), Raster::new(k()));
        all.render(k(), &refiner.placed.faces_cam, None);
        culled.render(k(), &refiner.placed.faces_cam, Some(&refiner.placed.drawn));
        for y in 0..H {
            for x in 0..W {
                // the same depth everywhere; another face only where two are equally near
                // (the common edge of two parts)
                assert_eq!(
                    culled.depth_at(x, y),
                    all.depth_at(x, y),
                    "{x}, {y} pose {i}"
                );
            }
        }
    }
}
