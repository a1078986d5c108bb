//! (being written: LM core)
