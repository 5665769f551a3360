//! TFRecord framing, the container of TensorBoard's event files (TensorFlow's
//! `core/lib/io/record_writer.cc`, tensorboard's `summary/writer/record_writer.py`). Each record
//! is, little-endian:
//!
//! | bytes | holds |
//! |---|---|
//! | 8 | payload length n (u64) |
//! | 4 | masked CRC-32C of those 8 length bytes (u32) |
//! | n | payload |
//! | 4 | masked CRC-32C of the payload (u32) |
//!
//! with mask(c) = ((c >> 15) | (c << 17)) + 0xa282ead8 (wrapping), i.e. c rotated right by 15.

/// CRC-32C (Castagnoli), reflected polynomial.
const CRC32C_POLY: u32 = 0x82F6_3B78;

/// The byte-at-a-time lookup table of CRC-32C, built at compile time.
const CRC32C_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 1 == 1 { (c >> 1) ^ CRC32C_POLY } else { c >> 1 };
            bit += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// The constant TFRecord adds to a rotated CRC.
const MASK_DELTA: u32 = 0xa282_ead8;

/// Bytes of a record's framing: the length, its CRC and the payload's CRC.
const FRAMING: usize = 8 + 4 + 4;

/// CRC-32C of `bytes` (initial value and final xor 0xFFFFFFFF, as iSCSI and TensorFlow use it).
pub(super) fn crc32c(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc = CRC32C_TABLE[((crc ^ u32::from(b)) & 0xff) as usize] ^ (crc >> 8);
    }
    !crc
}

/// TFRecord's masked CRC-32C of `bytes`.
pub(super) fn masked_crc32c(bytes: &[u8]) -> u32 {
    crc32c(bytes).rotate_right(15).wrapping_add(MASK_DELTA)
}

/// Appends one framed record holding `payload` to `out`.
pub(super) fn push_record(out: &mut Vec<u8>, payload: &[u8]) {
    let length = (payload.len() as u64).to_le_bytes();
    out.reserve(payload.len() + FRAMING);
    out.extend_from_slice(&length);
    out.extend_from_slice(&masked_crc32c(&length).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&masked_crc32c(payload).to_le_bytes());
}

/// The payloads of the whole, intact records at the start of `bytes`, in order: reading stops at
/// the end, at a record cut short (a write interrupted by a crash) or at a CRC mismatch.
pub(super) fn read_records(bytes: &[u8]) -> Vec<&[u8]> {
    let mut records = Vec::new();
    let mut rest = bytes;
    while rest.len() >= FRAMING {
        let (length, tail) = rest.split_at(8);
        let length_crc = u32::from_le_bytes(tail[..4].try_into().expect("4 bytes"));
        if masked_crc32c(length) != length_crc {
            break;
        }
        let n = u64::from_le_bytes(length.try_into().expect("8 bytes"));
        let Some(n) = usize::try_from(n).ok().filter(|&n| n <= tail.len() - 8) else {
            break;
        };
        let (payload, tail) = tail[4..].split_at(n);
        let payload_crc = u32::from_le_bytes(tail[..4].try_into().expect("4 bytes"));
        if masked_crc32c(payload) != payload_crc {
            break;
        }
        records.push(payload);
        rest = &tail[4..];
    }
    records
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_has_the_published_check_values() {
        // The CRC catalogue's check value of CRC-32C, and RFC 3720 (iSCSI) appendix B.4.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xFFu8; 32]), 0x62A8_AB43);
        let ascending: Vec<u8> = (0..32).collect();
        assert_eq!(crc32c(&ascending), 0x46DD_794E);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn the_mask_rotates_right_by_15_and_adds_the_delta_wrapping() {
        // 0xE3069283: its low 15 bits 0x1283 move to the top, its high 17 bits 0x1C60D to the
        // bottom: 0x2507C60D; + 0xa282ead8 = 0xC78AB0E5.
        assert_eq!(crc32c(b"123456789").rotate_right(15), (0x1283 << 17) | 0x1_C60D);
        assert_eq!(masked_crc32c(b"123456789"), 0xC78A_B0E5);
        // 32 zero bytes: 0x8A9136AA → 0x36AA << 17 | 0x11522 = 0x6D551522; + the delta passes 2^32.
        // (TensorBoard's own masked_crc32c, in tensorboard/compat/tensorflow_stub, gives the same.)
        assert_eq!(masked_crc32c(&[0u8; 32]), 0x6D55_1522u32.wrapping_add(0xa282_ead8));
        assert_eq!(masked_crc32c(&[0u8; 32]), 0x0FD7_FFFA);
        assert_eq!(masked_crc32c(b""), 0xa282_ead8);
    }

    #[test]
    fn a_record_is_length_crc_payload_crc() {
        let mut out = Vec::new();
        push_record(&mut out, b"123456789");
        assert_eq!(out.len(), 8 + 4 + 9 + 4);
        assert_eq!(&out[..8], &[9, 0, 0, 0, 0, 0, 0, 0], "u64 little-endian length");
        assert_eq!(&out[8..12], &masked_crc32c(&out[..8]).to_le_bytes());
        assert_eq!(&out[12..21], b"123456789");
        assert_eq!(&out[21..], &0xC78A_B0E5u32.to_le_bytes(), "masked CRC of the payload, little-endian");
        push_record(&mut out, b"");
        assert_eq!(out.len(), 25 + 16);
        assert_eq!(read_records(&out), vec![&b"123456789"[..], &b""[..]]);
    }

    #[test]
    fn reading_stops_at_a_cut_or_damaged_record() {
        let mut out = Vec::new();
        push_record(&mut out, b"first");
        push_record(&mut out, b"second");
        let whole = out.len();
        assert_eq!(read_records(&out[..whole - 1]), vec![&b"first"[..]], "payload CRC cut short");
        assert_eq!(read_records(&out[..21 + 10]), vec![&b"first"[..]], "length cut short");
        let mut damaged = out.clone();
        damaged[21 + 12] ^= 1; // a bit of "second"
        assert_eq!(read_records(&damaged), vec![&b"first"[..]]);
        let mut huge = out.clone();
        huge[21..29].copy_from_slice(&u64::MAX.to_le_bytes());
        assert_eq!(read_records(&huge), vec![&b"first"[..]], "a length whose CRC fails");
    }
}
