//! Voxel keys and a fast deterministic hasher for them, shared by every stage that hashes grid
//! cells (PointMap's map, point morphology's ball index, the network's grid subsampling).

use std::hash::{BuildHasherDefault, Hasher};

/// Multiplicative hasher for `u64` voxel keys (deterministic, no per-process seed: the order
/// of a map never leaks anyway, but lookups stay reproducible in timing too).
#[derive(Debug, Default, Clone, Copy)]
pub struct KeyHasher(u64);

impl Hasher for KeyHasher {
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    #[inline]
    fn write_u64(&mut self, k: u64) {
        // fold the high bits down: hashbrown uses the top 7 bits as tag and the low bits as bucket.
        let h = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        self.0 = h ^ (h >> 29);
    }
}

/// `HashMap` keyed by packed cells, with [`KeyHasher`].
pub type KeyMap<V> = std::collections::HashMap<u64, V, BuildHasherDefault<KeyHasher>>;

/// Bits per axis of a packed key.
pub const KEY_BITS: u32 = 21;
const KEY_OFFSET: i64 = 1 << (KEY_BITS - 1);
const KEY_MASK: i64 = (1 << KEY_BITS) - 1;

/// Packs up to 3 cell coordinates into one `u64` (21 bits per axis: ±10⁶ cells, ±31 km at
/// 3 cm; coordinates beyond wrap around).
#[inline]
pub fn pack_cell<const K: usize>(c: [i32; K]) -> u64 {
    let mut out = 0u64;
    for (k, &v) in c.iter().enumerate().take(3) {
        out |= (((i64::from(v) + KEY_OFFSET) & KEY_MASK) as u64) << (KEY_BITS * k as u32);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_keys_are_distinct_and_hash_deterministically() {
        let mut seen = std::collections::HashSet::new();
        for x in -3..3 {
            for y in -3..3 {
                for z in -3..3 {
                    assert!(seen.insert(pack_cell([x, y, z])), "{x} {y} {z}");
                }
            }
        }
        assert_eq!(pack_cell([0]), 1 << 20);
        assert_eq!(pack_cell([-1, 0]), ((1 << 20) - 1) | (1 << 41));
        let h = |k: u64| {
            let mut s = KeyHasher::default();
            s.write_u64(k);
            s.finish()
        };
        assert_eq!(h(pack_cell([1, 2, 3])), h(pack_cell([1, 2, 3])));
        assert_ne!(h(pack_cell([1, 2, 3])), h(pack_cell([1, 2, 4])));
    }
}
