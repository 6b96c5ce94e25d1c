//! The z-buffer against a per-pixel reference.

use super::*;

#[test]
fn the_nearest_face_wins_and_the_window_is_cleared() {
    let k = Pinhole {
        fx: 100.0,
        fy: 100.0,
        cx: 20.0,
        cy: 20.0,
        width: 41,
        height: 41,
    };
    let square = |z: f64, s: f64| {
        let v = |x: f64, y: f64| Vector3::new(x * s, y * s, z);
        [
            [v(-1., -1.), v(1., -1.), v(1., 1.)],
            [v(-1., -1.), v(1., 1.), v(-1., 1.)],
        ]
    };
    let mut r = Raster::new(k);
    let far = square(2.0, 0.3);
    let near = square(1.0, 0.05);
    let faces = [far[0], far[1], near[0], near[1]];
    r.render(k, &faces, None);
    // the centre sees the near square (faces 2, 3), the far one around it
    assert!(matches!(r.face_at(20, 20), 2 | 3));
    assert!(matches!(r.face_at(20, 6), 0 | 1));
    assert_eq!(r.face_at(0, 0), NO_FACE);
    assert!((r.depth_at(20, 20) - 1.0).abs() < 1e-6);
    // far square spans ±15 px about the centre
    assert_eq!(r.window, [5, 36, 5, 36]);
    r.render(k, &faces[2..], None);
    assert_eq!(r.face_at(20, 6), NO_FACE, "the last window was cleared");
    assert_eq!(r.window, [15, 26, 15, 26]);
}

/// The reference the render must equal: every pixel of a face's bounding box tested with
/// [`edge`], the nearest face kept.
fn per_pixel(k: Pinhole, faces: &[[Vector3<f64>; 3]]) -> (Vec<f32>, Vec<u32>) {
    let mut inv_depth = vec![0.0f32; k.width * k.height];
    let mut face = vec![NO_FACE; k.width * k.height];
    for (id, tri) in faces.iter().enumerate() {
        let p = tri.map(|v| screen(&k, &v));
        let area = edge(p[0], p[1], p[2]);
        if tri.iter().any(|v| v.z < NEAR_M) || area.abs() < 1e-12 {
            continue;
        }
        let s = area.signum();
        let n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
        for y in 0..k.height {
            for x in 0..k.width {
                let q = (x as f64, y as f64);
                let inside = [(1, 2), (2, 0), (0, 1)]
                    .iter()
                    .all(|&(a, b)| s * edge(p[a], p[b], q) >= 0.0);
                let ray = Vector3::new((q.0 - k.cx) / k.fx, (q.1 - k.cy) / k.fy, 1.0);
                let iz = ((n.x * ray.x + (n.y * ray.y + n.z)) * (1.0 / n.dot(&tri[0]))) as f32;
                let i = y * k.width + x;
                if inside && iz > inv_depth[i] {
                    inv_depth[i] = iz;
                    face[i] = id as u32;
                }
            }
        }
    }
    (inv_depth, face)
}

#[test]
fn rows_as_runs_draw_what_a_per_pixel_test_draws() {
    let k = Pinhole {
        fx: 300.0,
        fy: 300.0,
        cx: 40.0,
        cy: 30.0,
        width: 81,
        height: 61,
    };
    // triangles of every size and orientation, slivers, horizontal and vertical edges,
    // vertices on pixel centres and off the grid
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut faces = Vec::new();
    for i in 0..400 {
        let c = Vector3::new(
            uniform() * 0.4 - 0.2,
            uniform() * 0.3 - 0.15,
            1.0 + uniform(),
        );
        let size = [0.002, 0.02, 0.2][i % 3];
        let mut v = [0; 3]
            .map(|_| c + Vector3::new(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5) * size);
        match i % 5 {
            // a horizontal edge, a vertical one, on pixel centres
            0 => v[1].y = v[0].y * v[1].z / v[0].z,
            1 => v[1].x = v[0].x * v[1].z / v[0].z,
            2 => {
                for p in &mut v {
                    p.x = ((p.x / p.z * k.fx).round()) / k.fx * p.z;
                    p.y = ((p.y / p.z * k.fy).round()) / k.fy * p.z;
                }
            }
            _ => {}
        }
        faces.push(v);
    }
    // on this grid and on one of half its resolution (the depth map's)
    for (k, n) in [k, k.scaled_to(41, 31)]
        .into_iter()
        .flat_map(|k| [1, 7, faces.len()].map(|n| (k, n)))
    {
        let mut r = Raster::new(k);
        r.render(k, &faces[..n], None);
        let (inv_depth, face) = per_pixel(k, &faces[..n]);
        assert_eq!(r.face, face, "{n} faces, {}×{}", k.width, k.height);
        assert_eq!(
            r.inv_depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
            inv_depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
        );
    }
}
