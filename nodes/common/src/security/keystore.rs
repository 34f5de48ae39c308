//! A keystore as `ros2 security` (sros2 0.13) lays it out and signs it, on OpenSSL:
//!
//! ```text
//! KEYSTORE/public/ca.cert.pem            identity_ca.cert.pem, permissions_ca.cert.pem -> ca.cert.pem
//! KEYSTORE/private/ca.key.pem            identity_ca.key.pem, permissions_ca.key.pem -> ca.key.pem
//! KEYSTORE/enclaves/governance.xml|.p7s  the domain's governance, signed by the permissions CA
//! KEYSTORE/enclaves/NAME/                cert.pem key.pem permissions.xml permissions.p7s, and
//!                                        links to the two CA certificates and the governance
//! ```
//!
//! Keys are EC prime256v1 (DDS Security 9.3.1), PKCS#8 PEM, unencrypted; certificates X.509 v3,
//! SHA-256, valid from a day before creation for ten years (as sros2); the CA with
//! `basicConstraints` critical CA:TRUE, pathlen 1; documents signed S/MIME, detached, text mode.

use std::path::{Path, PathBuf};

use openssl::asn1::{Asn1Integer, Asn1Time};
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::BasicConstraints;
use openssl::x509::{X509Name, X509NameBuilder, X509};

use super::{enclave_dir, load_cert, validate_enclave_name, SecurityError};

/// sros2's CA common name.
pub const CA_COMMON_NAME: &str = "sros2CA";

/// How long a certificate is valid, in days (sros2: 3650).
pub const VALID_DAYS: u32 = 3650;

fn ks_err(what: &str, e: impl std::fmt::Display) -> SecurityError {
    SecurityError::Keystore(format!("{what}: {e}"))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SecurityError> {
    std::fs::write(path, bytes).map_err(|e| ks_err(&format!("writing {}", path.display()), e))
}

fn mkdir(path: &Path) -> Result<(), SecurityError> {
    std::fs::create_dir_all(path).map_err(|e| ks_err(&format!("creating {}", path.display()), e))
}

/// A symlink `dst -> src` (src relative to dst's folder), replaced if it points elsewhere.
fn symlink(src: &Path, dst: &Path) -> Result<(), SecurityError> {
    if let Ok(target) = std::fs::read_link(dst) {
        if target == src {
            return Ok(());
        }
    }
    if dst.symlink_metadata().is_ok() {
        std::fs::remove_file(dst)
            .map_err(|e| ks_err(&format!("replacing {}", dst.display()), e))?;
    }
    std::os::unix::fs::symlink(src, dst)
        .map_err(|e| ks_err(&format!("linking {}", dst.display()), e))
}

/// `src` relative to the folder `from` (both inside one keystore).
fn relative(src: &Path, from: &Path) -> PathBuf {
    let (s, f): (Vec<_>, Vec<_>) = (src.components().collect(), from.components().collect());
    let common = s.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &s[common..] {
        out.push(c);
    }
    out
}

fn name(common_name: &str) -> Result<X509Name, SecurityError> {
    let mut b = X509NameBuilder::new().map_err(|e| ks_err("name", e))?;
    b.append_entry_by_nid(Nid::COMMONNAME, common_name)
        .map_err(|e| ks_err("name", e))?;
    Ok(b.build())
}

/// A new prime256v1 key and a certificate for `common_name`, self-signed (`issuer` None) or
/// signed by the CA.
fn key_and_cert(
    common_name: &str,
    issuer: Option<(&X509, &PKey<Private>)>,
) -> Result<(PKey<Private>, X509), SecurityError> {
    let e = |x: &'static str| move |err: openssl::error::ErrorStack| ks_err(x, err);
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1).map_err(e("curve"))?;
    let key = PKey::from_ec_key(EcKey::generate(&group).map_err(e("key"))?).map_err(e("key"))?;
    let mut b = X509::builder().map_err(e("certificate"))?;
    b.set_version(2).map_err(e("certificate"))?;
    let mut serial = BigNum::new().map_err(e("serial"))?;
    serial
        .rand(159, MsbOption::MAYBE_ZERO, false)
        .map_err(e("serial"))?;
    let serial: Asn1Integer = serial.to_asn1_integer().map_err(e("serial"))?;
    b.set_serial_number(&serial).map_err(e("certificate"))?;
    let subject = name(common_name)?;
    b.set_subject_name(&subject).map_err(e("certificate"))?;
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_err(|err| ks_err("clock", err))?
        .as_secs() as i64;
    let before = Asn1Time::from_unix(now - 86_400).map_err(e("validity"))?;
    let after = Asn1Time::from_unix(now + i64::from(VALID_DAYS) * 86_400).map_err(e("validity"))?;
    b.set_not_before(&before).map_err(e("validity"))?;
    b.set_not_after(&after).map_err(e("validity"))?;
    b.set_pubkey(&key).map_err(e("certificate"))?;
    match issuer {
        None => {
            b.set_issuer_name(&subject).map_err(e("certificate"))?;
            let bc = BasicConstraints::new()
                .critical()
                .ca()
                .pathlen(1)
                .build()
                .map_err(e("extension"))?;
            b.append_extension(bc).map_err(e("extension"))?;
            b.sign(&key, MessageDigest::sha256())
                .map_err(e("signing"))?;
        }
        Some((ca_cert, ca_key)) => {
            b.set_issuer_name(ca_cert.subject_name())
                .map_err(e("certificate"))?;
            let bc = BasicConstraints::new().build().map_err(e("extension"))?;
            b.append_extension(bc).map_err(e("extension"))?;
            b.sign(ca_key, MessageDigest::sha256())
                .map_err(e("signing"))?;
        }
    }
    Ok((key, b.build()))
}

fn write_key(key: &PKey<Private>, path: &Path) -> Result<(), SecurityError> {
    let pem = key
        .private_key_to_pem_pkcs8()
        .map_err(|e| ks_err("key", e))?;
    write(path, &pem)?;
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(|e| ks_err(&format!("chmod {}", path.display()), e))
}

fn load_key(path: &Path) -> Result<PKey<Private>, SecurityError> {
    let bytes =
        std::fs::read(path).map_err(|e| ks_err(&format!("reading {}", path.display()), e))?;
    PKey::private_key_from_pem(&bytes).map_err(|e| ks_err(&format!("{}", path.display()), e))
}

/// Signs `content` as sros2 does: S/MIME, detached, text mode, SHA-256 (the signer's certificate
/// included).
pub fn sign_smime(
    cert: &X509,
    key: &PKey<Private>,
    content: &[u8],
) -> Result<Vec<u8>, SecurityError> {
    let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
    let certs = Stack::new().map_err(|e| ks_err("signing", e))?;
    let p7 = Pkcs7::sign(cert, key, &certs, content, flags).map_err(|e| ks_err("signing", e))?;
    p7.to_smime(content, flags)
        .map_err(|e| ks_err("signing", e))
}

/// A certificate's subject as DDS Security writes it in a grant (`CN=/fly/fly_drive`).
pub fn subject_string(cert: &X509) -> String {
    cert.subject_name()
        .entries()
        .map(|e| {
            let key = e.object().nid().short_name().unwrap_or("?");
            let v = e.data().to_string().unwrap_or_default();
            format!("{key}={v}")
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The keystore's layout.
#[derive(Debug, Clone)]
pub struct Keystore {
    /// The keystore folder.
    pub root: PathBuf,
}

impl Keystore {
    /// A keystore at `root` (not checked).
    pub fn at(root: impl Into<PathBuf>) -> Keystore {
        Keystore { root: root.into() }
    }
    fn public(&self, f: &str) -> PathBuf {
        self.root.join("public").join(f)
    }
    fn private(&self, f: &str) -> PathBuf {
        self.root.join("private").join(f)
    }
    fn enclaves(&self) -> PathBuf {
        self.root.join("enclaves")
    }

    /// Whether `root` is a keystore (sros2's `is_valid_keystore`).
    pub fn is_valid(&self) -> bool {
        self.public("permissions_ca.cert.pem").is_file()
            && self.public("identity_ca.cert.pem").is_file()
            && self.private("permissions_ca.key.pem").is_file()
            && self.private("identity_ca.key.pem").is_file()
            && self.enclaves().join("governance.p7s").is_file()
    }

    fn require_valid(&self) -> Result<(), SecurityError> {
        if self.is_valid() {
            Ok(())
        } else {
            Err(SecurityError::Keystore(format!(
                "{} is not a keystore (no public/*_ca.cert.pem, private/*_ca.key.pem and \
                 enclaves/governance.p7s; create one with `flystand security create-keystore`)",
                self.root.display()
            )))
        }
    }

    /// `ros2 security create-keystore`: one CA for identities and permissions, and the
    /// governance (`governance_xml`, its `<domains>` set to `domain_id`) signed. Refuses an
    /// existing keystore.
    pub fn create(&self, governance_xml: &str, domain_id: u16) -> Result<(), SecurityError> {
        if self.is_valid() {
            return Err(SecurityError::Keystore(format!(
                "{} is already a keystore",
                self.root.display()
            )));
        }
        for d in [
            self.root.clone(),
            self.root.join("public"),
            self.root.join("private"),
            self.enclaves(),
        ] {
            mkdir(&d)?;
        }
        let (key, cert) = key_and_cert(CA_COMMON_NAME, None)?;
        write_key(&key, &self.private("ca.key.pem"))?;
        write(
            &self.public("ca.cert.pem"),
            &cert.to_pem().map_err(|e| ks_err("certificate", e))?,
        )?;
        for f in ["identity_ca.cert.pem", "permissions_ca.cert.pem"] {
            symlink(Path::new("ca.cert.pem"), &self.public(f))?;
        }
        for f in ["identity_ca.key.pem", "permissions_ca.key.pem"] {
            symlink(Path::new("ca.key.pem"), &self.private(f))?;
        }
        let gov = super::policy::with_domain(governance_xml, domain_id)?;
        write(&self.enclaves().join("governance.xml"), gov.as_bytes())?;
        let signed = sign_smime(&cert, &key, gov.as_bytes())?;
        write(&self.enclaves().join("governance.p7s"), &signed)
    }

    /// The folder of an enclave.
    pub fn enclave_dir(&self, enclave: &str) -> PathBuf {
        enclave_dir(&self.root, enclave)
    }

    /// `ros2 security create-enclave`: key and certificate `CN=NAME` signed by the identity CA,
    /// links to the CA certificates and the governance, and permissions from `permissions_xml`
    /// (the sros2 default, everything allowed, when None) signed by the permissions CA. Keeps
    /// an existing key and certificate.
    pub fn create_enclave(
        &self,
        enclave: &str,
        domain_id: u16,
        permissions_policy: Option<&super::policy::Policy>,
    ) -> Result<PathBuf, SecurityError> {
        self.require_valid()?;
        validate_enclave_name(enclave)?;
        let dir = self.enclave_dir(enclave);
        mkdir(&dir)?;
        for f in ["identity_ca.cert.pem", "permissions_ca.cert.pem"] {
            symlink(&relative(&self.public(f), &dir), &dir.join(f))?;
        }
        symlink(
            &relative(&self.enclaves().join("governance.p7s"), &dir),
            &dir.join("governance.p7s"),
        )?;
        let (cert_path, key_path) = (dir.join("cert.pem"), dir.join("key.pem"));
        if !cert_path.is_file() || !key_path.is_file() {
            let ca_cert = load_cert(&self.public("identity_ca.cert.pem"))?;
            let ca_key = load_key(&self.private("identity_ca.key.pem"))?;
            let (key, cert) = key_and_cert(enclave, Some((&ca_cert, &ca_key)))?;
            write_key(&key, &key_path)?;
            write(
                &cert_path,
                &cert.to_pem().map_err(|e| ks_err("certificate", e))?,
            )?;
        }
        let default;
        let policy = match permissions_policy {
            Some(p) => p,
            None => {
                default = super::policy::Policy::allow_all(enclave);
                &default
            }
        };
        self.create_permission(enclave, domain_id, policy)?;
        Ok(dir)
    }

    /// `ros2 security create-permission`: the enclave's `permissions.xml` from its part of
    /// `policy`, valid as long as its certificate, signed by the permissions CA.
    pub fn create_permission(
        &self,
        enclave: &str,
        domain_id: u16,
        policy: &super::policy::Policy,
    ) -> Result<(), SecurityError> {
        self.require_valid()?;
        let dir = self.enclave_dir(enclave);
        let cert = load_cert(&dir.join("cert.pem"))?;
        let xml = policy.permissions_xml(enclave, domain_id, &cert)?;
        write(&dir.join("permissions.xml"), xml.as_bytes())?;
        let ca_cert = load_cert(&self.public("permissions_ca.cert.pem"))?;
        let ca_key = load_key(&self.private("permissions_ca.key.pem"))?;
        write(
            &dir.join("permissions.p7s"),
            &sign_smime(&ca_cert, &ca_key, xml.as_bytes())?,
        )
    }

    /// `ros2 security list-enclaves`: every folder with a `key.pem`, sorted.
    pub fn enclaves_list(&self) -> Result<Vec<String>, SecurityError> {
        self.require_valid()?;
        let mut out = Vec::new();
        let mut stack = vec![self.enclaves()];
        while let Some(d) = stack.pop() {
            let rd = std::fs::read_dir(&d).map_err(|e| ks_err(&format!("{}", d.display()), e))?;
            for entry in rd.flatten() {
                let p = entry.path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.file_name().is_some_and(|n| n == "key.pem") {
                    let rel = d.strip_prefix(self.enclaves()).unwrap_or(&d);
                    out.push(format!("/{}", rel.display()));
                }
            }
        }
        out.sort();
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_climb_to_the_common_folder() {
        assert_eq!(
            relative(
                Path::new("/k/public/ca.cert.pem"),
                Path::new("/k/enclaves/fly/fly_drive")
            ),
            PathBuf::from("../../../public/ca.cert.pem")
        );
        assert_eq!(
            relative(
                Path::new("/k/enclaves/governance.p7s"),
                Path::new("/k/enclaves/a")
            ),
            PathBuf::from("../governance.p7s")
        );
    }
}
