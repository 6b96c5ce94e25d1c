//! Synthetic frames of a configured geometry, for `nav-node check`/`bench` and tests that need
//! frames but not a scene (latency and allocation do not depend on what the image shows).

use nav_ipc::FrameLayout;
use nav_msgs::FrameHeader;

use crate::config::Config;

/// A synthetic frame of the configured geometry: a textured image and a 2 m plate of depth.
pub fn synthetic_frame(cfg: &Config, seq: u64) -> (FrameHeader, Vec<u8>) {
    let c = &cfg.camera;
    let l = FrameLayout::new(c.rgb_width, c.rgb_height, c.depth_width, c.depth_height)
        .expect("geometry fits");
    let mut payload = vec![0u8; l.payload_len as usize];
    for y in 0..c.rgb_height as usize {
        for x in 0..c.rgb_width as usize {
            let i = (y * c.rgb_width as usize + x) * 3;
            let v = ((x * 7 + y * 3 + seq as usize * 5) % 180 + 20) as u8;
            payload[i..i + 3].copy_from_slice(&[v, v / 2, 255 - v]);
        }
    }
    let (dw, dh) = (c.depth_width as usize, c.depth_height as usize);
    for y in dh / 4..3 * dh / 4 {
        for x in dw / 4..3 * dw / 4 {
            let o = l.depth.offset as usize + (y * dw + x) * 4;
            payload[o..o + 4].copy_from_slice(&2.0f32.to_le_bytes());
        }
    }
    let h = l.header(seq, seq * 100_000_000, [1278.5, 1278.5, 202.0, 140.0], 0);
    (h, payload)
}
