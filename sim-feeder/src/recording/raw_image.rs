//! Zero-copy view of a `foxglove.RawImage` protobuf message.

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

    fn skip(&mut self, wire: u64) -> Result<(), String> {
        match wire {
            0 => self.varint().map(|_| ()),
            1 => {
                self.pos += 8;
                (self.pos <= self.buf.len())
                    .then_some(())
                    .ok_or("truncated fixed64".into())
            }
            2 => self.bytes().map(|_| ()),
            5 => self.fixed32().map(|_| ()),
            w => Err(format!("unsupported wire type {w}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::CAMERA_FRAME_ID;
    use crate::recording::writer::timestamp;
    use foxglove::Decode;
    use foxglove::Encode;
    use foxglove::messages::RawImage;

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
}
