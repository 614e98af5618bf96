//! The offline generator: per (object, part) and language mode, N sentences from templates
//! filled with seeded choices of object word, part word and affordance or intention. Every
//! sentence passes the mode checker before it is kept; a fill that fails is drawn again.

use langshape_geometry::rng::{Rng, SeedKey};

use crate::data::{Kind, LanguageData, Slot, Template};
use crate::modes::{Candidate, Mode};
use crate::text::{capitalize, find_any, normalize, plural, with_article};

/// One offline sentence with what filled it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sentence {
    /// `<object_id>:<part_label>:<mode>:<k>`, unique per sentence of a build.
    pub sentence_id: String,
    /// The template it was filled from.
    pub template_id: String,
    /// The template's kind.
    pub kind: Kind,
    /// The language mode it obeys.
    pub mode: Mode,
    /// The final text.
    pub text: String,
    /// The object word used, when the template names the object.
    pub object: Option<String>,
    /// The part word used, when the template names the part.
    pub part: Option<String>,
    /// The affordance phrase used, when the template has one.
    pub affordance: Option<String>,
    /// The intention clause used, when the template has one.
    pub intention: Option<String>,
}

/// Fills of one template tried before moving to the next template.
const FILL_TRIES: usize = 8;

fn pick<'a, T>(rng: &mut Rng, v: &'a [T]) -> Option<&'a T> {
    if v.is_empty() {
        None
    } else {
        v.get(rng.below(v.len() as u64) as usize)
    }
}

fn shuffle<T>(rng: &mut Rng, v: &mut [T]) {
    for i in (1..v.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        v.swap(i, j);
    }
}

impl LanguageData {
    /// The modes a part gets sentences in (one_best_part only for the category's best part).
    pub fn modes_for(&self, category: &str, part: &str) -> Vec<Mode> {
        let best = self.category(category).map(|c| c.one_best_part.as_str());
        Mode::ALL
            .into_iter()
            .filter(|m| *m != Mode::OneBestPart || best == Some(part))
            .collect()
    }

    /// `per_mode` sentences in each mode for one part of one object; deterministic in
    /// (seed, object id, part label). Returns the sentences and how many could not be made.
    pub fn generate(
        &self,
        seed: u64,
        object_id: &str,
        category: &str,
        part_label: u8,
        part: &str,
        per_mode: u32,
    ) -> (Vec<Sentence>, u64) {
        let mut out = Vec::new();
        let mut dropped = 0;
        for (mi, mode) in self.modes_for(category, part).into_iter().enumerate() {
            let mut rng = SeedKey {
                build_seed: seed,
                stage: "language",
                object_id,
                part: i64::from(part_label),
                index: mi as u64,
            }
            .rng();
            let mut pool: Vec<&Template> = self
                .templates
                .iter()
                .filter(|t| t.modes.contains(&mode))
                .collect();
            shuffle(&mut rng, &mut pool);
            let mut next = 0usize;
            for k in 0..per_mode {
                let mut made = None;
                // Walk the shuffled pool from where the last sentence stopped, so the N
                // sentences of a mode use different templates while there are enough.
                for step in 0..pool.len() {
                    let t = pool[(next + step) % pool.len()];
                    if let Some(s) = self.fill(&mut rng, t, mode, category, part) {
                        next = (next + step + 1) % pool.len().max(1);
                        made = Some(s);
                        break;
                    }
                }
                match made {
                    Some(mut s) => {
                        s.sentence_id = format!("{object_id}:{part_label}:{}:{k}", mode.as_str());
                        out.push(s);
                    }
                    None => dropped += 1,
                }
            }
        }
        (out, dropped)
    }

    /// The mode a template's fill is checked against: a full_data sentence also obeys the
    /// narrowest mode its template serves, so no full_data sentence contradicts its template.
    fn fill_mode(t: &Template, mode: Mode) -> Mode {
        if mode == Mode::FullData {
            t.modes
                .iter()
                .copied()
                .find(|m| *m != Mode::FullData && *m != Mode::OneBestPart)
                .unwrap_or(Mode::FullData)
        } else {
            mode
        }
    }

    fn fill(
        &self,
        rng: &mut Rng,
        t: &Template,
        mode: Mode,
        category: &str,
        part: &str,
    ) -> Option<Sentence> {
        let cat = self.category(category)?;
        let pw = self.part(category, part)?;
        let check_mode = Self::fill_mode(t, mode);
        // Words that would break the mode on their own are never drawn.
        let object_forms: Vec<&String> = cat
            .forms
            .iter()
            .filter(|f| {
                !check_mode.hides_part() || find_any(&normalize(f), &self.all_part_vocab).is_none()
            })
            .collect();
        let part_forms: Vec<&String> = pw
            .forms
            .iter()
            .filter(|f| {
                !check_mode.hides_object()
                    || find_any(&normalize(f), &self.all_object_vocab).is_none()
            })
            .collect();
        for _ in 0..FILL_TRIES {
            let object = if t.has(Slot::Object) {
                Some((*pick(rng, &object_forms)?).clone())
            } else {
                None
            };
            let part_word = if t.has(Slot::Part) {
                Some((*pick(rng, &part_forms)?).clone())
            } else {
                None
            };
            let affordance = if t.has(Slot::Affordance) {
                Some(pick(rng, &pw.affordances)?.clone())
            } else {
                None
            };
            let intention = if t.has(Slot::Intention) {
                Some(pick(rng, &pw.intentions)?.clone())
            } else {
                None
            };
            let text = render(
                t,
                object.as_deref(),
                part_word.as_deref(),
                pw.many,
                affordance.as_deref(),
                intention.as_deref(),
            );
            let purpose = affordance.as_deref().or(intention.as_deref());
            let cand = Candidate {
                text: &text,
                kind: t.kind,
                mode: check_mode,
                category,
                part,
                purpose,
            };
            let ok = self.check(&cand).is_ok()
                && (check_mode == mode || self.check(&Candidate { mode, ..cand }).is_ok());
            if ok {
                return Some(Sentence {
                    sentence_id: String::new(),
                    template_id: t.id.clone(),
                    kind: t.kind,
                    mode,
                    text,
                    object,
                    part: part_word,
                    affordance,
                    intention,
                });
            }
        }
        None
    }
}

/// Fills a template's placeholders and fixes capitalisation and possessives.
pub fn render(
    t: &Template,
    object: Option<&str>,
    part: Option<&str>,
    many: bool,
    affordance: Option<&str>,
    intention: Option<&str>,
) -> String {
    let mut s = t.text.clone();
    if let Some(o) = object {
        // "the pair of headphones's" reads "the pair of headphones'".
        if o.ends_with('s') {
            s = s.replace("{object}'s", &format!("{o}'"));
        }
        s = s
            .replace("{a_object}", &with_article(o))
            .replace("{object}", o);
    }
    if let Some(p) = part {
        let the = if many {
            format!("one of the {}", plural(p))
        } else {
            format!("the {p}")
        };
        s = s
            .replace("{the_part}", &the)
            .replace("{a_part}", &with_article(p))
            .replace("{part}", p);
    }
    if let Some(a) = affordance {
        s = s.replace("{affordance}", a);
    }
    if let Some(i) = intention {
        s = s.replace("{intention}", i);
    }
    let s = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if t.kind == Kind::Fragment {
        s
    } else {
        capitalize(&s)
    }
}
