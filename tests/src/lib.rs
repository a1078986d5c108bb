//! Cross-crate and hardware-in-the-loop test support for insideout.
