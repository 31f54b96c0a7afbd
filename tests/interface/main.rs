//! What a user meets at the command line and in files: error messages, interrupts and
//! resume across signals (of a run and of a study), parsers that never panic on any input,
//! and files written by concurrent runs.

mod cli;
mod cli_interrupt;
mod cli_study;
mod concurrent_files;
mod fuzz_cases;
mod parsers_never_panic;
mod scenario_pieces;
