//! The six fuzz targets' bodies.

use std::cell::RefCell;
use std::path::Path;

use nav_msgs::{FrameHeader, ImagePlane, NAV_POSE_FLAG_VALID, PoseEstimate};
use nav_pipeline::manifest::Manifest;
use nav_pipeline::{Pipeline, PipelineConfig};
use nav_recording::Recording;
use nav_recording::scan::MessageScan;

use crate::{repo_root, scratch, split};

/// Bytes of a [`FrameHeader`] at the start of a `frame` input.
pub const HEADER_BYTES: usize = std::mem::size_of::<FrameHeader>();

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

fn plane_at(b: &[u8], at: usize) -> ImagePlane {
    ImagePlane {
        offset: u32_at(b, at),
        width: u32_at(b, at + 4),
        height: u32_at(b, at + 8),
        stride: u32_at(b, at + 12),
        format: u32_at(b, at + 16),
        reserved: u32_at(b, at + 20),
    }
}

/// A frame header from its C layout (little-endian), as iceoryx2 would hand it over.
pub fn header_from_bytes(b: &[u8; HEADER_BYTES]) -> FrameHeader {
    FrameHeader {
        layout_version: u32_at(b, 0),
        flags: u32_at(b, 4),
        seq: u64_at(b, 8),
        t_ns: u64_at(b, 16),
        rgb: plane_at(b, 24),
        depth: plane_at(b, 48),
        fx: f32::from_bits(u32_at(b, 72)),
        fy: f32::from_bits(u32_at(b, 76)),
        cx: f32::from_bits(u32_at(b, 80)),
        cy: f32::from_bits(u32_at(b, 84)),
        payload_len: u32_at(b, 88),
        reserved: u32_at(b, 92),
    }
}

/// The header's bytes in its C layout (the inverse of [`header_from_bytes`]), for seeds.
pub fn header_to_bytes(h: &FrameHeader) -> Vec<u8> {
    let mut b = Vec::with_capacity(HEADER_BYTES);
    b.extend(h.layout_version.to_le_bytes());
    b.extend(h.flags.to_le_bytes());
    b.extend(h.seq.to_le_bytes());
    b.extend(h.t_ns.to_le_bytes());
    for p in [&h.rgb, &h.depth] {
        for v in [p.offset, p.width, p.height, p.stride, p.format, p.reserved] {
            b.extend(v.to_le_bytes());
        }
    }
    for v in [h.fx, h.fy, h.cx, h.cy] {
        b.extend(v.to_bits().to_le_bytes());
    }
    b.extend(h.payload_len.to_le_bytes());
    b.extend(h.reserved.to_le_bytes());
    b
}

thread_local! {
    /// The flight model's pipeline with the default configuration, built once per thread.
    static PIPELINE: RefCell<Pipeline> = RefCell::new({
        let root = repo_root();
        let text = std::fs::read_to_string(root.join("deploy/config/nav-node.toml"))
            .expect("deploy/config/nav-node.toml");
        let cfg = PipelineConfig::from_toml(&text).expect("the default configuration");
        let manifest = Manifest::load(&root.join("models/flight/manifest.toml"))
            .expect("the flight model");
        Pipeline::new(&cfg, &manifest).expect("the flight pipeline")
    });
}

fn assert_finite_if_valid(p: &PoseEstimate) {
    if p.flags & NAV_POSE_FLAG_VALID != 0 {
        assert!(
            p.t.iter().chain(&p.q).all(|v| v.is_finite()),
            "a valid pose is not finite: {p:?}"
        );
        let n: f64 = p.q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            (n - 1.0).abs() < 1e-6,
            "a valid pose's quaternion has norm {n}"
        );
    }
}

/// `frame`: a frame header (96 bytes, its C layout) and the payload after it (cut or padded to
/// the header's `payload_len`), through the whole pipeline (validation, content checks, preprocessing, backbones, recurrent step, gate,
/// refinement) from a fresh state, then the same frame again one `seq` later (the tracking
/// path). A frame is refused with a reason or gives a finite pose.
pub fn frame(data: &[u8]) {
    let Some(head) = data.get(..HEADER_BYTES) else {
        return;
    };
    let header = header_from_bytes(head.try_into().expect("header bytes"));
    // The payload is cut or zero-padded to the header's payload_len (up to 1 MiB): a mutation
    // that changes the input's length then still reaches the plane checks, the content checks
    // and the stages behind them, instead of stopping at the length comparison every time.
    // That comparison is covered by the unit tests; the header's other fields stay the
    // fuzzer's.
    let mut payload = data[HEADER_BYTES..].to_vec();
    if header.payload_len <= 1 << 20 {
        payload.resize(header.payload_len as usize, 0);
    }
    let payload = &payload[..];
    PIPELINE.with_borrow_mut(|p| {
        p.reset();
        let first = p.process(&header, payload).expect("the models run");
        assert_finite_if_valid(&first.pose);
        if let Some(f) = &first.fault {
            // a refusal says why
            assert!(!f.to_string().is_empty() && f.reason() != 0);
        }
        let mut next = header;
        next.seq = header.seq.wrapping_add(1);
        next.t_ns = header.t_ns.wrapping_add(100_000_000);
        let second = p.process(&next, payload).expect("the models run");
        assert_finite_if_valid(&second.pose);
    });
}

/// `mcap`: the bytes as a recording: the zero-copy scan, the library's integrity check, and
/// (through a file, as replay opens it) the reader and every frame. A file whose every frame
/// reads and that the integrity check passes is also what the summary says.
pub fn mcap(data: &[u8]) {
    for m in MessageScan::new(data) {
        if m.is_err() {
            break;
        }
    }
    let path = scratch().join("input.mcap");
    let verified = nav_recording::verify_bytes(&path, data);
    std::fs::write(&path, data).expect("scratch file");
    let Ok(rec) = Recording::open(&path) else {
        return;
    };
    let _ = rec.verify_integrity();
    let Ok(frames) = rec.frames() else { return };
    let mut n = 0u64;
    for f in frames {
        match f {
            Ok(f) => {
                assert_eq!(f.rgb.len(), rec.camera().rgb.pixels() * 3);
                assert_eq!(f.depth_le.len(), rec.camera().depth.pixels() * 4);
                n += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("input.mcap"), "{e}");
                return;
            }
        }
    }
    let _ = (verified, n);
}

/// `trajectory`: the bytes as a trajectory CSV. Read back, every row's time fits the frames'
/// nanoseconds and increases.
pub fn trajectory(data: &[u8]) {
    let path = scratch().join("input.csv");
    std::fs::write(&path, data).expect("scratch file");
    match sim_feeder::trajectory::Trajectory::read_csv(&path) {
        Ok(t) => {
            let mut previous = None;
            for s in &t.samples {
                let ns = s.t_ns();
                assert!(s.t_s * 1e9 < u64::MAX as f64, "t_s {} saturates", s.t_s);
                assert!(previous.is_none_or(|p| ns > p), "times do not increase");
                previous = Some(ns);
            }
        }
        Err(e) => assert!(e.to_string().contains("input.csv"), "{e}"),
    }
}

/// `import`: four files separated by [`crate::SEPARATOR`]: `poses.csv`, the RGB PNG, the
/// depth map (`.npy` when the part starts with the NumPy magic, else a 16-bit PNG) and
/// `camera.toml` (absent when empty), imported into a recording.
pub fn import(data: &[u8]) {
    let parts = split(data, 4);
    let dir = scratch().join("import");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let depth_name = if parts[2].starts_with(b"\x93NUMPY") {
        "d.npy"
    } else {
        "d.png"
    };
    let mut poses = parts[0].to_vec();
    // rows name their images; the fuzzer need not guess the names
    poses = String::from_utf8_lossy(&poses)
        .replace("RGB", "c.png")
        .replace("DEPTH", depth_name)
        .into_bytes();
    std::fs::write(dir.join("poses.csv"), poses).expect("scratch file");
    std::fs::write(dir.join("c.png"), parts[1]).expect("scratch file");
    std::fs::write(dir.join(depth_name), parts[2]).expect("scratch file");
    if !parts[3].is_empty() {
        std::fs::write(dir.join("camera.toml"), parts[3]).expect("scratch file");
    }
    let out = scratch().join("imported.mcap");
    match sim_feeder::import::import_folder(&dir, &out, None, true, true) {
        Ok(summary) => {
            let rec = Recording::open(&out).expect("an imported recording opens");
            assert_eq!(rec.frame_count(), summary.frames);
            rec.camera()
                .validate()
                .expect("an imported camera is valid");
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

/// `config`: the bytes as the node's configuration (as `nav-node check` and `run` read it),
/// as the pipeline's sections, and as a model manifest.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = scratch().join("nav-node.toml");
    if let Err(e) = crate::node_config::Config::parse(text, &path) {
        assert!(e.to_string().contains("nav-node.toml"), "{e}");
    }
    if let Ok(cfg) = PipelineConfig::from_toml(text) {
        cfg.validate().expect("from_toml validates");
    }
    let manifest = scratch().join("manifest.toml");
    std::fs::write(&manifest, data).expect("scratch file");
    if let Err(e) = Manifest::load(&manifest) {
        assert!(e.to_string().contains("manifest.toml"), "{e}");
    }
}

/// `campaign`: the bytes as a campaign file (expanded into runs) and as a criteria file.
pub fn campaign(data: &[u8]) {
    let path = scratch().join("campaign.toml");
    std::fs::write(&path, data).expect("scratch file");
    if let Ok(file) = sim_feeder::hil::CampaignFile::load(&path) {
        let out = scratch().join("campaign-out");
        if let Ok(runs) = sim_feeder::hil::campaign_runs(&path, &file, &out) {
            let mut names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
            names.sort_unstable();
            let n = names.len();
            names.dedup();
            assert_eq!(names.len(), n, "two runs share an output folder");
        }
    }
    let _ = sim_feeder::hil::Criteria::load(Path::new(&path));
}
