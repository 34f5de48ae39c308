//! `flystand security`: SROS2 keystores as `ros2 security` makes them (docs/security.md). Logic:
//! `fly_node::security`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use fly_node::security::keystore::Keystore;
use fly_node::security::policy::Policy;

/// The stand's governance (every participant authenticated, the commands encrypted).
pub const STAND_GOVERNANCE: &str = include_str!("../../config/security/governance.xml");
/// The stand's policy: which enclave may publish and subscribe what.
pub const STAND_POLICY: &str = include_str!("../../config/security/policy.xml");
/// Where the stand's policy lives in the repository (for messages).
pub const STAND_POLICY_PATH: &str = "config/security/policy.xml";

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// A new keystore: one CA (identities and permissions) and the signed governance.
    CreateKeystore {
        /// Keystore folder (created).
        keystore: PathBuf,
        /// Governance document to sign (default: the stand's, config/security/governance.xml).
        #[arg(long)]
        governance: Option<PathBuf>,
        #[command(flatten)]
        domain: Domain,
    },
    /// A new enclave: key, certificate CN=NAME, and permissions (everything allowed, as
    /// `ros2 security create-enclave`, until `create-permission` narrows them).
    CreateEnclave {
        keystore: PathBuf,
        /// Enclave name, `/fly/fly_drive`.
        name: String,
        #[command(flatten)]
        domain: Domain,
    },
    /// An enclave's permissions from a policy file (the stand's: config/security/policy.xml).
    CreatePermission {
        keystore: PathBuf,
        name: String,
        /// SROS2 policy file (version 0.2.0).
        policy: PathBuf,
        #[command(flatten)]
        domain: Domain,
    },
    /// The keystore's enclaves.
    ListEnclaves { keystore: PathBuf },
    /// Keystore (if none yet) and every enclave of a policy with its permissions, in one go
    /// (`ros2 security generate_artifacts -k KEYSTORE -p POLICY`): what a secured stand needs.
    GenerateArtifacts {
        keystore: PathBuf,
        /// SROS2 policy file (default: the stand's).
        #[arg(long)]
        policy: Option<PathBuf>,
        #[command(flatten)]
        domain: Domain,
    },
}

/// The domain the documents name (sros2 reads `ROS_DOMAIN_ID`).
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct Domain {
    /// DDS domain id written into governance and permissions (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=232))]
    pub domain: Option<u16>,
}

impl Domain {
    fn id(self) -> anyhow::Result<u16> {
        if let Some(d) = self.domain {
            return Ok(d);
        }
        Ok(fly_node::Discovery::from_env(|k| std::env::var(k).ok())?.domain_id)
    }
}

fn load_policy(path: Option<&Path>) -> anyhow::Result<Policy> {
    Ok(match path {
        Some(p) => Policy::load(p)?,
        None => Policy::parse(STAND_POLICY, STAND_POLICY_PATH)?,
    })
}

/// Keystore at `keystore` (created if needed, the stand's governance) with every enclave of
/// `policy` (default: the stand's) and its permissions; returns the enclave names.
pub fn generate_artifacts(
    keystore: &Path,
    policy: Option<&Path>,
    domain_id: u16,
) -> anyhow::Result<Vec<String>> {
    let ks = Keystore::at(keystore);
    if !ks.is_valid() {
        ks.create(STAND_GOVERNANCE, domain_id)?;
    }
    let policy = load_policy(policy)?;
    let mut names = Vec::new();
    for e in &policy.enclaves {
        ks.create_enclave(&e.path, domain_id, Some(&policy))
            .with_context(|| format!("enclave {}", e.path))?;
        names.push(e.path.clone());
    }
    Ok(names)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::CreateKeystore {
            keystore,
            governance,
            domain,
        } => {
            let gov = match &governance {
                Some(p) => std::fs::read_to_string(p)
                    .with_context(|| format!("reading governance {}", p.display()))?,
                None => STAND_GOVERNANCE.to_string(),
            };
            Keystore::at(&keystore).create(&gov, domain.id()?)?;
            println!("keystore {} created", keystore.display());
        }
        Command::CreateEnclave {
            keystore,
            name,
            domain,
        } => {
            let dir = Keystore::at(&keystore).create_enclave(&name, domain.id()?, None)?;
            println!("enclave {name} created in {}", dir.display());
        }
        Command::CreatePermission {
            keystore,
            name,
            policy,
            domain,
        } => {
            let p = load_policy(Some(&policy))?;
            Keystore::at(&keystore).create_permission(&name, domain.id()?, &p)?;
            println!("permissions of {name} signed from {}", policy.display());
        }
        Command::ListEnclaves { keystore } => {
            for e in Keystore::at(&keystore).enclaves_list()? {
                println!("{e}");
            }
        }
        Command::GenerateArtifacts {
            keystore,
            policy,
            domain,
        } => {
            for e in generate_artifacts(&keystore, policy.as_deref(), domain.id()?)? {
                println!("enclave {e}");
            }
        }
    }
    Ok(())
}
