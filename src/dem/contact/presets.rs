//! The presets: names for one choice of the four contact roles, for `law = "..."` in model
//! files. Each is bitwise the single-piece Hertz–Mindlin law of its name that
//! `tests/reference` keeps, which `tests/contact_roles.rs` holds it to:
//!
//! | `law` | normal | adhesion | damping | tangential |
//! | --- | --- | --- | --- | --- |
//! | `hertz_mindlin` | hertz | none | viscoelastic | mindlin |
//! | `hertz_mindlin_jkr` | hertz | jkr | viscoelastic | mindlin |
//! | `hertz_mindlin_plastic` | plastic | none | viscoelastic | mindlin |
//! | `hertz_mindlin_hysteretic` | hysteretic | none | viscoelastic | mindlin |
//!
//! A composed law whose roles match a preset carries its name; other combinations are
//! "composed".

use super::registry::Preset;

inventory::submit! {
    Preset {
        name: "hertz_mindlin",
        summary: "Hertz normal + Mindlin incremental tangential spring, viscous damping from e, Coulomb cap",
        normal: "hertz",
        adhesion: "none",
        damping: "viscoelastic",
        tangential: "mindlin",
    }
}

inventory::submit! {
    Preset {
        name: "hertz_mindlin_jkr",
        summary: "Hertz-Mindlin with JKR cohesion (surface_energy, J/m²): attraction after touching, down to the critical gap",
        normal: "hertz",
        adhesion: "jkr",
        damping: "viscoelastic",
        tangential: "mindlin",
    }
}

inventory::submit! {
    Preset {
        name: "hertz_mindlin_plastic",
        summary: "Hertz-Mindlin whose normal contact yields at a mean pressure yield_pressure (Pa), elastic unloading along a flattened Hertz curve (Thornton)",
        normal: "plastic",
        adhesion: "none",
        damping: "viscoelastic",
        tangential: "mindlin",
    }
}

inventory::submit! {
    Preset {
        name: "hertz_mindlin_hysteretic",
        summary: "Hertz-Mindlin loading, stiffer Hertz unloading that keeps a permanent indentation: each load cycle returns plastic_restitution^2 of its work at any rate (Walton-Braun, nonlinear)",
        normal: "hysteretic",
        adhesion: "none",
        damping: "viscoelastic",
        tangential: "mindlin",
    }
}
