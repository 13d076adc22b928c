//! FNV-1a, 64 bits: the checksum of the journal's lines and of a portfolio's state.

/// FNV-1a, 64 bits: a checksum that catches torn writes and flipped bytes (not an
/// authenticity check).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}
