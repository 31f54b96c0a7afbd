//! Derringer–Suich desirability.
