//! The paper's dataset splits (LangSHAPE, "Data Organization"), as pure functions.
//!
//! * **object-wise**: within each object category (16 groups) the objects are ranked by a
//!   seeded hash and cut 8:1:1 into train / val / test; every part of an object shares its
//!   object's split.
//! * **part-wise**: within each part name (35 groups) the (object, part) keys are ranked by a
//!   seeded hash and cut 8:1:1.
//! * **compositional generalisation**: two fixed subsets, chair/laptop/skateboard -> table
//!   (leg, top) and guitar/pistol -> mug (body, handle), each with a `related` training set
//!   (the named categories, whose parts resemble some but not all of the test parts) and a
//!   `non_related` one (categories sharing no object and no part with the test set).
//!
//! The groups are ranked over a *population* the caller passes (the build uses every source
//! object with every part label of its category), so a key's split depends only on the seed
//! and that population, never on how the keys are cut into shards or machines.

#![warn(missing_docs)]

use std::collections::BTreeMap;

use langshape_geometry::SeedKey;
use langshape_schema::Category;
use langshape_schema::splits::SplitRecord;

/// Train : val : test, as in the paper.
pub const RATIOS: [u32; 3] = [8, 1, 1];

/// One split of a split mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Split {
    /// The training set (8 parts in 10).
    Train,
    /// The validation set (1 in 10).
    Val,
    /// The test set (1 in 10).
    Test,
}

impl Split {
    /// The three splits, in [`RATIOS`] order.
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// The split's name in the `splits` table.
    pub fn as_str(&self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

/// Sizes of train, val and test for a group of `n`: largest-remainder apportionment of 8:1:1
/// (ties go to the earlier split), so the sizes always sum to `n` and are as close to the
/// ratios as whole numbers allow (a group of 2 is all train; 10 is 8/1/1; 25 is 20/3/2).
pub fn apportion(n: usize) -> [usize; 3] {
    let total: u64 = RATIOS.iter().map(|&r| u64::from(r)).sum();
    let mut sizes = [0usize; 3];
    let mut remainders = [(0u64, 0usize); 3];
    for (k, &r) in RATIOS.iter().enumerate() {
        let exact = n as u64 * u64::from(r);
        sizes[k] = (exact / total) as usize;
        remainders[k] = (exact % total, k);
    }
    let left = n - sizes.iter().sum::<usize>();
    // Largest remainder first; the index breaks ties towards train.
    remainders.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    for &(_, k) in remainders.iter().take(left) {
        sizes[k] += 1;
    }
    sizes
}

/// One (object, part) of the population the splits are ranked over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Key<'a> {
    /// The object's id (`<synset>/<model_id>`).
    pub object_id: &'a str,
    /// The object's category.
    pub category: &'static Category,
    /// The part's GLOBAL label.
    pub part_label: u8,
}

impl Key<'_> {
    /// The part's name (empty for a label its category does not have).
    pub fn part_name(&self) -> &'static str {
        self.category.part_name(self.part_label).unwrap_or("")
    }
}

/// Every (object, part label) an object of each category can have: the population for a
/// source whose per-object part lists are not known until the objects are read.
pub fn population<'a>(objects: &[(&'a str, &'static Category)]) -> Vec<Key<'a>> {
    objects
        .iter()
        .flat_map(|&(object_id, category)| {
            category.global_labels().map(move |part_label| Key {
                object_id,
                category,
                part_label,
            })
        })
        .collect()
}

/// The rank of a member within its group: the first word of the SHA-256 seed of
/// (build seed, split mode, object id, part), then the id itself to break (improbable) ties.
fn rank_key(seed: u64, mode: &str, object_id: &str, part: i64) -> u64 {
    SeedKey {
        build_seed: seed,
        stage: mode,
        object_id,
        part,
        index: 0,
    }
    .seed()[0]
}

/// Cuts one group (already ranked) into train / val / test.
fn cut<K: Clone + Ord>(ranked: &[K], out: &mut BTreeMap<K, Split>) {
    let [train, val, _] = apportion(ranked.len());
    for (i, k) in ranked.iter().enumerate() {
        let s = if i < train {
            Split::Train
        } else if i < train + val {
            Split::Val
        } else {
            Split::Test
        };
        out.insert(k.clone(), s);
    }
}

/// The part-wise and object-wise assignment of a whole population.
#[derive(Debug, Clone, Default)]
pub struct Splits {
    object_wise: BTreeMap<String, Split>,
    part_wise: BTreeMap<(String, u8), Split>,
}

impl Splits {
    /// Ranks every group of `population` with `seed`. Duplicate keys count once.
    pub fn assign(seed: u64, population: &[Key<'_>]) -> Splits {
        let mut by_category: BTreeMap<&str, BTreeMap<&str, u64>> = BTreeMap::new();
        let mut by_part: BTreeMap<&str, BTreeMap<(&str, u8), u64>> = BTreeMap::new();
        for k in population {
            by_category
                .entry(k.category.name)
                .or_default()
                .entry(k.object_id)
                .or_insert_with(|| rank_key(seed, "splits/object_wise", k.object_id, -1));
            by_part
                .entry(k.part_name())
                .or_default()
                .entry((k.object_id, k.part_label))
                .or_insert_with(|| {
                    rank_key(
                        seed,
                        "splits/part_wise",
                        k.object_id,
                        i64::from(k.part_label),
                    )
                });
        }
        let mut out = Splits::default();
        for members in by_category.values() {
            let mut ranked: Vec<(u64, &str)> = members.iter().map(|(id, r)| (*r, *id)).collect();
            ranked.sort();
            let ids: Vec<String> = ranked.iter().map(|(_, id)| id.to_string()).collect();
            cut(&ids, &mut out.object_wise);
        }
        for members in by_part.values() {
            let mut ranked: Vec<(u64, (&str, u8))> =
                members.iter().map(|(key, r)| (*r, *key)).collect();
            ranked.sort();
            let keys: Vec<(String, u8)> = ranked
                .iter()
                .map(|(_, (id, l))| (id.to_string(), *l))
                .collect();
            cut(&keys, &mut out.part_wise);
        }
        out
    }

    /// The object-wise split of `object_id`, when it is in the population.
    pub fn object_wise(&self, object_id: &str) -> Option<Split> {
        self.object_wise.get(object_id).copied()
    }

    /// The part-wise split of the object's part `part_label`, when it is in the population.
    pub fn part_wise(&self, object_id: &str, part_label: u8) -> Option<Split> {
        self.part_wise
            .get(&(object_id.to_string(), part_label))
            .copied()
    }

    /// The `splits` row of one key, or `None` when the key is not in the population.
    pub fn record(&self, key: &Key<'_>) -> Option<SplitRecord> {
        Some(SplitRecord {
            object_id: key.object_id.to_string(),
            category: key.category.name.to_string(),
            part_label: key.part_label,
            part_name: key.part_name().to_string(),
            part_wise: self
                .part_wise(key.object_id, key.part_label)?
                .as_str()
                .into(),
            object_wise: self.object_wise(key.object_id)?.as_str().into(),
            compositional_table: COMPOSITIONAL[0]
                .role(key.category, key.part_name())
                .map(|r| r.as_str().to_string()),
            compositional_mug: COMPOSITIONAL[1]
                .role(key.category, key.part_name())
                .map(|r| r.as_str().to_string()),
        })
    }
}

/// A key's role in a compositional subset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// In the `related` training set (a related category's object).
    RelatedTrain,
    /// In the `non_related` training set (no part like the test parts).
    NonRelatedTrain,
    /// In the test set (a test part of the test category).
    Test,
}

impl Role {
    /// The role's name in the `splits` table.
    pub fn as_str(&self) -> &'static str {
        match self {
            Role::RelatedTrain => "related_train",
            Role::NonRelatedTrain => "non_related_train",
            Role::Test => "test",
        }
    }
}

/// One compositional-generalisation subset of the paper (TABLE "compositional
/// generalization").
#[derive(Debug, Clone, Copy)]
pub struct Compositional {
    /// The `splits` column.
    pub column: &'static str,
    /// The category whose test parts are held out.
    pub test_category: &'static str,
    /// The test parts (the paper's "board" of a table is its `top`).
    pub test_parts: &'static [&'static str],
    /// The related training categories: each has some, not all, parts resembling the test's.
    pub related_categories: &'static [&'static str],
    /// Part names counted as "occurring in the test set" for non-related training data: the
    /// test parts and the related categories' resembling parts (a skateboard deck and a
    /// laptop keyboard are the paper's "board").
    pub similar_parts: &'static [&'static str],
}

/// The paper's two subsets: chair/laptop/skateboard -> table (leg, top) and guitar/pistol ->
/// mug (body, handle).
pub const COMPOSITIONAL: [Compositional; 2] = [
    Compositional {
        column: "compositional_table",
        test_category: "table",
        test_parts: &["leg", "top"],
        related_categories: &["chair", "laptop", "skateboard"],
        similar_parts: &["leg", "top", "deck", "keyboard"],
    },
    Compositional {
        column: "compositional_mug",
        test_category: "mug",
        test_parts: &["body", "handle"],
        related_categories: &["guitar", "pistol"],
        similar_parts: &["body", "handle"],
    },
];

impl Compositional {
    /// The role of (category, part) in this subset. Training sets take every part of their
    /// objects (a sample is a whole object scene); the test set only the test parts.
    pub fn role(&self, category: &Category, part_name: &str) -> Option<Role> {
        if category.name == self.test_category {
            return self.test_parts.contains(&part_name).then_some(Role::Test);
        }
        if self.related_categories.contains(&category.name) {
            return Some(Role::RelatedTrain);
        }
        let shares_a_part = category
            .parts
            .iter()
            .any(|p| self.similar_parts.contains(p));
        (!shares_a_part).then_some(Role::NonRelatedTrain)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use langshape_schema::{CATEGORIES, category_by_name};

    fn ids(n: usize, cat: &str) -> Vec<String> {
        let c = category_by_name(cat).unwrap();
        (0..n).map(|i| format!("{}/m{i:04}", c.synset)).collect()
    }

    #[test]
    fn apportion_is_8_1_1_and_sums_to_n() {
        assert_eq!(apportion(0), [0, 0, 0]);
        assert_eq!(apportion(2), [2, 0, 0]);
        assert_eq!(apportion(10), [8, 1, 1]);
        assert_eq!(apportion(25), [20, 3, 2]);
        assert_eq!(apportion(1000), [800, 100, 100]);
        for n in 0..200 {
            let s = apportion(n);
            assert_eq!(s.iter().sum::<usize>(), n);
            assert!((s[0] as f64 - 0.8 * n as f64).abs() <= 1.0, "{n}: {s:?}");
            assert!((s[2] as f64 - 0.1 * n as f64).abs() <= 1.0, "{n}: {s:?}");
        }
    }

    #[test]
    fn object_wise_keeps_an_object_together_and_cuts_each_category_8_1_1() {
        let mugs = ids(40, "mug");
        let chairs = ids(20, "chair");
        let mut objs: Vec<(&str, &'static Category)> = Vec::new();
        for m in &mugs {
            objs.push((m, category_by_name("mug").unwrap()));
        }
        for c in &chairs {
            objs.push((c, category_by_name("chair").unwrap()));
        }
        let pop = population(&objs);
        let s = Splits::assign(7, &pop);
        for (group, expect) in [(&mugs, [32, 4, 4]), (&chairs, [16, 2, 2])] {
            let mut counts = [0; 3];
            for id in group.iter() {
                counts[s.object_wise(id).unwrap() as usize] += 1;
            }
            assert_eq!(counts, expect);
        }
        // Every part of an object carries the object's split.
        for k in &pop {
            let r = s.record(k).unwrap();
            assert_eq!(r.object_wise, s.object_wise(k.object_id).unwrap().as_str());
        }
        // Part-wise: the 40 mug handles and 40 mug bodies are cut 32/4/4 each (handle and
        // body are groups of their own, no other category here has them).
        let mut handles = [0; 3];
        for m in &mugs {
            handles[s.part_wise(m, 36).unwrap() as usize] += 1;
        }
        assert_eq!(handles, [32, 4, 4]);
    }

    #[test]
    fn splits_depend_on_the_seed_and_not_on_order_or_chunking() {
        let mugs = ids(50, "mug");
        let mug = category_by_name("mug").unwrap();
        let objs: Vec<(&str, &'static Category)> = mugs.iter().map(|m| (m.as_str(), mug)).collect();
        let a = Splits::assign(1, &population(&objs));
        let mut rev = objs.clone();
        rev.reverse();
        let b = Splits::assign(1, &population(&rev));
        let c = Splits::assign(2, &population(&objs));
        let sa: Vec<_> = mugs.iter().map(|m| a.object_wise(m)).collect();
        let sb: Vec<_> = mugs.iter().map(|m| b.object_wise(m)).collect();
        let sc: Vec<_> = mugs.iter().map(|m| c.object_wise(m)).collect();
        assert_eq!(sa, sb);
        assert_ne!(sa, sc);
    }

    #[test]
    fn compositional_subsets_follow_the_paper() {
        let role = |set: usize, cat: &str, part: &str| {
            COMPOSITIONAL[set].role(category_by_name(cat).unwrap(), part)
        };
        assert_eq!(role(0, "table", "leg"), Some(Role::Test));
        assert_eq!(role(0, "table", "top"), Some(Role::Test));
        assert_eq!(role(0, "table", "drawer"), None);
        assert_eq!(role(0, "chair", "back"), Some(Role::RelatedTrain));
        assert_eq!(role(0, "skateboard", "wheel"), Some(Role::RelatedTrain));
        assert_eq!(role(0, "mug", "handle"), Some(Role::NonRelatedTrain));
        assert_eq!(role(1, "mug", "body"), Some(Role::Test));
        assert_eq!(role(1, "pistol", "trigger"), Some(Role::RelatedTrain));
        assert_eq!(role(1, "chair", "leg"), Some(Role::NonRelatedTrain));
        // A knife has a handle and a bag a body: not "non-related" to a mug.
        assert_eq!(role(1, "knife", "blade"), None);
        assert_eq!(role(1, "bag", "handle"), None);
        // Non-related training data never shares a part name with its test set.
        for set in &COMPOSITIONAL {
            for c in &CATEGORIES {
                for p in c.parts {
                    if set.role(c, p) == Some(Role::NonRelatedTrain) {
                        assert!(
                            c.parts.iter().all(|q| !set.test_parts.contains(q)),
                            "{}",
                            c.name
                        );
                        assert_ne!(c.name, set.test_category);
                    }
                }
            }
        }
    }
}
