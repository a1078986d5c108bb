//! Cortex-M4F firmware example. On the host this is only a stub so that the workspace builds.
fn main() {}
