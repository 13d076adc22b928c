//! The fuzz targets' decoder: numbers read from the fuzzer's bytes, zero past their end.

/// Reads `f32`s and small integers from the input, zero past its end.
pub struct Input<'a>(pub &'a [u8]);

impl Input<'_> {
    /// The next byte.
    pub fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((b, rest)) => {
                self.0 = rest;
                *b
            }
            None => 0,
        }
    }
    /// The next four bytes as an `f32` bit pattern.
    pub fn f32(&mut self) -> f32 {
        f32::from_bits(u32::from_le_bytes([
            self.byte(),
            self.byte(),
            self.byte(),
            self.byte(),
        ]))
    }
}
