//! The protobuf messages a reader needs, decoded from their wire form without the Foxglove SDK:
//! `foxglove.RawImage` as a zero-copy view, the intrinsics of `foxglove.CameraCalibration` and
//! the pose of `foxglove.PoseInFrame` (field numbers as the Foxglove schemas give them; proto3
//! leaves out fields that hold their default, so an absent double is 0).

/// A borrowed view of a `foxglove.RawImage` message, decoded without copying its pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawImageView<'a> {
    /// Timestamp, ns.
    pub t_ns: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Encoding (`rgb8`, `32FC1`, …).
    pub encoding: &'a str,
    /// Bytes per row.
    pub step: u32,
    /// Pixel bytes.
    pub data: &'a [u8],
}

impl<'a> RawImageView<'a> {
    /// Parses the protobuf wire form of a RawImage, borrowing `data` from `buf`.
    pub fn parse(buf: &'a [u8]) -> Result<Self, String> {
        let mut view = RawImageView {
            t_ns: 0,
            width: 0,
            height: 0,
            encoding: "",
            step: 0,
            data: &[],
        };
        let mut r = WireReader { buf, pos: 0 };
        while r.pos < buf.len() {
            let key = r.varint()?;
            let (field, wire) = (key >> 3, key & 7);
            match (field, wire) {
                (1, 2) => {
                    let ts = r.bytes()?;
                    let mut t = WireReader { buf: ts, pos: 0 };
                    let (mut sec, mut nsec) = (0u64, 0u64);
                    while t.pos < ts.len() {
                        let k = t.varint()?;
                        match (k >> 3, k & 7) {
                            (1, 0) => sec = t.varint()?,
                            (2, 0) => nsec = t.varint()?,
                            (_, w) => t.skip(w)?,
                        }
                    }
                    view.t_ns = sec * 1_000_000_000 + nsec;
                }
                (2, 5) => view.width = r.fixed32()?,
                (3, 5) => view.height = r.fixed32()?,
                (4, 2) => {
                    view.encoding = std::str::from_utf8(r.bytes()?)
                        .map_err(|_| "encoding is not UTF-8".to_string())?
                }
                (5, 5) => view.step = r.fixed32()?,
                (6, 2) => view.data = r.bytes()?,
                (_, w) => r.skip(w)?,
            }
        }
        Ok(view)
    }
}

/// A reader of protobuf wire format over a borrowed buffer.
struct WireReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> WireReader<'a> {
    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self.buf.get(self.pos).ok_or("truncated varint")?;
            self.pos += 1;
            v |= ((b & 0x7F) as u64) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("varint too long".into())
    }

    fn fixed32(&mut self) -> Result<u32, String> {
        let b = self
            .buf
            .get(self.pos..self.pos + 4)
            .ok_or("truncated fixed32")?;
        self.pos += 4;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn bytes(&mut self) -> Result<&'a [u8], String> {
        let n = self.varint()? as usize;
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or("truncated bytes field")?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn fixed64(&mut self) -> Result<u64, String> {
        let b = self
            .buf
            .get(self.pos..self.pos + 8)
            .ok_or("truncated fixed64")?;
        self.pos += 8;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }

    fn double(&mut self) -> Result<f64, String> {
        self.fixed64().map(f64::from_bits)
    }

    /// Fields of the message in `self.buf`, each as (field number, wire type), handed to `f`
    /// positioned at the value; `f` reads the value or leaves it to be skipped (returns false).
    fn fields(
        &mut self,
        mut f: impl FnMut(&mut Self, u64, u64) -> Result<bool, String>,
    ) -> Result<(), String> {
        while self.pos < self.buf.len() {
            let key = self.varint()?;
            let (field, wire) = (key >> 3, key & 7);
            if !f(self, field, wire)? {
                self.skip(wire)?;
            }
        }
        Ok(())
    }

    /// A nested message's reader.
    fn message(&mut self) -> Result<WireReader<'a>, String> {
        Ok(WireReader {
            buf: self.bytes()?,
            pos: 0,
        })
    }

    fn skip(&mut self, wire: u64) -> Result<(), String> {
        match wire {
            0 => self.varint().map(|_| ()),
            1 => self.fixed64().map(|_| ()),
            2 => self.bytes().map(|_| ()),
            5 => self.fixed32().map(|_| ()),
            w => Err(format!("unsupported wire type {w}")),
        }
    }
}

/// What a reader takes from a `foxglove.CameraCalibration`: the image size and K (row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// K, row-major (9 values when well formed).
    pub k: Vec<f64>,
}

impl Calibration {
    /// Parses the wire form (fields 2 width, 3 height, 6 K as packed or single doubles).
    pub fn parse(buf: &[u8]) -> Result<Self, String> {
        let mut c = Calibration {
            width: 0,
            height: 0,
            k: Vec::with_capacity(9),
        };
        WireReader { buf, pos: 0 }.fields(|r, field, wire| {
            match (field, wire) {
                (2, 5) => c.width = r.fixed32()?,
                (3, 5) => c.height = r.fixed32()?,
                (6, 2) => {
                    let mut packed = r.message()?;
                    while packed.pos < packed.buf.len() {
                        c.k.push(packed.double()?);
                    }
                }
                (6, 1) => c.k.push(r.double()?),
                _ => return Ok(false),
            }
            Ok(true)
        })?;
        Ok(c)
    }
}

/// The pose of a `foxglove.PoseInFrame`: position (x, y, z) and orientation (w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFields {
    /// Position, m.
    pub position: [f64; 3],
    /// Orientation quaternion, scalar first.
    pub orientation_wxyz: [f64; 4],
}

impl PoseFields {
    /// Parses the wire form (field 3 pose: 1 position {x, y, z}, 2 orientation {x, y, z, w});
    /// a missing pose, position or orientation is an error naming it.
    pub fn parse(buf: &[u8]) -> Result<Self, String> {
        let mut pose = None;
        WireReader { buf, pos: 0 }.fields(|r, field, wire| {
            if (field, wire) != (3, 2) {
                return Ok(false);
            }
            let (mut position, mut orientation) = (None, None);
            r.message()?.fields(|m, field, wire| {
                match (field, wire) {
                    (1, 2) => position = Some(doubles::<3>(&mut m.message()?)?),
                    (2, 2) => orientation = Some(doubles::<4>(&mut m.message()?)?),
                    _ => return Ok(false),
                }
                Ok(true)
            })?;
            pose = Some((position, orientation));
            Ok(true)
        })?;
        match pose.ok_or("PoseInFrame without a pose")? {
            (None, _) => Err("pose without a position".into()),
            (_, None) => Err("pose without an orientation".into()),
            (Some(p), Some([x, y, z, w])) => Ok(Self {
                position: p,
                orientation_wxyz: [w, x, y, z],
            }),
        }
    }
}

/// Fields 1..=N of a message of doubles (a Vector3 or a Quaternion), absent ones 0.
fn doubles<const N: usize>(r: &mut WireReader<'_>) -> Result<[f64; N], String> {
    let mut v = [0.0; N];
    r.fields(|r, field, wire| match (field as usize, wire) {
        (f @ 1.., 1) if f <= N => {
            v[f - 1] = r.double()?;
            Ok(true)
        }
        _ => Ok(false),
    })?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CAMERA_FRAME_ID;
    use foxglove::Decode;
    use foxglove::Encode;
    use foxglove::messages::{
        CameraCalibration, Pose, PoseInFrame, Quaternion, RawImage, Timestamp, Vector3,
    };
    use proptest::prelude::*;

    fn timestamp(t_ns: u64) -> Timestamp {
        Timestamp::new((t_ns / 1_000_000_000) as u32, (t_ns % 1_000_000_000) as u32)
    }

    #[test]
    fn raw_image_view_agrees_with_the_protobuf_decoder() {
        let img = RawImage {
            timestamp: Some(timestamp(12_345_678_901)),
            frame_id: CAMERA_FRAME_ID.into(),
            width: 3,
            height: 2,
            encoding: "rgb8".into(),
            step: 9,
            data: bytes::Bytes::from((0..18u8).collect::<Vec<_>>()),
        };
        let mut buf = Vec::new();
        img.encode(&mut buf).unwrap();
        let v = RawImageView::parse(&buf).unwrap();
        let d = RawImage::decode(&buf[..]).unwrap();
        assert_eq!(
            (v.width, v.height, v.step, v.encoding),
            (d.width, d.height, d.step, d.encoding.as_str())
        );
        assert_eq!(v.data, &d.data[..]);
        assert_eq!(v.t_ns, 12_345_678_901);
        assert!(RawImageView::parse(&buf[..buf.len() - 3]).is_err());
    }

    #[test]
    fn calibration_agrees_with_the_protobuf_decoder() {
        let c = CameraCalibration {
            timestamp: Some(timestamp(5)),
            frame_id: CAMERA_FRAME_ID.into(),
            width: 405,
            height: 281,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: vec![1278.5, 0.0, 202.0, 0.0, 1278.5, 140.0, 0.0, 0.0, 1.0],
            r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: vec![0.5; 12],
        };
        let mut buf = Vec::new();
        c.encode(&mut buf).unwrap();
        let ours = Calibration::parse(&buf).unwrap();
        let theirs = CameraCalibration::decode(&buf[..]).unwrap();
        assert_eq!((ours.width, ours.height), (theirs.width, theirs.height));
        assert_eq!(ours.k, theirs.k);
        assert!(Calibration::parse(&buf[..buf.len() - 1]).is_err());
    }

    proptest! {
        #[test]
        fn pose_agrees_with_the_protobuf_decoder(
            p in proptest::array::uniform3(-5.0..5.0f64),
            q in proptest::array::uniform4(-1.0..1.0f64),
            zero in 0usize..7,
        ) {
            // zeros are left out of the wire form by proto3: test them too
            let mut v = [p[0], p[1], p[2], q[0], q[1], q[2], q[3]];
            v[zero] = 0.0;
            let m = PoseInFrame {
                timestamp: Some(timestamp(1_000_000_007)),
                frame_id: CAMERA_FRAME_ID.into(),
                pose: Some(Pose {
                    position: Some(Vector3 { x: v[0], y: v[1], z: v[2] }),
                    orientation: Some(Quaternion { w: v[3], x: v[4], y: v[5], z: v[6] }),
                }),
            };
            let mut buf = Vec::new();
            m.encode(&mut buf).unwrap();
            let ours = PoseFields::parse(&buf).unwrap();
            let d = PoseInFrame::decode(&buf[..]).unwrap().pose.unwrap();
            let (t, o) = (d.position.unwrap(), d.orientation.unwrap());
            prop_assert_eq!(ours.position, [t.x, t.y, t.z]);
            prop_assert_eq!(ours.orientation_wxyz, [o.w, o.x, o.y, o.z]);
        }
    }

    #[test]
    fn a_pose_without_its_parts_is_named() {
        let mut buf = Vec::new();
        PoseInFrame {
            timestamp: None,
            frame_id: CAMERA_FRAME_ID.into(),
            pose: None,
        }
        .encode(&mut buf)
        .unwrap();
        assert_eq!(
            PoseFields::parse(&buf).unwrap_err(),
            "PoseInFrame without a pose"
        );
        buf.clear();
        PoseInFrame {
            timestamp: None,
            frame_id: String::new(),
            pose: Some(Pose {
                position: None,
                orientation: Some(Quaternion {
                    w: 1.0,
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                }),
            }),
        }
        .encode(&mut buf)
        .unwrap();
        assert_eq!(
            PoseFields::parse(&buf).unwrap_err(),
            "pose without a position"
        );
    }
}
