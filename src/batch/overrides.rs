//! Parameter overrides: a design factor names the value it changes by a dotted path into the
//! fully resolved scenario, and the value is written into the parsed TOML before anything is
//! deserialised. Every key that the scenario or its model accepts can therefore be a factor,
//! and the scenario's own checks (unknown keys, ranges) judge the result.
//!
//! The resolved scenario is the scenario file with its model file read and inlined as the
//! `[model]` table, so one TOML text holds everything a run depends on; its stable hash
//! ([`run_hash`]) is the key of the batch runner's result cache.
//!
//! Paths are dotted segments. Scenario keys come first (`seed`, `drop.height`,
//! `time.duration`, `drop.pot.seed`); a path whose first segment is not a scenario key but a
//! model key is looked up in the model (`interaction.pot/soil.restitution`; `model.` may also
//! be written explicitly). Inside an array the segment selects one element:
//! - `a/b` — the `[[interaction]]` or `[[bond]]` whose `materials` are a and b, in either order;
//! - `#n` — the n-th element, counted from 1 (as error messages count them);
//! - any other name — the element whose `name` is that name (`material.pot.density`).
//!
//! A missing key or table on the way is created (defaults need not be written out in the
//! scenario); whether the scenario accepts it is then up to its parser. A replaced value keeps
//! its TOML type: integer keys take integral values only.

use crate::scenario::Scenario;
use std::fmt;
use std::path::{Path, PathBuf};

/// A dotted path into the resolved scenario.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct TargetPath {
    text: String,
    segments: Vec<String>,
}

impl TargetPath {
    /// Parses `a.b.c`; segments must be non-empty.
    pub fn parse(text: &str) -> Result<Self, String> {
        let segments: Vec<String> = text.split('.').map(|s| s.trim().to_string()).collect();
        if text.trim().is_empty() || segments.iter().any(String::is_empty) {
            return Err(format!(
                "target \"{text}\": expected dotted keys such as \"drop.height\" or \
                 \"interaction.pot/soil.restitution\""
            ));
        }
        Ok(Self {
            text: text.trim().to_string(),
            segments,
        })
    }

    /// The path as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The segments.
    pub fn segments(&self) -> &[String] {
        &self.segments
    }
}

impl fmt::Display for TargetPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// One value written at one path.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Where.
    pub path: TargetPath,
    /// What.
    pub value: toml::Value,
}

impl Override {
    /// A numeric override, rounded to 12 significant digits so that coded → actual
    /// arithmetic leaves no float noise (0.30000000000000004) in the resolved text.
    pub fn number(path: TargetPath, value: f64) -> Self {
        Self {
            path,
            value: toml::Value::Float(round_significant(value)),
        }
    }
}

/// `value` rounded to 12 significant digits.
pub fn round_significant(value: f64) -> f64 {
    if !value.is_finite() || value == 0.0 {
        return value;
    }
    format!("{value:.11e}").parse().unwrap_or(value)
}

/// Why an override could not be applied.
#[derive(Debug, Clone, PartialEq)]
pub enum OverrideError {
    /// The path leads nowhere in the resolved scenario.
    NotFound {
        /// The path.
        path: String,
        /// Which part was not found, and what is there instead.
        reason: String,
    },
    /// The path exists but cannot take this value.
    Invalid {
        /// The path.
        path: String,
        /// Why.
        reason: String,
    },
    /// The overridden scenario does not parse or validate.
    Scenario {
        /// The scenario's own message.
        message: String,
        /// Override paths that created keys absent from the scenario (candidates for a
        /// misspelt path).
        created: Vec<String>,
    },
}

impl fmt::Display for OverrideError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OverrideError::NotFound { path, reason } => {
                write!(f, "path \"{path}\" not found: {reason}")
            }
            OverrideError::Invalid { path, reason } => write!(f, "path \"{path}\": {reason}"),
            OverrideError::Scenario { message, created } if created.is_empty() => {
                write!(f, "{message}")
            }
            OverrideError::Scenario { message, created } => write!(
                f,
                "path \"{}\" not found: the scenario and its model have no such key, and \
                 adding it was rejected: {message}",
                created.join("\", \"")
            ),
        }
    }
}

impl std::error::Error for OverrideError {}

/// A scenario with its model inlined, as parsed TOML, ready to take overrides.
#[derive(Debug, Clone)]
pub struct BaseScenario {
    /// The scenario file (for messages).
    pub origin: String,
    /// Directory that relative paths in the scenario are resolved against.
    pub base_dir: PathBuf,
    /// Where the model came from.
    pub model_origin: String,
    table: toml::Table,
}

/// A scenario after overrides: its text, hash and the validated scenario.
#[derive(Debug, Clone)]
pub struct ResolvedScenario {
    /// The resolved TOML (scenario with `[model]` inlined).
    pub text: String,
    /// [`run_hash`] of the text.
    pub hash: String,
    /// The parsed, validated scenario.
    pub scenario: Scenario,
}

impl BaseScenario {
    /// Reads a scenario file and the model file it names.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read scenario file: {e}", path.display()))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_str(&text, &path.display().to_string(), &base)
    }

    /// Parses scenario text; a `model = "file"` is read relative to `base_dir` and inlined.
    pub fn from_str(text: &str, origin: &str, base_dir: &Path) -> Result<Self, String> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        let model_origin = match table.get("model") {
            Some(toml::Value::String(file)) => {
                let path = base_dir.join(file);
                let model_text = std::fs::read_to_string(&path)
                    .map_err(|e| format!("{}: cannot read model file: {e}", path.display()))?;
                let model: toml::Table =
                    toml::from_str(&model_text).map_err(|e| format!("{}: {e}", path.display()))?;
                table.insert("model".into(), toml::Value::Table(model));
                path.display().to_string()
            }
            Some(toml::Value::Table(_)) => format!("{origin} [model]"),
            Some(other) => {
                return Err(format!(
                    "{origin}: key 'model': expected a file name or a [model] table, found {}",
                    other.type_str()
                ))
            }
            None => return Err(format!("{origin}: key 'model': missing")),
        };
        let base = Self {
            origin: origin.to_string(),
            base_dir: base_dir.to_path_buf(),
            model_origin,
            table,
        };
        base.resolve(&[]).map_err(|e| e.to_string())?;
        Ok(base)
    }

    /// The loaded scenario `scenario` as a base: its file's top level with its model
    /// inlined as read, so that a sweep can derive scenarios from it without reading
    /// anything again.
    pub fn of_scenario(scenario: &Scenario) -> Result<Self, String> {
        let mut table = scenario.source.clone();
        let model = toml::Table::try_from(&scenario.model)
            .map_err(|e| format!("{}: cannot write its model as TOML: {e}", scenario.origin))?;
        table.insert("model".into(), toml::Value::Table(model));
        Ok(Self {
            origin: scenario.origin.clone(),
            base_dir: scenario.base_dir.clone(),
            model_origin: scenario.model_origin.clone(),
            table,
        })
    }

    /// A new base without the top-level key `key` (a sweep's own table, say), with the
    /// top-level string keys `replace` set (its kind, say). Not checked until resolved.
    pub fn reshaped(&self, key: &str, replace: &[(&str, &str)]) -> Self {
        let mut table = self.table.clone();
        table.remove(key);
        for (k, v) in replace {
            table.insert(k.to_string(), toml::Value::String(v.to_string()));
        }
        Self {
            table,
            ..self.clone()
        }
    }

    /// A new base with `edit` applied to its table (the scenario with its model inlined as
    /// `[model]`): what switching on a physical effect does ([`crate::effects`]). Checked
    /// when resolved.
    pub fn edited(
        &self,
        edit: impl FnOnce(&mut toml::Table) -> Result<(), String>,
    ) -> Result<Self, String> {
        let mut table = self.table.clone();
        edit(&mut table).map_err(|e| format!("{}: {e}", self.origin))?;
        Ok(Self {
            table,
            ..self.clone()
        })
    }

    /// The scenario kind as written (`settle`, `drop`).
    pub fn kind(&self) -> Option<&str> {
        self.table.get("kind").and_then(|v| v.as_str())
    }

    /// The value at `path`, if the resolved scenario holds one.
    pub fn get(&self, path: &TargetPath) -> Option<&toml::Value> {
        let segments = path.segments();
        let table = if is_model_key(&self.table, &segments[0]) {
            self.table.get("model")?.as_table()?
        } else {
            &self.table
        };
        let mut current = table.get(&segments[0])?;
        for segment in &segments[1..] {
            current = match current {
                toml::Value::Table(t) => t.get(segment)?,
                toml::Value::Array(a) => &a[select(a, segment).ok()?],
                _ => return None,
            };
        }
        Some(current)
    }

    /// A new base with `overrides` written in (fixed settings of a study).
    pub fn with_overrides(&self, overrides: &[Override]) -> Result<Self, OverrideError> {
        let mut table = self.table.clone();
        let mut created = Vec::new();
        for o in overrides {
            if apply(&mut table, o)? {
                created.push(o.path.to_string());
            }
        }
        let base = Self {
            table,
            ..self.clone()
        };
        base.resolve(&[]).map_err(|e| match e {
            OverrideError::Scenario { message, .. } => OverrideError::Scenario { message, created },
            other => other,
        })?;
        Ok(base)
    }

    /// Writes `overrides` into a copy of the scenario, then parses and validates it.
    pub fn resolve(&self, overrides: &[Override]) -> Result<ResolvedScenario, OverrideError> {
        let mut table = self.table.clone();
        let mut created = Vec::new();
        for o in overrides {
            if apply(&mut table, o)? {
                created.push(o.path.to_string());
            }
        }
        let mut text = toml::to_string(&table).map_err(|e| OverrideError::Scenario {
            message: format!("{}: cannot write the resolved scenario: {e}", self.origin),
            created: Vec::new(),
        })?;
        let scenario =
            Scenario::from_str(&text, &self.origin, &self.base_dir, None).map_err(|message| {
                OverrideError::Scenario {
                    message,
                    created: created.clone(),
                }
            })?;
        // Files the run reads besides (a bench's tests) are hashed with it, as comments.
        if let Some(inputs) =
            scenario
                .settings
                .inputs(&scenario)
                .map_err(|message| OverrideError::Scenario {
                    message,
                    created: created.clone(),
                })?
        {
            text.push_str(&inputs);
        }
        Ok(ResolvedScenario {
            hash: run_hash(&text),
            text,
            scenario,
        })
    }
}

/// Stable 128-bit FNV-1a hash of a resolved scenario text, as 32 hex digits. The crate
/// version and a format tag are hashed with it, so results of another solver version are
/// not taken for this one's.
pub fn run_hash(resolved_text: &str) -> String {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    let mut h = OFFSET;
    let header = format!("dibble-run/1 {}\n", env!("CARGO_PKG_VERSION"));
    for b in header.bytes().chain(resolved_text.bytes()) {
        h ^= b as u128;
        h = h.wrapping_mul(PRIME);
    }
    format!("{h:032x}")
}

/// True when `root` has no key `first` but its `model` table does.
fn is_model_key(root: &toml::Table, first: &str) -> bool {
    !root.contains_key(first)
        && root
            .get("model")
            .and_then(|m| m.as_table())
            .is_some_and(|m| m.contains_key(first))
}

/// Writes one override; returns true when it created a key that was not there.
fn apply(root: &mut toml::Table, o: &Override) -> Result<bool, OverrideError> {
    let segments = o.path.segments();
    let path = o.path.as_str();
    if is_model_key(root, &segments[0]) {
        let model = root
            .get_mut("model")
            .and_then(|m| m.as_table_mut())
            .expect("checked by is_model_key");
        return set_in_table(model, segments, &o.value, path, "[model]");
    }
    set_in_table(root, segments, &o.value, path, "the scenario")
}

fn set_in_table(
    table: &mut toml::Table,
    segments: &[String],
    value: &toml::Value,
    path: &str,
    trail: &str,
) -> Result<bool, OverrideError> {
    let key = &segments[0];
    let rest = &segments[1..];
    let here = format!("{trail} › {key}");
    if rest.is_empty() {
        return match table.get_mut(key) {
            Some(existing) => {
                *existing = coerce(existing, value, path)?;
                Ok(false)
            }
            None => {
                table.insert(key.clone(), fresh(value));
                Ok(true)
            }
        };
    }
    match table.get_mut(key) {
        Some(toml::Value::Table(sub)) => set_in_table(sub, rest, value, path, &here),
        Some(toml::Value::Array(items)) => {
            if key == "interaction" {
                write_out_preset_for_role(items, rest, path, &here)?;
            }
            set_in_array(items, rest, value, path, &here)
        }
        Some(other) => Err(OverrideError::NotFound {
            path: path.to_string(),
            reason: format!(
                "{here} is a {}, not a table: there is no key \"{}\" below it",
                other.type_str(),
                rest[0]
            ),
        }),
        None => {
            let mut sub = toml::Table::new();
            set_in_table(&mut sub, rest, value, path, &here)?;
            table.insert(key.clone(), toml::Value::Table(sub));
            Ok(true)
        }
    }
}

fn set_in_array(
    items: &mut [toml::Value],
    segments: &[String],
    value: &toml::Value,
    path: &str,
    trail: &str,
) -> Result<bool, OverrideError> {
    let selector = &segments[0];
    let index = select(items, selector).map_err(|reason| OverrideError::NotFound {
        path: path.to_string(),
        reason: format!("{trail}: {reason}"),
    })?;
    let rest = &segments[1..];
    let here = format!("{trail} › {selector}");
    let item = &mut items[index];
    if rest.is_empty() {
        *item = coerce(item, value, path)?;
        return Ok(false);
    }
    match item {
        toml::Value::Table(sub) => set_in_table(sub, rest, value, path, &here),
        toml::Value::Array(inner) => set_in_array(inner, rest, value, path, &here),
        other => Err(OverrideError::NotFound {
            path: path.to_string(),
            reason: format!(
                "{here} is a {}: there is no key \"{}\" below it",
                other.type_str(),
                rest[0]
            ),
        }),
    }
}

/// Setting one contact role (`interaction.pot/soil.normal = "plastic"`) of an interaction
/// that names a preset (`law = "hertz_mindlin_jkr"`): the preset is written out as its four
/// roles first, so the others stay what the preset made them (a model may not give both).
fn write_out_preset_for_role(
    items: &mut [toml::Value],
    segments: &[String],
    path: &str,
    trail: &str,
) -> Result<(), OverrideError> {
    let [selector, role] = segments else {
        return Ok(());
    };
    if !crate::dem::contact::registry::PRESET_ROLES.contains(&role.as_str()) {
        return Ok(());
    }
    let Ok(index) = select(items, selector) else {
        return Ok(()); // set_in_array names the bad selector
    };
    if let toml::Value::Table(entry) = &mut items[index] {
        crate::dem::contact::registry::expand_preset(entry, &format!("{trail} › {selector}"))
            .map_err(|reason| OverrideError::Invalid {
                path: path.to_string(),
                reason,
            })?;
    }
    Ok(())
}

/// Index of the element `selector` names (see the module docs).
fn select(items: &[toml::Value], selector: &str) -> Result<usize, String> {
    if let Some(number) = selector.strip_prefix('#') {
        let n: usize = number
            .parse()
            .map_err(|_| format!("\"{selector}\": expected #n with n a whole number ≥ 1"))?;
        if n == 0 || n > items.len() {
            return Err(format!(
                "\"{selector}\": the array has {} elements (#1 … #{})",
                items.len(),
                items.len()
            ));
        }
        return Ok(n - 1);
    }
    let describe = |v: &toml::Value| -> String {
        let t = v.as_table();
        if let Some(pair) = t.and_then(materials_of) {
            pair.join("/")
        } else if let Some(name) = t.and_then(|t| t.get("name")).and_then(|n| n.as_str()) {
            name.to_string()
        } else {
            "(unnamed)".to_string()
        }
    };
    let found = if let Some((a, b)) = selector.split_once('/') {
        items.iter().position(|v| {
            v.as_table()
                .and_then(materials_of)
                .is_some_and(|m| (m[0] == a && m[1] == b) || (m[0] == b && m[1] == a))
        })
    } else {
        items.iter().position(|v| {
            v.as_table()
                .and_then(|t| t.get("name"))
                .and_then(|n| n.as_str())
                == Some(selector)
        })
    };
    found.ok_or_else(|| {
        let what = if selector.contains('/') {
            "materials"
        } else {
            "name"
        };
        let have: Vec<String> = items.iter().map(describe).collect();
        format!(
            "no element with {what} \"{selector}\" (the array holds: {}; or select by #n)",
            if have.is_empty() {
                "nothing".to_string()
            } else {
                have.join(", ")
            }
        )
    })
}

fn materials_of(table: &toml::Table) -> Option<[String; 2]> {
    let list = table.get("materials")?.as_array()?;
    match list.as_slice() {
        [a, b] => Some([a.as_str()?.to_string(), b.as_str()?.to_string()]),
        _ => None,
    }
}

/// `value` in the TOML type of `existing`.
fn coerce(
    existing: &toml::Value,
    value: &toml::Value,
    path: &str,
) -> Result<toml::Value, OverrideError> {
    let invalid = |reason: String| OverrideError::Invalid {
        path: path.to_string(),
        reason,
    };
    match (existing, value) {
        (toml::Value::Integer(_), toml::Value::Float(x)) => {
            if x.fract() == 0.0 && x.abs() < 9.0e15 {
                Ok(toml::Value::Integer(*x as i64))
            } else {
                Err(invalid(format!(
                    "holds a whole number; found {x}, expected a whole number"
                )))
            }
        }
        (toml::Value::Float(_), toml::Value::Integer(i)) => Ok(toml::Value::Float(*i as f64)),
        (toml::Value::Table(_), toml::Value::Table(_)) | (toml::Value::Array(_), _) => {
            Ok(value.clone())
        }
        (a, b) if a.same_type(b) => Ok(b.clone()),
        (a, b) => Err(invalid(format!(
            "holds a {}; found a {}, expected a {}",
            a.type_str(),
            b.type_str(),
            a.type_str()
        ))),
    }
}

/// A value for a key that was absent: whole numbers are written as integers, which every
/// numeric key accepts (integer keys such as seeds need them).
fn fresh(value: &toml::Value) -> toml::Value {
    match value {
        toml::Value::Float(x) if x.fract() == 0.0 && x.abs() < 9.0e15 => {
            toml::Value::Integer(*x as i64)
        }
        other => other.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_removes_float_noise() {
        assert_eq!(round_significant(0.1 + 0.2), 0.3);
        assert_eq!(round_significant(-1.0), -1.0);
        assert_eq!(round_significant(1.5e-5), 1.5e-5);
    }

    #[test]
    fn hash_is_stable() {
        assert_eq!(run_hash("a"), run_hash("a"));
        assert_ne!(run_hash("a"), run_hash("b"));
        assert_eq!(run_hash("a").len(), 32);
    }
}
