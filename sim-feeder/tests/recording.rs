//! Recordings: determinism, round trip through the reader, and refusal of bad files.

use std::path::{Path, PathBuf};

use sim_feeder::recording::{Recording, RecordingError, RecordingWriter, partial_path};
use sim_feeder::render::Renderer;
use sim_feeder::run::{PoseSource, RenderRun, SceneOptions};
use sim_feeder::scenario::ScenarioKind;

fn run(kind: ScenarioKind, frames: usize) -> RenderRun {
    let source = PoseSource::Scenario {
        kind,
        seed: 11,
        frames: Some(frames),
        rate_hz: 10.0,
    };
    RenderRun::new(&source, &SceneOptions::default()).unwrap()
}

fn render(run: &RenderRun, path: &Path, threads: usize) -> PathBuf {
    run.render_to_recording(path, true, threads, true)
        .unwrap()
        .path
}

#[test]
fn same_render_gives_identical_bytes_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let r = run(ScenarioKind::ApproachEarth, 8);
    let a = std::fs::read(render(&r, &dir.path().join("a.mcap"), 1)).unwrap();
    let b = std::fs::read(render(&r, &dir.path().join("b.mcap"), 2)).unwrap();
    assert!(
        a == b,
        "recordings differ ({} vs {} bytes)",
        a.len(),
        b.len()
    );
    let other = run(ScenarioKind::Approach, 8);
    let c = std::fs::read(render(&other, &dir.path().join("c.mcap"), 2)).unwrap();
    assert!(a != c);
}

#[test]
fn frames_read_back_exactly_as_rendered() {
    let dir = tempfile::tempdir().unwrap();
    let r = run(ScenarioKind::Tumble, 6);
    let path = render(&r, &dir.path().join("t.mcap"), 2);
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.frame_count(), 6);
    assert_eq!(*rec.camera(), r.scene.camera);
    assert_eq!(rec.info().scenario, "tumble");
    assert_eq!(rec.info().seed, 11);
    assert_eq!(rec.info().background, "black");
    let mut renderer = Renderer::new(r.scene.camera);
    let mut rgb = vec![0u8; r.scene.camera.rgb.pixels() * 3];
    let mut depth = vec![0f32; r.scene.camera.depth.pixels()];
    let mut n = 0;
    for (i, f) in rec.frames().unwrap().enumerate() {
        let f = f.unwrap();
        let s = &r.trajectory.samples[i];
        renderer.render(&r.scene, &s.pose, s.t_s, i as u64, &mut rgb, &mut depth);
        assert_eq!(f.index, i as u64);
        assert_eq!(f.t_ns, s.t_ns());
        assert!(f.rgb == rgb.as_slice(), "rgb of frame {i}");
        assert!(
            f.depth()
                .iter()
                .map(|d| d.to_bits())
                .eq(depth.iter().map(|d| d.to_bits())),
            "depth of frame {i}"
        );
        let truth = f.truth.unwrap();
        assert!((truth.translation - s.pose.translation).norm() < 1e-12);
        assert!(sim_feeder::pose::rotation_angle_between(&truth.rotation, &s.pose.rotation) < 1e-9);
        n += 1;
    }
    assert_eq!(n, 6);
}

#[test]
fn an_interrupted_writer_leaves_no_file_that_looks_complete() {
    let dir = tempfile::tempdir().unwrap();
    let r = run(ScenarioKind::Approach, 2);
    let path = dir.path().join("cut.mcap");
    {
        let mut w = RecordingWriter::create(&path, r.scene.camera, r.info.clone(), false).unwrap();
        let rgb = vec![0u8; r.scene.camera.rgb.pixels() * 3];
        let depth = vec![0f32; r.scene.camera.depth.pixels()];
        w.write_frame(1, &rgb, &depth, None).unwrap();
        // time going backwards is refused and names the file
        let e = w
            .write_frame(1, &rgb, &depth, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cut.mcap") && e.contains("not after"), "{e}");
        // dropped without finish()
    }
    assert!(!path.exists());
    assert!(!partial_path(&path).exists());
    // an existing file is not overwritten unless asked
    std::fs::write(&path, b"keep").unwrap();
    let e = RecordingWriter::create(&path, r.scene.camera, r.info.clone(), false)
        .err()
        .unwrap();
    assert!(matches!(e, RecordingError::Exists(_)), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"keep");
}

#[test]
fn truncated_foreign_and_non_mcap_files_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let r = run(ScenarioKind::Approach, 4);
    let good = render(&r, &dir.path().join("good.mcap"), 1);
    let bytes = std::fs::read(&good).unwrap();

    let truncated = dir.path().join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let e = Recording::open(&truncated).unwrap_err().to_string();
    assert!(e.contains("truncated.mcap"), "{e}");
    assert!(
        e.contains("truncated") || e.contains("summary") || e.contains("MCAP"),
        "{e}"
    );

    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, "t_s,x,y,z\n").unwrap();
    let e = Recording::open(&text).unwrap_err().to_string();
    assert!(e.contains("notes.mcap") && e.contains("MCAP magic"), "{e}");

    // a valid MCAP written by someone else, without our channels
    let foreign = dir.path().join("foreign.mcap");
    {
        let ctx = foxglove::Context::new();
        let h = ctx
            .mcap_writer()
            .create_new_buffered_file(&foreign)
            .unwrap();
        let ch = ctx
            .channel_builder("/lidar/points")
            .build::<foxglove::messages::Log>();
        ch.log_with_time(
            &foxglove::messages::Log {
                message: "hi".into(),
                ..Default::default()
            },
            5u64,
        );
        h.close().unwrap();
    }
    let e = Recording::open(&foreign).unwrap_err().to_string();
    assert!(
        e.contains("foreign.mcap")
            && e.contains("no channel `/camera/rgb`")
            && e.contains("/lidar/points"),
        "{e}"
    );

    // corruption inside the data section: the reader names the offset, never panics
    let mut corrupt = bytes.clone();
    let at = corrupt
        .windows(5)
        .position(|w| w == b"rgb8\x2d")
        .unwrap_or(bytes.len() / 3);
    for b in &mut corrupt[at - 40..at + 40] {
        *b = 0xFF;
    }
    let corrupt_path = dir.path().join("corrupt.mcap");
    std::fs::write(&corrupt_path, &corrupt).unwrap();
    match Recording::open(&corrupt_path) {
        Err(e) => assert!(e.to_string().contains("corrupt.mcap"), "{e}"),
        Ok(rec) => {
            let err = rec
                .frames()
                .unwrap()
                .find_map(|f| f.err())
                .expect("a corrupt frame is reported");
            let e = err.to_string();
            assert!(e.contains("corrupt.mcap") && e.contains("offset"), "{e}");
        }
    }

    let missing = dir.path().join("missing.mcap");
    let e = Recording::open(&missing).unwrap_err().to_string();
    assert!(e.contains("missing.mcap"), "{e}");
}

/// The first error reading the frames of `rec` gives.
fn first_frame_error(rec: &Recording) -> String {
    rec.frames()
        .unwrap()
        .find_map(|f| f.err())
        .expect("an error")
        .to_string()
}

/// Offsets of the chunk records (opcode 0x06), walking the records from the magic.
fn chunks(bytes: &[u8]) -> Vec<usize> {
    let (mut pos, mut found) = (8, vec![]);
    while bytes[pos] != 0x0F {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == 0x06 {
            found.push(pos);
        }
        pos += 9 + len;
    }
    found
}

#[test]
fn a_flipped_byte_or_a_forged_chunk_length_is_found_by_replay_and_by_verify() {
    let dir = tempfile::tempdir().unwrap();
    let r = run(ScenarioKind::Approach, 12);
    let good = render(&r, &dir.path().join("good.mcap"), 1);
    let bytes = std::fs::read(&good).unwrap();
    let integrity = Recording::open(&good).unwrap().verify_integrity().unwrap();
    assert!(integrity.data_crc_checked && integrity.summary_crc_checked);
    assert!(integrity.messages >= 12 * 3, "{integrity:?}");

    // one image byte flipped (inside the last chunk's records, past the calibration at the
    // start): the frame decodes, so only the CRC can tell
    let all = chunks(&bytes);
    assert!(all.len() >= 2, "{all:?}");
    let chunk = *all.last().unwrap();
    let len = u64::from_le_bytes(bytes[chunk + 1..chunk + 9].try_into().unwrap()) as usize;
    let mut flipped = bytes.clone();
    flipped[chunk + 9 + len - 1000] ^= 0x01;
    let path = dir.path().join("flipped.mcap");
    std::fs::write(&path, &flipped).unwrap();
    let rec = Recording::open(&path).unwrap();
    let e = first_frame_error(&rec);
    assert!(
        e.contains("flipped.mcap") && e.contains("CRC mismatch") && e.contains(&chunk.to_string()),
        "{e}"
    );
    let e = rec.verify_integrity().unwrap_err().to_string();
    assert!(e.contains("flipped.mcap") && e.contains("corrupt"), "{e}");

    // in the first chunk, the file is refused when opened
    let first = all[0];
    let mut flipped = bytes.clone();
    flipped[first + 200] ^= 0x01;
    std::fs::write(&path, &flipped).unwrap();
    let e = Recording::open(&path).unwrap_err().to_string();
    assert!(e.contains("CRC mismatch"), "{e}");

    // the chunk record's length forged to 2^63 - 1
    let chunk = all[1];
    let mut forged = bytes.clone();
    forged[chunk + 1..chunk + 9].copy_from_slice(&(i64::MAX as u64).to_le_bytes());
    let path = dir.path().join("forged.mcap");
    std::fs::write(&path, &forged).unwrap();
    let rec = Recording::open(&path).unwrap();
    let e = first_frame_error(&rec);
    assert!(
        e.contains("forged.mcap") && e.contains("past the end of the file"),
        "{e}"
    );
    assert!(rec.verify_integrity().is_err());

    // a directory, and a truncated file, say what they are
    let e = Recording::open(dir.path()).unwrap_err().to_string();
    assert!(e.contains("is a directory"), "{e}");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let e = Recording::open(&cut).unwrap_err().to_string();
    let at = (bytes.len() - 100).to_string();
    assert!(e.contains("truncated at") && e.contains(&at), "{e}");
}

#[test]
fn a_looped_recording_continues_seq_and_time_across_passes() {
    use sim_feeder::recording::source::{FrameSource, LoopedSource, next_owned_frame};
    let dir = tempfile::tempdir().unwrap();
    let r = run(ScenarioKind::Approach, 3);
    let rec = Recording::open(&render(&r, &dir.path().join("l.mcap"), 1)).unwrap();
    let mut source = LoopedSource::new(&rec, 3).unwrap();
    assert_eq!(source.len(), 9);
    let frames: Vec<_> =
        std::iter::from_fn(|| next_owned_frame(&mut source).map(Result::unwrap)).collect();
    let seqs: Vec<u64> = frames.iter().map(|f| f.0.seq).collect();
    let times: Vec<u64> = frames.iter().map(|f| f.0.t_ns).collect();
    assert_eq!(seqs, (0..9).collect::<Vec<_>>());
    // 10 Hz: the next pass starts one interval after the last frame
    assert_eq!(&times[..4], &[0, 100_000_000, 200_000_000, 300_000_000]);
    assert_eq!(times[8], 800_000_000);
    // the same pixels each pass
    assert!(frames[0].1 == frames[3].1 && frames[2].1 == frames[8].1);
}
