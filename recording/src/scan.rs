//! Zero-copy scan of the messages in an MCAP file's data section.
//!
//! The `mcap` crate's readers copy every record out of the file; replay must not (the frame is
//! to be copied once, into shared memory). This scanner walks the records of a memory-mapped
//! file by the MCAP specification and borrows message payloads from the map. It reads
//! uncompressed chunks (what [`crate::recording`] writes); a compressed chunk is an error that
//! says so. The summary, metadata and indexes are still read with the `mcap` crate.
//!
//! Every chunk's CRC (when the writer stored one, i.e. it is not zero) is checked before any of
//! its messages is returned, so a corrupt recording is refused, not replayed: CRC-32 runs at
//! several GB/s: about 6 µs per frame at the default camera, and reading a frame, CRC included,
//! about 16 µs (`cargo bench -p sim-feeder --bench read`).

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
        // inside a chunk, a record may not run past the chunk's records
        let (limit, of) = match self.chunk_end {
            Some(end) => (end, "its chunk"),
            None => (self.buf.len(), "the file"),
        };
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= limit)
            .ok_or_else(|| {
                format!(
                    "{what} at offset {} ({n} bytes) runs past the end of {of} (offset {limit}); the file is truncated or corrupt",
                    self.pos,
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
                let record_end = body_start
                    .checked_add(len)
                    .filter(|&e| e <= self.buf.len())
                    .ok_or_else(|| {
                        format!(
                            "chunk at offset {offset} declares {len} bytes, past the end of the file ({} bytes); the file is truncated or corrupt",
                            self.buf.len()
                        )
                    })?;
                let header = self.take(8 + 8 + 8, "chunk header")?;
                let uncompressed_size =
                    u64::from_le_bytes(header[16..24].try_into().expect("8 bytes"));
                let stored_crc =
                    u32::from_le_bytes(self.take(4, "chunk CRC")?.try_into().expect("4 bytes"));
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
                );
                let records_start = self.pos;
                let records_end = usize::try_from(rlen)
                    .ok()
                    .and_then(|r| records_start.checked_add(r));
                if records_end != Some(record_end) || rlen != uncompressed_size {
                    return Err(format!(
                        "chunk at offset {offset}: its record is {len} bytes but its header and {rlen} bytes of records (uncompressed size {uncompressed_size}) make {}; the file is corrupt",
                        (records_start - body_start) as u64 + rlen
                    ));
                }
                let records = &self.buf[records_start..record_end];
                if stored_crc != 0 {
                    let computed = crc32fast::hash(records);
                    if computed != stored_crc {
                        return Err(format!(
                            "chunk at offset {offset}: CRC mismatch (stored {stored_crc:#010x}, computed {computed:#010x}); the file is corrupt"
                        ));
                    }
                }
                self.chunk_end = Some(record_end);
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
