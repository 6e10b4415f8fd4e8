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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_values_as_toml_or_string() {
        let o: Override = "match.checkpoint=/m/c.safetensors".parse().unwrap();
        assert_eq!((o.table.as_str(), o.keys.as_slice()), ("match", &["checkpoint".to_string()][..]));
        assert_eq!(o.value, toml::Value::String("/m/c.safetensors".into()));
        let o: Override = "train.range=[0, 8]".parse().unwrap();
        assert_eq!(o.value.as_array().map(Vec::len), Some(2));
        let o: Override = "match.adapt.steps = 4".parse().unwrap();
        assert_eq!((o.keys.len(), o.value.as_integer()), (2, Some(4)));
        assert!("match".parse::<Override>().is_err());
        assert!("match.=3".parse::<Override>().is_err());
        assert!("match.kind=train".parse::<Override>().is_err());
    }

    #[test]
    fn sets_keys_of_named_stages_and_the_header() {
        let mut doc: toml::Table = toml::from_str(
            "[pipeline]\nname = \"n\"\nseed = 1\n[[stage]]\nkind = \"match\"\ncheckpoint = \"a\"\n[[stage]]\nkind = \"refine\"\nname = \"r2\"\n",
        )
        .unwrap();
        let set = |s: &str| s.parse::<Override>().unwrap();
        apply(&mut doc, &[set("match.checkpoint=b"), set("r2.zoomout.k_final=60"), set("pipeline.seed=7")]).unwrap();
        let stages = doc["stage"].as_array().unwrap();
        assert_eq!(stages[0]["checkpoint"].as_str(), Some("b"));
        assert_eq!(stages[1]["zoomout"]["k_final"].as_integer(), Some(60));
        assert_eq!(doc["pipeline"]["seed"].as_integer(), Some(7));
        let e = apply(&mut doc, &[set("refine.x=1")]).unwrap_err();
        assert!(e.contains("no stage named `refine`"), "{e}");
    }
}
