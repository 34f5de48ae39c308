//! A node refuses bad security files at start-up, naming the file and the reason
//! (`fly_node::security::check_enclave`, run before rustdds sees them): a missing file, an
//! expired certificate, one signed by another keystore's CA, a tampered permissions document,
//! a key that is not the certificate's; and under Permissive a bad enclave runs unsecured with
//! the reason. No DDS here.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::path::{Path, PathBuf};

use fly_node::security::{
    check_enclave, keystore::Keystore, policy::Policy, resolve, Security, SecurityError,
};

const GOVERNANCE: &str = include_str!("../../../config/security/governance.xml");

fn keystore(dir: &Path, name: &str) -> Keystore {
    let ks = Keystore::at(dir.join(name));
    ks.create(GOVERNANCE, 0).unwrap();
    ks.create_enclave(
        "/fly/fly_drive",
        0,
        Some(&Policy::allow_all("/fly/fly_drive")),
    )
    .unwrap();
    ks
}

/// A copy of the enclave's files (links resolved) in `dir`, to spoil one.
fn copy_enclave(ks: &Keystore, dir: &Path) -> PathBuf {
    let src = ks.enclave_dir("/fly/fly_drive");
    std::fs::create_dir_all(dir).unwrap();
    for f in fly_node::security::ENCLAVE_FILES {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    dir.to_path_buf()
}

fn refused(dir: &Path) -> String {
    match check_enclave(dir) {
        Ok(()) => panic!("{} was accepted", dir.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_good_enclave_passes() {
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), "ks");
    check_enclave(&ks.enclave_dir("/fly/fly_drive")).unwrap();
}

#[test]
fn a_missing_file_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), "ks");
    let d = copy_enclave(&ks, &tmp.path().join("e"));
    std::fs::remove_file(d.join("permissions.p7s")).unwrap();
    let e = refused(&d);
    assert!(
        e.contains("permissions.p7s") && e.contains("missing"),
        "{e}"
    );
}

#[test]
fn a_certificate_of_another_keystores_ca_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), "ks");
    let other = keystore(tmp.path(), "other");
    let d = copy_enclave(&ks, &tmp.path().join("e"));
    for f in ["cert.pem", "key.pem"] {
        std::fs::copy(other.enclave_dir("/fly/fly_drive").join(f), d.join(f)).unwrap();
    }
    let e = refused(&d);
    assert!(
        e.contains("cert.pem") && e.contains("not signed by the identity CA"),
        "{e}"
    );
}

#[test]
fn a_key_that_is_not_the_certificates_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), "ks");
    let other = keystore(tmp.path(), "other");
    let d = copy_enclave(&ks, &tmp.path().join("e"));
    std::fs::copy(
        other.enclave_dir("/fly/fly_drive").join("key.pem"),
        d.join("key.pem"),
    )
    .unwrap();
    let e = refused(&d);
    assert!(
        e.contains("key.pem") && e.contains("does not belong to cert.pem"),
        "{e}"
    );
}

#[test]
fn tampered_permissions_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), "ks");
    let d = copy_enclave(&ks, &tmp.path().join("e"));
    let p = d.join("permissions.p7s");
    let text = std::fs::read_to_string(&p).unwrap();
    // Widen a grant: DENY becomes ALLOW, or the subscribe list grows.
    let tampered = text.replacen("<default>DENY</default>", "<default>ALLOW</default>", 1);
    assert_ne!(tampered, text, "no default rule to tamper with");
    std::fs::write(&p, tampered).unwrap();
    let e = refused(&d);
    assert!(
        e.contains("permissions.p7s") && e.contains("does not verify"),
        "{e}"
    );
}

#[test]
fn an_expired_certificate_is_refused_with_its_date() {
    use openssl::asn1::Asn1Time;
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), "ks");
    let d = copy_enclave(&ks, &tmp.path().join("e"));
    // The same subject and key, signed by the keystore's CA, valid only in 2020.
    let ca_cert = openssl::x509::X509::from_pem(
        &std::fs::read(ks.root.join("public/identity_ca.cert.pem")).unwrap(),
    )
    .unwrap();
    let ca_key = openssl::pkey::PKey::private_key_from_pem(
        &std::fs::read(ks.root.join("private/identity_ca.key.pem")).unwrap(),
    )
    .unwrap();
    let cert = openssl::x509::X509::from_pem(&std::fs::read(d.join("cert.pem")).unwrap()).unwrap();
    let mut b = openssl::x509::X509::builder().unwrap();
    b.set_version(2).unwrap();
    b.set_subject_name(cert.subject_name()).unwrap();
    b.set_issuer_name(ca_cert.subject_name()).unwrap();
    b.set_pubkey(&cert.public_key().unwrap()).unwrap();
    b.set_serial_number(cert.serial_number()).unwrap();
    b.set_not_before(&Asn1Time::from_str("20200101000000Z").unwrap())
        .unwrap();
    b.set_not_after(&Asn1Time::from_str("20201231000000Z").unwrap())
        .unwrap();
    b.sign(&ca_key, openssl::hash::MessageDigest::sha256())
        .unwrap();
    std::fs::write(d.join("cert.pem"), b.build().to_pem().unwrap()).unwrap();
    let e = refused(&d);
    assert!(
        e.contains("cert.pem") && e.contains("expired") && e.contains("2020"),
        "{e}"
    );
}

fn env<'a>(vars: &'a [(&'a str, String)]) -> impl Fn(&str) -> Option<String> + 'a {
    move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.clone())
}

#[test]
fn enforce_refuses_and_permissive_runs_unsecured_saying_why() {
    let tmp = tempfile::tempdir().unwrap();
    let ks = keystore(tmp.path(), "ks");
    let root = ks.root.display().to_string();
    let vars = |strategy: &str| {
        vec![
            ("ROS_SECURITY_ENABLE", "true".to_string()),
            ("ROS_SECURITY_STRATEGY", strategy.to_string()),
            ("ROS_SECURITY_KEYSTORE", root.clone()),
        ]
    };
    // A good enclave is used.
    let v = vars("Enforce");
    match resolve(env(&v), Some("/fly/fly_drive"), "/").unwrap() {
        Security::On(e) => assert_eq!(e.name, "/fly/fly_drive"),
        other => panic!("{other:?}"),
    }
    // No such enclave: Enforce refuses naming it and how to make it.
    let e = resolve(env(&v), Some("/fly/nobody"), "/").unwrap_err();
    assert!(matches!(e, SecurityError::Enforced { .. }), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("/fly/nobody") && e.contains("create-enclave"),
        "{e}"
    );
    // Permissive runs unsecured, with the reason.
    let v = vars("Permissive");
    match resolve(env(&v), Some("/fly/nobody"), "/").unwrap() {
        Security::Unsecured { reason } => {
            assert!(
                reason.contains("/fly/nobody") && reason.contains("WITHOUT security"),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    // Security off: nothing changes, whatever else is set.
    let off = vec![("ROS_SECURITY_KEYSTORE", root.clone())];
    assert_eq!(
        resolve(env(&off), Some("/fly/nobody"), "/").unwrap(),
        Security::Off
    );
    // A bad strategy names the variable and the allowed values.
    let bad = vec![
        ("ROS_SECURITY_ENABLE", "true".to_string()),
        ("ROS_SECURITY_STRATEGY", "Strict".to_string()),
    ];
    let e = resolve(env(&bad), None, "/").unwrap_err().to_string();
    assert!(
        e.contains("ROS_SECURITY_STRATEGY") && e.contains("Enforce or Permissive"),
        "{e}"
    );
}
