//! Names read back into `&'static str` fields (a summary's status, an event's or a sliding
//! variable's name) when a summary is read from its bytes (`Summary::from_bytes`): each
//! distinct text is kept once for the process.

use serde::{Deserialize, Deserializer};

/// A fixed name (`&'static str`; the alias keeps serde from taking the field for text it
/// borrows from its input: it is read by [`interned`]).
pub type Name = &'static str;

/// A text read back into a `&'static str` field (a status, an event's or a sliding variable's
/// name): each distinct text is leaked once and shared after, so reading many summaries costs
/// no more than the handful of names there are.
pub(crate) fn intern(text: &str) -> &'static str {
    static NAMES: std::sync::Mutex<Vec<&'static str>> = std::sync::Mutex::new(Vec::new());
    let mut names = NAMES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(name) = names.iter().find(|n| **n == text) {
        return name;
    }
    let name: &'static str = Box::leak(text.to_owned().into_boxed_str());
    names.push(name);
    name
}

pub(crate) fn interned<'de, D: Deserializer<'de>>(d: D) -> Result<&'static str, D::Error> {
    String::deserialize(d).map(|s| intern(&s))
}

pub(crate) fn interned_pair<'de, D: Deserializer<'de>>(d: D) -> Result<[&'static str; 2], D::Error> {
    <[String; 2]>::deserialize(d).map(|[a, b]| [intern(&a), intern(&b)])
}
