//! A scenario field named by its path, `section.key[index].key`, read and set in the scenario's
//! TOML tree: `plant.payload`, `motor.resistance[0]`, `friction.observer_gain`,
//! `sensors.adc_noise`, `compliance.elbow.stiffness`.
//!
//! A per-joint value given once for both joints (`resistance = 0.6`) is indexed as the pair it
//! stands for: setting `motor.resistance[0]` makes it `[value, 0.6]`. A key missing from a
//! table is created (and refused later by the scenario's own parsing if no such field exists).
//!
//! ```
//! use host_sim::sweep::field::FieldPath;
//! let mut doc: toml::Value = toml::from_str("[motor]\nresistance = 0.6").unwrap();
//! let path = FieldPath::parse("motor.resistance[1]").unwrap();
//! assert_eq!(path.get(&doc).unwrap().as_float(), Some(0.6));
//! path.set(&mut doc, toml::Value::Float(0.66)).unwrap();
//! assert_eq!(doc["motor"]["resistance"].as_array().unwrap().len(), 2);
//! assert_eq!(doc["motor"]["resistance"][1].as_float(), Some(0.66));
//! assert_eq!(doc["motor"]["resistance"][0].as_float(), Some(0.6));
//! ```

use std::fmt;

/// One step of a path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Step {
    Key(String),
    Index(usize),
}

/// A parsed field path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldPath {
    text: String,
    steps: Vec<Step>,
}

/// Longest index accepted in a path.
const MAX_INDEX: usize = 1 << 16;

impl FieldPath {
    /// Parse `a.b[0].c`: keys of letters, digits, `_` and `-`, indices in brackets after a key.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("field \"{text}\": {why}");
        let mut steps = Vec::new();
        for part in text.split('.') {
            let (key, mut rest) = match part.find('[') {
                Some(i) => part.split_at(i),
                None => (part, ""),
            };
            let key_ok = !key.is_empty()
                && key
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !key_ok {
                return Err(bad(
                    "expected keys of letters, digits, _ and - joined by dots, e.g. motor.resistance[0]",
                ));
            }
            steps.push(Step::Key(key.to_string()));
            while !rest.is_empty() {
                let Some(close) = rest.find(']') else {
                    return Err(bad("an index without its closing ]"));
                };
                let index = rest[1..close]
                    .parse::<usize>()
                    .ok()
                    .filter(|&i| i < MAX_INDEX)
                    .ok_or_else(|| bad("an index must be a whole number below 65536"))?;
                steps.push(Step::Index(index));
                rest = &rest[close + 1..];
                if !(rest.is_empty() || rest.starts_with('[')) {
                    return Err(bad("text after an index"));
                }
            }
        }
        Ok(Self {
            text: text.to_string(),
            steps,
        })
    }

    /// Whether setting one of the two paths sets (part of) the other: one is the other or
    /// leads into it (`motor.resistance` and `motor.resistance[0]`).
    pub fn overlaps(&self, other: &Self) -> bool {
        let n = self.steps.len().min(other.steps.len());
        self.steps[..n] == other.steps[..n]
    }

    /// The value at the path, if there is one (a scalar indexed as a pair reads as itself).
    pub fn get<'a>(&self, doc: &'a toml::Value) -> Option<&'a toml::Value> {
        let mut v = doc;
        for s in &self.steps {
            v = match (s, v) {
                (Step::Key(k), toml::Value::Table(t)) => t.get(k)?,
                (Step::Index(i), toml::Value::Array(a)) => a.get(*i)?,
                (Step::Index(i), scalar) if *i < 2 && !scalar.is_table() => scalar,
                _ => return None,
            };
        }
        Some(v)
    }

    /// Set the value at the path: missing keys are created, a scalar indexed as a pair
    /// becomes the pair (module docs).
    pub fn set(&self, doc: &mut toml::Value, value: toml::Value) -> Result<(), String> {
        let mut v = doc;
        let mut walked = String::new();
        for s in &self.steps {
            v = match s {
                Step::Key(k) => {
                    let toml::Value::Table(t) = v else {
                        return Err(format!(
                            "field \"{}\": {walked} is not a table, it has no key {k}",
                            self.text
                        ));
                    };
                    walked = if walked.is_empty() {
                        k.clone()
                    } else {
                        format!("{walked}.{k}")
                    };
                    t.entry(k.clone())
                        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                }
                Step::Index(i) => {
                    if *i < 2 && !(v.is_array() || v.is_table()) {
                        *v = toml::Value::Array(vec![v.clone(), v.clone()]);
                    }
                    let toml::Value::Array(a) = v else {
                        return Err(format!(
                            "field \"{}\": {walked} is not a list, it has no index {i}",
                            self.text
                        ));
                    };
                    let len = a.len();
                    walked = format!("{walked}[{i}]");
                    a.get_mut(*i).ok_or_else(|| {
                        format!(
                            "field \"{}\": index {i} is past the end of a list of {len}",
                            self.text
                        )
                    })?
                }
            };
        }
        *v = value;
        Ok(())
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_parse_and_bad_ones_are_named() {
        let p = FieldPath::parse("friction.identified[1].coulomb").unwrap();
        assert_eq!(
            p.steps,
            [
                Step::Key("friction".into()),
                Step::Key("identified".into()),
                Step::Index(1),
                Step::Key("coulomb".into())
            ]
        );
        for (bad, why) in [
            ("", "expected keys"),
            ("a..b", "expected keys"),
            ("a[x]", "whole number"),
            ("a[1", "closing ]"),
            ("a[1]b", "text after an index"),
            ("a b", "expected keys"),
        ] {
            let e = FieldPath::parse(bad).unwrap_err();
            assert!(
                e.contains(why) && e.contains(&format!("\"{bad}\"")),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn paths_overlap_when_one_leads_into_the_other() {
        let p = |t: &str| FieldPath::parse(t).unwrap();
        assert!(p("motor.resistance").overlaps(&p("motor.resistance[0]")));
        assert!(p("motor.resistance[0]").overlaps(&p("motor.resistance")));
        assert!(p("plant.payload").overlaps(&p("plant.payload")));
        assert!(!p("motor.resistance[0]").overlaps(&p("motor.resistance[1]")));
        assert!(!p("motor.resistance").overlaps(&p("motor.resistances")));
    }

    #[test]
    fn setting_creates_keys_and_refuses_what_is_not_there() {
        let mut doc: toml::Value = toml::from_str("x = 1\n[a]\nb = [1.0, 2.0, 3.0]").unwrap();
        FieldPath::parse("plant.payload")
            .unwrap()
            .set(&mut doc, toml::Value::Float(1.5))
            .unwrap();
        assert_eq!(doc["plant"]["payload"].as_float(), Some(1.5));
        FieldPath::parse("a.b[2]")
            .unwrap()
            .set(&mut doc, toml::Value::Float(9.0))
            .unwrap();
        assert_eq!(doc["a"]["b"][2].as_float(), Some(9.0));
        let e = FieldPath::parse("a.b[3]")
            .unwrap()
            .set(&mut doc, toml::Value::Float(0.0))
            .unwrap_err();
        assert_eq!(
            e,
            "field \"a.b[3]\": index 3 is past the end of a list of 3"
        );
        let e = FieldPath::parse("x.y")
            .unwrap()
            .set(&mut doc, toml::Value::Float(0.0))
            .unwrap_err();
        assert_eq!(e, "field \"x.y\": x is not a table, it has no key y");
        // a scalar is a pair only: index 2 of it does not exist
        let e = FieldPath::parse("x[2]")
            .unwrap()
            .set(&mut doc, toml::Value::Float(0.0))
            .unwrap_err();
        assert_eq!(e, "field \"x[2]\": x is not a list, it has no index 2");
    }
}
