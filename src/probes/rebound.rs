//! The rebound of a dropped body and when it comes to rest, from the height and vertical
//! speed of its centre of mass and the force it exerts on what it lands on:
//! - [`ReboundTracker`]: the impact (the first step the landing force is positive), the
//!   height of the centre then, and the apex of the rebound after it (the highest the centre
//!   gets once it has risen); the bounce height is apex − impact height, and a drop from
//!   h1 rebounds with e = √(h2/h1);
//! - [`RestDetector`]: since when the centre's vertical speed has stayed below a threshold
//!   after the impact; the body rests once that has lasted a hold time.

use crate::io::binary::{Decoder, Encoder, Persist};

/// Impact and apex of a rebound.
#[derive(Clone, Debug, Default)]
pub struct ReboundTracker {
    impact_time: Option<f64>,
    impact_height: f64,
    apex_height: f64,
    rising: bool,
}

impl ReboundTracker {
    /// A tracker before the impact.
    pub fn new() -> Self {
        Self {
            impact_time: None,
            impact_height: 0.0,
            apex_height: f64::NEG_INFINITY,
            rising: false,
        }
    }

    /// Takes one step's look: at `time`, landing force `force` (N), centre height `z` and
    /// vertical speed `vz`.
    pub fn observe(&mut self, time: f64, force: f64, z: f64, vz: f64) {
        if self.impact_time.is_none() && force > 0.0 {
            self.impact_time = Some(time);
            self.impact_height = z;
        }
        if self.impact_time.is_some() {
            if vz > 0.0 {
                self.rising = true;
            }
            if self.rising {
                self.apex_height = self.apex_height.max(z);
            }
        }
    }

    /// Whether the body has landed.
    pub fn landed(&self) -> bool {
        self.impact_time.is_some()
    }

    /// Whether the body has risen since it landed.
    pub fn rising(&self) -> bool {
        self.rising
    }

    /// The apex minus the height at the impact, m (0 before any rebound).
    pub fn bounce_height(&self) -> f64 {
        if self.apex_height.is_finite() {
            (self.apex_height - self.impact_height).max(0.0)
        } else {
            0.0
        }
    }

    /// Writes the tracker's state.
    pub fn save(&self, out: &mut Encoder) {
        (
            self.impact_time,
            self.impact_height,
            self.apex_height,
            self.rising,
        )
            .save(out);
    }

    /// Reads what [`ReboundTracker::save`] wrote.
    pub fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        (
            self.impact_time,
            self.impact_height,
            self.apex_height,
            self.rising,
        ) = Persist::load(input)?;
        Ok(())
    }
}

/// When a body comes to rest: its speed below `speed` for `hold` seconds.
#[derive(Clone, Debug)]
pub struct RestDetector {
    speed: f64,
    hold: f64,
    since: Option<f64>,
}

impl RestDetector {
    /// Rest means slower than `speed` (m/s) for `hold` seconds.
    pub fn new(speed: f64, hold: f64) -> Self {
        Self {
            speed,
            hold,
            since: None,
        }
    }

    /// Takes one step's look at `time` with the body's speed `speed`.
    pub fn observe(&mut self, time: f64, speed: f64) {
        self.since = if speed.abs() < self.speed {
            self.since.or(Some(time))
        } else {
            None
        };
    }

    /// Whether the body has been slow for the hold time at `time`.
    pub fn at_rest(&self, time: f64) -> bool {
        self.since.is_some_and(|t| time - t > self.hold)
    }

    /// Writes the detector's state.
    pub fn save(&self, out: &mut Encoder) {
        self.since.save(out);
    }

    /// Reads what [`RestDetector::save`] wrote.
    pub fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        self.since = Persist::load(input)?;
        Ok(())
    }
}
