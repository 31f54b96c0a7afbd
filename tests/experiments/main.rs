//! The experiments on reduced beds: the bench of several tests, drops and their physical trends, the sleeping far bed,
//! bounce and incline trends, the firmness tester, checkpoints and resume of every kind, the soil builders and
//! their cache, the pressure film.

mod bench;
mod checkpoint;
mod drop;
mod drop_far_bed;
mod drop_resume;
mod film;
mod firmness;
mod pot_on_soil;
mod resume_kinds;
mod roots;
mod soil_cache_recipes;
mod soil_compaction;
mod transplant;
