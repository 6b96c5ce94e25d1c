use super::*;
use crate::frame::tests::good;

#[test]
fn pixel_content_faults() {
    let (h, n) = good();
    let mut payload = vec![0u8; n];
    let k = RgbCoeffs::new(&RgbNorm {
        image: None,
        downsample: 1,
        scale: 1.0 / 255.0,
        mean: [0.0; 3],
        std: [1.0; 3],
    });
    let lim = ContentLimits {
        min_valid_depth: 10,
        blank_spread_dn: 2,
        max_depth_m: 100.0,
    };
    let mut out = vec![0f32; 405 * 281 * 3];
    assert_eq!(
        preprocess_rgb(&payload, &h.rgb, &k, &lim, &mut out),
        Err(FrameFault::ImageBlank { min: 0, max: 0 })
    );
    payload[99] = 200; // pixel 33, red
    assert_eq!(preprocess_rgb(&payload, &h.rgb, &k, &lim, &mut out), Ok(()));
    assert!(
        (out[33] - 200.0 / 255.0).abs() < 1e-6,
        "pixel 33's red channel"
    );
    let dn = DepthNorm {
        image: None,
        downsample: 1,
        scale: 0.5,
        invalid_value: 0.0,
    };
    let mut d = vec![0f32; 203 * 141];
    assert_eq!(
        preprocess_depth(&payload, &h.depth, &dn, &lim, &mut d),
        Err(FrameFault::DepthEmpty {
            valid: 0,
            needed: 10
        })
    );
    let off = h.depth.offset as usize;
    for i in 0..20 {
        payload[off + 4 * i..off + 4 * i + 4].copy_from_slice(&2.0f32.to_le_bytes());
    }
    assert_eq!(
        preprocess_depth(&payload, &h.depth, &dn, &lim, &mut d),
        Ok(())
    );
    assert_eq!((d[0], d[25]), (1.0, 0.0));
    payload[off + 40..off + 44].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = preprocess_depth(&payload, &h.depth, &dn, &lim, &mut d).unwrap_err();
    assert_eq!(e.reason(), NAV_REJECT_DEPTH_NOT_FINITE);
    assert_eq!(e.to_string(), "depth pixel 10 is NaN");
}

#[test]
fn two_by_two_reductions_are_the_block_mean_and_the_block_max() {
    // a 5x3 RGB plane (odd sizes: the last column and row are dropped) and a 5x3 depth map
    let rgb = ImagePlane {
        offset: 0,
        width: 5,
        height: 3,
        stride: 15,
        format: NAV_PIXEL_FORMAT_RGB8,
        reserved: 0,
    };
    let depth = ImagePlane {
        offset: 48,
        width: 5,
        height: 3,
        stride: 20,
        format: NAV_PIXEL_FORMAT_DEPTH_F32,
        reserved: 0,
    };
    let mut payload = vec![0u8; 48 + 60];
    for (i, v) in payload[..45].iter_mut().enumerate() {
        *v = (i * 5) as u8;
    }
    let d = [
        1.0f32, 0.0, 2.0, 4.0, 9.0, 0.0, 3.0, 0.0, 0.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0,
    ];
    for (i, v) in d.iter().enumerate() {
        payload[48 + 4 * i..48 + 4 * i + 4].copy_from_slice(&v.to_le_bytes());
    }
    let lim = ContentLimits {
        min_valid_depth: 1,
        blank_spread_dn: 0,
        max_depth_m: 100.0,
    };
    let k = RgbCoeffs::new(&RgbNorm {
        image: None,
        downsample: 2,
        scale: 1.0,
        mean: [0.0; 3],
        std: [1.0; 3],
    });
    let mut out = vec![0f32; 3 * 2];
    preprocess_rgb(&payload, &rgb, &k, &lim, &mut out).unwrap();
    // red of output (0, 0): bytes 0, 3 (row 0) and 15, 18 (row 1), times 5
    assert_eq!(out[0], (0.0 + 15.0 + 75.0 + 90.0) / 4.0);
    // green of output (1, 0): bytes 7, 10, 22, 25
    assert_eq!(out[2 + 1], (35.0 + 50.0 + 110.0 + 125.0) / 4.0);
    let n = DepthNorm {
        image: None,
        downsample: 2,
        scale: 0.5,
        invalid_value: 0.0,
    };
    let mut dout = vec![0f32; 2];
    preprocess_depth(&payload, &depth, &n, &lim, &mut dout).unwrap();
    assert_eq!(dout, vec![3.0 * 0.5, 4.0 * 0.5]);
}

/// A fixed sequence of pseudo-random values (a 64-bit LCG), for test planes.
fn lcg(mut state: u64) -> impl FnMut() -> u64 {
    move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        state
    }
}

#[test]
fn the_rgb_pass_is_the_block_mean_through_the_tables_bit_for_bit() {
    let lim = ContentLimits {
        min_valid_depth: 0,
        blank_spread_dn: 0,
        max_depth_m: 50.0,
    };
    let mut next = lcg(0x2545_F491_4F6C_DD1D);
    let mut byte = move || (next() >> 56) as u8;
    // odd sizes (the last column and row dropped), padded strides, 2×2 and 1×1 blocks
    for (w, h, ds) in [
        (405, 281, 2),
        (513, 5, 2),
        (516, 4, 2),
        (7, 3, 2),
        (9, 4, 1),
    ] {
        let norm = RgbNorm {
            image: None,
            downsample: ds,
            scale: 1.0 / 255.0,
            mean: [0.485, 0.456, 0.406],
            std: [0.229, 0.224, 0.225],
        };
        let k = RgbCoeffs::new(&norm);
        let stride = 3 * w + 5;
        let plane = ImagePlane {
            offset: 7,
            width: w as u32,
            height: h as u32,
            stride: stride as u32,
            format: NAV_PIXEL_FORMAT_RGB8,
            reserved: 0,
        };
        let payload: Vec<u8> = (0..7 + stride * h).map(|_| byte()).collect();
        let (ow, oh) = (w / ds, h / ds);
        let mut out = vec![f32::NAN; 3 * ow * oh];
        preprocess_rgb(&payload, &plane, &k, &lim, &mut out).unwrap();
        for (c, y, x) in
            (0..3).flat_map(|c| (0..oh).flat_map(move |y| (0..ow).map(move |x| (c, y, x))))
        {
            let sum: usize = (0..ds * ds)
                .map(|i| {
                    let (py, px) = (y * ds + i / ds, x * ds + i % ds);
                    payload[7 + py * stride + 3 * px + c] as usize
                })
                .sum();
            let want =
                ((sum as f64 / (ds * ds) as f64 * norm.scale - norm.mean[c]) / norm.std[c]) as f32;
            assert_eq!(
                out[(c * oh + y) * ow + x].to_bits(),
                want.to_bits(),
                "{w}x{h}, channel {c}, block ({x}, {y})"
            );
        }
    }
}

/// The depth pass, written pixel by pixel: the block maximum of the pixels inside whole
/// blocks, the count of valid pixels, the first implausible pixel in scan order.
fn depth_reference(
    d: &[f32],
    (w, h): (usize, usize),
    n: &DepthNorm,
    lim: &ContentLimits,
) -> Result<Vec<f32>, FrameFault> {
    let ds = n.downsample.max(1);
    let (ow, oh) = (w / ds, h / ds);
    let mut out = vec![0f32; ow * oh];
    let mut valid = 0;
    for (i, &v) in d.iter().enumerate() {
        if !(v.is_finite() && (0.0..=lim.max_depth_m).contains(&v)) {
            return Err(FrameFault::DepthNotFinite {
                index: i as u32,
                value: v,
            });
        }
        valid += u32::from(v != NAV_DEPTH_INVALID);
        let (ox, oy) = (i % w / ds, i / w / ds);
        if ox < ow && oy < oh {
            out[oy * ow + ox] = out[oy * ow + ox].max(v);
        }
    }
    if valid < lim.min_valid_depth {
        return Err(FrameFault::DepthEmpty {
            valid,
            needed: lim.min_valid_depth,
        });
    }
    Ok(out
        .into_iter()
        .map(|v| {
            if v == NAV_DEPTH_INVALID {
                n.invalid_value as f32
            } else {
                v * n.scale as f32
            }
        })
        .collect())
}

#[test]
fn the_depth_pass_is_the_pixel_by_pixel_reduction_bit_for_bit() {
    let lim = ContentLimits {
        min_valid_depth: 4,
        blank_spread_dn: 0,
        max_depth_m: 50.0,
    };
    let mut random = lcg(0x9E37_79B9_7F4A_7C15);
    let mut next = move || (random() >> 40) as u32;
    for (w, h, ds) in [
        (5, 3, 2),
        (7, 8, 3),
        (203, 141, 2),
        (203, 141, 1),
        (9, 9, 4),
    ] {
        let n = DepthNorm {
            image: None,
            downsample: ds,
            scale: 0.26,
            invalid_value: -1.0,
        };
        // rows padded to a stride, after 12 bytes of something else
        let stride = 4 * w + 8;
        let plane = ImagePlane {
            offset: 12,
            width: w as u32,
            height: h as u32,
            stride: stride as u32,
            format: NAV_PIXEL_FORMAT_DEPTH_F32,
            reserved: 0,
        };
        // a third invalid, the rest 0.1–50 m, with -0.0 (a valid depth that is not > 0)
        let mut d: Vec<f32> = (0..w * h)
            .map(|_| match next() % 3 {
                0 => NAV_DEPTH_INVALID,
                _ => 0.1 + (next() % 49_900) as f32 * 1e-3,
            })
            .collect();
        d[w * h / 2] = -0.0;
        let write = |d: &[f32]| {
            let mut payload = vec![0xAAu8; 12 + stride * h];
            for (i, v) in d.iter().enumerate() {
                let at = 12 + (i / w) * stride + 4 * (i % w);
                payload[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
            payload
        };
        let mut out = vec![f32::NAN; (w / ds) * (h / ds)];
        let got = preprocess_depth(&write(&d), &plane, &n, &lim, &mut out).map(|_| out.clone());
        let want = depth_reference(&d, (w, h), &n, &lim);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            got.as_deref().map(bits),
            want.as_deref().map(bits),
            "{w}x{h}, blocks of {ds}"
        );
        // implausible pixels late in a row and early in the next: the first one is named
        for (at, bad) in [(w * h - 1, f32::INFINITY), (w + 1, 51.0), (w - 1, f32::NAN)] {
            d[at] = bad;
            let got = preprocess_depth(&write(&d), &plane, &n, &lim, &mut out);
            let want = depth_reference(&d, (w, h), &n, &lim);
            assert_eq!(
                format!("{got:?}"),
                format!("{:?}", want.map(|_| ())),
                "{w}x{h}: pixel {at} = {bad}"
            );
        }
    }
}
