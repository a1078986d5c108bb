//! (being written: evaluation and outputs)
