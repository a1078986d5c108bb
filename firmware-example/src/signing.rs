//! Which weight images a firmware accepts ([`UpdatePolicy`]): any well-formed blob (the default build), or, built
//! with feature `signed-updates` and the public keys in `INSIDEOUT_UPDATE_KEYS`, only images signed by one of those
//! keys (`estimator::signature`) whose rollback version is not lower than the running model's (unless built with
//! `allow-rollback`). The policy is applied at `UpdateCommit`, before the slot header makes the new slot valid, and
//! at boot, to every slot; a refused slot is skipped like a corrupt one.
//!
//! `INSIDEOUT_UPDATE_KEYS` is read by this crate's build script: a comma-separated list of public keys, each the
//! path of a PEM file `insideout keygen` wrote (`*.pub.pem`, SubjectPublicKeyInfo) or 64 hex digits; at most 4. A
//! bare-metal build with `signed-updates` and no keys fails to build; a host build (tests, simulations) without
//! keys accepts unsigned blobs.

use crate::fault::BlobFault;

/// The most trusted keys a build takes (a key rotation needs two: the old and the new).
pub const MAX_TRUSTED_KEYS: usize = 4;

#[cfg(feature = "signed-updates")]
mod built {
    include!(concat!(env!("OUT_DIR"), "/trusted_keys.rs"));
}

/// Which weight images a firmware accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UpdatePolicy {
    trusted_keys: &'static [[u8; 32]],
    allow_rollback: bool,
}

/// An image the policy accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Accepted<'a> {
    /// The blob to decode (the image less its signature trailer).
    pub blob: &'a [u8],
    /// The rollback version of a signed image (also on a firmware that does not check signatures).
    pub rollback_version: Option<u32>,
}

impl UpdatePolicy {
    /// Any well-formed blob, signed or not; no rollback check (the firmware without `signed-updates`).
    pub const ACCEPT_UNSIGNED: UpdatePolicy = UpdatePolicy {
        trusted_keys: &[],
        allow_rollback: true,
    };

    /// This build's policy: the keys of `INSIDEOUT_UPDATE_KEYS` with feature `signed-updates` (rollback refused
    /// unless feature `allow-rollback`), else [`UpdatePolicy::ACCEPT_UNSIGNED`].
    #[cfg(feature = "signed-updates")]
    pub const BUILT: UpdatePolicy = if built::TRUSTED_KEYS.is_empty() {
        UpdatePolicy::ACCEPT_UNSIGNED
    } else {
        UpdatePolicy::signed(built::TRUSTED_KEYS, cfg!(feature = "allow-rollback"))
    };

    /// This build's policy: [`UpdatePolicy::ACCEPT_UNSIGNED`] (built without `signed-updates`).
    #[cfg(not(feature = "signed-updates"))]
    pub const BUILT: UpdatePolicy = UpdatePolicy::ACCEPT_UNSIGNED;

    /// Only images signed by one of `trusted_keys` (Ed25519 public keys; at least one, at most
    /// [`MAX_TRUSTED_KEYS`]), refusing a lower rollback version than the running model's unless `allow_rollback`.
    #[cfg(feature = "signed-updates")]
    pub const fn signed(trusted_keys: &'static [[u8; 32]], allow_rollback: bool) -> UpdatePolicy {
        assert!(
            !trusted_keys.is_empty() && trusted_keys.len() <= MAX_TRUSTED_KEYS,
            "1 to MAX_TRUSTED_KEYS trusted keys"
        );
        UpdatePolicy {
            trusted_keys,
            allow_rollback,
        }
    }

    /// How many keys the policy trusts (0: it accepts unsigned blobs).
    pub const fn trusted_key_count(&self) -> usize {
        self.trusted_keys.len()
    }

    /// Whether an older rollback version than the running model's is accepted.
    pub const fn allows_rollback(&self) -> bool {
        self.allow_rollback
    }

    /// Checks `image`'s signature (a policy with trusted keys) and returns the blob to decode.
    pub fn check<'a>(&self, image: &'a [u8]) -> Result<Accepted<'a>, BlobFault> {
        #[cfg(feature = "signed-updates")]
        if !self.trusted_keys.is_empty() {
            let verified = estimator::signature::verify(image, self.trusted_keys).map_err(BlobFault::from)?;
            return Ok(Accepted {
                blob: verified.blob,
                rollback_version: Some(verified.rollback_version),
            });
        }
        let split = estimator::signature::Image::split(image);
        Ok(Accepted {
            blob: split.blob,
            rollback_version: split.trailer.map(|t| t.rollback_version),
        })
    }

    /// Refuses `offered` if it is lower than `running` (a policy with trusted keys that does not allow rollback).
    pub fn check_rollback(&self, running: Option<u32>, offered: Option<u32>) -> Result<(), BlobFault> {
        if self.trusted_keys.is_empty() || self.allow_rollback {
            return Ok(());
        }
        match (running, offered) {
            (Some(running), Some(offered)) if offered < running => {
                Err(BlobFault::Rollback { running, offered })
            }
            _ => Ok(()),
        }
    }
}
