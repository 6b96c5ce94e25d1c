//! `verify`: every check a recording's bytes allow, with the `mcap` crate's own reader.
//!
//! Replay checks chunk CRCs as it reads ([`crate::scan`]); this reads the whole file once more
//! with the MCAP library's linear reader, which checks the record framing, every chunk's CRC,
//! the data section's CRC (DataEnd) and the summary section's CRC (Footer), and that nothing
//! follows the closing magic. A CRC stored as zero means "not computed" (MCAP specification)
//! and is reported as such, not as checked.

use std::path::Path;

use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::RecordingError;

const OP_FOOTER: u8 = 0x02;
const OP_MESSAGE: u8 = 0x05;
const OP_DATA_END: u8 = 0x0F;

/// What [`verify_bytes`] checked.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Integrity {
    /// Message records read.
    pub messages: u64,
    /// The DataEnd record carried a data-section CRC, and it matched.
    pub data_crc_checked: bool,
    /// The Footer carried a summary CRC, and it matched.
    pub summary_crc_checked: bool,
}

/// Reads `bytes`, a whole MCAP file, checking every CRC it carries. `path` names the file in
/// errors.
pub fn verify_bytes(path: &Path, bytes: &[u8]) -> Result<Integrity, RecordingError> {
    let fail = |e: mcap::McapError| RecordingError::Corrupt {
        path: path.to_owned(),
        cause: e,
    };
    let options = LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_check_finishes_after_end_magic(true)
        // no record in a recording is larger than the file that holds it
        .with_record_length_limit(bytes.len());
    let mut reader = LinearReader::new_with_options(options);
    let mut fed = 0usize;
    let mut out = Integrity::default();
    while let Some(event) = reader.next_event() {
        match event.map_err(fail)? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(bytes.len() - fed);
                reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
                reader.notify_read(n);
                fed += n;
            }
            LinearReadEvent::Record { opcode, data } => match opcode {
                OP_MESSAGE => out.messages += 1,
                // the reader has already compared these with what it computed
                OP_DATA_END => out.data_crc_checked = data.len() >= 4 && data[..4] != [0; 4],
                OP_FOOTER => out.summary_crc_checked = data.len() >= 20 && data[16..20] != [0; 4],
                _ => {}
            },
        }
    }
    Ok(out)
}
