//! `insideout`: simulate, babble, train, evaluate and export joint-angle estimators.

fn main() -> anyhow::Result<()> {
    anyhow::bail!("insideout: not built yet")
}
