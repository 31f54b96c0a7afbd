//! Physical effects a model can switch on by name: the "add it" of comparing a model with
//! measurements. Each effect is one file that registers an [`EffectSchema`] with
//! `inventory`: its name, a paragraph on the physics, its strength parameters (units, the
//! value meaning "absent", a typical value) and the observables it is expected to move.
//! Switching an effect on edits the resolved scenario (the scenario with its model inlined)
//! before it is parsed, so an effect is made of what scenario and model files can already
//! say — a contact role, a bond parameter, a key of the experiment — and the scenario's own
//! checks judge the result. `dibble effects` lists them.
//!
//! An effect acts on the experiments it has a meaning for and leaves the others as they are
//! (air drag slows a drop's fall; an incline has none): each file says where it acts.
//!
//! The first parameter is the effect's strength. Diagnosis moves it along one amplitude
//! `t ≥ 0` ([`EffectSetting::at_amplitude`]): 0 is the absent value, 1 the typical one,
//! linear between them when the absent value is finite (a drag coefficient from 0), and as
//! `typical / t` when it is infinite (a yield pressure from ∞).

pub mod air_drag;
pub mod bond_damping;
pub mod compacting_soil;
pub mod film_frame_rate;
pub mod film_layer;
pub mod film_spatial_averaging;
pub mod hysteretic_bonds;
pub mod hysteretic_contact;
pub mod moisture;
pub mod plastic_soil_surface;
pub mod pot_mass_bias;
pub mod root_reinforcement;
pub mod velocity_dependent_restitution;
pub mod yielding_pot;
pub mod yielding_soil;

use crate::batch::overrides::BaseScenario;
use std::collections::BTreeMap;

/// One parameter of an effect.
#[derive(Debug)]
pub struct EffectParameter {
    /// Key in a model's `[[effect]]` entry.
    pub name: &'static str,
    /// The values the model's checks accept (a restitution in (0, 1], a drag ≥ 0): a
    /// diagnosis keeps the strength inside.
    pub range: (f64, f64),
    /// Whether the strength may lie on both sides of its absent value (a moisture change,
    /// a mass factor); otherwise only from absent towards typical and beyond.
    pub two_sided: bool,
    /// Unit ("" for a pure number).
    pub unit: &'static str,
    /// The value at which the effect is absent (may be infinite).
    pub absent: f64,
    /// A typical value: the default when a model does not give one, and amplitude 1.
    pub typical: f64,
    /// What it is.
    pub summary: &'static str,
}

/// The parameter values of one effect, by name.
pub type EffectValues = BTreeMap<String, f64>;

/// A registered effect.
#[derive(Debug)]
pub struct EffectSchema {
    /// The name model files use (`[[effect]] name = "..."`).
    pub name: &'static str,
    /// One paragraph: the physics, and where it acts.
    pub summary: &'static str,
    /// Its parameters, the strength first.
    pub parameters: &'static [EffectParameter],
    /// Observables it is expected to move.
    pub moves: &'static [&'static str],
    /// Writes the effect into a resolved scenario table (the model inlined as `[model]`).
    pub apply: fn(&mut toml::Table, &EffectValues) -> Result<(), String>,
}

inventory::collect!(EffectSchema);

/// Every registered effect, by name.
pub fn effects() -> Vec<&'static EffectSchema> {
    let mut all: Vec<_> = inventory::iter::<EffectSchema>().collect();
    all.sort_by_key(|e| e.name);
    all
}

/// The effect registered as `name`.
pub fn effect(name: &str) -> Result<&'static EffectSchema, String> {
    inventory::iter::<EffectSchema>()
        .find(|e| e.name == name)
        .ok_or_else(|| {
            format!(
                "found \"{name}\", expected one of {:?}",
                effects().iter().map(|e| e.name).collect::<Vec<_>>()
            )
        })
}

/// An effect switched on, with every parameter's value.
#[derive(Debug, Clone)]
pub struct EffectSetting {
    /// The effect.
    pub schema: &'static EffectSchema,
    /// Its parameters (the typical value where none was given).
    pub values: EffectValues,
}

impl EffectSetting {
    /// The effect `name` at its typical values.
    pub fn typical(name: &str) -> Result<Self, String> {
        let schema = effect(name)?;
        let values = schema
            .parameters
            .iter()
            .map(|p| (p.name.to_string(), p.typical))
            .collect();
        Ok(Self { schema, values })
    }

    /// Reads one `[[effect]]` entry: `name` and any of the effect's parameters; `at` names
    /// the file and entry for messages.
    pub fn parse(entry: &toml::Table, at: &str) -> Result<Self, String> {
        let name = match entry.get("name") {
            Some(toml::Value::String(s)) => s.as_str(),
            Some(other) => {
                return Err(format!(
                    "{at}: key 'name': found a {}, expected the name of an effect",
                    other.type_str()
                ))
            }
            None => return Err(format!("{at}: key 'name': missing (the effect's name)")),
        };
        let mut setting = Self::typical(name).map_err(|e| format!("{at}: key 'name': {e}"))?;
        for (key, value) in entry {
            if key == "name" {
                continue;
            }
            let Some(p) = setting.schema.parameters.iter().find(|p| p.name == key) else {
                return Err(format!(
                    "{at}: key '{key}': unknown; the effect \"{name}\" takes {:?}",
                    setting
                        .schema
                        .parameters
                        .iter()
                        .map(|p| p.name)
                        .collect::<Vec<_>>()
                ));
            };
            let number = match value {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(i) => *i as f64,
                toml::Value::String(s) if s == "inf" => f64::INFINITY,
                other => {
                    return Err(format!(
                        "{at}: key '{key}': found {other}, expected a number ({})",
                        p.unit
                    ))
                }
            };
            if number.is_nan() {
                return Err(format!("{at}: key '{key}': found NaN, expected a number"));
            }
            setting.values.insert(key.clone(), number);
        }
        Ok(setting)
    }

    /// The strength parameter's value.
    pub fn strength(&self) -> f64 {
        self.values[self.schema.parameters[0].name]
    }

    /// This effect with its strength at amplitude `t` (see the module docs): 0 absent,
    /// 1 typical.
    pub fn at_amplitude(&self, t: f64) -> Self {
        let p = &self.schema.parameters[0];
        let value = if p.absent.is_finite() {
            p.absent + t * (p.typical - p.absent)
        } else if t <= 0.0 {
            p.absent
        } else {
            p.typical / t
        };
        let mut out = self.clone();
        out.values.insert(p.name.to_string(), value);
        out
    }

    /// The amplitude of this setting's strength (inverse of [`Self::at_amplitude`]).
    pub fn amplitude(&self) -> f64 {
        let p = &self.schema.parameters[0];
        let v = self.strength();
        if p.absent.is_finite() {
            (v - p.absent) / (p.typical - p.absent)
        } else if v.is_infinite() {
            0.0
        } else {
            p.typical / v
        }
    }

    /// The amplitudes whose strength lies in the parameter's range (and on the typical side
    /// of absent unless the parameter is two-sided).
    pub fn amplitude_range(&self) -> (f64, f64) {
        let p = &self.schema.parameters[0];
        let (lo, hi) = p.range;
        let (a, b) = if p.absent.is_finite() {
            let span = p.typical - p.absent;
            let (x, y) = ((lo - p.absent) / span, (hi - p.absent) / span);
            (x.min(y), x.max(y))
        } else {
            // amplitude = typical / value, falling as the value grows.
            let at = |v: f64| if v.is_infinite() { 0.0 } else { p.typical / v };
            (at(hi).min(at(lo)), at(hi).max(at(lo)))
        };
        if p.two_sided {
            (a, b)
        } else {
            (a.max(0.0), b)
        }
    }

    /// Whether the strength is at its absent value.
    pub fn is_absent(&self) -> bool {
        self.strength() == self.schema.parameters[0].absent
    }

    /// `base` with this effect written in (nothing when it is absent).
    pub fn apply_to(&self, base: &BaseScenario) -> Result<BaseScenario, String> {
        if self.is_absent() {
            return Ok(base.clone());
        }
        base.edited(|table| {
            (self.schema.apply)(table, &self.values)
                .map_err(|e| format!("effect \"{}\": {e}", self.schema.name))
        })
    }

    /// A short label: `air_drag(drag_coefficient = 1)`.
    pub fn label(&self) -> String {
        let values: Vec<String> = self
            .schema
            .parameters
            .iter()
            .map(|p| format!("{} = {}", p.name, self.values[p.name]))
            .collect();
        format!("{}({})", self.schema.name, values.join(", "))
    }
}

/// The text `dibble effects` prints.
pub fn describe_all() -> String {
    let mut out = String::new();
    for e in effects() {
        out.push_str(&format!("{}\n", e.name));
        for line in wrap(e.summary, 86) {
            out.push_str(&format!("    {line}\n"));
        }
        for p in e.parameters {
            let unit = if p.unit.is_empty() {
                String::new()
            } else {
                format!(" {}", p.unit)
            };
            out.push_str(&format!(
                "    - {}{unit}: absent at {}, typical {} — {}\n",
                p.name,
                show(p.absent),
                show(p.typical),
                p.summary
            ));
        }
        out.push_str(&format!("    moves: {}\n\n", e.moves.join(", ")));
    }
    out
}

fn show(x: f64) -> String {
    if x.is_infinite() {
        "inf".into()
    } else {
        format!("{x}")
    }
}

fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

// ---- helpers the effect files share --------------------------------------------------------

/// The scenario's kind.
pub fn kind(root: &toml::Table) -> &str {
    root.get("kind").and_then(|v| v.as_str()).unwrap_or("")
}

/// The table that holds the pot-on-soil recipe (`pot`, `soil`) for the scenario's kind.
pub fn assembly_table(root: &toml::Table) -> &'static str {
    if kind(root) == "transplant" {
        "transplant"
    } else {
        "drop"
    }
}

/// `root[name]` as a table, created if missing.
pub fn table_mut<'a>(root: &'a mut toml::Table, name: &str) -> Result<&'a mut toml::Table, String> {
    root.entry(name.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .ok_or_else(|| format!("key '{name}' is not a table"))
}

fn model_list<'a>(
    root: &'a mut toml::Table,
    list: &str,
) -> Result<&'a mut Vec<toml::Value>, String> {
    table_mut(root, "model")?
        .get_mut(list)
        .and_then(|v| v.as_array_mut())
        .ok_or_else(|| format!("the model has no [[{list}]] entries"))
}

fn names_pair(materials: &toml::Value, a: &str, b: &str) -> bool {
    let Some(m) = materials.as_array() else {
        return false;
    };
    let names: Vec<&str> = m.iter().filter_map(|v| v.as_str()).collect();
    names.len() == 2 && ((names[0] == a && names[1] == b) || (names[0] == b && names[1] == a))
}

/// The model's `[[list]]` entry (`interaction`, `bond`) for exactly the materials a and b.
pub fn pair_entry_mut<'a>(
    root: &'a mut toml::Table,
    list: &str,
    a: &str,
    b: &str,
) -> Result<&'a mut toml::Table, String> {
    model_list(root, list)?
        .iter_mut()
        .filter_map(|v| v.as_table_mut())
        .find(|t| t.get("materials").is_some_and(|m| names_pair(m, a, b)))
        .ok_or_else(|| {
            format!("the model has no [[{list}]] with materials = [\"{a}\", \"{b}\"] of its own")
        })
}

/// The interaction of a and b with its preset (`law`) written out as its four roles, so
/// that one role can be changed.
pub fn interaction_roles_mut<'a>(
    root: &'a mut toml::Table,
    a: &str,
    b: &str,
) -> Result<&'a mut toml::Table, String> {
    let entry = pair_entry_mut(root, "interaction", a, b)?;
    crate::dem::contact::registry::expand_preset(entry, &format!("interaction {a}/{b}"))?;
    Ok(entry)
}

/// Multiplies the number at `key` of `table` by `factor`; `what` names the table.
pub fn scale(table: &mut toml::Table, key: &str, factor: f64, what: &str) -> Result<(), String> {
    let value = match table.get(key) {
        Some(toml::Value::Float(x)) => *x,
        Some(toml::Value::Integer(i)) => *i as f64,
        _ => return Err(format!("{what} has no number '{key}' to scale")),
    };
    table.insert(key.into(), toml::Value::Float(value * factor));
    Ok(())
}

/// Sets `key` of `table` to the number `value`.
pub fn set(table: &mut toml::Table, key: &str, value: f64) {
    table.insert(key.into(), toml::Value::Float(value));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplitude_runs_from_absent_to_typical_and_back() {
        let drag = EffectSetting::typical("air_drag").unwrap();
        assert_eq!(drag.at_amplitude(0.0).strength(), 0.0);
        assert_eq!(drag.at_amplitude(1.0).strength(), drag.strength());
        assert!((drag.at_amplitude(2.5).amplitude() - 2.5).abs() < 1e-12);
        let (lo, hi) = drag.amplitude_range();
        assert_eq!((lo, hi), (0.0, 100.0));
        let plastic = EffectSetting::typical("plastic_soil_surface").unwrap();
        let (lo, hi) = plastic.amplitude_range();
        assert_eq!(lo, 0.0);
        assert!((plastic.at_amplitude(hi).strength() - 10.0).abs() < 1e-9);
        let hysteresis = EffectSetting::typical("hysteretic_contact").unwrap();
        let (_, hi) = hysteresis.amplitude_range();
        assert!((hysteresis.at_amplitude(hi).strength() - 0.05).abs() < 1e-12);
        assert!(plastic.at_amplitude(0.0).strength().is_infinite());
        assert!(plastic.at_amplitude(0.0).is_absent());
        assert!((plastic.at_amplitude(4.0).amplitude() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn every_effect_is_described_with_units_and_observables() {
        let all = effects();
        assert!(all.len() >= 10);
        for e in all {
            assert!(e.summary.len() > 80, "{}", e.name);
            assert!(
                !e.parameters.is_empty() && !e.moves.is_empty(),
                "{}",
                e.name
            );
            let strength = &e.parameters[0];
            assert_ne!(strength.absent, strength.typical, "{}", e.name);
        }
        assert!(describe_all().contains("air_drag"));
    }

    #[test]
    fn entries_name_unknown_effects_and_keys() {
        let entry: toml::Table = toml::from_str("name = \"air_drg\"").unwrap();
        let e = EffectSetting::parse(&entry, "m.toml: [[effect]] #1").unwrap_err();
        assert!(
            e.contains("m.toml: [[effect]] #1: key 'name'") && e.contains("air_drag"),
            "{e}"
        );
        let entry: toml::Table = toml::from_str("name = \"air_drag\"\ndrag = 1.0").unwrap();
        let e = EffectSetting::parse(&entry, "m.toml").unwrap_err();
        assert!(
            e.contains("key 'drag'") && e.contains("drag_coefficient"),
            "{e}"
        );
        let entry: toml::Table =
            toml::from_str("name = \"air_drag\"\ndrag_coefficient = \"x\"").unwrap();
        assert!(EffectSetting::parse(&entry, "m.toml").is_err());
    }
}
