//! `insideout keygen`, `sign`, `verify`, `train --sign-key` and `inspect` of a signed model, end to end.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

fn insideout(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_insideout"))
        .args(args)
        .output()
        .expect("the insideout binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        text(&o.stdout),
        text(&o.stderr)
    );
    text(&o.stdout)
}

fn fails(o: &Output, needles: &[&str]) {
    assert_eq!(o.status.code(), Some(1), "stdout:\n{}", text(&o.stdout));
    let err = text(&o.stderr);
    for needle in needles {
        assert!(err.contains(needle), "stderr does not mention {needle:?}:\n{err}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_model_trained_with_a_key_verifies_with_its_public_key_only() {
    let dir = tempfile::tempdir().unwrap();
    let owner = dir.path().join("keys/owner");
    let printed = ok(&insideout(&["keygen", "--out", s(&owner)]));
    let (secret, public) = (
        dir.path().join("keys/owner.pem"),
        dir.path().join("keys/owner.pub.pem"),
    );
    assert!(printed.contains("owner.pub.pem"), "{printed}");
    assert!(fs::read_to_string(&secret).unwrap().contains("BEGIN PRIVATE KEY"));
    assert!(fs::read_to_string(&public).unwrap().contains("BEGIN PUBLIC KEY"));
    // A second keygen never overwrites the pair.
    let before = fs::read(&secret).unwrap();
    fails(
        &insideout(&["keygen", "--out", s(&owner)]),
        &["owner.pem", "exists"],
    );
    assert_eq!(fs::read(&secret).unwrap(), before);

    let out = dir.path().join("out");
    ok(&insideout(&[
        "train",
        "--hidden",
        "4",
        "--babble-seconds",
        "2",
        "--epochs",
        "10",
        "--no-plots",
        "--out",
        s(&out),
        "--quiet",
        "--sign-key",
        s(&secret),
        "--rollback-version",
        "7",
    ]));
    let model = out.join("model.postcard");
    let verified = ok(&insideout(&["verify", "--key", s(&public), s(&model)]));
    assert!(verified.contains("rollback version 7"), "{verified}");
    let inspected = ok(&insideout(&["inspect", s(&model)]));
    assert!(
        inspected.contains("signature:") && inspected.contains("rollback version 7"),
        "{inspected}"
    );

    let other = dir.path().join("other");
    ok(&insideout(&["keygen", "--out", s(&other), "--quiet"]));
    let other_public = dir.path().join("other.pub.pem");
    fails(
        &insideout(&["verify", "--key", s(&other_public), s(&model)]),
        &["model.postcard", "not trusted"],
    );
    // Both keys (a rotation): verified.
    ok(&insideout(&[
        "verify",
        "--key",
        s(&other_public),
        "--key",
        s(&public),
        s(&model),
    ]));

    // Re-signed with the other key at a higher version, into a new file: the original stays as it was.
    let resigned = dir.path().join("resigned.postcard");
    let original = fs::read(&model).unwrap();
    ok(&insideout(&[
        "sign",
        "--key",
        s(&dir.path().join("other.pem")),
        "--rollback-version",
        "8",
        "--out",
        s(&resigned),
        s(&model),
    ]));
    assert_eq!(fs::read(&model).unwrap(), original);
    assert_eq!(fs::read(&resigned).unwrap().len(), original.len());
    let verified = ok(&insideout(&["verify", "--key", s(&other_public), s(&resigned)]));
    assert!(verified.contains("rollback version 8"), "{verified}");
    fails(
        &insideout(&["verify", "--key", s(&public), s(&resigned)]),
        &["resigned.postcard"],
    );
}

#[test]
fn bad_keys_and_files_are_refused_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("k");
    ok(&insideout(&["keygen", "--out", s(&stem), "--quiet"]));
    let not_a_blob = dir.path().join("notes.txt");
    fs::write(&not_a_blob, "hello").unwrap();
    fails(
        &insideout(&["sign", "--key", s(&dir.path().join("k.pem")), s(&not_a_blob)]),
        &["notes.txt", "not an insideout weight blob"],
    );
    assert_eq!(fs::read_to_string(&not_a_blob).unwrap(), "hello");
    // The public key where the secret one belongs.
    fails(
        &insideout(&["sign", "--key", s(&dir.path().join("k.pub.pem")), s(&not_a_blob)]),
        &["k.pub.pem", "PKCS#8"],
    );
    fails(
        &insideout(&["verify", "--key", "00ff", s(&not_a_blob)]),
        &["00ff"],
    );
}
