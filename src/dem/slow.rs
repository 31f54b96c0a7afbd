//! Multiple time stepping: the forces among particles of soft, coarse materials (a soil bed)
//! evaluated every few steps only, while the small, stiff particles that set the step (a pot),
//! the bed around them and the bed a moving wall pushes are stepped every step.

/// Multiple time stepping (r-RESPA with impulses): the pairs and bonds between two *slow*
/// particles are evaluated every `ratio` steps only and kick their particles with `ratio`
/// times their force then, while everything else (pairs and bonds with a fast particle, walls,
/// gravity) acts every step. A soft, coarse bed whose own Rayleigh time is several times that
/// of the small, stiff particles that set the step is then stepped at its own pace where
/// nothing fast is near, and at the small step around them.
///
/// Which particles are slow: those of the slow `materials`, except the ones within `layers`
/// neighbour-list hops of a particle of a fast material or of a particle listed against a
/// moving wall (the bed under an impact or beside a jaw: its own contacts there are loaded at
/// the fast particles' pace). The region is drawn again at every slow evaluation, so it
/// follows what moves; with `layers = 0` and no moving wall the split is by material alone.
///
/// Evaluation n (the state after n steps) is a slow one when n is a multiple of `ratio`; the
/// histories of the pairs and bonds that were slow over the slow step just ended then advance
/// by `ratio` steps, seeing each particle's mean velocity and spin over them (its displacement
/// and rotation since the last slow evaluation): the forces that act every step change the
/// velocities between slow evaluations, and springs advanced by the velocity of the moment
/// would not follow the motion, so they would pump energy into a bed resting on a floor. A
/// pair or bond handed over between the classes keeps its spring: one that was fast has been
/// advanced every step, one that was slow is advanced over the whole slow step once. Between
/// slow evaluations the slow pairs' loads and activity flags are those of the last one.
#[derive(Clone, Debug, PartialEq)]
pub struct SlowForces {
    /// Material indices (bit m: material m is slow).
    pub materials: u64,
    /// Steps per slow evaluation (at least 2).
    pub ratio: u32,
    /// Neighbour-list hops from a fast particle (or one touching a moving wall) within which
    /// a particle of a slow material is stepped as a fast one.
    pub layers: u32,
}

impl SlowForces {
    /// Slow forces between the given materials every `ratio` steps, split by material alone
    /// (no fast region: see [`SlowForces::with_layers`]).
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
            layers: 0,
        })
    }

    /// The same with the slow materials' particles within `layers` hops of a fast particle
    /// stepped as fast ones.
    pub fn with_layers(mut self, layers: u32) -> Self {
        self.layers = layers;
        self
    }

    /// Whether material `m` is one of the slow ones.
    #[inline]
    pub fn is_slow_material(&self, m: u16) -> bool {
        (self.materials >> m) & 1 == 1
    }
}

/// A particle's class bits (`Particles::slow_class`): slow over the present slow step.
pub const SLOW_NOW: u8 = 1;
/// A particle's class bits: slow over the slow step that ended with the last slow evaluation
/// (meaningful in that evaluation only, where histories are caught up).
pub const SLOW_BEFORE: u8 = SLOW_NOW << 1;

/// How the slow forces enter one force evaluation.
#[derive(Clone, Copy, Debug)]
pub struct SlowPass<'a> {
    /// Whether multiple time stepping is on (else nothing is slow).
    pub on: bool,
    /// Whether slow pairs and bonds are evaluated in this pass.
    pub evaluated: bool,
    /// Their weight in the particles' forces: the ratio in a slow pass, 0 between.
    pub weight: f64,
    /// Their history step, s.
    pub dt: f64,
    /// Each particle's class bits ([`SLOW_NOW`], [`SLOW_BEFORE`]), by index.
    pub class: &'a [u8],
    /// Changes whenever the classes do (lists built from them know when to look again).
    pub generation: u64,
}

impl SlowPass<'_> {
    /// Every force every step.
    pub fn off(dt: f64) -> SlowPass<'static> {
        SlowPass {
            on: false,
            evaluated: true,
            weight: 1.0,
            dt,
            class: &[],
            generation: 0,
        }
    }

    /// Whether the pair or bond of particles `i` and `j` is slow now (its load acts with the
    /// slow weight and is kept between slow passes).
    #[inline]
    pub fn is_slow(&self, i: usize, j: usize) -> bool {
        self.on && self.class[i] & self.class[j] & SLOW_NOW != 0
    }

    /// Whether the pair or bond of particles `i` and `j` was slow over the slow step that ends
    /// with this (slow) evaluation: its history then advances over the whole slow step.
    #[inline]
    pub fn was_slow(&self, i: usize, j: usize) -> bool {
        self.on && self.class[i] & self.class[j] & SLOW_BEFORE != 0
    }

    /// Whether particle `k` is slow now (a pair or bond with it may be).
    #[inline]
    pub fn may_be_slow(&self, k: usize) -> bool {
        self.on && self.class[k] & SLOW_NOW != 0
    }
}
