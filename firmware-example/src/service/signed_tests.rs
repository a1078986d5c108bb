//! A firmware that trusts signing keys (`crate::signing`, feature `signed-updates`): what it boots and what it
//! commits, with the old model serving after every refusal.

use super::tests::{blob, flash_with, reply, Flash, Fw};
use super::*;
use crate::client::{check_reply, requests, Step};
use estimator::signature::{key_id, public_key, sign, TRAILER_LEN};
use estimator::SensorySet;

const OWNER_SECRET: [u8; 32] = [0x11; 32];
const NEXT_OWNER_SECRET: [u8; 32] = [0x22; 32];
const STRANGER_SECRET: [u8; 32] = [0x33; 32];

fn keys(secrets: &[[u8; 32]]) -> &'static [[u8; 32]] {
    Box::leak(
        secrets
            .iter()
            .map(public_key)
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    )
}

fn owner_policy() -> UpdatePolicy {
    UpdatePolicy::signed(keys(&[OWNER_SECRET]), false)
}

fn signed(blob: &[u8], version: u32, secret: &[u8; 32]) -> Vec<u8> {
    let mut out = vec![0u8; blob.len() + TRAILER_LEN];
    let len = sign(blob, version, secret, &mut out).unwrap();
    out.truncate(len);
    out
}

fn boot_with(flash: Flash, policy: UpdatePolicy) -> Fw {
    let models = [
        Box::leak(Box::new(Model::empty())),
        Box::leak(Box::new(Model::empty())),
    ];
    let controllers = [Box::leak(Box::new(None)), Box::leak(Box::new(None))];
    let (service, live) = Service::boot_with_policy(
        flash,
        models,
        controllers,
        FirmwareBuild::for_board(crate::Board::Host),
        policy,
    );
    Fw { service, live }
}

fn angle(fw: &mut Fw) -> Option<u32> {
    let request = Request::Estimate {
        seq: 5,
        sensors: heapless::Vec::from_slice(&[0.4, 0.1, -0.3, 1.0, 2.0, -0.5]).unwrap(),
    };
    match reply(fw, request) {
        Reply::Estimate { joint_angle_rad, .. } => Some(joint_angle_rad.to_bits()),
        _ => None,
    }
}

fn update(fw: &mut Fw, image: &[u8]) -> Result<Step, UpdateError> {
    for request in requests(image, 1000) {
        let answer = reply(fw, request.clone());
        match answer {
            Reply::Error {
                error: FrameError::Update(error),
                ..
            } => return Err(error),
            answer => match check_reply(&request, &answer) {
                Step::Accepted => {}
                step => return Ok(step),
            },
        }
    }
    Ok(Step::Other)
}

fn rollback_version(fw: &Fw) -> Option<u32> {
    match fw.live.model_status() {
        ModelStatus::Ready { rollback_version, .. } => rollback_version,
        ModelStatus::Invalid { error } => panic!("no model: {error}"),
    }
}

#[test]
fn it_boots_its_owners_image_and_refuses_an_unsigned_or_strangers_one() {
    let network = blob(SensorySet::BioInspired, 0.2, None);
    let fw = boot_with(flash_with(&signed(&network, 7, &OWNER_SECRET)), owner_policy());
    assert_eq!(rollback_version(&fw), Some(7));
    assert_eq!(fw.service.build().trusted_keys, 1);
    assert!(!fw.service.build().allows_rollback);

    let unsigned = boot_with(flash_with(&network), owner_policy());
    assert_eq!(
        unsigned.live.model_status(),
        ModelStatus::Invalid {
            error: BlobFault::Unsigned
        }
    );
    let stranger = boot_with(flash_with(&signed(&network, 7, &STRANGER_SECRET)), owner_policy());
    assert_eq!(
        stranger.live.model_status(),
        ModelStatus::Invalid {
            error: BlobFault::UnknownKey {
                key_id: key_id(&public_key(&STRANGER_SECRET))
            }
        }
    );
}

#[test]
fn a_newer_or_equal_version_commits_and_reboots_into_the_new_model() {
    let old = signed(&blob(SensorySet::BioInspired, 0.2, None), 3, &OWNER_SECRET);
    let new_network = blob(SensorySet::BioInspired, -0.1, None);
    let mut fw = boot_with(flash_with(&old), owner_policy());
    let before = angle(&mut fw);
    assert_eq!(
        update(&mut fw, &signed(&new_network, 3, &OWNER_SECRET)),
        Ok(Step::Committed { slot: 1, sequence: 1 })
    );
    assert_eq!(
        update(&mut fw, &signed(&new_network, 4, &OWNER_SECRET)),
        Ok(Step::Committed { slot: 0, sequence: 2 })
    );
    assert_eq!(rollback_version(&fw), Some(4));
    let after = angle(&mut fw);
    assert_ne!(after, before);
    // A power cycle boots the same image.
    let mut rebooted = boot_with(fw.service.flash.clone(), owner_policy());
    assert_eq!(rollback_version(&rebooted), Some(4));
    assert_eq!(angle(&mut rebooted), after);
}

#[test]
fn every_bad_image_is_refused_and_the_old_model_keeps_serving() {
    let old = signed(&blob(SensorySet::BioInspired, 0.2, None), 10, &OWNER_SECRET);
    let network = blob(SensorySet::BioInspired, -0.1, None);
    let good = signed(&network, 11, &OWNER_SECRET);
    let mut fw = boot_with(flash_with(&old), owner_policy());
    let serving = angle(&mut fw);

    let mut changed_version = good.clone();
    changed_version[network.len() + 4] = 12;
    let mut flipped_signature = good.clone();
    *flipped_signature.last_mut().unwrap() ^= 0x80;
    let cases: [(&str, Vec<u8>, BlobFault); 6] = [
        ("unsigned", network.clone(), BlobFault::Unsigned),
        (
            "older version",
            signed(&network, 9, &OWNER_SECRET),
            BlobFault::Rollback {
                running: 10,
                offered: 9,
            },
        ),
        (
            "another key",
            signed(&network, 11, &STRANGER_SECRET),
            BlobFault::UnknownKey {
                key_id: key_id(&public_key(&STRANGER_SECRET)),
            },
        ),
        ("changed version", changed_version, BlobFault::BadSignature),
        ("flipped signature", flipped_signature, BlobFault::BadSignature),
        (
            "truncated signature",
            good[..good.len() - 1].to_vec(),
            BlobFault::Unsigned,
        ),
    ];
    for (what, image, fault) in cases {
        assert_eq!(
            update(&mut fw, &image),
            Err(UpdateError::Invalid(fault)),
            "{what}"
        );
        assert_eq!(angle(&mut fw), serving, "{what}: the old model serves");
        assert_eq!(rollback_version(&fw), Some(10), "{what}");
        // Nothing refused becomes bootable: a power cycle boots the old model.
        let mut rebooted = boot_with(fw.service.flash.clone(), owner_policy());
        assert_eq!(angle(&mut rebooted), serving, "{what}: after a reboot");
    }
    assert_eq!(
        update(&mut fw, &good),
        Ok(Step::Committed { slot: 1, sequence: 1 })
    );
}

#[test]
fn a_rotation_build_trusts_both_keys_and_allow_rollback_takes_an_older_version() {
    let network = blob(SensorySet::BioInspired, -0.1, None);
    let both = UpdatePolicy::signed(keys(&[OWNER_SECRET, NEXT_OWNER_SECRET]), false);
    let old = signed(&blob(SensorySet::BioInspired, 0.2, None), 5, &OWNER_SECRET);
    let mut fw = boot_with(flash_with(&old), both);
    assert_eq!(fw.service.build().trusted_keys, 2);
    assert!(matches!(
        update(&mut fw, &signed(&network, 6, &NEXT_OWNER_SECRET)),
        Ok(Step::Committed { .. })
    ));

    let lenient = UpdatePolicy::signed(keys(&[OWNER_SECRET]), true);
    let mut fw = boot_with(flash_with(&old), lenient);
    assert!(fw.service.build().allows_rollback);
    assert!(matches!(
        update(&mut fw, &signed(&network, 1, &OWNER_SECRET)),
        Ok(Step::Committed { .. })
    ));
    assert_eq!(rollback_version(&fw), Some(1));
    assert_eq!(
        update(&mut fw, &network),
        Err(UpdateError::Invalid(BlobFault::Unsigned)),
        "rollback allowed, signatures still checked"
    );
}

#[test]
fn a_firmware_without_keys_accepts_signed_and_unsigned_images_alike() {
    let network = blob(SensorySet::BioInspired, -0.1, None);
    let mut fw = boot_with(
        flash_with(&signed(
            &blob(SensorySet::BioInspired, 0.2, None),
            9,
            &STRANGER_SECRET,
        )),
        UpdatePolicy::ACCEPT_UNSIGNED,
    );
    assert_eq!(rollback_version(&fw), Some(9));
    assert_eq!(fw.service.build().trusted_keys, 0);
    assert!(matches!(update(&mut fw, &network), Ok(Step::Committed { .. })));
    assert_eq!(rollback_version(&fw), None);
    assert!(matches!(
        update(&mut fw, &signed(&network, 1, &OWNER_SECRET)),
        Ok(Step::Committed { .. })
    ));
}
