//! Seeded, version-stable randomness: every random choice in a build derives from
//! (build seed, stage, object id, part, index), never from time or thread order.
//!
//! The generator is implemented here (xoshiro256**) rather than taken from `rand` so that the
//! bytes of a dataset never change because a dependency changed its stream.

use sha2::{Digest, Sha256};

/// The identity of one random stream.
#[derive(Debug, Clone, Copy)]
pub struct SeedKey<'a> {
    /// The build's seed (from the manifest).
    pub build_seed: u64,
    /// Name of the stream's consumer (`render`, `language`, ...).
    pub stage: &'a str,
    /// Object the stream is for (empty when none).
    pub object_id: &'a str,
    /// Global part label the stream is for; -1 for a whole-object stream.
    pub part: i64,
    /// Index of the stream among those of the same (stage, object, part).
    pub index: u64,
}

impl SeedKey<'_> {
    /// A 256-bit seed from the key; the fields are length-prefixed so no two keys collide.
    pub fn seed(&self) -> [u64; 4] {
        let mut h = Sha256::new();
        h.update(b"langshape-rng-v1");
        h.update(self.build_seed.to_le_bytes());
        for s in [self.stage, self.object_id] {
            h.update((s.len() as u64).to_le_bytes());
            h.update(s.as_bytes());
        }
        h.update(self.part.to_le_bytes());
        h.update(self.index.to_le_bytes());
        let d = h.finalize();
        let mut out = [0u64; 4];
        for (i, o) in out.iter_mut().enumerate() {
            let mut b = [0u8; 8];
            b.copy_from_slice(&d[i * 8..i * 8 + 8]);
            *o = u64::from_le_bytes(b);
        }
        if out == [0; 4] {
            out[0] = 1;
        }
        out
    }

    /// A fresh generator seeded from the key.
    pub fn rng(&self) -> Rng {
        Rng { s: self.seed() }
    }
}

/// xoshiro256** generator.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator from a single integer (tests, tools); builds use [`SeedKey`].
    pub fn from_u64(seed: u64) -> Self {
        SeedKey {
            build_seed: seed,
            stage: "",
            object_id: "",
            part: 0,
            index: 0,
        }
        .rng()
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// Uniform integer in [0, n); `n == 0` gives 0.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        // Lemire's multiply-shift; the bias is below 2^-64 * n, irrelevant here.
        ((self.next_u64() as u128 * n as u128) >> 64) as u64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.f64();
        let u2 = self.f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A uniformly distributed unit vector.
    pub fn unit_vector(&mut self) -> [f64; 3] {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        [r * phi.cos(), r * phi.sin(), z]
    }

    /// Fisher-Yates shuffle.
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            v.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_key_same_stream_and_fields_separate() {
        let k = SeedKey {
            build_seed: 7,
            stage: "render",
            object_id: "03797390/abc",
            part: 36,
            index: 2,
        };
        let a: Vec<u64> = (0..4)
            .map(|_| 0)
            .scan(k.rng(), |r, _| Some(r.next_u64()))
            .collect();
        let b: Vec<u64> = (0..4)
            .map(|_| 0)
            .scan(k.rng(), |r, _| Some(r.next_u64()))
            .collect();
        assert_eq!(a, b);
        let k2 = SeedKey { index: 3, ..k };
        assert_ne!(k.seed(), k2.seed());
        let k3 = SeedKey {
            stage: "render0",
            object_id: "3797390/abc",
            ..k
        };
        assert_ne!(k.seed(), k3.seed());
    }

    #[test]
    fn uniform_moments() {
        let mut r = Rng::from_u64(1);
        let n = 100_000;
        let mean: f64 = (0..n).map(|_| r.f64()).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        let nm: f64 = (0..n).map(|_| r.normal()).sum::<f64>() / n as f64;
        assert!(nm.abs() < 0.02, "{nm}");
        assert!((0..1000).all(|_| r.below(7) < 7));
    }
}
