//! Frame sources: what replay publishes and `nav-node bench` measures, one frame at a time.
//!
//! A source writes each frame's planes into [`PlaneBuf`]s. On replay those are samples loaned
//! from shared memory, not yet initialised; a `PlaneBuf` can only be filled with initialised
//! bytes (copied in, or zeroed and then written), so no safe source can leave uninitialised
//! memory behind, and the caller learns how many bytes the source really wrote.

use std::mem::MaybeUninit;

use nav_ipc::FrameLayout;
use nav_msgs::{FrameHeader, NAV_FRAME_FLAG_SIMULATED};

use crate::camera::CameraModel;
use crate::{FrameIter, Recording, RecordingError};

/// Why a source could not give a frame.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// Reading the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The camera's frames do not fit a payload.
    #[error("camera {0}x{1} with depth {2}x{3} does not fit a frame payload")]
    Geometry(u32, u32, u32, u32),
    /// A source wrote more or fewer bytes than its plane holds.
    #[error("frame seq {seq}: the source wrote {written} of the {len} bytes of the {plane} plane")]
    PlaneSize {
        /// Frame.
        seq: u64,
        /// `rgb` or `depth`.
        plane: &'static str,
        /// Bytes written.
        written: usize,
        /// Bytes in the plane.
        len: usize,
    },
}

/// One image plane of a frame being written: memory that need not be initialised yet, which
/// can only be filled with initialised bytes.
#[derive(Debug)]
pub struct PlaneBuf<'a> {
    buf: &'a mut [MaybeUninit<u8>],
    /// Bytes the source has written, from the start.
    written: usize,
    /// Leading bytes known to be initialised (≥ `written`).
    init: usize,
}

// The one place of this crate that touches uninitialised memory: every write goes through it.
#[allow(unsafe_code)]
impl<'a> PlaneBuf<'a> {
    /// A plane over memory that may be uninitialised (a loaned shared-memory sample).
    pub fn new(buf: &'a mut [MaybeUninit<u8>]) -> Self {
        Self {
            buf,
            written: 0,
            init: 0,
        }
    }

    /// A plane over initialised memory (an owned frame buffer).
    pub fn from_init(buf: &'a mut [u8]) -> Self {
        let init = buf.len();
        // SAFETY: `[u8]` and `[MaybeUninit<u8>]` have the same layout. Viewing initialised bytes
        // as maybe-uninitialised is sound as long as nothing writes an uninitialised byte
        // through the view, and a `PlaneBuf` writes only bytes copied from a `&[u8]` or zeros.
        let buf = unsafe { &mut *(buf as *mut [u8] as *mut [MaybeUninit<u8>]) };
        Self {
            buf,
            written: 0,
            init,
        }
    }

    /// Size of the plane, bytes.
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// True for a plane of no bytes.
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    /// Bytes written so far.
    pub fn written(&self) -> usize {
        self.written
    }

    /// Appends `bytes` after what was written; false (and nothing written) when they do not fit.
    pub fn push(&mut self, bytes: &[u8]) -> bool {
        let Some(dst) = self.buf.get_mut(self.written..self.written + bytes.len()) else {
            return false;
        };
        // SAFETY: `dst` has exactly `bytes.len()` elements (the range was checked by `get_mut`),
        // the regions cannot overlap (`dst` is borrowed mutably), and `MaybeUninit<u8>` has the
        // layout of `u8`; writing initialises those bytes.
        unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), dst.as_mut_ptr().cast::<u8>(), dst.len())
        };
        self.written += bytes.len();
        self.init = self.init.max(self.written);
        true
    }

    /// The whole plane as initialised bytes, for a source that writes in place: bytes not yet
    /// written are zeroed first, and the source answers for every byte of it.
    pub fn init_mut(&mut self) -> &mut [u8] {
        self.buf[self.init..].fill(MaybeUninit::new(0));
        self.init = self.buf.len();
        self.written = self.buf.len();
        // SAFETY: every byte is initialised: `..init` by earlier writes (or given initialised to
        // `from_init`), the rest zeroed just above; the layouts of the element types are equal.
        unsafe { &mut *(&mut *self.buf as *mut [MaybeUninit<u8>] as *mut [u8]) }
    }

    /// Ends the plane: zeroes whatever is still uninitialised, so that the whole buffer is
    /// initialised, and returns how many bytes the source wrote.
    pub fn finish(self) -> usize {
        self.buf[self.init..].fill(MaybeUninit::new(0));
        self.written
    }
}

/// Time and sequence number of a frame a source produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameStamp {
    /// Sequence number.
    pub seq: u64,
    /// Exposure time, ns.
    pub t_ns: u64,
}

/// Something that produces frames: a recording, a renderer, synthetic frames.
pub trait FrameSource {
    /// Camera of the frames.
    fn camera(&self) -> CameraModel;
    /// Frames it will produce (an upper bound for progress).
    fn len(&self) -> u64;
    /// True when it produces no frames.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Writes the next frame's RGB (W × H × 3 bytes) and depth (W_d × H_d little-endian f32)
    /// into the planes, every byte of each; `None` after the last frame.
    fn write_next(
        &mut self,
        rgb: &mut PlaneBuf<'_>,
        depth_le: &mut PlaneBuf<'_>,
    ) -> Option<Result<FrameStamp, SourceError>>;
}

/// Frames of a recording, in order, seq = index in the recording.
pub struct RecordingSource<'a> {
    camera: CameraModel,
    frames: u64,
    iter: FrameIter<'a>,
}

impl<'a> RecordingSource<'a> {
    /// A source over `recording`.
    pub fn new(recording: &'a Recording) -> Result<Self, RecordingError> {
        Ok(Self {
            camera: *recording.camera(),
            frames: recording.frame_count(),
            iter: recording.frames()?,
        })
    }
}

impl FrameSource for RecordingSource<'_> {
    fn camera(&self) -> CameraModel {
        self.camera
    }

    fn len(&self) -> u64 {
        self.frames
    }

    fn write_next(
        &mut self,
        rgb: &mut PlaneBuf<'_>,
        depth_le: &mut PlaneBuf<'_>,
    ) -> Option<Result<FrameStamp, SourceError>> {
        Some(self.iter.next()?.map_err(SourceError::from).map(|f| {
            // the reader checked the sizes against the calibration; a mismatch shows in `finish`
            rgb.push(f.rgb);
            depth_le.push(f.depth_le);
            FrameStamp {
                seq: f.index,
                t_ns: f.t_ns,
            }
        }))
    }
}

/// A recording played `passes` times in a row, for soaks and long lockstep runs: `seq`
/// continues across passes, and each pass's times follow the last pass's by the recording's
/// last frame interval, so the stream never goes back in time.
pub struct LoopedSource<'a> {
    recording: &'a Recording,
    passes: u64,
    pass: u64,
    iter: FrameIter<'a>,
    frames: u64,
    /// Added to the recording's times in this pass.
    offset_ns: u64,
    /// First frame's time to one past the last (the span plus one interval), ns.
    period_ns: u64,
}

impl<'a> LoopedSource<'a> {
    /// `recording`, `passes` times (reads it through once to learn its span).
    pub fn new(recording: &'a Recording, passes: u64) -> Result<Self, RecordingError> {
        let mut times = (None, 0u64, 0u64);
        for f in recording.frames()? {
            let t = f?.t_ns;
            times = (times.0.or(Some(t)), times.2, t);
        }
        let (first, before_last, last) = times;
        let first = first.unwrap_or(0);
        let step = if recording.frame_count() > 1 {
            last.saturating_sub(before_last).max(1)
        } else {
            100_000_000
        };
        Ok(Self {
            recording,
            passes,
            pass: 0,
            iter: recording.frames()?,
            frames: recording.frame_count(),
            offset_ns: 0,
            period_ns: last.saturating_sub(first).saturating_add(step),
        })
    }
}

impl FrameSource for LoopedSource<'_> {
    fn camera(&self) -> CameraModel {
        *self.recording.camera()
    }

    fn len(&self) -> u64 {
        self.frames.saturating_mul(self.passes)
    }

    fn write_next(
        &mut self,
        rgb: &mut PlaneBuf<'_>,
        depth_le: &mut PlaneBuf<'_>,
    ) -> Option<Result<FrameStamp, SourceError>> {
        let f = match self.iter.next() {
            Some(f) => f,
            None => {
                self.pass += 1;
                if self.pass >= self.passes {
                    return None;
                }
                self.offset_ns = self.offset_ns.saturating_add(self.period_ns);
                self.iter = match self.recording.frames() {
                    Ok(i) => i,
                    Err(e) => return Some(Err(e.into())),
                };
                self.iter.next()?
            }
        };
        let (pass, frames, offset) = (self.pass, self.frames, self.offset_ns);
        Some(f.map_err(SourceError::from).map(|f| {
            rgb.push(f.rgb);
            depth_le.push(f.depth_le);
            FrameStamp {
                seq: pass * frames + f.index,
                t_ns: f.t_ns.saturating_add(offset),
            }
        }))
    }
}

/// Synthetic frames of a camera's geometry, 10 Hz: a texture that moves with the frame number
/// and a plate of depth at 2 m over the middle half of the map. For latency and allocation
/// measurements, which do not depend on what the image shows.
#[derive(Debug, Clone)]
pub struct SyntheticSource {
    camera: CameraModel,
    frames: u64,
    next: u64,
}

impl SyntheticSource {
    /// `frames` synthetic frames of `camera`.
    pub fn new(camera: CameraModel, frames: u64) -> Self {
        Self {
            camera,
            frames,
            next: 0,
        }
    }
}

impl FrameSource for SyntheticSource {
    fn camera(&self) -> CameraModel {
        self.camera
    }

    fn len(&self) -> u64 {
        self.frames
    }

    fn write_next(
        &mut self,
        rgb: &mut PlaneBuf<'_>,
        depth_le: &mut PlaneBuf<'_>,
    ) -> Option<Result<FrameStamp, SourceError>> {
        let seq = self.next;
        if seq >= self.frames {
            return None;
        }
        self.next += 1;
        let (w, h) = (
            self.camera.rgb.width as usize,
            self.camera.rgb.height as usize,
        );
        let rgb = rgb.init_mut();
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) * 3;
                let v = ((x * 7 + y * 3 + seq as usize * 5) % 180 + 20) as u8;
                if let Some(px) = rgb.get_mut(i..i + 3) {
                    px.copy_from_slice(&[v, v / 2, 255 - v]);
                }
            }
        }
        let (dw, dh) = (
            self.camera.depth.width as usize,
            self.camera.depth.height as usize,
        );
        let depth = depth_le.init_mut();
        depth.fill(0);
        for y in dh / 4..3 * dh / 4 {
            for x in dw / 4..3 * dw / 4 {
                let o = (y * dw + x) * 4;
                if let Some(d) = depth.get_mut(o..o + 4) {
                    d.copy_from_slice(&2.0f32.to_le_bytes());
                }
            }
        }
        Some(Ok(FrameStamp {
            seq,
            t_ns: seq * 100_000_000,
        }))
    }
}

/// The payload layout and the header intrinsics `[fx, fy, cx, cy]` of frames from `cam`.
pub fn frame_layout(cam: &CameraModel) -> Result<(FrameLayout, [f32; 4]), SourceError> {
    let layout = FrameLayout::new(
        cam.rgb.width,
        cam.rgb.height,
        cam.depth.width,
        cam.depth.height,
    )
    .ok_or(SourceError::Geometry(
        cam.rgb.width,
        cam.rgb.height,
        cam.depth.width,
        cam.depth.height,
    ))?;
    let intrinsics = [
        cam.rgb.fx as f32,
        cam.rgb.fy as f32,
        cam.rgb.cx as f32,
        cam.rgb.cy as f32,
    ];
    Ok((layout, intrinsics))
}

/// Checks that a source wrote every byte of both planes of frame `seq`.
pub fn check_planes(
    seq: u64,
    rgb: (usize, usize),
    depth: (usize, usize),
) -> Result<(), SourceError> {
    for (plane, (written, len)) in [("rgb", rgb), ("depth", depth)] {
        if written != len {
            return Err(SourceError::PlaneSize {
                seq,
                plane,
                written,
                len,
            });
        }
    }
    Ok(())
}

/// The next frame of `source` as a node receives it, owned: the header replay would send and
/// the payload (planes at the layout's offsets, padding zero). For offline users of frames
/// (`nav-node bench`, tests); `None` after the last frame.
pub fn next_owned_frame(
    source: &mut dyn FrameSource,
) -> Option<Result<(FrameHeader, Vec<u8>), SourceError>> {
    let (layout, intrinsics) = match frame_layout(&source.camera()) {
        Ok(l) => l,
        Err(e) => return Some(Err(e)),
    };
    let mut payload = vec![0u8; layout.payload_len as usize];
    let (rgb_len, depth_off, depth_len) = (
        layout.rgb.byte_len() as usize,
        layout.depth.offset as usize,
        layout.depth.byte_len() as usize,
    );
    let (rgb_part, rest) = payload.split_at_mut(rgb_len);
    let depth_part = &mut rest[depth_off - rgb_len..depth_off - rgb_len + depth_len];
    let (mut rgb, mut depth) = (
        PlaneBuf::from_init(rgb_part),
        PlaneBuf::from_init(depth_part),
    );
    let stamp = match source.write_next(&mut rgb, &mut depth)? {
        Ok(s) => s,
        Err(e) => return Some(Err(e)),
    };
    let written = ((rgb.finish(), rgb_len), (depth.finish(), depth_len));
    if let Err(e) = check_planes(stamp.seq, written.0, written.1) {
        return Some(Err(e));
    }
    let header = layout.header(stamp.seq, stamp.t_ns, intrinsics, NAV_FRAME_FLAG_SIMULATED);
    Some(Ok((header, payload)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(unsafe_code)]
    fn a_plane_takes_only_what_fits_and_says_what_was_written() {
        let mut mem = [MaybeUninit::<u8>::uninit(); 8];
        let mut p = PlaneBuf::new(&mut mem);
        assert!(p.push(&[1, 2, 3]));
        assert!(!p.push(&[0; 6]), "6 more bytes do not fit in 5");
        assert!(p.push(&[4, 5]));
        assert_eq!(p.written(), 5);
        assert_eq!(p.finish(), 5);
        // finish zeroed the rest: every byte is initialised now
        // SAFETY: `finish` initialised the whole buffer (pushed bytes, then zeros).
        let bytes: [u8; 8] = unsafe { std::mem::transmute(mem) };
        assert_eq!(bytes, [1, 2, 3, 4, 5, 0, 0, 0]);
        let mut owned = vec![9u8; 4];
        let mut p = PlaneBuf::from_init(&mut owned);
        assert!(p.push(&[7]));
        assert_eq!(
            &p.init_mut()[..2],
            &[7, 9],
            "initialised bytes are kept, not zeroed"
        );
        assert_eq!(p.finish(), 4);
    }

    #[test]
    fn owned_frames_of_a_source_are_whole_and_a_short_write_is_named() {
        let cam = CameraModel::default_camera();
        let mut s = SyntheticSource::new(cam, 2);
        let (h, payload) = next_owned_frame(&mut s).unwrap().unwrap();
        assert_eq!(
            (h.seq, h.t_ns, h.payload_len as usize),
            (0, 0, payload.len())
        );
        let mid = h.depth.offset as usize + 4 * (70 * 203 + 101);
        assert_eq!(payload[mid..mid + 4], 2.0f32.to_le_bytes());
        assert_eq!(next_owned_frame(&mut s).unwrap().unwrap().0.seq, 1);
        assert!(next_owned_frame(&mut s).is_none());

        /// A source that writes half of its RGB plane.
        struct Short(CameraModel);
        impl FrameSource for Short {
            fn camera(&self) -> CameraModel {
                self.0
            }
            fn len(&self) -> u64 {
                1
            }
            fn write_next(
                &mut self,
                rgb: &mut PlaneBuf<'_>,
                depth_le: &mut PlaneBuf<'_>,
            ) -> Option<Result<FrameStamp, SourceError>> {
                rgb.push(&vec![1; rgb.len() / 2]);
                depth_le.init_mut();
                Some(Ok(FrameStamp { seq: 4, t_ns: 0 }))
            }
        }
        let e = next_owned_frame(&mut Short(cam)).unwrap().unwrap_err();
        assert_eq!(
            e.to_string(),
            "frame seq 4: the source wrote 170707 of the 341415 bytes of the rgb plane"
        );
    }
}
