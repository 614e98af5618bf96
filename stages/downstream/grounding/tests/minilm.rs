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

/// The encoder (crate::bert, on candle-nn) reproduces the BERT of candle-transformers 0.11.1,
/// which the crate used until 2026-12-25: that model's mean-pooled embeddings of two sentences,
/// first 8 of 384 values, recorded the day it was dropped (its last hidden states and ours
/// differed by exactly 0 on a padded batch).
#[test]
fn embeddings_match_candle_transformers_bert() {
    let mut enc = encoder();
    let e = enc
        .encode(&["grasp the mug by its handle", "the blade of the knife"])
        .unwrap();
    let reference: [[f32; 8]; 2] = [
        [
            0.073126234,
            0.64222527,
            -0.042355716,
            0.48346856,
            -0.26407534,
            0.042549934,
            1.0238622,
            0.056732453,
        ],
        [
            -0.21209927,
            0.68545663,
            -0.30884048,
            0.4907188,
            -0.18886063,
            -0.012550584,
            0.5313306,
            -0.1322894,
        ],
    ];
    for (got, want) in e.iter().zip(reference) {
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-5, "{g} against {w}");
        }
    }
}
