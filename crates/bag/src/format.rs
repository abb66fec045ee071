//! The bytes of ROS bag format 2.0 (<http://wiki.ros.org/Bags/Format/2.0>): constants, record encoding for the
//! writer, and a bounds-checked record parser for the reader's fallback scan.
//!
//! A record is `header_len: u32, header, data_len: u32, data`; a header is a sequence of fields
//! `field_len: u32, name=value`. All integers are little-endian; a time is `sec: u32, nsec: u32`.

/// The version line every 2.0 bag starts with.
pub(crate) const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
/// The prefix shared by every bag version line.
pub(crate) const MAGIC_PREFIX: &[u8] = b"#ROSBAG V";

pub(crate) const OP_MSG_DATA: u8 = 0x02;
pub(crate) const OP_FILE_HEADER: u8 = 0x03;
pub(crate) const OP_INDEX_DATA: u8 = 0x04;
pub(crate) const OP_CHUNK: u8 = 0x05;
pub(crate) const OP_CHUNK_INFO: u8 = 0x06;
pub(crate) const OP_CONNECTION: u8 = 0x07;

/// The file header record's header plus padding is this long, as rosbag writes it, so that it can be rewritten
/// in place when the bag is closed.
pub(crate) const FILE_HEADER_LEN: usize = 4096;

/// Appends one header field `name=value` with its length prefix.
pub(crate) fn put_field(buf: &mut Vec<u8>, name: &str, value: &[u8]) {
    let len = name.len() + 1 + value.len();
    // Field lengths are bounded by the callers (names are short; values are checked against u32 before).
    buf.extend_from_slice(&(len as u32).to_le_bytes());
    buf.extend_from_slice(name.as_bytes());
    buf.push(b'=');
    buf.extend_from_slice(value);
}

/// Appends a whole record (header and data, each with its length prefix). Lengths must fit a u32 (checked by
/// the writer before).
pub(crate) fn put_record(out: &mut Vec<u8>, header: &[u8], data: &[u8]) {
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

/// The 8 bytes of a ROS `time` for `ns` nanoseconds since the epoch (`ns` < 2^32 s, checked by the writer).
pub(crate) fn time_bytes(ns: u64) -> [u8; 8] {
    let sec = (ns / 1_000_000_000) as u32;
    let nsec = (ns % 1_000_000_000) as u32;
    let mut b = [0u8; 8];
    b[..4].copy_from_slice(&sec.to_le_bytes());
    b[4..].copy_from_slice(&nsec.to_le_bytes());
    b
}

/// The file header record (op 0x03), padded with spaces to [`FILE_HEADER_LEN`] like rosbag.
pub(crate) fn file_header_record(index_pos: u64, conn_count: u32, chunk_count: u32) -> Vec<u8> {
    let mut h = Vec::with_capacity(96);
    put_field(&mut h, "op", &[OP_FILE_HEADER]);
    put_field(&mut h, "index_pos", &index_pos.to_le_bytes());
    put_field(&mut h, "conn_count", &conn_count.to_le_bytes());
    put_field(&mut h, "chunk_count", &chunk_count.to_le_bytes());
    let pad = vec![b' '; FILE_HEADER_LEN.saturating_sub(h.len())];
    let mut out = Vec::with_capacity(8 + FILE_HEADER_LEN);
    put_record(&mut out, &h, &pad);
    out
}

/// Why a record could not be parsed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum RecordError {
    /// The buffer ends inside the record: `needed` bytes from the record start, `available` there.
    Truncated(String),
    /// The record is malformed.
    Corrupt(String),
}

/// The fields of one record header, in file order.
#[derive(Debug, Clone)]
pub(crate) struct Fields<'a>(Vec<(&'a str, &'a [u8])>);

impl<'a> Fields<'a> {
    /// Splits a header into `name=value` fields, checking every length.
    pub(crate) fn parse(mut buf: &'a [u8]) -> Result<Self, String> {
        let mut fields = Vec::new();
        while !buf.is_empty() {
            let len = read_u32(buf, 0).ok_or_else(|| format!("header field length cut ({} bytes left)", buf.len()))?;
            let len = len as usize;
            let body = buf
                .get(4..4usize.saturating_add(len))
                .ok_or_else(|| format!("header field of {len} bytes runs past the header ({} left)", buf.len() - 4))?;
            let eq = body.iter().position(|&b| b == b'=').ok_or_else(|| "header field without '='".to_string())?;
            let name = std::str::from_utf8(&body[..eq]).map_err(|_| "header field name is not UTF-8".to_string())?;
            fields.push((name, &body[eq + 1..]));
            buf = &buf[4 + len..];
        }
        Ok(Fields(fields))
    }

    /// The value of field `name`, if present (the first one).
    pub(crate) fn get(&self, name: &str) -> Option<&'a [u8]> {
        self.0.iter().find(|(n, _)| *n == name).map(|(_, v)| *v)
    }

    fn require(&self, name: &str) -> Result<&'a [u8], String> {
        self.get(name).ok_or_else(|| format!("header field {name:?} missing"))
    }

    /// The one-byte `op` field.
    pub(crate) fn op(&self) -> Result<u8, String> {
        match self.require("op")? {
            [op] => Ok(*op),
            v => Err(format!("header field \"op\" has {} bytes, expected 1", v.len())),
        }
    }

    /// A u32 field.
    pub(crate) fn u32(&self, name: &str) -> Result<u32, String> {
        let v = self.require(name)?;
        <[u8; 4]>::try_from(v)
            .map(u32::from_le_bytes)
            .map_err(|_| format!("header field {name:?} has {} bytes, expected 4", v.len()))
    }

    /// A u64 field.
    pub(crate) fn u64(&self, name: &str) -> Result<u64, String> {
        let v = self.require(name)?;
        <[u8; 8]>::try_from(v)
            .map(u64::from_le_bytes)
            .map_err(|_| format!("header field {name:?} has {} bytes, expected 8", v.len()))
    }

    /// A time field, as nanoseconds since the epoch.
    pub(crate) fn time(&self, name: &str) -> Result<i64, String> {
        let v = self.require(name)?;
        let b =
            <[u8; 8]>::try_from(v).map_err(|_| format!("header field {name:?} has {} bytes, expected 8", v.len()))?;
        Ok(time_from_bytes(b))
    }

    /// A UTF-8 string field.
    pub(crate) fn str(&self, name: &str) -> Result<&'a str, String> {
        std::str::from_utf8(self.require(name)?).map_err(|_| format!("header field {name:?} is not UTF-8"))
    }
}

/// Nanoseconds since the epoch of the 8 bytes of a ROS `time`.
pub(crate) fn time_from_bytes(b: [u8; 8]) -> i64 {
    let sec = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let nsec = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
    i64::from(sec) * 1_000_000_000 + i64::from(nsec)
}

/// The little-endian u32 at `at`, if the buffer holds it.
pub(crate) fn read_u32(buf: &[u8], at: usize) -> Option<u32> {
    let b = buf.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// One record parsed from a buffer.
#[derive(Debug, Clone)]
pub(crate) struct Record<'a> {
    pub(crate) op: u8,
    pub(crate) fields: Fields<'a>,
    pub(crate) data: &'a [u8],
}

/// Parses the record starting at `pos` of `buf`; returns it and the position after it.
pub(crate) fn parse_record(buf: &[u8], pos: usize) -> Result<(Record<'_>, usize), RecordError> {
    let left = buf.len().saturating_sub(pos);
    let header_len = read_u32(buf, pos)
        .ok_or_else(|| RecordError::Truncated(format!("record header length cut ({left} bytes left)")))?
        as usize;
    let header_end = pos + 4 + header_len;
    let header = buf.get(pos + 4..header_end).ok_or_else(|| {
        RecordError::Truncated(format!("record header of {header_len} bytes runs past the end ({left} bytes left)"))
    })?;
    let data_len = read_u32(buf, header_end)
        .ok_or_else(|| RecordError::Truncated(format!("record data length cut ({left} bytes left)")))?
        as usize;
    let end = header_end + 4 + data_len;
    let data = buf.get(header_end + 4..end).ok_or_else(|| {
        RecordError::Truncated(format!(
            "record data of {data_len} bytes runs past the end ({} bytes left)",
            buf.len().saturating_sub(header_end + 4)
        ))
    })?;
    let fields = Fields::parse(header).map_err(RecordError::Corrupt)?;
    let op = fields.op().map_err(RecordError::Corrupt)?;
    Ok((Record { op, fields, data }, end))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_header_is_padded_like_rosbag() {
        let r = file_header_record(123, 4, 5);
        // 4-byte header length + header + 4-byte data length + padding = 4104 bytes, as rosbag writes it.
        assert_eq!(r.len(), 4 + 4096 + 4);
        let (rec, end) = parse_record(&r, 0).expect("parses");
        assert_eq!(end, r.len());
        assert_eq!(rec.op, OP_FILE_HEADER);
        assert_eq!(rec.fields.u64("index_pos"), Ok(123));
        assert_eq!(rec.fields.u32("conn_count"), Ok(4));
        assert_eq!(rec.fields.u32("chunk_count"), Ok(5));
        assert!(rec.data.iter().all(|&b| b == b' '));
    }

    #[test]
    fn every_cut_of_a_record_is_reported_not_panicked() {
        let mut h = Vec::new();
        put_field(&mut h, "op", &[OP_MSG_DATA]);
        put_field(&mut h, "conn", &7u32.to_le_bytes());
        put_field(&mut h, "time", &time_bytes(1_500_000_000));
        let mut r = Vec::new();
        put_record(&mut r, &h, b"payload");
        for cut in 0..r.len() {
            assert!(matches!(parse_record(&r[..cut], 0), Err(RecordError::Truncated(_))), "cut at {cut}");
        }
        let (rec, _) = parse_record(&r, 0).expect("whole record parses");
        assert_eq!(rec.fields.time("time"), Ok(1_500_000_000));
        assert_eq!(rec.fields.u32("conn"), Ok(7));
        assert_eq!(rec.data, b"payload");
        assert!(rec.fields.u32("time").is_err(), "8-byte field read as u32 must fail");
    }

    #[test]
    fn malformed_fields_are_corrupt() {
        let mut r = Vec::new();
        put_record(&mut r, &[3, 0, 0, 0, b'o', b'p', b'x'], b"");
        assert!(matches!(parse_record(&r, 0), Err(RecordError::Corrupt(_))));
        let mut r = Vec::new();
        put_record(&mut r, &[200, 0, 0, 0, b'o'], b"");
        assert!(matches!(parse_record(&r, 0), Err(RecordError::Corrupt(_))));
    }
}
