//! Signing keys and signed weight images on the host (`estimator::signature` has the layout): Ed25519 key pairs
//! in PEM files (PKCS#8 for the secret key, SubjectPublicKeyInfo for the public one: what OpenSSL writes and reads),
//! signing a blob, and checking a signed image against public keys.

use std::fmt;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use ed25519_dalek::pkcs8::{DecodePrivateKey, DecodePublicKey, EncodePrivateKey, EncodePublicKey};
use ed25519_dalek::{SigningKey, VerifyingKey};
use estimator::signature::{self, SignatureError, Verified, PUBLIC_KEY_LEN, TRAILER_LEN};

/// Why a key or an image could not be read, written, signed or verified.
#[derive(Debug)]
pub enum SigningError {
    /// A file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The key file exists already (keys are never overwritten).
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// The file is not a key of the expected kind.
    NotAKey {
        /// The file (or the text given for a key).
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The bytes to sign are not a weight blob.
    NotABlob {
        /// The file.
        path: PathBuf,
    },
    /// The operating system gave no random bytes for a new key.
    Random(String),
    /// A signed image's signature was refused.
    Refused(SignatureError),
}

impl fmt::Display for SigningError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SigningError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            SigningError::Exists { path } => write!(
                f,
                "{} exists: a key is never overwritten (move it away or choose another --out)",
                path.display()
            ),
            SigningError::NotAKey { path, reason } => write!(f, "{}: {reason}", path.display()),
            SigningError::NotABlob { path } => write!(
                f,
                "{} is not an insideout weight blob (it does not end with its own CRC-32)",
                path.display()
            ),
            SigningError::Random(reason) => write!(f, "no random bytes for a new key: {reason}"),
            SigningError::Refused(error) => write!(f, "{error}"),
        }
    }
}

impl std::error::Error for SigningError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SigningError::Io { source, .. } => Some(source),
            SigningError::Refused(error) => Some(error),
            _ => None,
        }
    }
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> SigningError + '_ {
    move |source| SigningError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The two files of a key pair.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyFiles {
    /// The secret key (PKCS#8 PEM, readable by its owner only).
    pub secret: PathBuf,
    /// The public key (SubjectPublicKeyInfo PEM), for `INSIDEOUT_UPDATE_KEYS`.
    pub public: PathBuf,
    /// The public key's bytes.
    pub public_key: [u8; PUBLIC_KEY_LEN],
}

/// The files of the key pair named `stem`: `stem.pem` and `stem.pub.pem`.
pub fn key_file_names(stem: &Path) -> (PathBuf, PathBuf) {
    let name = stem.as_os_str().to_string_lossy();
    let name = name.strip_suffix(".pem").unwrap_or(&name);
    (
        PathBuf::from(format!("{name}.pem")),
        PathBuf::from(format!("{name}.pub.pem")),
    )
}

/// A new Ed25519 key pair from the operating system's random source, written as `stem.pem` (secret, mode 0600 on
/// Unix) and `stem.pub.pem`. Refuses to overwrite either file; writes nothing if either exists.
pub fn generate_key_pair(stem: &Path) -> Result<KeyFiles, SigningError> {
    let mut seed = [0u8; 32];
    getrandom::fill(&mut seed).map_err(|e| SigningError::Random(e.to_string()))?;
    write_key_pair(stem, &seed)
}

/// Writes the key pair of the 32-byte secret `seed` as [`generate_key_pair`] does (for tests and for importing a
/// key made elsewhere).
pub fn write_key_pair(stem: &Path, seed: &[u8; 32]) -> Result<KeyFiles, SigningError> {
    let (secret_path, public_path) = key_file_names(stem);
    for path in [&secret_path, &public_path] {
        if path.exists() {
            return Err(SigningError::Exists { path: path.clone() });
        }
    }
    let key = SigningKey::from_bytes(seed);
    let secret_pem = key
        .to_pkcs8_pem(Default::default())
        .map_err(|e| SigningError::NotAKey {
            path: secret_path.clone(),
            reason: e.to_string(),
        })?;
    let public_pem = key
        .verifying_key()
        .to_public_key_pem(Default::default())
        .map_err(|e| SigningError::NotAKey {
            path: public_path.clone(),
            reason: e.to_string(),
        })?;
    if let Some(dir) = secret_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    }
    write_new(&secret_path, secret_pem.as_bytes(), true)?;
    if let Err(e) = write_new(&public_path, public_pem.as_bytes(), false) {
        let _ = std::fs::remove_file(&secret_path);
        return Err(e);
    }
    Ok(KeyFiles {
        secret: secret_path,
        public: public_path,
        public_key: key.verifying_key().to_bytes(),
    })
}

/// Creates `path` (failing if it exists) with `bytes`; `private`: readable by the owner only.
fn write_new(path: &Path, bytes: &[u8], private: bool) -> Result<(), SigningError> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(if private { 0o600 } else { 0o644 });
    }
    #[cfg(not(unix))]
    let _ = private;
    let mut file = options.open(path).map_err(|source| match source.kind() {
        std::io::ErrorKind::AlreadyExists => SigningError::Exists {
            path: path.to_path_buf(),
        },
        _ => SigningError::Io {
            path: path.to_path_buf(),
            source,
        },
    })?;
    file.write_all(bytes).map_err(io_error(path))?;
    file.sync_all().map_err(io_error(path))
}

/// The 32-byte secret of the PKCS#8 PEM key file `path`.
pub fn read_secret_key(path: &Path) -> Result<[u8; 32], SigningError> {
    let pem = std::fs::read_to_string(path).map_err(io_error(path))?;
    let key = SigningKey::from_pkcs8_pem(&pem).map_err(|e| SigningError::NotAKey {
        path: path.to_path_buf(),
        reason: format!(
            "not an Ed25519 secret key in PKCS#8 PEM ({e}); `insideout keygen` writes one, as does \
             `openssl genpkey -algorithm ed25519`"
        ),
    })?;
    Ok(key.to_bytes())
}

/// A public key: 64 hex digits, or the path of a SubjectPublicKeyInfo PEM file (`*.pub.pem`).
pub fn read_public_key(key: &str) -> Result<[u8; PUBLIC_KEY_LEN], SigningError> {
    let not_a_key = |reason: String| SigningError::NotAKey {
        path: PathBuf::from(key),
        reason,
    };
    let bytes = if let Some(bytes) = parse_hex_key(key) {
        bytes
    } else {
        let path = Path::new(key);
        let pem = std::fs::read_to_string(path).map_err(io_error(path))?;
        VerifyingKey::from_public_key_pem(&pem)
            .map_err(|e| {
                not_a_key(format!(
                    "not an Ed25519 public key in PEM (SubjectPublicKeyInfo): {e}; `insideout keygen` writes one \
                     (*.pub.pem)"
                ))
            })?
            .to_bytes()
    };
    VerifyingKey::from_bytes(&bytes)
        .map_err(|e| not_a_key(format!("not a valid Ed25519 public key: {e}")))?;
    Ok(bytes)
}

fn parse_hex_key(text: &str) -> Option<[u8; PUBLIC_KEY_LEN]> {
    if text.len() != 2 * PUBLIC_KEY_LEN {
        return None;
    }
    let mut out = [0u8; PUBLIC_KEY_LEN];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(text.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(out)
}

/// `bytes` as lowercase hex.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Signs `image` (a blob, or a signed image whose trailer is replaced) with `secret` at `rollback_version`;
/// `path` names the image in errors.
pub fn sign_image(
    image: &[u8],
    rollback_version: u32,
    secret: &[u8; 32],
    path: &Path,
) -> Result<Vec<u8>, SigningError> {
    let mut out = vec![0u8; image.len() + TRAILER_LEN];
    let len =
        signature::sign(image, rollback_version, secret, &mut out).map_err(|_| SigningError::NotABlob {
            path: path.to_path_buf(),
        })?;
    out.truncate(len);
    Ok(out)
}

/// Checks `image`'s signature against `trusted` public keys.
pub fn verify_image<'a>(
    image: &'a [u8],
    trusted: &[[u8; PUBLIC_KEY_LEN]],
) -> Result<Verified<'a>, SigningError> {
    signature::verify(image, trusted).map_err(SigningError::Refused)
}

/// The default rollback version: the current Unix time in seconds (so that every image signed later has a higher
/// one without a counter to keep; good until 2106).
pub fn default_rollback_version() -> u32 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u32::try_from(d.as_secs()).unwrap_or(u32::MAX))
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename: a reader (or a power
/// cut) sees the old file or the new one, never half of one.
pub fn replace_file(path: &Path, bytes: &[u8]) -> Result<(), SigningError> {
    let partial = path.with_extension("partial");
    let write = || -> std::io::Result<()> {
        let mut file = std::fs::File::create(&partial)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&partial, path)
    };
    write().map_err(|source| {
        let _ = std::fs::remove_file(&partial);
        SigningError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimator's golden blob (estimator/BLOB.md, "Worked example").
    fn blob() -> Vec<u8> {
        include_bytes!("../../estimator/tests/fixtures/golden-v1.blob").to_vec()
    }

    #[test]
    fn a_key_pair_round_trips_through_its_pem_files_and_signs_what_its_public_key_verifies() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("keys/owner");
        let files = generate_key_pair(&stem).unwrap();
        assert_eq!(files.secret, dir.path().join("keys/owner.pem"));
        assert_eq!(files.public, dir.path().join("keys/owner.pub.pem"));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&files.secret).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "the secret key is readable by its owner only");
        }
        let secret = read_secret_key(&files.secret).unwrap();
        let public = read_public_key(files.public.to_str().unwrap()).unwrap();
        assert_eq!(public, files.public_key);
        assert_eq!(read_public_key(&hex(&public)).unwrap(), public);
        let image = sign_image(&blob(), 77, &secret, Path::new("model.postcard")).unwrap();
        let verified = verify_image(&image, &[public]).unwrap();
        assert_eq!(verified.rollback_version, 77);
        // Another pair does not verify it.
        let other = generate_key_pair(&dir.path().join("other")).unwrap();
        assert!(matches!(
            verify_image(&image, &[other.public_key]),
            Err(SigningError::Refused(SignatureError::UnknownKey { .. }))
        ));
    }

    #[test]
    fn keys_are_never_overwritten_and_bad_key_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("owner");
        let first = write_key_pair(&stem, &[5; 32]).unwrap();
        let before = std::fs::read(&first.secret).unwrap();
        assert!(matches!(
            generate_key_pair(&stem),
            Err(SigningError::Exists { path }) if path == first.secret
        ));
        assert_eq!(std::fs::read(&first.secret).unwrap(), before);
        // The public file as a secret key, and the secret one as a public key: each refused, naming the file.
        let as_secret = read_secret_key(&first.public).unwrap_err().to_string();
        assert!(
            as_secret.contains("owner.pub.pem") && as_secret.contains("PKCS#8"),
            "{as_secret}"
        );
        let as_public = read_public_key(first.secret.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            as_public.contains("owner.pem") && as_public.contains("SubjectPublicKeyInfo"),
            "{as_public}"
        );
        assert!(matches!(
            sign_image(b"not a blob", 1, &[5; 32], Path::new("x.postcard")),
            Err(SigningError::NotABlob { .. })
        ));
    }
}
