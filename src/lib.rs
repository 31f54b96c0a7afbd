//! dibble

pub mod calibrate;
