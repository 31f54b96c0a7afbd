//! Builders of the particle assemblies that experiments start from, reproducible from a seed
//! and cached: a soil bed poured into a bin and settled, a plug-seedling pot filled into its
//! frustum-shaped cell. Each builder reports how it reached its particle count.

pub mod pot;
pub mod pot_on_soil;
pub mod snapshot;
pub mod soil;
