//! The 16 ShapeNet-part categories, their synsets and global part labels (0..49), the 35
//! part names those labels merge into for language, and the lookups that also see the
//! categories a source declared.

/// One ShapeNet-part category.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Category {
    /// Lower-case name used in manifests and the `category` column (`mug`).
    pub name: &'static str,
    /// The name as written in `synsetoffset2category.txt` (`Mug`).
    pub shapenet_name: &'static str,
    /// ShapeNet synset id of the category (`03797390`).
    pub synset: &'static str,
    /// Global label of local label 1 (`.seg` files count 1..k within a category).
    pub first_label: u8,
    /// Part name of each local label, in order (index 0 = local label 1).
    pub parts: &'static [&'static str],
}

impl Category {
    /// Number of parts, i.e. of local labels 1..k.
    pub fn num_parts(&self) -> usize {
        self.parts.len()
    }

    /// Global label (0..49) of a local `.seg` label (1..k).
    pub fn global_label(&self, local: u8) -> Option<u8> {
        (local >= 1 && (local as usize) <= self.parts.len()).then(|| self.first_label + local - 1)
    }

    /// Local label (1..k) of a global label of this category.
    pub fn local_label(&self, global: u8) -> Option<u8> {
        (global >= self.first_label && ((global - self.first_label) as usize) < self.parts.len())
            .then(|| global - self.first_label + 1)
    }

    /// The category's global labels (0..49), in local-label order.
    pub fn global_labels(&self) -> impl Iterator<Item = u8> + '_ {
        (0..self.parts.len() as u8).map(|i| self.first_label + i)
    }

    /// Part name of a global label of this category.
    pub fn part_name(&self, global: u8) -> Option<&'static str> {
        self.local_label(global)
            .map(|l| self.parts[(l - 1) as usize])
    }
}

/// The categories in synset order, as ShapeNet-part numbers its global labels.
pub const CATEGORIES: [Category; 16] = [
    Category {
        name: "airplane",
        shapenet_name: "Airplane",
        synset: "02691156",
        first_label: 0,
        parts: &["body", "wing", "tail", "engine"],
    },
    Category {
        name: "bag",
        shapenet_name: "Bag",
        synset: "02773838",
        first_label: 4,
        parts: &["handle", "body"],
    },
    Category {
        name: "cap",
        shapenet_name: "Cap",
        synset: "02954340",
        first_label: 6,
        parts: &["panel", "peak"],
    },
    Category {
        name: "car",
        shapenet_name: "Car",
        synset: "02958343",
        first_label: 8,
        parts: &["roof", "hood", "wheel", "body"],
    },
    Category {
        name: "chair",
        shapenet_name: "Chair",
        synset: "03001627",
        first_label: 12,
        parts: &["back", "seat", "leg", "arm"],
    },
    Category {
        name: "earphone",
        shapenet_name: "Earphone",
        synset: "03261776",
        first_label: 16,
        parts: &["earphone", "headband", "microphone"],
    },
    Category {
        name: "guitar",
        shapenet_name: "Guitar",
        synset: "03467517",
        first_label: 19,
        parts: &["head", "neck", "body"],
    },
    Category {
        name: "knife",
        shapenet_name: "Knife",
        synset: "03624134",
        first_label: 22,
        parts: &["blade", "handle"],
    },
    // ShapeNet-part's lamp labels are base, lampshade, canopy, tube; the canopy (the mount of
    // a hanging lamp) has no name of its own among the 35 and is called its base.
    Category {
        name: "lamp",
        shapenet_name: "Lamp",
        synset: "03636649",
        first_label: 24,
        parts: &["base", "shade", "base", "tube"],
    },
    Category {
        name: "laptop",
        shapenet_name: "Laptop",
        synset: "03642806",
        first_label: 28,
        parts: &["keyboard", "screen"],
    },
    Category {
        name: "motorbike",
        shapenet_name: "Motorbike",
        synset: "03790512",
        first_label: 30,
        parts: &["tank", "seat", "wheel", "handle", "light", "body"],
    },
    Category {
        name: "mug",
        shapenet_name: "Mug",
        synset: "03797390",
        first_label: 36,
        parts: &["handle", "body"],
    },
    Category {
        name: "pistol",
        shapenet_name: "Pistol",
        synset: "03948459",
        first_label: 38,
        parts: &["barrel", "handle", "trigger"],
    },
    Category {
        name: "rocket",
        shapenet_name: "Rocket",
        synset: "04099429",
        first_label: 41,
        parts: &["body", "fin", "nose"],
    },
    Category {
        name: "skateboard",
        shapenet_name: "Skateboard",
        synset: "04225987",
        first_label: 44,
        parts: &["wheel", "deck", "bearing"],
    },
    Category {
        name: "table",
        shapenet_name: "Table",
        synset: "04379243",
        first_label: 47,
        parts: &["top", "leg", "drawer"],
    },
];

/// The 35 part names used in language.
pub const PART_NAMES: [&str; 35] = [
    "body",
    "wing",
    "tail",
    "engine",
    "handle",
    "peak",
    "panel",
    "roof",
    "hood",
    "wheel",
    "back",
    "seat",
    "leg",
    "arm",
    "earphone",
    "headband",
    "microphone",
    "head",
    "neck",
    "blade",
    "base",
    "shade",
    "tube",
    "keyboard",
    "screen",
    "tank",
    "light",
    "barrel",
    "trigger",
    "fin",
    "nose",
    "deck",
    "bearing",
    "top",
    "drawer",
];

/// Every category this process knows: the 16 built-in ones, then those a source declared
/// (see [`crate::user_categories`]), in label order.
pub fn categories() -> impl Iterator<Item = &'static Category> {
    CATEGORIES
        .iter()
        .chain(crate::user_categories::installed().iter())
}

/// Part labels in use: 50 plus the parts of the declared categories.
pub fn num_labels() -> usize {
    categories().map(Category::num_parts).sum()
}

/// Every part name: the 35 of ShapeNet-part, then the new names of declared categories in
/// label order.
pub fn part_names() -> Vec<&'static str> {
    let mut names: Vec<&'static str> = PART_NAMES.to_vec();
    for c in crate::user_categories::installed() {
        for p in c.parts {
            if !names.contains(p) {
                names.push(p);
            }
        }
    }
    names
}

impl Category {
    /// Whether this is one of ShapeNet-part's 16 categories (labels 0..49).
    pub fn is_builtin(&self) -> bool {
        (self.first_label as usize) < PART_LABELS_BUILTIN
    }
}

/// ShapeNet-part's label count.
pub const PART_LABELS_BUILTIN: usize = 50;

/// The category with this name: its lower-case [`Category::name`] in any case, or its exact
/// [`Category::shapenet_name`].
pub fn category_by_name(name: &str) -> Option<&'static Category> {
    categories().find(|c| c.name.eq_ignore_ascii_case(name) || c.shapenet_name == name)
}

/// The category of a ShapeNet synset id (or a declared category's synset).
pub fn category_by_synset(synset: &str) -> Option<&'static Category> {
    categories().find(|c| c.synset == synset)
}

/// The category owning a global label.
pub fn category_of_label(global: u8) -> Option<&'static Category> {
    categories().find(|c| c.local_label(global).is_some())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifty_labels_contiguous_and_35_names() {
        let mut next = 0u8;
        for c in &CATEGORIES {
            assert_eq!(c.first_label, next, "{}", c.name);
            next += c.num_parts() as u8;
            for p in c.parts {
                assert!(PART_NAMES.contains(p), "{p}");
            }
        }
        assert_eq!(next, 50);
        let mut used: Vec<&str> = CATEGORIES
            .iter()
            .flat_map(|c| c.parts.iter().copied())
            .collect();
        used.sort_unstable();
        used.dedup();
        assert_eq!(used.len(), 35);
    }

    #[test]
    fn label_conversions() {
        let mug = category_by_name("mug").unwrap();
        assert_eq!(mug.global_label(1), Some(36));
        assert_eq!(mug.global_label(3), None);
        assert_eq!(mug.global_label(0), None);
        assert_eq!(mug.part_name(37), Some("body"));
        assert_eq!(category_of_label(49).unwrap().name, "table");
        assert_eq!(category_by_synset("03797390").unwrap().name, "mug");
    }
}
