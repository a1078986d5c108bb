//! `insideout keygen`, `sign`, `verify`, and `train --sign-key`: the command-line half of `trainer::signing`.

use std::path::Path;

use anyhow::{Context, Result};
use trainer::signing;

use crate::args::{KeygenArgs, SignArgs, VerifyArgs};

/// `insideout keygen`.
pub fn run_keygen(args: &KeygenArgs, quiet: bool) -> Result<()> {
    let files = signing::generate_key_pair(&args.out)?;
    if !quiet {
        println!(
            "secret key: {} (keep it off the robot and out of version control)",
            files.secret.display()
        );
        println!(
            "public key: {} ({})",
            files.public.display(),
            signing::hex(&files.public_key)
        );
        println!(
            "build a firmware that trusts it: INSIDEOUT_UPDATE_KEYS={} cargo build … --features signed-updates",
            files.public.display()
        );
    }
    Ok(())
}

/// Signs the file `file` with the secret key at `key` into `out` (or in place); returns the rollback version.
pub fn sign_file(key: &Path, file: &Path, rollback_version: Option<u32>, out: Option<&Path>) -> Result<u32> {
    let secret = signing::read_secret_key(key)?;
    let image = std::fs::read(file)
        .with_context(|| format!("cannot read the weight blob {} (check the path)", file.display()))?;
    let version = rollback_version.unwrap_or_else(signing::default_rollback_version);
    let signed = signing::sign_image(&image, version, &secret, file)?;
    signing::replace_file(out.unwrap_or(file), &signed)?;
    Ok(version)
}

/// `insideout sign`.
pub fn run_sign(args: &SignArgs, quiet: bool) -> Result<()> {
    let version = sign_file(&args.key, &args.file, args.rollback_version, args.out.as_deref())?;
    if !quiet {
        println!(
            "signed {} with {} at rollback version {version}",
            args.out.as_deref().unwrap_or(&args.file).display(),
            args.key.display()
        );
    }
    Ok(())
}

/// `insideout verify`: exit status 0 only for an image signed by one of the keys.
pub fn run_verify(args: &VerifyArgs, quiet: bool) -> Result<()> {
    let keys = args
        .keys
        .iter()
        .map(|k| signing::read_public_key(k))
        .collect::<Result<Vec<_>, _>>()?;
    let image = std::fs::read(&args.file).with_context(|| {
        format!(
            "cannot read the weight blob {} (check the path)",
            args.file.display()
        )
    })?;
    let verified = signing::verify_image(&image, &keys)
        .with_context(|| format!("{} is refused", args.file.display()))?;
    estimator::inspect(verified.blob).map_err(|e| {
        anyhow::anyhow!(
            "{}: the signature is good but the blob is not: {e}",
            args.file.display()
        )
    })?;
    if !quiet {
        println!(
            "{}: signed by key {} ({}), rollback version {}",
            args.file.display(),
            verified.key_index,
            signing::hex(&keys[verified.key_index]),
            verified.rollback_version
        );
    }
    Ok(())
}
