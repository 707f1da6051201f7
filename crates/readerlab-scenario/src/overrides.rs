//! `--set key=value` overrides, applied to the parsed document before validation.

use std::str::FromStr;

/// One `key=value` override: a dotted key into the scenario and a TOML value.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    pub key: String,
    pub value: toml::Value,
}

impl FromStr for Override {
    type Err = String;

    /// `task.time_limit=300`, `task.start_position=[-0.5,-0.5]`, `task.placement=original`:
    /// the value is read as TOML, and as a plain string when it is not valid TOML.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        // TOML would read a second line as a second key and the override would drop it
        // silently; a tab is whitespace TOML allows.
        if let Some(c) = s.chars().find(|&c| c.is_control() && c != '\t') {
            return Err(format!("{s:?} contains the control character {c:?}: an override is one key=value on one line (give each key its own --set)"));
        }
        let (key, raw) = s.split_once('=').ok_or_else(|| format!("`{s}` is not of the form key=value (for example task.time_limit=300)"))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(|part| part.is_empty()) {
            return Err(format!("`{key}` is not a dotted key such as task.time_limit"));
        }
        let raw = raw.trim();
        let value = match format!("value = {raw}").parse::<toml::Table>() {
            Ok(mut t) => t.remove("value").expect("the key just written"),
            Err(_) => toml::Value::String(raw.to_string()),
        };
        Ok(Override { key: key.to_string(), value })
    }
}

impl Override {
    /// Set the value in `document`, creating tables on the way.
    pub(crate) fn apply(&self, document: &mut toml::Table) -> Result<(), String> {
        let parts: Vec<&str> = self.key.split('.').collect();
        let (last, tables) = parts.split_last().expect("a key has at least one part");
        let mut table = document;
        for (depth, part) in tables.iter().enumerate() {
            let entry = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(t) => t,
                other => {
                    return Err(format!(
                        "cannot set a key inside `{}`, which is {}, not a table",
                        parts[..=depth].join("."),
                        crate::with_article(other.type_str())
                    ));
                }
            };
        }
        table.insert(last.to_string(), self.value.clone());
        Ok(())
    }
}
