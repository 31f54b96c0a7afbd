//! Multiple time stepping: the forces among particles of soft, coarse materials (a soil bed)
//! evaluated every few steps only, while the small, stiff particles that set the step (a pot)
//! and everything touching them are stepped every step.

/// Multiple time stepping (r-RESPA with impulses): the pairs and bonds between two particles
/// of the slow materials are evaluated every `ratio` steps only and kick their particles with
/// `ratio` times their force then, while everything else (pairs and bonds that involve a fast
/// material, walls, gravity) acts every step. A soft, coarse bed whose own Rayleigh time is
/// several times that of the small, stiff particles that set the step is then stepped at its
/// own pace where it touches only itself, and at the small step where it touches them.
///
/// Evaluation n (the state after n steps) is a slow one when n is a multiple of `ratio`; the
/// slow pairs' and bonds' histories then advance by `ratio` steps, seeing each particle's mean
/// velocity and spin over them (its displacement and rotation since the last slow evaluation):
/// the forces that act every step change the velocities between slow evaluations, and springs
/// advanced by the velocity of the moment would not follow the motion, so they would pump
/// energy into a bed resting on a floor. Between slow evaluations the slow pairs' loads and
/// activity flags are those of the last slow evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct SlowForces {
    /// Material indices (bit m: material m is slow).
    pub materials: u64,
    /// Steps per slow evaluation (at least 2).
    pub ratio: u32,
}

impl SlowForces {
    /// Slow forces between the given materials every `ratio` steps.
    pub fn new(materials: &[u16], ratio: u32) -> Result<Self, String> {
        if ratio < 2 {
            return Err(format!(
                "a slow-force ratio must be at least 2 steps, found {ratio}"
            ));
        }
        let mut bits = 0u64;
        for &m in materials {
            if m >= 64 {
                return Err(format!(
                    "multiple time stepping handles materials 0–63, found material {m}"
                ));
            }
            bits |= 1 << m;
        }
        Ok(Self {
            materials: bits,
            ratio,
        })
    }
}

/// How the slow forces enter one force evaluation.
#[derive(Clone, Copy, Debug)]
pub struct SlowPass {
    /// Slow materials (bit m), 0 without multiple time stepping: then nothing is slow.
    pub bits: u64,
    /// Whether slow pairs and bonds are evaluated in this pass.
    pub evaluated: bool,
    /// Their weight in the particles' forces: the ratio in a slow pass, 0 between.
    pub weight: f64,
    /// Their history step, s.
    pub dt: f64,
}

impl SlowPass {
    /// Whether a pair or bond of materials `a` and `b` is slow.
    #[inline]
    pub fn is_slow(&self, a: u16, b: u16) -> bool {
        (self.bits >> a) & (self.bits >> b) & 1 == 1
    }

    /// Whether material `a` is slow (a pair or bond with it may be).
    #[inline]
    pub fn may_be_slow(&self, a: u16) -> bool {
        (self.bits >> a) & 1 == 1
    }
}
