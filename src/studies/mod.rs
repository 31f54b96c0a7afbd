//! Studies: a grid or a list of runs over any fields of a scenario, with replicates, run in
//! parallel through the shared batch runner ([`crate::batch`]: the same cache keyed by the
//! hash of the resolved scenario, the same resumable `results.csv`), then tabulated and
//! plotted. `dibble study FILE` runs one:
//!
//! ```toml
//! name = "drop-height"              # default: the file stem
//! scenario = "drop-350mm.toml"      # relative to this file
//! replicates = 3                    # runs per point (default 1)
//! # replicate_seeds = ["drop.pot.seed", "drop.film.seed"]   # default: by the kind
//! responses = ["impact_force_sensor_n", "matrix_loss_pct"]  # default: every numeric one
//!
//! [fixed]                           # settings of every run (any scenario or model key)
//! "time.duration" = 0.2
//!
//! [grid]                            # full factorial; or [[point]] tables of path = value
//! "drop.height" = [0.15, 0.25, 0.35]
//! "interaction.pot/soil.restitution" = [0.26, 0.37, 0.48]
//!
//! [plots]                           # all optional
//! x = "drop.height"                 # default: the first numeric factor
//! lines = "interaction.pot/soil.restitution"   # default: the next factor
//! heat_map = ["drop.height", "interaction.pot/soil.restitution"]  # [] for none
//!
//! [batch]                           # jobs, threads_per_run, frames (default off)
//! ```
//!
//! Paths are those of [`crate::batch::overrides`]: any key of the scenario or its model, so a
//! study of a new experiment kind is a plan file over its own tables. Everything is checked
//! before the first run ([`plan`]). The study directory gets `runs/` (one file per run, the
//! cache, and each run's own outputs), `results.csv` (one row per run: run, point,
//! replicate, hash, run directory, factor values, responses), `summary.csv` (per point:
//! mean, SD and n of each response; [`tables`]) and `plots/` (per response, the mean with
//! ± SD bars against the x factor, one line per value of the line factor, and a heat map of
//! the mean over two factors; [`plots`]). [`flow`] runs it all, [`cli`] is the command.

#![warn(missing_docs)]

pub mod cli;
pub mod flow;
pub mod plan;
pub mod plots;
pub mod tables;
