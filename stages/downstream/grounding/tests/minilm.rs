//! The frozen all-MiniLM-L6-v2 encoder from the venv that `scripts/setup.sh` fills: loads,
//! embeds, pools over real tokens only, and ranks related sentences above unrelated ones.
// Helpers outside #[test] functions count as non-test code to clippy (repo convention).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use candle_core::Device;
use langshape_grounding::{SentenceEncoder, minilm_dir_in_venv};

fn encoder() -> SentenceEncoder {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../.tools/venv");
    let dir = minilm_dir_in_venv(&venv)
        .unwrap_or_else(|e| panic!("all-MiniLM-L6-v2 missing: {e}; run scripts/setup.sh"));
    SentenceEncoder::load(&dir, &Device::Cpu).unwrap()
}

fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    dot / (na * nb)
}

#[test]
fn minilm_embeds_and_pools_over_real_tokens() {
    let mut enc = encoder();
    assert_eq!(enc.dim(), 384);
    let short = "grasp the mug by its handle";
    let sentences = [
        short,
        "hold the cup by the handle",
        "the weather in the mountains is cold and windy today, with snow expected tonight",
    ];
    let batch = enc.encode(&sentences).unwrap();
    assert_eq!(batch.len(), 3);
    assert!(
        batch
            .iter()
            .all(|e| e.len() == 384 && e.iter().all(|x| x.is_finite()))
    );
    // a paraphrase is closer than an unrelated sentence
    assert!(cosine(&batch[0], &batch[1]) > cosine(&batch[0], &batch[2]) + 0.2);
    // padding trap: the short sentence batched beside a long one (padded) embeds the same as
    // alone, so pad tokens never enter the mean
    let mut alone_enc = encoder();
    let alone = alone_enc.encode(&[short]).unwrap();
    let max_diff = alone[0]
        .iter()
        .zip(&batch[0])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(max_diff < 1e-4, "batched vs alone differ by {max_diff}");
    // the cache answers repeats without re-encoding
    assert_eq!(enc.cached(), 3);
    assert_eq!(enc.encode(&[short]).unwrap()[0], batch[0]);
    assert_eq!(enc.cached(), 3);
}
