//! Measured values no simulation can match: checks of a measurement file against the laws
//! its instruments obey, with the set-up the model's runs report (the dropped mass, the
//! drop height, the film's frame rate).
//!
//! A film that samples frames (a scan, or frame averages) and is calibrated statically
//! reads at most f m v (1 + e) + 2 m g of a body of mass m hitting at v and leaving at e v
//! ([`crate::instruments::film::sampled_reading_ceiling_n`]): the reading is bounded by
//! the impulse per frame, however short and high the true peak. A measured reading above
//! that ceiling at the restitution measured at the same height cannot come from such a
//! film, and a model that matched it would have to give up the restitution (or the mass)
//! to do so: the comparison should not chase it. Above the ceiling even at e = 1 it cannot
//! come from any rebound at all. Either way the instrument read something the model of
//! the instrument leaves out (a gain above its static calibration under impact, a faster
//! sampling), or more mass hit it than the model drops, or an adhesive pull the film does
//! not sense (it reads compression only) acted during the impact: the report gives the
//! mass and the unsensed impulse each explanation would need.

use super::engine::Point;
use super::measurements::{Measurement, Measurements, Uncertainty};
use super::model_file::ComparisonModel;
use crate::batch::runner::RunRecord;
use crate::instruments::film::sampled_reading_ceiling_n;
use crate::io::numbers::significant;
use std::fmt::Write as _;

/// Standard gravity, m/s², for the impact speed of a measured drop height.
const GRAVITY: f64 = 9.81;

/// One measured film reading set against the ceiling the dropped body's momentum puts on it.
#[derive(Debug, Clone)]
pub struct FilmCeiling {
    /// The measured row.
    pub row: Measurement,
    /// The dropped mass the model's run uses, kg.
    pub mass_kg: f64,
    /// The drop height, m.
    pub height_m: f64,
    /// The film's frame rate, frames per second.
    pub frame_rate_hz: f64,
    /// The largest restitution measured at the same height (the upper end of its range) and
    /// the line it is on, if one was.
    pub restitution: Option<(f64, usize)>,
    /// The ceiling at that restitution, N.
    pub ceiling_at_measured_n: Option<f64>,
    /// The ceiling of a perfectly elastic rebound (e = 1), N.
    pub elastic_ceiling_n: f64,
}

impl FilmCeiling {
    /// True when the reading lies above what the measured restitution allows (or, where
    /// none was measured, above the elastic ceiling).
    pub fn exceeded(&self) -> bool {
        self.row.value > self.ceiling_at_measured_n.unwrap_or(self.elastic_ceiling_n)
    }

    /// The mass that would read the measured value at the measured restitution (e = 1 where
    /// none was measured), kg.
    pub fn mass_needed_kg(&self) -> f64 {
        let e = self.restitution.map_or(1.0, |(e, _)| e);
        let per_kg = sampled_reading_ceiling_n(
            self.frame_rate_hz,
            1.0,
            (2.0 * GRAVITY * self.height_m).sqrt(),
            e,
            GRAVITY,
        );
        self.row.value / per_kg
    }

    /// The impulse an unsensed adhesive pull would have to add over the impact for the
    /// reading (at the measured restitution, e = 1 where none was measured), N s; 0 when
    /// the reading lies within its ceiling.
    pub fn unsensed_impulse_needed_ns(&self) -> f64 {
        let ceiling = self.ceiling_at_measured_n.unwrap_or(self.elastic_ceiling_n);
        ((self.row.value - ceiling) / self.frame_rate_hz).max(0.0)
    }
}

/// The run observable a measured row is read as, if its experiment maps it.
fn run_name<'m>(model: &'m ComparisonModel, row: &Measurement) -> Option<&'m str> {
    model
        .experiment(&row.experiment)
        .and_then(|e| e.observables.get(&row.observable))
        .map(String::as_str)
}

/// Every measured film reading (a row the model reads as `impact_force_sensor…`) whose run
/// reports the film's frame rate, set against its ceiling; `record` gives a point's run.
pub fn film_ceilings(
    model: &ComparisonModel,
    measurements: &Measurements,
    record: impl Fn(&Point) -> Option<RunRecord>,
) -> Vec<FilmCeiling> {
    let point = |row: &Measurement| Point {
        experiment: row.experiment.clone(),
        conditions: row.conditions.clone(),
    };
    let setup = |row: &Measurement| {
        let r = record(&point(row))?;
        Some((
            r.number("pot_mass_kg")?,
            r.number("drop_height_m")?,
            r.number("film_frame_rate_hz"),
        ))
    };
    // The restitutions measured, by drop height: the upper end of a range.
    let restitutions: Vec<(f64, f64, usize)> = measurements
        .rows
        .iter()
        .filter(|row| run_name(model, row) == Some("restitution"))
        .filter_map(|row| {
            let (_, height, _) = setup(row)?;
            let highest = match row.uncertainty {
                Uncertainty::Range(_, hi) => hi,
                _ => row.value,
            };
            Some((height, highest, row.line))
        })
        .collect();
    measurements
        .rows
        .iter()
        .filter(|row| run_name(model, row).is_some_and(|n| n.starts_with("impact_force_sensor")))
        .filter_map(|row| {
            let (mass_kg, height_m, rate) = setup(row)?;
            let frame_rate_hz = rate.filter(|r| *r > 0.0)?;
            let speed = (2.0 * GRAVITY * height_m).sqrt();
            let restitution = restitutions
                .iter()
                .find(|(h, _, _)| (h - height_m).abs() < 1e-9)
                .map(|&(_, e, line)| (e, line));
            let ceiling =
                |e: f64| sampled_reading_ceiling_n(frame_rate_hz, mass_kg, speed, e, GRAVITY);
            Some(FilmCeiling {
                row: row.clone(),
                mass_kg,
                height_m,
                frame_rate_hz,
                restitution,
                ceiling_at_measured_n: restitution.map(|(e, _)| ceiling(e)),
                elastic_ceiling_n: ceiling(1.0),
            })
        })
        .collect()
}

/// The report's section on the film readings (empty when there are none).
pub fn report_section(ceilings: &[FilmCeiling]) -> String {
    if ceilings.is_empty() {
        return String::new();
    }
    let mut s = String::new();
    let _ = writeln!(s, "\n## What the film can have read\n");
    let _ = writeln!(
        s,
        "A film sampling f frames per second, statically calibrated, reads at most f m v (1 + e) + 2 m g of a body of mass m hitting at v = √(2 g h) and leaving at e v: the impulse per frame, however high the true peak (a film senses compression only, so an adhesive pull during the impact may add the compression that balances it). The ceiling is taken at the largest restitution measured at that height, at e = 1 where none was; so are the mass and the pull a reading above it would need.\n"
    );
    let _ = writeln!(
        s,
        "| experiment | conditions | observable | measured | mass | frame rate | restitution measured | ceiling there | ceiling at e = 1 | mass that reads it | or an unsensed pull of |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for c in ceilings {
        let (restitution, at_measured) = match (c.restitution, c.ceiling_at_measured_n) {
            (Some((e, line)), Some(n)) => (
                format!("{} (line {line})", significant(e, 3)),
                format!("{} N", significant(n, 3)),
            ),
            _ => ("—".into(), "—".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} N{} | {} g | {} Hz | {} | {} | {} N | {} g | {} mN s |",
            c.row.experiment,
            c.row.condition_text(),
            c.row.observable,
            significant(c.row.value, 4),
            if c.exceeded() { " **above**" } else { "" },
            significant(1e3 * c.mass_kg, 3),
            significant(c.frame_rate_hz, 3),
            restitution,
            at_measured,
            significant(c.elastic_ceiling_n, 3),
            significant(1e3 * c.mass_needed_kg(), 3),
            significant(1e3 * c.unsensed_impulse_needed_ns(), 3),
        );
    }
    let above: Vec<&FilmCeiling> = ceilings.iter().filter(|c| c.exceeded()).collect();
    let _ = writeln!(s);
    if above.is_empty() {
        let _ = writeln!(s, "Every reading lies within what its impact can give.");
    } else {
        let _ = writeln!(
            s,
            "{} of {} readings lie above their ceiling: a model of the pot and soil that matched them with this film and this mass would have to give up the measured restitution. The instrument read more than the impulse per frame (a gain above its static calibration under impact, or faster sampling), or more mass hit it, or an adhesive pull the film does not sense (it reads compression only) acted during the impact, balanced by as much more compression: the last two columns give the mass, or the unsensed impulse, each reading would need.",
            above.len(),
            ceilings.len()
        );
    }
    s
}
