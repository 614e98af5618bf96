//! The embedded templates and corpus load and validate; the mode checker catches planted
//! violations; every offline sentence of every category and part obeys its mode.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use langshape_language::{Candidate, Kind, LanguageData, Mode};
use langshape_schema::CATEGORIES;

fn data() -> LanguageData {
    LanguageData::embedded().unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn embedded_data_loads_with_at_least_99_balanced_templates() {
    let d = data();
    let counts = d.counts_per_kind();
    eprintln!("templates per kind: {counts:?}");
    let sentences: usize = Kind::SENTENCE_KINDS
        .iter()
        .map(|k| counts.get(k.as_str()).copied().unwrap_or(0))
        .sum();
    assert!(sentences >= 99, "{sentences}");
    for k in Kind::SENTENCE_KINDS {
        let n = counts.get(k.as_str()).copied().unwrap_or(0);
        assert!((15..=25).contains(&n), "{}: {n}", k.as_str());
    }
    assert!(counts.get("fragment").copied().unwrap_or(0) >= 4);
    assert_eq!(d.categories.len(), 16);
    assert_eq!(
        d.parts.len(),
        49,
        "50 labels, the lamp's two `base` share one entry"
    );
}

fn cand<'a>(
    text: &'a str,
    kind: Kind,
    mode: Mode,
    category: &'a str,
    part: &'a str,
) -> Candidate<'a> {
    Candidate {
        text,
        kind,
        mode,
        category,
        part,
        purpose: None,
    }
}

#[test]
fn planted_violations_are_caught() {
    let d = data();
    let imp = Kind::Imperative;
    let ok = |c: Candidate<'_>| d.check(&c).unwrap_or_else(|v| panic!("{v}"));
    let bad = |c: Candidate<'_>| {
        let e = d.check(&c);
        assert!(e.is_err(), "not caught: {}", c.text);
        e.err().unwrap().problem
    };
    use Mode::*;
    ok(cand(
        "Grab it by the handle so I can carry it to the sofa.",
        imp,
        PartKnownObjectUnknown,
        "mug",
        "handle",
    ));
    // Object name, a synonym, a synonym's plural, a hyponym, in any case.
    for t in [
        "Grab the mug by the handle so I can carry it.",
        "Grab the CUP by the handle so I can carry it.",
        "Grab one of the cups by the handle so I can carry it.",
        "Grab the travel mug by the handle so I can carry it.",
        // Another category's word counts as well.
        "Grab the handle so I can carry it to the table.",
    ] {
        bad(cand(t, imp, PartKnownObjectUnknown, "mug", "handle"));
    }
    // Word boundaries: cupboard and hiccup are not cups.
    ok(cand(
        "Grab the handle so I can put it in the cupboard.",
        imp,
        PartKnownObjectUnknown,
        "mug",
        "handle",
    ));
    // Part words hidden.
    ok(cand(
        "Bring me the mug so I can warm my hands.",
        imp,
        PartUnknownObjectKnown,
        "mug",
        "body",
    ));
    bad(cand(
        "Bring me the mug by its handle so I can warm my hands.",
        imp,
        PartUnknownObjectKnown,
        "mug",
        "body",
    ));
    bad(cand(
        "Bring me the mug so I can rest it on the seat.",
        imp,
        PartUnknownObjectKnown,
        "mug",
        "body",
    ));
    bad(cand(
        "Hand me the chair by one of its armrests, please.",
        imp,
        PartUnknownObjectKnown,
        "chair",
        "arm",
    ));
    bad(cand(
        "Give me something to sit on, like a chair.",
        imp,
        PartUnknownObjectUnknown,
        "chair",
        "seat",
    ));
    bad(cand(
        "Give me something with a seat.",
        imp,
        PartUnknownObjectUnknown,
        "chair",
        "seat",
    ));
    // Required names.
    bad(cand(
        "Grab it so I can carry it.",
        imp,
        KnownAll,
        "mug",
        "handle",
    ));
    bad(cand(
        "Grab the mug so I can carry it.",
        imp,
        KnownAll,
        "mug",
        "handle",
    ));
    ok(cand(
        "Grab the coffee mug by the handle so I can carry it.",
        imp,
        KnownAll,
        "mug",
        "handle",
    ));
    // One best part: the right part, and no other part named.
    ok(cand(
        "Pick up the mug by the handle.",
        imp,
        OneBestPart,
        "mug",
        "handle",
    ));
    bad(cand(
        "Pick up the mug by the body.",
        imp,
        OneBestPart,
        "mug",
        "body",
    ));
    bad(cand(
        "Pick up the mug by the handle, not the body.",
        imp,
        OneBestPart,
        "mug",
        "handle",
    ));
    // Fragments.
    ok(cand(
        "the handle of the mug",
        Kind::Fragment,
        PartObjectFragment,
        "mug",
        "handle",
    ));
    bad(cand(
        "the handle of the mug.",
        Kind::Fragment,
        PartObjectFragment,
        "mug",
        "handle",
    ));
    bad(cand(
        "the handle",
        Kind::Fragment,
        PartObjectFragment,
        "mug",
        "handle",
    ));
    // Grammar in every mode.
    for t in [
        "Grab the the mug by the handle.",
        "Grab a airplane by the body.",
        "Grab the {object} by the handle.",
        "grab the mug by the handle.",
        "Grab the mug by the handle",
        "Grab the mug\tby the handle.",
    ] {
        bad(cand(t, imp, FullData, "mug", "handle"));
    }
    bad(cand(
        "Could you grab the mug by the handle.",
        Kind::Interrogative,
        FullData,
        "mug",
        "handle",
    ));
    // The purpose must survive filling.
    let mut c = cand(
        "Grab the mug by the handle.",
        imp,
        KnownAll,
        "mug",
        "handle",
    );
    c.purpose = Some("carry it to the sofa");
    bad(c);
}

#[test]
fn every_offline_sentence_of_every_part_obeys_its_mode() {
    let d = data();
    let mut per_mode = std::collections::BTreeMap::new();
    let mut dropped = 0;
    for c in &CATEGORIES {
        for label in c.global_labels() {
            let part = c.part_name(label).unwrap();
            let (s, drop) = d.generate(7, "x/y", c.name, label, part, 3);
            dropped += drop;
            for s in &s {
                *per_mode.entry(s.mode.as_str()).or_insert(0) += 1;
                let purpose = s.affordance.as_deref().or(s.intention.as_deref());
                d.check(&Candidate {
                    text: &s.text,
                    kind: s.kind,
                    mode: s.mode,
                    category: c.name,
                    part,
                    purpose,
                })
                .unwrap_or_else(|v| panic!("{v}"));
            }
        }
    }
    eprintln!("per mode: {per_mode:?}, dropped {dropped}");
    assert_eq!(dropped, 0);
    // The same inputs give the same sentences; another seed gives others.
    let a = d.generate(7, "x/y", "mug", 36, "handle", 3).0;
    assert_eq!(a, d.generate(7, "x/y", "mug", 36, "handle", 3).0);
    assert_ne!(a, d.generate(8, "x/y", "mug", 36, "handle", 3).0);
}

#[test]
fn bad_data_is_rejected_naming_the_file_and_the_entry() {
    let files: Vec<(String, String)> = langshape_language::data::EMBEDDED
        .iter()
        .map(|(p, t)| ((*p).to_string(), (*t).to_string()))
        .collect();
    let with = |file: &str, from: &str, to: &str| {
        let mut f = files.clone();
        for (p, t) in &mut f {
            if p == file {
                assert!(t.contains(from), "{from}");
                *t = t.replacen(from, to, 1);
            }
        }
        LanguageData::from_files(&f)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let e = with(
        "corpus/affordances.toml",
        "\"slice the bread\"",
        "\"slice the bread on the table\"",
    );
    assert!(
        e.contains("corpus/affordances.toml")
            && e.contains("(knife, blade)")
            && e.contains("table"),
        "{e}"
    );
    let e = with(
        "corpus/categories.toml",
        "one_best_part = \"handle\"",
        "one_best_part = \"lid\"",
    );
    assert!(
        e.contains("categories.toml") && e.contains("bag") && e.contains("lid"),
        "{e}"
    );
    let e = with(
        "templates/imperative.toml",
        "slots = [\"object\", \"part\", \"affordance\"]",
        "slots = [\"object\", \"affordance\"]",
    );
    assert!(
        e.contains("imperative.toml") && e.contains("imp-001"),
        "{e}"
    );
    let e = with(
        "templates/imperative.toml",
        "modes = [\"full_data\", \"known_all\", \"one_best_part\"]",
        "modes = [\"full_data\", \"part_unknown_object_unknown\"]",
    );
    assert!(
        e.contains("imp-001") && e.contains("part_unknown_object_unknown"),
        "{e}"
    );
    let e = with("corpus/parts.toml", "name = \"drawer\"", "name = \"drawr\"");
    assert!(e.contains("parts.toml") && e.contains("drawr"), "{e}");
}

#[test]
#[ignore = "prints samples"]
fn print_samples() {
    let d = data();
    for (c, l, p) in [
        ("mug", 36, "handle"),
        ("earphone", 16, "earphone"),
        ("chair", 14, "leg"),
        ("lamp", 26, "base"),
    ] {
        for s in d.generate(3, "a/b", c, l, p, 2).0 {
            println!("{:<28} {:<8} {}", s.mode.as_str(), s.template_id, s.text);
        }
    }
}

#[test]
#[ignore = "throughput figure for the README"]
fn offline_sentences_per_second() {
    let d = data();
    let t = std::time::Instant::now();
    let mut n = 0usize;
    for i in 0..200 {
        let id = format!("obj/{i}");
        for c in &CATEGORIES {
            for label in c.global_labels() {
                n += d
                    .generate(1, &id, c.name, label, c.part_name(label).unwrap(), 2)
                    .0
                    .len();
            }
        }
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{n} sentences in {s:.2} s: {:.0} sentences/s (one thread)",
        n as f64 / s
    );
}
