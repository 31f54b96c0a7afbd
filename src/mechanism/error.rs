//! The one error type of the mechanism layer. Every message says where the problem is: the
//! URDF file and element, the configuration field (as its dotted path in a scenario, e.g.
//! `mechanism.joints.rotor.lambda`), or the unknown name that was asked for.

use std::fmt;

/// What went wrong while loading, building or using a mechanism.
#[derive(Clone, Debug, PartialEq)]
pub enum MechanismError {
    /// The URDF file (or a mesh it names) is unreadable or describes no valid mechanism.
    Urdf {
        /// The URDF file, as given.
        file: String,
        /// The element at fault, e.g. `<joint name="rotor">` or `<link name="cup0"> <inertial>`.
        element: String,
        /// What is wrong with it.
        message: String,
    },
    /// The driver configuration is invalid.
    Config {
        /// Dotted path of the field, e.g. `mechanism.joints.rotor.lambda`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A link or joint was asked for by a name the mechanism does not have.
    UnknownName {
        /// `"link"` or `"joint"`.
        kind: &'static str,
        /// The name asked for.
        name: String,
    },
    /// A saved state could not be restored.
    State(String),
}

impl MechanismError {
    pub(crate) fn urdf(file: &str, element: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Urdf {
            file: file.to_string(),
            element: element.into(),
            message: message.into(),
        }
    }

    pub(crate) fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Config {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for MechanismError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Urdf {
                file,
                element,
                message,
            } if element.is_empty() => write!(f, "{file}: {message}"),
            Self::Urdf {
                file,
                element,
                message,
            } => write!(f, "{file}: {element}: {message}"),
            Self::Config { field, message } => write!(f, "{field}: {message}"),
            Self::UnknownName { kind, name } => {
                write!(f, "the mechanism has no {kind} named `{name}`")
            }
            Self::State(message) => write!(f, "mechanism state: {message}"),
        }
    }
}

impl std::error::Error for MechanismError {}
