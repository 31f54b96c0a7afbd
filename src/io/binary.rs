//! A small binary codec for checkpoints: little-endian integers, every `f64` as its IEEE-754
//! bits (so each value, infinities and NaN payloads included, comes back bit for bit), and
//! sequences prefixed by their length. Types say how they are written through [`Persist`];
//! [`persist_fields!`](crate::persist_fields) writes the impl of a struct field by field.
//!
//! Reading never panics on bad input: a short or corrupt buffer gives an error naming the
//! byte offset, and a length prefix larger than what is left is refused before anything is
//! allocated.
//!
//! ```
//! use dibble::io::binary::{Decoder, Encoder, Persist};
//! let mut out = Encoder::new();
//! (0.1f64, vec![f64::NEG_INFINITY, -0.0], Some(7u32)).save(&mut out);
//! let bytes = out.into_bytes();
//! let mut input = Decoder::new(&bytes);
//! let back: (f64, Vec<f64>, Option<u32>) = Persist::load(&mut input).unwrap();
//! assert_eq!(back.0.to_bits(), 0.1f64.to_bits());
//! assert_eq!(back.1[1].to_bits(), (-0.0f64).to_bits());
//! input.finish().unwrap();
//! ```

use crate::dem::Vec3;
use parry3d_f64::math::{Pose, Rotation};

/// Bytes being written.
#[derive(Default)]
pub struct Encoder {
    bytes: Vec<u8>,
}

impl Encoder {
    /// An empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends raw bytes (no length prefix).
    pub fn raw(&mut self, bytes: &[u8]) {
        self.bytes.extend_from_slice(bytes);
    }

    /// Appends a length prefix.
    pub fn count(&mut self, n: usize) {
        self.raw(&(n as u64).to_le_bytes());
    }

    /// Number of bytes written so far.
    pub fn position(&self) -> usize {
        self.bytes.len()
    }

    /// The bytes written.
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
}

/// Bytes being read.
pub struct Decoder<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Decoder<'a> {
    /// Reads from `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// The next `n` bytes.
    pub fn raw(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "truncated: {n} bytes wanted at byte {}, {} left",
                self.at,
                self.bytes.len() - self.at
            ));
        };
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.raw(N)?);
        Ok(a)
    }

    /// A length prefix, refused when more than `remaining / min_item_bytes` items could not
    /// fit in what is left.
    pub fn count(&mut self, min_item_bytes: usize) -> Result<usize, String> {
        let at = self.at;
        let n = u64::from_le_bytes(self.array()?);
        let left = (self.bytes.len() - self.at) as u64;
        if n.saturating_mul(min_item_bytes.max(1) as u64) > left {
            return Err(format!(
                "corrupt length {n} at byte {at}: only {left} bytes follow"
            ));
        }
        Ok(n as usize)
    }

    /// Bytes read so far.
    pub fn position(&self) -> usize {
        self.at
    }

    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), String> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(format!(
                "{} unexpected bytes after byte {}",
                self.bytes.len() - self.at,
                self.at
            ))
        }
    }
}

/// A value that writes itself to an [`Encoder`] and reads itself back exactly.
pub trait Persist: Sized {
    /// Writes the value.
    fn save(&self, out: &mut Encoder);
    /// Reads a value written by [`Persist::save`].
    fn load(input: &mut Decoder) -> Result<Self, String>;
}

macro_rules! persist_number {
    ($($t:ty),*) => {$(
        impl Persist for $t {
            fn save(&self, out: &mut Encoder) {
                out.raw(&self.to_le_bytes());
            }
            fn load(input: &mut Decoder) -> Result<Self, String> {
                Ok(<$t>::from_le_bytes(input.array()?))
            }
        }
    )*};
}
persist_number!(u8, u16, u32, u64, i64);

impl Persist for f32 {
    fn save(&self, out: &mut Encoder) {
        out.raw(&self.to_bits().to_le_bytes());
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        Ok(f32::from_bits(u32::from_le_bytes(input.array()?)))
    }
}

impl Persist for f64 {
    fn save(&self, out: &mut Encoder) {
        out.raw(&self.to_bits().to_le_bytes());
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        Ok(f64::from_bits(u64::from_le_bytes(input.array()?)))
    }
}

impl Persist for usize {
    fn save(&self, out: &mut Encoder) {
        (*self as u64).save(out);
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let at = input.position();
        let v = u64::load(input)?;
        usize::try_from(v).map_err(|_| format!("value {v} at byte {at} does not fit a usize"))
    }
}

impl Persist for bool {
    fn save(&self, out: &mut Encoder) {
        out.raw(&[*self as u8]);
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let at = input.position();
        match input.raw(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("corrupt flag {b} at byte {at}, expected 0 or 1")),
        }
    }
}

impl Persist for String {
    fn save(&self, out: &mut Encoder) {
        out.count(self.len());
        out.raw(self.as_bytes());
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let n = input.count(1)?;
        let at = input.position();
        String::from_utf8(input.raw(n)?.to_vec())
            .map_err(|_| format!("text at byte {at} is not UTF-8"))
    }
}

impl<T: Persist> Persist for Vec<T> {
    fn save(&self, out: &mut Encoder) {
        out.count(self.len());
        for v in self {
            v.save(out);
        }
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let n = input.count(1)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(T::load(input)?);
        }
        Ok(v)
    }
}

impl<T: Persist> Persist for Option<T> {
    fn save(&self, out: &mut Encoder) {
        self.is_some().save(out);
        if let Some(v) = self {
            v.save(out);
        }
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        Ok(if bool::load(input)? {
            Some(T::load(input)?)
        } else {
            None
        })
    }
}

impl<T: Persist + Copy + Default, const N: usize> Persist for [T; N] {
    fn save(&self, out: &mut Encoder) {
        for v in self {
            v.save(out);
        }
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let mut a = [T::default(); N];
        for v in &mut a {
            *v = T::load(input)?;
        }
        Ok(a)
    }
}

macro_rules! persist_tuple {
    ($($name:ident),*) => {
        impl<$($name: Persist),*> Persist for ($($name,)*) {
            #[allow(non_snake_case)]
            fn save(&self, out: &mut Encoder) {
                let ($($name,)*) = self;
                $($name.save(out);)*
            }
            fn load(input: &mut Decoder) -> Result<Self, String> {
                Ok(($($name::load(input)?,)*))
            }
        }
    };
}
persist_tuple!(A, B);
persist_tuple!(A, B, C);
persist_tuple!(A, B, C, D);

impl Persist for Vec3 {
    fn save(&self, out: &mut Encoder) {
        [self.x, self.y, self.z].save(out);
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let [x, y, z] = <[f64; 3]>::load(input)?;
        Ok(Vec3::new(x, y, z))
    }
}

impl Persist for Pose {
    fn save(&self, out: &mut Encoder) {
        let q = self.rotation;
        [q.x, q.y, q.z, q.w].save(out);
        self.translation.save(out);
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let [x, y, z, w] = <[f64; 4]>::load(input)?;
        let translation = Vec3::load(input)?;
        Ok(Pose::from_parts(
            translation,
            Rotation::from_xyzw(x, y, z, w),
        ))
    }
}

/// Implements [`Persist`] for a struct by writing the named fields in order. Every field must
/// be listed: the struct literal of `load` does not compile otherwise, so a field added later
/// cannot be silently left out of checkpoints.
#[macro_export]
macro_rules! persist_fields {
    ($ty:ty { $($field:ident),* $(,)? }) => {
        impl $crate::io::binary::Persist for $ty {
            fn save(&self, out: &mut $crate::io::binary::Encoder) {
                $($crate::io::binary::Persist::save(&self.$field, out);)*
            }
            fn load(input: &mut $crate::io::binary::Decoder) -> Result<Self, String> {
                Ok(Self { $($field: $crate::io::binary::Persist::load(input)?,)* })
            }
        }
    };
}

/// A stable 64-bit FNV-1a hash of `bytes` (the same on every platform and build).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_float_comes_back_bit_for_bit() {
        let values = [
            0.0,
            -0.0,
            f64::MIN_POSITIVE / 3.0,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::from_bits(0x7ff8_dead_beef_0001),
            std::f64::consts::PI,
        ];
        let mut out = Encoder::new();
        values.to_vec().save(&mut out);
        let bytes = out.into_bytes();
        let back = Vec::<f64>::load(&mut Decoder::new(&bytes)).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&values));
    }

    #[test]
    fn truncated_or_oversized_input_is_an_error() {
        let mut out = Encoder::new();
        vec![1u32, 2, 3].save(&mut out);
        let bytes = out.into_bytes();
        for cut in 0..bytes.len() {
            assert!(Vec::<u32>::load(&mut Decoder::new(&bytes[..cut])).is_err());
        }
        let mut huge = u64::MAX.to_le_bytes().to_vec();
        huge.extend_from_slice(&[0; 8]);
        let e = Vec::<u64>::load(&mut Decoder::new(&huge)).unwrap_err();
        assert!(e.contains("corrupt length"), "{e}");
    }
}
