//! Little-endian encodings of numeric arrays as BLOBs. DMP weights are f32 (4 bytes per
//! parameter, the paper's eq. 14); raw trials are f64 so relearning sees the data as recorded.

/// Each value's `N` little-endian bytes, in order.
fn to_le<T, const N: usize>(values: impl IntoIterator<Item = T>, le: fn(T) -> [u8; N]) -> Vec<u8> {
    values.into_iter().flat_map(le).collect()
}

/// The values of `N` little-endian bytes each; `None` unless `bytes` holds whole values.
fn from_le<T, const N: usize>(bytes: &[u8], value: fn([u8; N]) -> T) -> Option<Vec<T>> {
    if bytes.len() % N != 0 {
        return None;
    }
    Some(
        bytes
            .chunks_exact(N)
            .map(|c| value(c.try_into().expect("chunk of N")))
            .collect(),
    )
}

pub fn f32_to_le(values: &[f32]) -> Vec<u8> {
    to_le(values.iter().copied(), f32::to_le_bytes)
}

pub fn f32_from_le(bytes: &[u8]) -> Option<Vec<f32>> {
    from_le(bytes, f32::from_le_bytes)
}

pub fn f64_to_le<'a>(values: impl IntoIterator<Item = &'a f64>) -> Vec<u8> {
    to_le(values.into_iter().copied(), f64::to_le_bytes)
}

pub fn f64_from_le(bytes: &[u8]) -> Option<Vec<f64>> {
    from_le(bytes, f64::from_le_bytes)
}

/// Rows of 7 values, row-major.
pub fn rows7_to_le(rows: &[[f64; 7]]) -> Vec<u8> {
    f64_to_le(rows.iter().flatten())
}

pub fn rows7_from_le(bytes: &[u8]) -> Option<Vec<[f64; 7]>> {
    let flat = f64_from_le(bytes)?;
    if flat.len() % 7 != 0 {
        return None;
    }
    Some(
        flat.chunks_exact(7)
            .map(|c| c.try_into().expect("chunk of 7"))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_round_trip_is_four_bytes_per_value() {
        let v = [1.5f32, -2.25, 0.0, f32::MAX];
        let b = f32_to_le(&v);
        assert_eq!(b.len(), 16);
        assert_eq!(f32_from_le(&b).unwrap(), v);
        assert!(f32_from_le(&b[..3]).is_none());
    }

    #[test]
    fn rows_round_trip() {
        let rows = vec![[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]; 3];
        assert_eq!(rows7_from_le(&rows7_to_le(&rows)).unwrap(), rows);
    }
}
