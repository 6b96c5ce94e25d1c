use super::*;
use crate::manifest::{DepthNorm, RgbNorm};
use crate::preprocess::{ContentLimits, RgbCoeffs, preprocess_depth, preprocess_rgb};
use proptest::prelude::*;

const GEO: Geometry = Geometry {
    rgb_width: 405,
    rgb_height: 281,
    depth_width: 203,
    depth_height: 141,
    intrinsics: None,
};

/// A header of the default geometry and its payload length.
pub(crate) fn good() -> (FrameHeader, usize) {
    let l = nav_ipc::FrameLayout::new(405, 281, 203, 141).unwrap();
    (
        l.header(3, 1000, [1278.0, 1278.0, 202.0, 140.0], 0),
        l.payload_len as usize,
    )
}

#[test]
fn the_contract_layout_passes_and_each_fault_is_named() {
    let (h, n) = good();
    assert_eq!(check_header(&h, n, &GEO), Ok(()));
    let mut v = h;
    v.layout_version = 9;
    assert_eq!(
        check_header(&v, n, &GEO).unwrap_err().reason(),
        NAV_REJECT_LAYOUT_VERSION
    );
    let mut g = h;
    g.rgb.width = 320;
    let e = check_header(&g, n, &GEO).unwrap_err();
    assert_eq!(e.reason(), NAV_REJECT_GEOMETRY);
    assert_eq!(
        e.to_string(),
        "rgb plane 320x281 format 1, the model needs 405x281 format 1"
    );
    assert_eq!(
        check_header(&h, n - 8, &GEO).unwrap_err().reason(),
        NAV_REJECT_PAYLOAD_SIZE
    );
    let mut o = h;
    o.depth.offset = 4;
    assert_eq!(
        check_header(&o, n, &GEO).unwrap_err().reason(),
        NAV_REJECT_PAYLOAD_SIZE
    );
    let mut a = h;
    a.depth.offset += 2;
    assert_eq!(
        check_header(&a, n, &GEO).unwrap_err().reason(),
        NAV_REJECT_PAYLOAD_SIZE
    );
    for (k, bad) in [
        (0, f32::NAN),
        (1, f32::INFINITY),
        (2, f32::NAN),
        (0, 0.0),
        (1, -5.0),
    ] {
        let mut i = h;
        *[&mut i.fx, &mut i.fy, &mut i.cx, &mut i.cy][k] = bad;
        let e = check_header(&i, n, &GEO).unwrap_err();
        assert_eq!(e.reason(), NAV_REJECT_GEOMETRY, "{e}");
        assert!(e.to_string().starts_with("intrinsics fx"), "{e}");
    }
}

#[test]
fn frames_of_another_camera_are_refused_when_the_config_states_its_intrinsics() {
    let (h, n) = good();
    let geo = Geometry {
        intrinsics: Some([1278.0, 1278.0, 202.0, 140.0]),
        ..GEO
    };
    assert_eq!(check_header(&h, n, &geo), Ok(()));
    // f32 rounding of the same decimal value is the same camera
    let mut r = h;
    r.fx = f32::from_bits(1278.0f32.to_bits() + 1);
    assert_eq!(check_header(&r, n, &geo), Ok(()));
    for (k, key) in ["fx", "fy", "cx", "cy"].into_iter().enumerate() {
        let mut o = h;
        *[&mut o.fx, &mut o.fy, &mut o.cx, &mut o.cy][k] += 0.5;
        let e = check_header(&o, n, &geo).unwrap_err();
        assert_eq!(e.reason(), NAV_REJECT_GEOMETRY, "{e}");
        let expected = [1278.0, 1278.0, 202.0, 140.0][k];
        assert_eq!(
            e.to_string(),
            format!(
                "intrinsics {key} {} px, the configured camera's is {expected} px ([camera] {key}_px)",
                expected + 0.5
            )
        );
        // without stated intrinsics the node takes the frame's own
        assert_eq!(check_header(&o, n, &GEO), Ok(()));
    }
}

proptest! {
    #[test]
    fn random_headers_and_payloads_never_panic_and_passing_headers_fit_the_payload(
        words in proptest::collection::vec(any::<u32>(), 24),
        len in 0usize..1_000_000,
    ) {
        let (mut h, _) = good();
        // scramble the plane descriptions and lengths, keep sizes plausible half the time
        h.rgb.offset = words[0] % 1_000_000;
        h.rgb.stride = if words[1] % 2 == 0 { 1215 } else { words[2] };
        h.depth.offset = words[3] % 1_000_000;
        h.depth.stride = if words[4] % 2 == 0 { 812 } else { words[5] };
        h.payload_len = if words[6] % 2 == 0 { len as u32 } else { words[7] };
        if words[8] % 4 == 0 { h.rgb.height = words[9]; }
        if words[10] % 4 == 0 { h.layout_version = words[11]; }
        if check_header(&h, len, &GEO).is_ok() {
            prop_assert!(plane_end(&h.rgb, 3) <= len as u64 && plane_end(&h.depth, 4) <= len as u64);
            // random bytes: any u8 image, and depth words that are NaN, inf, negative or huge
            let mut x = u64::from(words[12]) | 1;
            let payload: Vec<u8> = (0..len)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x >> 56) as u8
                })
                .collect();
            let k = RgbCoeffs::new(&RgbNorm { image: None, downsample: 1, scale: 1.0, mean: [0.0; 3], std: [1.0; 3] });
            let lim = ContentLimits { min_valid_depth: 0, blank_spread_dn: 0, max_depth_m: 100.0 };
            let mut out = vec![0f32; 405 * 281 * 3];
            let _ = preprocess_rgb(&payload, &h.rgb, &k, &lim, &mut out);
            let mut d = vec![0f32; 203 * 141];
            let n = DepthNorm { image: None, downsample: 1, scale: 1.0, invalid_value: 0.0 };
            let _ = preprocess_depth(&payload, &h.depth, &n, &lim, &mut d);
        }
    }
}
