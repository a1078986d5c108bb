//! With feature `signed-updates`: reads the trusted public keys from `INSIDEOUT_UPDATE_KEYS` (comma-separated; each
//! the path of a PEM SubjectPublicKeyInfo file, as `insideout keygen` writes `*.pub.pem`, or 64 hex digits) into
//! `$OUT_DIR/trusted_keys.rs` (`src/signing.rs`). A bare-metal build without keys is an error: a firmware that
//! trusts no key would refuse every model.
use std::env;
use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

use ed25519_dalek::pkcs8::DecodePublicKey;
use ed25519_dalek::VerifyingKey;

const KEYS_ENV: &str = "INSIDEOUT_UPDATE_KEYS";
const MAX_TRUSTED_KEYS: usize = 4;

fn parse_hex(text: &str) -> Option<[u8; 32]> {
    if text.len() != 64 {
        return None;
    }
    let mut key = [0u8; 32];
    for (i, byte) in key.iter_mut().enumerate() {
        *byte = u8::from_str_radix(text.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(key)
}

fn read_key(entry: &str) -> Result<[u8; 32], String> {
    let key = if let Some(key) = parse_hex(entry) {
        key
    } else {
        println!("cargo:rerun-if-changed={entry}");
        let pem = fs::read_to_string(entry).map_err(|e| {
            format!("{KEYS_ENV}: `{entry}` is neither 64 hex digits nor a readable PEM file ({e})")
        })?;
        VerifyingKey::from_public_key_pem(&pem)
            .map_err(|e| {
                format!(
                    "{KEYS_ENV}: `{entry}` is not an Ed25519 public key in PEM (SubjectPublicKeyInfo): {e}"
                )
            })?
            .to_bytes()
    };
    VerifyingKey::from_bytes(&key)
        .map_err(|e| format!("{KEYS_ENV}: `{entry}` is not a valid Ed25519 public key: {e}"))?;
    Ok(key)
}

fn main() {
    println!("cargo:rerun-if-env-changed={KEYS_ENV}");
    println!("cargo:rerun-if-changed=build.rs");
    if env::var_os("CARGO_FEATURE_SIGNED_UPDATES").is_none() {
        return;
    }
    let entries = env::var(KEYS_ENV).unwrap_or_default();
    let entries: Vec<&str> = entries
        .split(',')
        .map(str::trim)
        .filter(|e| !e.is_empty())
        .collect();
    let bare_metal = env::var("CARGO_CFG_TARGET_OS").unwrap_or_default() == "none";
    if entries.is_empty() && bare_metal {
        panic!(
            "feature `signed-updates` needs the trusted public keys: set {KEYS_ENV}=path/to/update.pub.pem \
             (`insideout keygen --out update` writes one; several keys comma-separated)"
        );
    }
    if entries.len() > MAX_TRUSTED_KEYS {
        panic!("{KEYS_ENV}: {} keys, at most {MAX_TRUSTED_KEYS}", entries.len());
    }
    let mut source = String::from(
        "/// The trusted public keys of `INSIDEOUT_UPDATE_KEYS`.\npub const TRUSTED_KEYS: &[[u8; 32]] = &[\n",
    );
    for entry in entries {
        let key = read_key(entry).unwrap_or_else(|message| panic!("{message}"));
        source.push_str("    [");
        for byte in key {
            write!(source, "{byte:#04x}, ").expect("writing to a String");
        }
        source.push_str("],\n");
    }
    source.push_str("];\n");
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR")).join("trusted_keys.rs");
    fs::write(out, source).expect("write trusted_keys.rs");
}
