//! `run --set STAGE.KEY=VALUE`: a key of a pipeline file changed for one run, as if written in
//! the file (so a relative path in VALUE is relative to the pipeline file's folder, like the
//! file's own). A scheduler uses it to point a nightly benchmark at tonight's checkpoint without
//! editing the file. `pipeline.KEY=VALUE` sets a key of the `[pipeline]` table; `KEY` may be
//! dotted (`match.adapt.steps=4`). VALUE is read as a TOML value (`4`, `true`, `[0, 80]`,
//! `{ dir = "x" }`) and, when it is not one, as a string (`/models/ckpt.safetensors`).

use std::str::FromStr;

/// One `--set` argument.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// `pipeline`, or the name of a stage (its `name`, else its `kind`).
    pub table: String,
    /// The key path inside the table.
    pub keys: Vec<String>,
    /// The new value.
    pub value: toml::Value,
    /// The argument as given.
    pub raw: String,
}

impl FromStr for Override {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (path, value) = s.split_once('=').ok_or_else(|| format!("{s:?}: expected STAGE.KEY=VALUE"))?;
        let mut parts = path.trim().split('.').map(str::to_string);
        let table = parts.next().filter(|t| !t.is_empty()).ok_or_else(|| format!("{s:?}: no stage name"))?;
        let keys: Vec<String> = parts.collect();
        if keys.is_empty() || keys.iter().any(String::is_empty) {
            return Err(format!("{s:?}: expected STAGE.KEY=VALUE"));
        }
        if keys.len() == 1 && keys[0] == "kind" {
            return Err(format!("{s:?}: a stage's kind cannot be overridden"));
        }
        let value = value.trim();
        let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        Ok(Self { table, keys, value, raw: s.trim().to_string() })
    }
}

/// Applies `overrides` to a parsed pipeline document; an override naming no table is an error.
pub fn apply(doc: &mut toml::Table, overrides: &[Override]) -> Result<(), String> {
    for o in overrides {
        let table = if o.table == "pipeline" {
            doc.get_mut("pipeline").and_then(toml::Value::as_table_mut)
        } else {
            doc.get_mut("stage").and_then(toml::Value::as_array_mut).and_then(|stages| {
                stages
                    .iter_mut()
                    .filter_map(toml::Value::as_table_mut)
                    .find(|t| stage_name(t) == Some(o.table.as_str()))
            })
        };
        let mut table =
            table.ok_or_else(|| format!("--set {}: the pipeline has no stage named `{}`", o.table, o.table))?;
        let (last, parents) = o.keys.split_last().expect("at least one key");
        for k in parents {
            let entry = table.entry(k.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry
                .as_table_mut()
                .ok_or_else(|| format!("--set {}.{}: `{k}` is not a table", o.table, o.keys.join(".")))?;
        }
        table.insert(last.clone(), o.value.clone());
    }
    Ok(())
}

fn stage_name(t: &toml::Table) -> Option<&str> {
    t.get("name").and_then(toml::Value::as_str).or_else(|| t.get("kind").and_then(toml::Value::as_str))
}
