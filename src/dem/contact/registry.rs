//! The registry of sub-models and presets, and the choice of sub-models one `[[interaction]]`
//! makes.
//!
//! Every sub-model registers a [`SubModel`] with `inventory`: its name, a one-line summary
//! and a [`Builder`] whose variant is its role. Every preset registers a [`Preset`]: a name
//! for one choice of the four contact roles. [`RoleChoice::read`] takes the choice from a
//! model-file table (a preset under `law`, or the role keys, each with its default), and
//! [`RoleChoice::build`] builds the sub-models, each reading its own parameters.

use super::adhesion::AdhesionModel;
use super::damping::DampingModel;
use super::normal::NormalModel;
use super::tangential::TangentialModel;
use super::{Composed, LawContext, ParamReader, RollingLaw};

/// What part of a contact a sub-model is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The elastic normal force against the overlap.
    Normal,
    /// Attraction, and whether a pair interacts at all.
    Adhesion,
    /// The normal and tangential dampers.
    Damping,
    /// The tangential spring and its friction cap.
    Tangential,
    /// Rolling resistance (and, for `epsd`, twist).
    Rolling,
}

impl Role {
    /// The four roles of the contact law itself (rolling is a law of its own).
    pub const CONTACT: [Role; 4] = [
        Role::Normal,
        Role::Adhesion,
        Role::Damping,
        Role::Tangential,
    ];

    /// The model-file key that chooses this role's sub-model.
    pub fn key(self) -> &'static str {
        match self {
            Role::Normal => "normal",
            Role::Adhesion => "adhesion",
            Role::Damping => "damping",
            Role::Tangential => "tangential",
            Role::Rolling => "rolling",
        }
    }

    /// The sub-model chosen when the model file names none.
    pub fn default_name(self) -> &'static str {
        match self {
            Role::Normal => "hertz",
            Role::Adhesion => "none",
            Role::Damping => "viscoelastic",
            Role::Tangential => "mindlin",
            Role::Rolling => "none",
        }
    }
}

/// Builds one sub-model from its context and parameters.
pub type Build<T> = fn(&LawContext, &mut ParamReader) -> Result<T, String>;

/// A sub-model's builder; the variant is the sub-model's role.
#[derive(Clone, Copy)]
pub enum Builder {
    /// A normal curve.
    Normal(Build<NormalModel>),
    /// An adhesion.
    Adhesion(Build<AdhesionModel>),
    /// A damping.
    Damping(Build<DampingModel>),
    /// A tangential spring with its friction.
    Tangential(Build<TangentialModel>),
    /// A rolling law.
    Rolling(Build<Box<dyn RollingLaw>>),
}

/// Registers a sub-model under a name, for its role.
pub struct SubModel {
    /// Name used in model files (`normal = "..."`, `rolling = "..."`, …).
    pub name: &'static str,
    /// One line that says what the sub-model is.
    pub summary: &'static str,
    /// Builds it, reading its own parameters; the variant gives the role.
    pub build: Builder,
}

impl SubModel {
    /// The role this sub-model fills.
    pub fn role(&self) -> Role {
        match self.build {
            Builder::Normal(_) => Role::Normal,
            Builder::Adhesion(_) => Role::Adhesion,
            Builder::Damping(_) => Role::Damping,
            Builder::Tangential(_) => Role::Tangential,
            Builder::Rolling(_) => Role::Rolling,
        }
    }
}

/// Registers a name for one choice of the four contact roles (`law = "..."`).
pub struct Preset {
    /// Name used in model files (`law = "..."`) and returned by the law's `name()`.
    pub name: &'static str,
    /// One line that says what the preset is.
    pub summary: &'static str,
    /// The normal curve.
    pub normal: &'static str,
    /// The adhesion.
    pub adhesion: &'static str,
    /// The damping.
    pub damping: &'static str,
    /// The tangential spring.
    pub tangential: &'static str,
}

inventory::collect!(SubModel);
inventory::collect!(Preset);

/// The registered sub-model of `role` called `name`.
pub fn sub_model(role: Role, name: &str) -> Option<&'static SubModel> {
    inventory::iter::<SubModel>().find(|s| s.role() == role && s.name == name)
}

/// Names of the registered sub-models of `role`, sorted (with "none" first where the role
/// may be left out: adhesion has a "none" sub-model, rolling is then no law at all).
pub fn sub_model_names(role: Role) -> Vec<&'static str> {
    let mut v: Vec<_> = inventory::iter::<SubModel>()
        .filter(|s| s.role() == role)
        .map(|s| s.name)
        .collect();
    if role == Role::Rolling {
        v.push("none");
    }
    v.sort_unstable_by_key(|&n| (n != "none", n));
    v.dedup();
    v
}

/// The registered preset called `name`.
pub fn preset(name: &str) -> Option<&'static Preset> {
    inventory::iter::<Preset>().find(|p| p.name == name)
}

/// The four role keys a preset stands for, in the order a model file gives them.
pub const PRESET_ROLES: [&str; 4] = ["normal", "adhesion", "damping", "tangential"];

/// Writes out the `law = "..."` of an `[[interaction]]` table as its four roles, so that one
/// role can be changed while the others stay the preset's; a table without `law` is left as
/// it is. `what` names the interaction in the error for an unknown law.
pub fn expand_preset(entry: &mut toml::Table, what: &str) -> Result<(), String> {
    let Some(law) = entry.remove("law") else {
        return Ok(());
    };
    let Some(preset) = preset(law.as_str().unwrap_or("")) else {
        let message = format!("{what}: unknown law {law}");
        entry.insert("law".into(), law);
        return Err(message);
    };
    for (role, choice) in PRESET_ROLES.into_iter().zip([
        preset.normal,
        preset.adhesion,
        preset.damping,
        preset.tangential,
    ]) {
        entry.insert(role.into(), toml::Value::String(choice.into()));
    }
    Ok(())
}

/// Names of all registered presets, sorted.
pub fn preset_names() -> Vec<&'static str> {
    let mut v: Vec<_> = inventory::iter::<Preset>().map(|p| p.name).collect();
    v.sort_unstable();
    v
}

/// The name of the preset that makes exactly these four choices, if one does.
pub fn preset_of(
    normal: &str,
    adhesion: &str,
    damping: &str,
    tangential: &str,
) -> Option<&'static str> {
    inventory::iter::<Preset>()
        .find(|p| {
            p.normal == normal
                && p.adhesion == adhesion
                && p.damping == damping
                && p.tangential == tangential
        })
        .map(|p| p.name)
}

/// The sub-models one `[[interaction]]` chose for the four contact roles, by name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RoleChoice {
    /// The normal curve.
    pub normal: String,
    /// The adhesion.
    pub adhesion: String,
    /// The damping.
    pub damping: String,
    /// The tangential spring.
    pub tangential: String,
}

impl Default for RoleChoice {
    /// The defaults of every role: the `hertz_mindlin` preset.
    fn default() -> Self {
        Self {
            normal: Role::Normal.default_name().into(),
            adhesion: Role::Adhesion.default_name().into(),
            damping: Role::Damping.default_name().into(),
            tangential: Role::Tangential.default_name().into(),
        }
    }
}

impl RoleChoice {
    /// The choice a preset names.
    pub fn of_preset(p: &Preset) -> Self {
        Self {
            normal: p.normal.into(),
            adhesion: p.adhesion.into(),
            damping: p.damping.into(),
            tangential: p.tangential.into(),
        }
    }

    /// The sub-model name chosen for `role` (one of the four contact roles).
    pub fn name(&self, role: Role) -> &str {
        match role {
            Role::Normal => &self.normal,
            Role::Adhesion => &self.adhesion,
            Role::Damping => &self.damping,
            Role::Tangential => &self.tangential,
            Role::Rolling => panic!("rolling is not one of the contact law's roles"),
        }
    }

    fn name_mut(&mut self, role: Role) -> &mut String {
        match role {
            Role::Normal => &mut self.normal,
            Role::Adhesion => &mut self.adhesion,
            Role::Damping => &mut self.damping,
            Role::Tangential => &mut self.tangential,
            Role::Rolling => panic!("rolling is not one of the contact law's roles"),
        }
    }

    /// Reads the choice from a model-file table: the preset named by `law`, or the keys
    /// `normal`, `adhesion`, `damping` and `tangential`, each defaulting to its role's default.
    /// Names are checked against the registry; `law` together with a role key is an error.
    pub fn read(p: &mut ParamReader) -> Result<Self, String> {
        let law = p.string("law")?;
        let mut given = Vec::new();
        let mut choice = Self::default();
        for role in Role::CONTACT {
            if let Some(name) = p.string(role.key())? {
                if sub_model(role, &name).is_none() {
                    return Err(p.error(
                        role.key(),
                        format!(
                            "found \"{name}\", expected one of {:?}",
                            sub_model_names(role)
                        ),
                    ));
                }
                given.push(role);
                *choice.name_mut(role) = name;
            }
        }
        let Some(law) = law else {
            return Ok(choice);
        };
        let preset = preset(&law).ok_or_else(|| {
            p.error(
                "law",
                format!("found \"{law}\", expected one of {:?}", preset_names()),
            )
        })?;
        if let Some(role) = given.first() {
            return Err(p.error(
                role.key(),
                format!(
                    "given together with 'law'; the preset \"{}\" is normal = \"{}\", adhesion = \"{}\", damping = \"{}\", tangential = \"{}\": give either 'law' or the roles {:?}",
                    preset.name,
                    preset.normal,
                    preset.adhesion,
                    preset.damping,
                    preset.tangential,
                    Role::CONTACT.map(Role::key)
                ),
            ));
        }
        Ok(Self::of_preset(preset))
    }

    /// Builds the contact law, each sub-model reading its own parameters: the damping
    /// first (`restitution`, …), then the tangential spring (`static_friction`, …), the
    /// normal curve and the adhesion.
    pub fn build(&self, ctx: &LawContext, p: &mut ParamReader) -> Result<Composed, String> {
        let find = |role: Role| {
            let name = self.name(role);
            sub_model(role, name).ok_or_else(|| {
                p.error(
                    role.key(),
                    format!(
                        "found \"{name}\", expected one of {:?}",
                        sub_model_names(role)
                    ),
                )
            })
        };
        let (damping, tangential, normal, adhesion) = (
            find(Role::Damping)?,
            find(Role::Tangential)?,
            find(Role::Normal)?,
            find(Role::Adhesion)?,
        );
        let Builder::Damping(build_damping) = damping.build else {
            unreachable!("sub_model filters by role")
        };
        let Builder::Tangential(build_tangential) = tangential.build else {
            unreachable!("sub_model filters by role")
        };
        let Builder::Normal(build_normal) = normal.build else {
            unreachable!("sub_model filters by role")
        };
        let Builder::Adhesion(build_adhesion) = adhesion.build else {
            unreachable!("sub_model filters by role")
        };
        let damping = build_damping(ctx, p)?;
        let tangential = build_tangential(ctx, p)?;
        let normal = build_normal(ctx, p)?;
        let adhesion = build_adhesion(ctx, p)?;
        Ok(Composed::new(normal, adhesion, damping, tangential))
    }
}

/// The rolling law named by the table's `rolling` key ("none", the default: no law), built
/// from its parameters.
pub fn read_rolling(
    ctx: &LawContext,
    p: &mut ParamReader,
) -> Result<Option<Box<dyn RollingLaw>>, String> {
    let name = p
        .string(Role::Rolling.key())?
        .unwrap_or_else(|| Role::Rolling.default_name().into());
    if name == "none" {
        return Ok(None);
    }
    let Some(SubModel {
        build: Builder::Rolling(build),
        ..
    }) = sub_model(Role::Rolling, &name)
    else {
        return Err(p.error(
            Role::Rolling.key(),
            format!(
                "found \"{name}\", expected one of {:?}",
                sub_model_names(Role::Rolling)
            ),
        ));
    };
    Ok(Some(build(ctx, p)?))
}
