//! Zero-copy scan of the messages in an MCAP file's data section.
//!
//! The `mcap` crate's readers copy every record out of the file; replay must not (the frame is
//! to be copied once, into shared memory). This scanner walks the records of a memory-mapped
//! file by the MCAP specification and borrows message payloads from the map. It reads
//! uncompressed chunks (what [`crate::recording`] writes); a compressed chunk is an error that
//! says so. The summary, metadata and indexes are still read with the `mcap` crate.

const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0F;

/// A message record, its payload borrowed from the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawMsg<'a> {
    /// Channel id.
    pub channel_id: u16,
    /// Log time, ns.
    pub log_time: u64,
    /// Serialised message.
    pub data: &'a [u8],
    /// Byte offset of the message record in the file.
    pub file_offset: u64,
}

/// Iterator over the message records of an MCAP file, in file order.
pub struct MessageScan<'a> {
    buf: &'a [u8],
    pos: usize,
    chunk_end: Option<usize>,
    done: bool,
}

impl<'a> MessageScan<'a> {
    /// Scans `buf`, a whole MCAP file (magic included).
    pub fn new(buf: &'a [u8]) -> Self {
        Self {
            buf,
            pos: 8,
            chunk_end: None,
            done: buf.len() < 8,
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| {
                format!(
                    "{what} at offset {} runs past the end of the file ({} bytes)",
                    self.pos,
                    self.buf.len()
                )
            })?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn record(&mut self) -> Result<Option<RawMsg<'a>>, String> {
        if let Some(end) = self.chunk_end
            && self.pos >= end
        {
            self.chunk_end = None;
        }
        let offset = self.pos as u64;
        let op = self.take(1, "record opcode")?[0];
        let len = u64::from_le_bytes(self.take(8, "record length")?.try_into().expect("8 bytes"))
            as usize;
        match op {
            OP_MESSAGE => {
                let body = self.take(len, "message record")?;
                if body.len() < 22 {
                    return Err(format!(
                        "message record at offset {offset} is {} bytes, shorter than its header",
                        body.len()
                    ));
                }
                Ok(Some(RawMsg {
                    channel_id: u16::from_le_bytes([body[0], body[1]]),
                    log_time: u64::from_le_bytes(body[6..14].try_into().expect("8 bytes")),
                    data: &body[22..],
                    file_offset: offset,
                }))
            }
            OP_CHUNK if self.chunk_end.is_none() => {
                let body_start = self.pos;
                self.take(8 + 8 + 8 + 4, "chunk header")?;
                let clen = u32::from_le_bytes(
                    self.take(4, "chunk compression")?
                        .try_into()
                        .expect("4 bytes"),
                ) as usize;
                let compression = self.take(clen, "chunk compression")?;
                if !compression.is_empty() {
                    return Err(format!(
                        "chunk at offset {offset} is compressed ({}); replay reads uncompressed recordings only",
                        String::from_utf8_lossy(compression)
                    ));
                }
                let rlen = u64::from_le_bytes(
                    self.take(8, "chunk records length")?
                        .try_into()
                        .expect("8 bytes"),
                ) as usize;
                let records_start = self.pos;
                let end = records_start
                    .checked_add(rlen)
                    .filter(|&e| e <= body_start + len && e <= self.buf.len());
                let end = end.ok_or_else(|| {
                    format!("chunk at offset {offset} runs past its record or the file")
                })?;
                self.chunk_end = Some(end);
                Ok(None)
            }
            OP_DATA_END if self.chunk_end.is_none() => {
                self.done = true;
                Ok(None)
            }
            _ => {
                self.take(len, "record")?;
                Ok(None)
            }
        }
    }
}

impl<'a> Iterator for MessageScan<'a> {
    type Item = Result<RawMsg<'a>, String>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            if self.pos >= self.buf.len() {
                self.done = true;
                return Some(Err(
                    "the file ends before its data-end record (truncated)".into()
                ));
            }
            match self.record() {
                Ok(Some(m)) => return Some(Ok(m)),
                Ok(None) => {}
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
        None
    }
}
