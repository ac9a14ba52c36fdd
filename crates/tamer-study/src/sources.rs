//! Where a protocol's settings come from: its `sources` map.
//!
//! A replication must be able to show, setting by setting, which values are the paper's and
//! which the lab chose. A protocol's `sources` maps a setting's path in the file to that
//! account ("Section IV: ..." or "not in the paper: ..."). A path is written as an error
//! names a field, `conditions[2].learner.noise.c`, with `[*]` standing for every index of a
//! list (`conditions[*].learner.noise.c`), and it may name a whole section
//! (`questionnaires`), which then covers every setting inside it.

use serde_json::Value;
use std::collections::BTreeMap;

/// Every setting's path in a protocol's JSON, with its indices: a setting is a value that
/// is not an object, nor a list holding objects (a list of numbers or names is one
/// setting), or an empty object. The `sources` map itself is left out.
pub fn setting_paths(protocol: &Value) -> Vec<String> {
    let mut out = Vec::new();
    collect(protocol, String::new(), &mut out);
    out.retain(|p| p != "sources" && !p.starts_with("sources."));
    out
}

fn collect(value: &Value, path: String, out: &mut Vec<String>) {
    match value {
        Value::Object(map) if !map.is_empty() => {
            for (key, child) in map {
                let child_path = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                collect(child, child_path, out);
            }
        }
        Value::Array(items) if items.iter().any(Value::is_object) => {
            for (i, child) in items.iter().enumerate() {
                collect(child, format!("{path}[{i}]"), out);
            }
        }
        _ => out.push(path),
    }
}

/// `conditions[2].learner` -> `conditions[*].learner`.
fn with_wildcards(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for c in path.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push_str("[*]");
            }
            ']' => in_index = false,
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// Whether `key` names `path` or a section holding it (ending at a field boundary).
fn covers(key: &str, path: &str) -> bool {
    [path.to_owned(), with_wildcards(path)].iter().any(|p| {
        p.strip_prefix(key)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with('.') || rest.starts_with('['))
    })
}

/// The settings of `protocol` that no key of `sources` covers, sorted by path.
pub fn uncited(protocol: &Value, sources: &BTreeMap<String, String>) -> Vec<String> {
    setting_paths(protocol)
        .into_iter()
        .filter(|path| !sources.keys().any(|key| covers(key, path)))
        .collect()
}

/// The first key of `sources` that covers no setting of `protocol` (a typo, or a setting
/// since removed).
pub fn stale_source<'a>(
    protocol: &Value,
    sources: &'a BTreeMap<String, String>,
) -> Option<&'a str> {
    let paths = setting_paths(protocol);
    sources
        .keys()
        .find(|key| !paths.iter().any(|path| covers(key, path)))
        .map(String::as_str)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn settings_are_leaves_and_lists_of_names_are_one_setting() {
        let value = json!({
            "id": "x",
            "conditions": [{"condition": "nlp", "learner": {"noise": {"c": 0.1}}}],
            "questionnaires": {"pre": ["nars", "sus"]},
            "params": {},
            "sources": {"id": "not in the paper"}
        });
        assert_eq!(
            setting_paths(&value),
            [
                "conditions[0].condition",
                "conditions[0].learner.noise.c",
                "id",
                "params",
                "questionnaires.pre"
            ]
        );
    }

    #[test]
    fn a_key_covers_its_setting_its_section_and_every_index_by_wildcard() {
        let value = json!({
            "conditions": [{"condition": "nlp", "learner": {"noise": {"c": 0.1, "k": 3}}},
                           {"condition": "deep-tamer"}],
            "training": {"episodes": 15},
            "order": {"policy": "fixed"}
        });
        let sources: BTreeMap<String, String> = [
            ("conditions[*].condition", "IV"),
            ("conditions[0].learner.noise.c", "III-b"),
            ("training", "not in the paper"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect();
        assert_eq!(
            uncited(&value, &sources),
            ["conditions[0].learner.noise.k", "order.policy"]
        );
        assert_eq!(stale_source(&value, &sources), None);
        // "train" is a prefix of "training" but not a section of the file.
        let mut typo = sources.clone();
        typo.insert("train".into(), "?".into());
        assert_eq!(stale_source(&value, &typo), Some("train"));
    }
}
