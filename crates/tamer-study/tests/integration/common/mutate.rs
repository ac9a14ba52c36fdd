//! JSON-ish mutations for the fuzz tests of the protocol and script loaders: random edits of
//! a parsed file's tree (values replaced, removed, added, copied from elsewhere in the file,
//! numbers pushed to their edges) and of its text (cut short, characters spliced in).

use proptest::prelude::*;
use serde_json::{Map, Value};

/// Names that mean something somewhere in a protocol or script, so that mutations often
/// produce files that get past the parser to the checks behind it.
const WORDS: &[&str] = &[
    "",
    "nlp",
    "nlp-pauses",
    "deep-tamer",
    "deep-tamer-pauses",
    "practice",
    "default",
    "latin-square",
    "seeded-random",
    "fixed",
    "episodes",
    "seconds",
    "push-to-talk",
    "voice-activity",
    "mountain-car",
    "reach",
    "tuned",
    "paper",
    "sus",
    "nasa_tlx",
    "nars",
    "questionnaires",
    "../questionnaires",
    "/nonexistent",
    "pause",
    "resume",
    "skip",
    "abort",
    "expert",
    "novice",
    "bank",
    "model",
    "ArrowUp",
    "ArrowDown",
    "../../assets/audio/good_job.wav",
    "../../assets/audio/README.md",
    "conditions[*].learner.noise.c",
    "conditions[99999999999999999999]",
    "evaluation.runs",
    "[",
    "]",
    "[*]",
    ".",
    "ü🙂\u{0}",
];

/// Numbers at the edges of what fields hold.
fn edge_number() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::from(0)),
        Just(Value::from(1)),
        Just(Value::from(-1)),
        Just(Value::from(2)),
        Just(Value::from(u64::MAX)),
        Just(Value::from(i64::MIN)),
        Just(Value::from(u32::MAX)),
        Just(Value::from(u32::MAX as u64 + 1)),
        Just(Value::from(0.5)),
        Just(Value::from(-0.0)),
        Just(Value::from(1e300)),
        Just(Value::from(-1e300)),
        Just(Value::from(1e-300)),
        Just(Value::from(f64::MAX)),
        any::<i64>().prop_map(Value::from),
        any::<f64>()
            .prop_map(|x| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)),
    ]
}

/// A short string: a meaningful word or anything printable.
fn word() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => proptest::sample::select(WORDS).prop_map(str::to_owned),
        1 => "\\PC{0,12}",
    ]
}

/// Any JSON value, small, leaning to the kinds that fields hold.
pub fn value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        edge_number(),
        word().prop_map(Value::String),
    ];
    leaf.prop_recursive(3, 12, 4, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            proptest::collection::vec((word(), inner), 0..4)
                .prop_map(|kv| Value::Object(kv.into_iter().collect::<Map<_, _>>())),
        ]
    })
}

/// One edit of a JSON tree; the indices pick the nodes it applies to.
#[derive(Clone, Debug)]
pub enum Edit {
    /// The node becomes this value.
    Replace(prop::sample::Index, Value),
    /// The node is removed from its object or list.
    Remove(prop::sample::Index),
    /// An object node gains this field (a list node, this item).
    Add(prop::sample::Index, String, Value),
    /// The node becomes a copy of another node of the file.
    Graft(prop::sample::Index, prop::sample::Index),
    /// A number node is pushed: negated, scaled by 1e6, made 0, or its integer part + 1.
    Nudge(prop::sample::Index, u8),
}

pub fn edit() -> impl Strategy<Value = Edit> {
    let index = any::<prop::sample::Index>;
    prop_oneof![
        3 => (index(), value()).prop_map(|(i, v)| Edit::Replace(i, v)),
        2 => index().prop_map(Edit::Remove),
        2 => (index(), word(), value()).prop_map(|(i, k, v)| Edit::Add(i, k, v)),
        2 => (index(), index()).prop_map(|(i, j)| Edit::Graft(i, j)),
        2 => (index(), any::<u8>()).prop_map(|(i, k)| Edit::Nudge(i, k)),
    ]
}

/// A node's place: object keys and list indices from the root.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    At(usize),
}

fn paths(value: &Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(here.clone());
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                here.push(Step::Key(k.clone()));
                paths(v, here, out);
                here.pop();
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                here.push(Step::At(i));
                paths(v, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(root: &'a mut Value, path: &[Step]) -> &'a mut Value {
    path.iter().fold(root, |v, step| match step {
        Step::Key(k) => &mut v[k.as_str()],
        Step::At(i) => &mut v[*i],
    })
}

/// Applies `edits` in turn.
pub fn apply(root: &mut Value, edits: &[Edit]) {
    for edit in edits {
        let mut all = Vec::new();
        paths(root, &mut Vec::new(), &mut all);
        let pick = |i: &prop::sample::Index| all[i.index(all.len())].clone();
        match edit {
            Edit::Replace(i, v) => *node(root, &pick(i)) = v.clone(),
            Edit::Remove(i) => {
                let path = pick(i);
                if let Some((last, parent)) = path.split_last() {
                    match (node(root, parent), last) {
                        (Value::Object(map), Step::Key(k)) => {
                            map.remove(k);
                        }
                        (Value::Array(items), Step::At(at)) => {
                            items.remove(*at);
                        }
                        _ => {}
                    }
                }
            }
            Edit::Add(i, key, v) => match node(root, &pick(i)) {
                Value::Object(map) => {
                    map.insert(key.clone(), v.clone());
                }
                Value::Array(items) => items.push(v.clone()),
                other => *other = v.clone(),
            },
            Edit::Graft(i, j) => {
                let copy = node(root, &pick(j)).clone();
                *node(root, &pick(i)) = copy;
            }
            Edit::Nudge(i, how) => {
                let n = node(root, &pick(i));
                if let Some(x) = n.as_f64() {
                    let pushed = match how % 4 {
                        0 => -x,
                        1 => x * 1e6,
                        2 => 0.0,
                        _ => x.trunc() + 1.0,
                    };
                    *n = match (n.as_u64(), how % 4) {
                        (Some(u), 3) => Value::from(u.saturating_add(1)),
                        _ => {
                            serde_json::Number::from_f64(pushed).map_or(Value::Null, Value::Number)
                        }
                    };
                }
            }
        }
    }
}

/// An edit of a file's text, after its tree was edited.
#[derive(Clone, Debug)]
pub enum TextEdit {
    /// The text as it is.
    Keep,
    /// Cut at a character boundary (an editor or copy stopped short).
    Cut(prop::sample::Index),
    /// Some characters put in at a place.
    Splice(prop::sample::Index, String),
    /// The bytes at a place overwritten (possibly leaving invalid UTF-8).
    Bytes(prop::sample::Index, Vec<u8>),
}

pub fn text_edit() -> impl Strategy<Value = TextEdit> {
    let index = any::<prop::sample::Index>;
    prop_oneof![
        6 => Just(TextEdit::Keep),
        1 => index().prop_map(TextEdit::Cut),
        1 => (index(), prop_oneof![Just(",".to_owned()), Just("}".to_owned()), Just("\"".to_owned()), "\\PC{1,4}"])
            .prop_map(|(i, s)| TextEdit::Splice(i, s)),
        1 => (index(), proptest::collection::vec(any::<u8>(), 1..4)).prop_map(|(i, b)| TextEdit::Bytes(i, b)),
    ]
}

/// The file's bytes after `edit`.
pub fn apply_text(text: &str, edit: &TextEdit) -> Vec<u8> {
    let boundary = |i: &prop::sample::Index| {
        let mut at = i.index(text.len() + 1);
        while !text.is_char_boundary(at) {
            at -= 1;
        }
        at
    };
    match edit {
        TextEdit::Keep => text.as_bytes().to_vec(),
        TextEdit::Cut(i) => text.as_bytes()[..boundary(i)].to_vec(),
        TextEdit::Splice(i, s) => {
            let at = boundary(i);
            [&text.as_bytes()[..at], s.as_bytes(), &text.as_bytes()[at..]].concat()
        }
        TextEdit::Bytes(i, b) => {
            let mut bytes = text.as_bytes().to_vec();
            let at = i.index(bytes.len().max(1)).min(bytes.len());
            for (k, byte) in b.iter().enumerate() {
                if let Some(slot) = bytes.get_mut(at + k) {
                    *slot = *byte;
                }
            }
            bytes
        }
    }
}
