//! dibble
