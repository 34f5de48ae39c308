//! SROS2 security (DDS Security: PKI-DH authentication, signed governance and permissions,
//! AES-GCM-GMAC), read as rcl reads it (docs/security.md):
//! - `ROS_SECURITY_ENABLE=true` turns it on (anything else: off, nothing changes);
//! - `ROS_SECURITY_STRATEGY=Enforce`: a node without valid security files refuses to start;
//!   otherwise (Permissive) it warns and runs unsecured;
//! - `ROS_SECURITY_KEYSTORE=DIR`: the keystore (`enclaves/`, `public/`, `private/`);
//! - the enclave: `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `--ros-args --enclave NAME`, else the
//!   program's default (`/` for a node, as rcl; the CLI's tools name theirs);
//! - the enclave's folder `DIR/enclaves/NAME` holds [`ENCLAVE_FILES`].
//!
//! Before rustdds sees them, [`check_enclave`] verifies the files with OpenSSL (certificate
//! chain and validity, S/MIME signatures of governance and permissions, permissions subject and
//! validity), so a bad keystore is refused at start-up naming the file and the reason.

pub mod keystore;
pub mod policy;

use std::path::{Path, PathBuf};

use thiserror::Error;

/// The files of an enclave, as rmw_dds_common names them (`crl.pem` is optional and unused).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// The enclave of the operator's tools (`flystand topic`, `flystand param`, ...) unless
/// `ROS_SECURITY_ENCLAVE_OVERRIDE` names another.
pub const OPERATOR_ENCLAVE: &str = "/fly/operator";

/// The enclave of a read-only `flystand view`.
pub const VIEW_ENCLAVE: &str = "/fly/view";
/// The enclave of `flystand bag record` (`flystand launch` gives the recorder `/NS/fly_recorder`).
pub const RECORDER_ENCLAVE: &str = "/fly/fly_recorder";
/// The enclave of `flystand experiment`'s own node.
pub const EXPERIMENT_ENCLAVE: &str = "/fly/experiment";

/// The environment variables rcl reads for security.
pub const ENV_ENABLE: &str = "ROS_SECURITY_ENABLE";
/// `Enforce` or `Permissive`.
pub const ENV_STRATEGY: &str = "ROS_SECURITY_STRATEGY";
/// The keystore folder.
pub const ENV_KEYSTORE: &str = "ROS_SECURITY_KEYSTORE";
/// Overrides every enclave name.
pub const ENV_ENCLAVE_OVERRIDE: &str = "ROS_SECURITY_ENCLAVE_OVERRIDE";

/// What happens when security is on but the enclave's files are missing or invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Warn and run unsecured (rcl's default).
    Permissive,
}

/// A secured participant's enclave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Enclave {
    /// Enclave name, `/fly/fly_drive`.
    pub name: String,
    /// Its folder, `KEYSTORE/enclaves/fly/fly_drive`.
    pub dir: PathBuf,
}

/// The security a participant runs with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// `ROS_SECURITY_ENABLE` is not `true`.
    Off,
    /// Secured with this enclave.
    On(Enclave),
    /// Security asked for, Permissive, but the enclave is unusable: runs unsecured (the reason is
    /// logged as a warning and shown in `/diagnostics`).
    Unsecured {
        /// Why not secured.
        reason: String,
    },
}

/// A security set-up that cannot be used.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum SecurityError {
    /// A variable with a value outside what rcl accepts.
    #[error("{var}={value:?}: {reason}")]
    Env {
        var: &'static str,
        value: String,
        reason: String,
    },
    /// An enclave name that is not a valid absolute ROS name.
    #[error("enclave {name:?}: {reason} (an enclave is an absolute ROS name, `/fly/fly_drive`)")]
    BadEnclaveName { name: String, reason: String },
    /// Security is enforced and the keystore or enclave cannot be used.
    #[error(
        "security enforced (ROS_SECURITY_STRATEGY=Enforce) and enclave {enclave} unusable: {reason}"
    )]
    Enforced { enclave: String, reason: String },
    /// A keystore file that is missing, unreadable or invalid.
    #[error("{}: {reason}", path.display())]
    File { path: PathBuf, reason: String },
    /// A keystore operation that cannot be done.
    #[error("{0}")]
    Keystore(String),
}

/// Checks `name` as rcl validates an enclave (an absolute namespace: `/`, or `/` followed by
/// tokens of `[A-Za-z0-9_]` not starting with a digit, separated by single `/`).
pub fn validate_enclave_name(name: &str) -> Result<(), SecurityError> {
    let bad = |reason: &str| SecurityError::BadEnclaveName {
        name: name.to_string(),
        reason: reason.to_string(),
    };
    if !name.starts_with('/') {
        return Err(bad("must start with `/`"));
    }
    if name == "/" {
        return Ok(());
    }
    if name.ends_with('/') {
        return Err(bad("must not end with `/`"));
    }
    for token in name[1..].split('/') {
        if token.is_empty() {
            return Err(bad("must not contain `//`"));
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(bad("may contain only letters, digits, `_` and `/`"));
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(bad("a token must not start with a digit"));
        }
    }
    Ok(())
}

/// Whether security is asked for (`ROS_SECURITY_ENABLE=true` in `get`), as rcl decides it.
pub fn requested(get: impl Fn(&str) -> Option<String>) -> bool {
    get(ENV_ENABLE).as_deref().map(str::trim) == Some("true")
}

/// The folder of `enclave` in `keystore` (`/` is `enclaves/` itself, as rcl).
pub fn enclave_dir(keystore: &Path, enclave: &str) -> PathBuf {
    let mut d = keystore.join("enclaves");
    for t in enclave.split('/').filter(|t| !t.is_empty()) {
        d.push(t);
    }
    d
}

/// The security of a participant from the environment (`get`), the `--enclave` argument and the
/// program's default enclave, as rcl decides it; the enclave's files are checked
/// ([`check_enclave`]). An error only where rcl would fail too (bad values; Enforce with an
/// unusable enclave).
pub fn resolve(
    get: impl Fn(&str) -> Option<String>,
    enclave_arg: Option<&str>,
    default_enclave: &str,
) -> Result<Security, SecurityError> {
    if !requested(&get) {
        return Ok(Security::Off);
    }
    let nonempty = |v: &str| get(v).filter(|s| !s.trim().is_empty());
    let strategy = match nonempty(ENV_STRATEGY).as_deref() {
        Some("Enforce") => Strategy::Enforce,
        None | Some("Permissive") => Strategy::Permissive,
        Some(other) => {
            return Err(SecurityError::Env {
                var: ENV_STRATEGY,
                value: other.to_string(),
                reason: "must be Enforce or Permissive".into(),
            })
        }
    };
    let name = nonempty(ENV_ENCLAVE_OVERRIDE)
        .or_else(|| enclave_arg.map(str::to_string))
        .unwrap_or_else(|| default_enclave.to_string());
    validate_enclave_name(&name)?;
    let found = match nonempty(ENV_KEYSTORE) {
        None => Err(format!("{ENV_KEYSTORE} is not set")),
        Some(ks) => {
            let dir = enclave_dir(Path::new(&ks), &name);
            if dir.is_dir() {
                check_enclave(&dir).map(|()| dir).map_err(|e| e.to_string())
            } else {
                Err(format!(
                    "no folder {} in keystore {ks} (create it with `flystand security \
                     create-enclave {ks} {name}`)",
                    dir.display()
                ))
            }
        }
    };
    match (found, strategy) {
        (Ok(dir), _) => Ok(Security::On(Enclave { name, dir })),
        (Err(reason), Strategy::Enforce) => Err(SecurityError::Enforced {
            enclave: name,
            reason,
        }),
        (Err(reason), Strategy::Permissive) => Ok(Security::Unsecured {
            reason: format!("enclave {name}: {reason}; running WITHOUT security (Permissive)"),
        }),
    }
}

fn file_err(path: &Path, reason: impl std::fmt::Display) -> SecurityError {
    SecurityError::File {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

fn read(path: &Path) -> Result<Vec<u8>, SecurityError> {
    std::fs::read(path).map_err(|e| file_err(path, format!("cannot read: {e}")))
}

/// Loads a PEM certificate.
pub fn load_cert(path: &Path) -> Result<openssl::x509::X509, SecurityError> {
    openssl::x509::X509::from_pem(&read(path)?)
        .map_err(|e| file_err(path, format!("not a PEM certificate: {e}")))
}

fn now_asn1() -> Result<openssl::asn1::Asn1Time, SecurityError> {
    openssl::asn1::Asn1Time::days_from_now(0)
        .map_err(|e| SecurityError::Keystore(format!("clock: {e}")))
}

/// Whether `cert` is valid now; the reason if not.
fn check_validity(path: &Path, cert: &openssl::x509::X509Ref) -> Result<(), SecurityError> {
    let now = now_asn1()?;
    if cert.not_after() < now {
        return Err(file_err(
            path,
            format!("certificate expired on {}", cert.not_after()),
        ));
    }
    if cert.not_before() > now {
        return Err(file_err(
            path,
            format!("certificate not valid before {}", cert.not_before()),
        ));
    }
    Ok(())
}

/// Verifies an S/MIME signed document against the permissions CA; returns the signed content.
pub fn verify_signed(path: &Path, ca: &openssl::x509::X509) -> Result<Vec<u8>, SecurityError> {
    use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
    use openssl::stack::Stack;
    use openssl::x509::store::X509StoreBuilder;
    let bytes = read(path)?;
    let (p7, content) = Pkcs7::from_smime(&bytes)
        .map_err(|e| file_err(path, format!("not an S/MIME signed document: {e}")))?;
    let mut store = X509StoreBuilder::new().map_err(|e| file_err(path, e))?;
    store.add_cert(ca.clone()).map_err(|e| file_err(path, e))?;
    let store = store.build();
    let certs = Stack::new().map_err(|e| file_err(path, e))?;
    let mut out = Vec::new();
    p7.verify(
        &certs,
        &store,
        content.as_deref(),
        Some(&mut out),
        Pkcs7Flags::TEXT,
    )
    .map_err(|e| {
        file_err(
            path,
            format!("signature does not verify against the permissions CA (tampered, or signed by another CA): {e}"),
        )
    })?;
    Ok(out)
}

/// Checks an enclave's files as DDS Security will: all present; the identity certificate signed
/// by the identity CA and valid now; the key matching it; governance and permissions signed by
/// the permissions CA; the permissions naming the certificate's subject, valid now.
pub fn check_enclave(dir: &Path) -> Result<(), SecurityError> {
    for f in ENCLAVE_FILES {
        let p = dir.join(f);
        if !p.is_file() {
            return Err(file_err(&p, "missing (an enclave needs all of identity_ca.cert.pem, cert.pem, key.pem, permissions_ca.cert.pem, governance.p7s, permissions.p7s)"));
        }
    }
    let id_ca_path = dir.join("identity_ca.cert.pem");
    let id_ca = load_cert(&id_ca_path)?;
    check_validity(&id_ca_path, &id_ca)?;
    let cert_path = dir.join("cert.pem");
    let cert = load_cert(&cert_path)?;
    check_validity(&cert_path, &cert)?;
    let ca_key = id_ca.public_key().map_err(|e| file_err(&id_ca_path, e))?;
    if !cert.verify(&ca_key).unwrap_or(false) {
        return Err(file_err(
            &cert_path,
            "not signed by the identity CA identity_ca.cert.pem (wrong CA?)",
        ));
    }
    let key_path = dir.join("key.pem");
    let key = openssl::pkey::PKey::private_key_from_pem(&read(&key_path)?)
        .map_err(|e| file_err(&key_path, format!("not a PEM private key: {e}")))?;
    let cert_key = cert.public_key().map_err(|e| file_err(&cert_path, e))?;
    if !key.public_eq(&cert_key) {
        return Err(file_err(&key_path, "does not belong to cert.pem"));
    }
    let perm_ca_path = dir.join("permissions_ca.cert.pem");
    let perm_ca = load_cert(&perm_ca_path)?;
    check_validity(&perm_ca_path, &perm_ca)?;
    verify_signed(&dir.join("governance.p7s"), &perm_ca)?;
    let perm_path = dir.join("permissions.p7s");
    let permissions = verify_signed(&perm_path, &perm_ca)?;
    let subject = keystore::subject_string(&cert);
    policy::check_permissions_grant(&perm_path, &permissions, &subject)
}
