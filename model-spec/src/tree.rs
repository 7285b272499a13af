//! A TOML document as a tree that keeps the byte span of every key and every
//! value, so that validation can point at the exact place of each mistake.
//!
//! `toml` hands out spans through the `serde_spanned` protocol: asking for the
//! magic `Spanned` struct yields a map `{start, end, value}`. The visitors here
//! ask for it at every level and fall back gracefully when a value has no span
//! (the span is then filled in from the enclosing value, see [`parse_tree`]).

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_spanned::__unstable as spanned;
use std::fmt;
use std::ops::Range;

/// Marker of a span that the parser did not provide.
const UNKNOWN: Range<usize> = usize::MAX..usize::MAX;
/// Field name `toml` uses to smuggle a date-time through serde.
const DATETIME_FIELD: &str = "$__toml_private_datetime";

#[derive(Debug, Clone)]
pub(crate) struct Key {
    pub span: Range<usize>,
    pub name: String,
}

#[derive(Debug, Clone)]
pub(crate) struct Item {
    pub span: Range<usize>,
    pub value: Value,
}

#[derive(Debug, Clone)]
pub(crate) enum Value {
    String(String),
    Integer(i64),
    Float(f64),
    Boolean(bool),
    Datetime,
    Array(Vec<Item>),
    /// Entries in document order.
    Table(Vec<(Key, Item)>),
}

/// Parses `text` into a spanned tree; on a syntax error returns its message
/// and span.
pub(crate) fn parse_tree(text: &str) -> Result<Item, (String, Option<Range<usize>>)> {
    let mut root: Item = toml::from_str(text).map_err(|e| (e.message().to_string(), e.span()))?;
    let whole = 0..0;
    fill_spans(&mut root, &whole);
    Ok(root)
}

/// Gives every value without a span the span of its parent.
fn fill_spans(item: &mut Item, parent: &Range<usize>) {
    if item.span == UNKNOWN {
        item.span = parent.clone();
    }
    let here = item.span.clone();
    match &mut item.value {
        Value::Array(items) => items.iter_mut().for_each(|i| fill_spans(i, &here)),
        Value::Table(entries) => {
            for (k, v) in entries {
                if k.span == UNKNOWN {
                    k.span = here.clone();
                }
                fill_spans(v, &here);
            }
        }
        _ => {}
    }
}

impl<'de> Deserialize<'de> for Key {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_struct(spanned::NAME, &FIELDS, KeyVisitor)
    }
}

const FIELDS: [&str; 3] = [
    spanned::START_FIELD,
    spanned::END_FIELD,
    spanned::VALUE_FIELD,
];

struct KeyVisitor;

impl<'de> Visitor<'de> for KeyVisitor {
    type Value = Key;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a key")
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Key, E> {
        Ok(Key {
            span: UNKNOWN,
            name: v.to_owned(),
        })
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Key, A::Error> {
        let (span, name) = read_spanned::<A, String>(&mut map)?;
        Ok(Key { span, name })
    }
}

/// Reads the rest of a `{start, end, value}` map whose first key is due.
fn read_spanned<'de, A: MapAccess<'de>, T: Deserialize<'de>>(
    map: &mut A,
) -> Result<(Range<usize>, T), A::Error> {
    let mut start = None;
    let mut end = None;
    let mut value = None;
    while let Some(k) = map.next_key::<String>()? {
        if k == spanned::START_FIELD {
            start = Some(map.next_value::<usize>()?);
        } else if k == spanned::END_FIELD {
            end = Some(map.next_value::<usize>()?);
        } else if k == spanned::VALUE_FIELD {
            value = Some(map.next_value::<T>()?);
        } else {
            return Err(de::Error::custom("unexpected field in a spanned value"));
        }
    }
    match (start, end, value) {
        (Some(s), Some(e), Some(v)) => Ok((s..e, v)),
        _ => Err(de::Error::custom("incomplete spanned value")),
    }
}

impl<'de> Deserialize<'de> for Item {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_struct(spanned::NAME, &FIELDS, ItemVisitor)
    }
}

struct ItemVisitor;

impl<'de> Visitor<'de> for ItemVisitor {
    type Value = Item;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a TOML value")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Item, E> {
        ValueVisitor.visit_bool(v).map(unspanned)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Item, E> {
        ValueVisitor.visit_i64(v).map(unspanned)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Item, E> {
        ValueVisitor.visit_u64(v).map(unspanned)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Item, E> {
        ValueVisitor.visit_f64(v).map(unspanned)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Item, E> {
        ValueVisitor.visit_str(v).map(unspanned)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Item, A::Error> {
        ValueVisitor.visit_seq(seq).map(unspanned)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Item, A::Error> {
        let Some(first) = map.next_key::<Key>()? else {
            return Ok(unspanned(Value::Table(Vec::new())));
        };
        if first.name == spanned::START_FIELD {
            let start = map.next_value::<usize>()?;
            let mut end = None;
            let mut value = None;
            while let Some(k) = map.next_key::<String>()? {
                if k == spanned::END_FIELD {
                    end = Some(map.next_value::<usize>()?);
                } else if k == spanned::VALUE_FIELD {
                    value = Some(map.next_value::<Value>()?);
                } else {
                    return Err(de::Error::custom("unexpected field in a spanned value"));
                }
            }
            return match (end, value) {
                (Some(end), Some(value)) => Ok(Item {
                    span: start..end,
                    value,
                }),
                _ => Err(de::Error::custom("incomplete spanned value")),
            };
        }
        table_from(first, map).map(unspanned)
    }
}

fn unspanned(value: Value) -> Item {
    Item {
        span: UNKNOWN,
        value,
    }
}

/// A table (or a date-time in disguise) whose first key has been read.
fn table_from<'de, A: MapAccess<'de>>(first: Key, mut map: A) -> Result<Value, A::Error> {
    if first.name == DATETIME_FIELD {
        let _ = map.next_value::<de::IgnoredAny>()?;
        return Ok(Value::Datetime);
    }
    let mut entries = vec![(first, map.next_value::<Item>()?)];
    while let Some(k) = map.next_key::<Key>()? {
        let v = map.next_value::<Item>()?;
        entries.push((k, v));
    }
    Ok(Value::Table(entries))
}

impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ValueVisitor)
    }
}

struct ValueVisitor;

impl<'de> Visitor<'de> for ValueVisitor {
    type Value = Value;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a TOML value")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Boolean(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Value, E> {
        Ok(Value::Integer(v))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Value, E> {
        Ok(match i64::try_from(v) {
            Ok(i) => Value::Integer(i),
            Err(_) => Value::Float(v as f64),
        })
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Value, E> {
        Ok(Value::Float(v))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_owned()))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(i) = seq.next_element::<Item>()? {
            items.push(i);
        }
        Ok(Value::Array(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        match map.next_key::<Key>()? {
            None => Ok(Value::Table(Vec::new())),
            Some(first) => table_from(first, map),
        }
    }
}
