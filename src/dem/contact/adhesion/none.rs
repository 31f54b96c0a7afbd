//! No adhesion (`adhesion = "none"`, the default): a pair interacts while its normal curve
//! says so, at its geometric overlap, and nothing attracts.

use super::{Adhesion, AdhesionModel, Engaged};
use crate::dem::contact::normal::NormalModel;
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{ContactHistory, LawContext, ParamReader};

/// No adhesion.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoAdhesion;

impl Adhesion for NoAdhesion {
    fn name(&self) -> &'static str {
        "none"
    }

    #[inline(always)]
    fn engage(&self, overlap: f64, _: f64, _: &mut ContactHistory) -> Option<Engaged> {
        Some(Engaged {
            overlap,
            contact_radius: 0.0,
        })
    }

    #[inline(always)]
    fn attracts(&self) -> bool {
        false
    }

    #[inline(always)]
    fn attraction(&self, _: &Engaged) -> f64 {
        0.0
    }

    fn max_gap(&self, _: f64) -> f64 {
        0.0
    }

    fn energy_bound(&self, _: &NormalModel, _: f64) -> f64 {
        0.0
    }
}

fn build(_: &LawContext, _: &mut ParamReader) -> Result<AdhesionModel, String> {
    Ok(NoAdhesion.into())
}

inventory::submit! {
    SubModel {
        name: "none",
        summary: "no adhesion: the pair interacts while it overlaps",
        build: Builder::Adhesion(build),
    }
}
