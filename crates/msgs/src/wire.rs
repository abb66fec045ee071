//! ROS 1 serialisation: little-endian primitives, `string` and variable arrays prefixed by a `u32` length,
//! fixed arrays without one, `time`/`duration` as two 32-bit words.
use crate::{DecodeError, Duration, Time};

/// A field type that ROS 1 serialises: every builtin, arrays of them and every generated message.
pub trait Wire: Sized {
    /// Appends `self` to `w`.
    fn write(&self, w: &mut Vec<u8>);
    /// Reads one value.
    ///
    /// # Errors
    /// [`DecodeError`] if the data ends early or is invalid.
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
    /// Appends the elements of a slice (one by one; `u8` copies the bytes at once).
    fn write_slice(items: &[Self], w: &mut Vec<u8>) {
        for x in items {
            x.write(w);
        }
    }
    /// Reads `n` elements (one by one; `u8` copies the bytes at once).
    ///
    /// # Errors
    /// [`DecodeError`] if the data ends early or is invalid.
    fn read_vec(r: &mut Reader<'_>, n: usize) -> Result<Vec<Self>, DecodeError> {
        let mut v = Vec::with_capacity(n.min(r.remaining()));
        for _ in 0..n {
            v.push(Self::read(r)?);
        }
        Ok(v)
    }
}

/// A cursor over serialised bytes.
#[derive(Debug)]
pub struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// Reads from the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Reader { data, pos: 0 }
    }
    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
    /// The next `n` bytes.
    ///
    /// # Errors
    /// [`DecodeError`] if fewer than `n` are left.
    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError(format!(
                "data ends at byte {} while reading {what} ({n} bytes wanted, {} left)",
                self.pos,
                self.remaining()
            )));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn length(&mut self) -> Result<usize, DecodeError> {
        Ok(u32::read(self)? as usize)
    }
}

macro_rules! primitive {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn write(&self, w: &mut Vec<u8>) {
                w.extend_from_slice(&self.to_le_bytes());
            }
            fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
                let b = r.take(std::mem::size_of::<$t>(), stringify!($t))?;
                Ok(<$t>::from_le_bytes(b.try_into().map_err(|_| DecodeError("short read".into()))?))
            }
        }
    )*};
}
primitive!(i8, i16, u16, i32, u32, i64, u64, f32, f64);

impl Wire for u8 {
    fn write(&self, w: &mut Vec<u8>) {
        w.push(*self);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(r.take(1, "uint8")?[0])
    }
    fn write_slice(items: &[Self], w: &mut Vec<u8>) {
        w.extend_from_slice(items);
    }
    fn read_vec(r: &mut Reader<'_>, n: usize) -> Result<Vec<Self>, DecodeError> {
        Ok(r.take(n, "uint8[]")?.to_vec())
    }
}

impl Wire for bool {
    fn write(&self, w: &mut Vec<u8>) {
        w.push(u8::from(*self));
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(r.take(1, "bool")?[0] != 0)
    }
}

impl Wire for String {
    fn write(&self, w: &mut Vec<u8>) {
        (self.len() as u32).write(w);
        w.extend_from_slice(self.as_bytes());
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let n = r.length()?;
        let b = r.take(n, "string")?;
        String::from_utf8(b.to_vec()).map_err(|e| DecodeError(format!("string is not UTF-8: {e}")))
    }
}

impl Wire for Time {
    fn write(&self, w: &mut Vec<u8>) {
        self.sec.write(w);
        self.nsec.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Time { sec: u32::read(r)?, nsec: u32::read(r)? })
    }
}

impl Wire for Duration {
    fn write(&self, w: &mut Vec<u8>) {
        self.sec.write(w);
        self.nsec.write(w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Duration { sec: i32::read(r)?, nsec: i32::read(r)? })
    }
}

impl<T: Wire> Wire for Vec<T> {
    fn write(&self, w: &mut Vec<u8>) {
        (self.len() as u32).write(w);
        T::write_slice(self, w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let n = r.length()?;
        T::read_vec(r, n)
    }
}

impl<T: Wire, const N: usize> Wire for [T; N] {
    fn write(&self, w: &mut Vec<u8>) {
        T::write_slice(self, w);
    }
    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let v = T::read_vec(r, N)?;
        v.try_into().map_err(|_| DecodeError(format!("fixed array of {N} elements")))
    }
}
