//! SROS2 policies (`policy.xml`, version 0.2.0) and the DDS permissions they become, as sros2's
//! `policy/templates/dds/permissions.xsl` writes them: one grant per enclave, `CN=ENCLAVE`, the
//! certificate's validity, a deny rule then an allow rule, ROS names mangled to DDS topics (`rt`
//! topics, `rq`/`rr` service requests and replies, actions' five topics each), the
//! `ros_discovery_info` topic allowed, default DENY.

use std::path::Path;

use super::SecurityError;

/// Allowed or denied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qualifier {
    /// `ALLOW`.
    Allow,
    /// `DENY`.
    Deny,
}

/// What a rule lets an enclave do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `<topics publish=...>`.
    Publish,
    /// `<topics subscribe=...>`.
    Subscribe,
    /// `<services request=...>` (a client).
    Request,
    /// `<services reply=...>` (a server).
    Reply,
    /// `<actions call=...>`.
    Call,
    /// `<actions execute=...>`.
    Execute,
}

/// One `<topics>`, `<services>` or `<actions>` entry of a profile, for one attribute.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rule {
    /// What it allows or denies.
    pub kind: Kind,
    /// Allow or deny.
    pub qualifier: Qualifier,
    /// The names, fully qualified (`/fly/drive/command`, `/fly/*`).
    pub names: Vec<String>,
}

/// One enclave of a policy: its rules from every profile.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnclavePolicy {
    /// `/fly/fly_drive`.
    pub path: String,
    /// Every profile's rules, in document order.
    pub rules: Vec<Rule>,
}

/// A parsed SROS2 policy.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Policy {
    /// Its enclaves.
    pub enclaves: Vec<EnclavePolicy>,
}

fn bad(path: &str, reason: impl std::fmt::Display) -> SecurityError {
    SecurityError::File {
        path: path.into(),
        reason: reason.to_string(),
    }
}

/// Resolves a policy name in a profile as the XSL does: absolute stays, `~x` is `NS/NODE/x`,
/// relative is `NS/x`.
fn qualify(name: &str, ns: &str, node: &str) -> String {
    let ns = if ns.ends_with('/') {
        ns.to_string()
    } else {
        format!("{ns}/")
    };
    if name.starts_with('/') {
        name.to_string()
    } else if let Some(rest) = name.strip_prefix('~') {
        format!("{ns}{node}{rest}")
    } else {
        format!("{ns}{name}")
    }
}

fn qualifier(text: &str, origin: &str) -> Result<Qualifier, SecurityError> {
    match text {
        "ALLOW" => Ok(Qualifier::Allow),
        "DENY" => Ok(Qualifier::Deny),
        other => Err(bad(
            origin,
            format!("qualifier {other:?}: must be ALLOW or DENY"),
        )),
    }
}

impl Policy {
    /// Reads a policy file.
    pub fn load(path: &Path) -> Result<Policy, SecurityError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad(&path.display().to_string(), format!("cannot read: {e}")))?;
        Policy::parse(&text, &path.display().to_string())
    }

    /// Parses a policy document (`origin` names it in errors).
    pub fn parse(text: &str, origin: &str) -> Result<Policy, SecurityError> {
        let doc = roxmltree::Document::parse(text).map_err(|e| bad(origin, e))?;
        let root = doc.root_element();
        if root.tag_name().name() != "policy" {
            return Err(bad(origin, "the root element must be <policy>"));
        }
        if root.descendants().any(|n| n.tag_name().name() == "include") {
            return Err(bad(
                origin,
                "XInclude is not supported: inline the profiles",
            ));
        }
        let mut enclaves = Vec::new();
        for enclave in root
            .children()
            .filter(|n| n.has_tag_name("enclaves"))
            .flat_map(|n| n.children().filter(|c| c.has_tag_name("enclave")))
        {
            let path = enclave
                .attribute("path")
                .ok_or_else(|| bad(origin, "an <enclave> has no path"))?;
            super::validate_enclave_name(path)?;
            let mut rules = Vec::new();
            for profile in enclave.descendants().filter(|n| n.has_tag_name("profile")) {
                let ns = profile.attribute("ns").unwrap_or("/");
                let node = profile.attribute("node").unwrap_or("");
                for group in profile.children().filter(|n| n.is_element()) {
                    let (item, kinds): (&str, &[(&str, Kind)]) = match group.tag_name().name() {
                        "topics" => (
                            "topic",
                            &[("publish", Kind::Publish), ("subscribe", Kind::Subscribe)],
                        ),
                        "services" => (
                            "service",
                            &[("request", Kind::Request), ("reply", Kind::Reply)],
                        ),
                        "actions" => (
                            "action",
                            &[("call", Kind::Call), ("execute", Kind::Execute)],
                        ),
                        other => {
                            return Err(bad(
                                origin,
                                format!(
                                    "<{other}> in a profile: expected topics, services or actions"
                                ),
                            ))
                        }
                    };
                    let names: Vec<String> = group
                        .children()
                        .filter(|n| n.has_tag_name(item))
                        .filter_map(|n| n.text())
                        .map(|t| qualify(t.trim(), ns, node))
                        .collect();
                    for (attr, kind) in kinds {
                        if let Some(q) = group.attribute(*attr) {
                            rules.push(Rule {
                                kind: *kind,
                                qualifier: qualifier(q, origin)?,
                                names: names.clone(),
                            });
                        }
                    }
                }
            }
            enclaves.push(EnclavePolicy {
                path: path.to_string(),
                rules,
            });
        }
        Ok(Policy { enclaves })
    }

    /// sros2's default policy for one enclave (what `create-enclave` signs): everything allowed.
    pub fn allow_all(enclave: &str) -> Policy {
        let all = vec!["/*".to_string()];
        let rule = |kind| Rule {
            kind,
            qualifier: Qualifier::Allow,
            names: all.clone(),
        };
        Policy {
            enclaves: vec![EnclavePolicy {
                path: enclave.to_string(),
                rules: [
                    Kind::Publish,
                    Kind::Subscribe,
                    Kind::Reply,
                    Kind::Request,
                    Kind::Call,
                    Kind::Execute,
                ]
                .into_iter()
                .map(rule)
                .collect(),
            }],
        }
    }

    /// The enclave's part.
    pub fn enclave(&self, path: &str) -> Option<&EnclavePolicy> {
        self.enclaves.iter().find(|e| e.path == path)
    }

    /// The enclave's DDS permissions document, valid as long as `cert`.
    pub fn permissions_xml(
        &self,
        enclave: &str,
        domain_id: u16,
        cert: &openssl::x509::X509,
    ) -> Result<String, SecurityError> {
        let e = self.enclave(enclave).ok_or_else(|| {
            SecurityError::Keystore(format!(
                "unable to find enclave {enclave:?} in the policy (it has: {})",
                self.enclaves
                    .iter()
                    .map(|e| e.path.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?;
        let (before, after) = (
            iso(cert.not_before(), "not_before")?,
            iso(cert.not_after(), "not_after")?,
        );
        let domains =
            format!("        <domains>\n          <id>{domain_id}</id>\n        </domains>\n");
        let mut x = String::new();
        x.push_str(
            "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" \
             xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd\">\n  <permissions>\n",
        );
        x.push_str(&format!(
            "    <grant name=\"{}\">\n      <subject_name>CN={}</subject_name>\n      <validity>\n        <not_before>{before}</not_before>\n        <not_after>{after}</not_after>\n      </validity>\n",
            escape(enclave),
            escape(enclave)
        ));
        for (q, tag) in [
            (Qualifier::Deny, "deny_rule"),
            (Qualifier::Allow, "allow_rule"),
        ] {
            let (publish, subscribe) = e.dds_topics(q);
            if publish.is_empty() && subscribe.is_empty() {
                continue;
            }
            x.push_str(&format!("      <{tag}>\n{domains}"));
            for (list, what) in [(publish, "publish"), (subscribe, "subscribe")] {
                if list.is_empty() {
                    continue;
                }
                x.push_str(&format!("        <{what}>\n          <topics>\n"));
                for t in list {
                    x.push_str(&format!("            <topic>{}</topic>\n", escape(&t)));
                }
                x.push_str(&format!("          </topics>\n        </{what}>\n"));
            }
            x.push_str(&format!("      </{tag}>\n"));
        }
        // rmw_fastrtps, rmw_cyclonedds and ros2-client all use the graph topic.
        x.push_str(&format!(
            "      <allow_rule>\n{domains}        <publish>\n          <topics>\n            <topic>ros_discovery_info</topic>\n          </topics>\n        </publish>\n        <subscribe>\n          <topics>\n            <topic>ros_discovery_info</topic>\n          </topics>\n        </subscribe>\n      </allow_rule>\n"
        ));
        x.push_str("      <default>DENY</default>\n    </grant>\n  </permissions>\n</dds>\n");
        Ok(x)
    }
}

impl EnclavePolicy {
    /// The DDS topic expressions this enclave may (`Allow`) or may not (`Deny`) publish and
    /// subscribe, sorted and without repeats, as the XSL's sort and prune modes leave them.
    pub fn dds_topics(&self, q: Qualifier) -> (Vec<String>, Vec<String>) {
        let (mut publish, mut subscribe) = (Vec::new(), Vec::new());
        for r in self.rules.iter().filter(|r| r.qualifier == q) {
            for n in &r.names {
                let (p, s): (Vec<String>, Vec<String>) = match r.kind {
                    Kind::Publish => (vec![format!("rt{n}")], vec![]),
                    Kind::Subscribe => (vec![], vec![format!("rt{n}")]),
                    Kind::Request => (vec![format!("rq{n}Request")], vec![format!("rr{n}Reply")]),
                    Kind::Reply => (vec![format!("rr{n}Reply")], vec![format!("rq{n}Request")]),
                    Kind::Call => (
                        ACTION_SERVICES
                            .iter()
                            .map(|s| format!("rq{n}/_action/{s}Request"))
                            .collect(),
                        ACTION_SERVICES
                            .iter()
                            .map(|s| format!("rr{n}/_action/{s}Reply"))
                            .chain(ACTION_TOPICS.iter().map(|t| format!("rt{n}/_action/{t}")))
                            .collect(),
                    ),
                    Kind::Execute => (
                        ACTION_SERVICES
                            .iter()
                            .map(|s| format!("rr{n}/_action/{s}Reply"))
                            .chain(ACTION_TOPICS.iter().map(|t| format!("rt{n}/_action/{t}")))
                            .collect(),
                        ACTION_SERVICES
                            .iter()
                            .map(|s| format!("rq{n}/_action/{s}Request"))
                            .collect(),
                    ),
                };
                publish.extend(p);
                subscribe.extend(s);
            }
        }
        for l in [&mut publish, &mut subscribe] {
            l.sort();
            l.dedup();
        }
        (publish, subscribe)
    }

    /// Whether this enclave may publish (`publish` true) or subscribe the DDS topic `dds_topic`
    /// (`rt/fly/wing_angle`): allowed by a pattern and not denied (DDS Security 9.4.1.3: deny
    /// rules first, then allow, default deny).
    pub fn may(&self, dds_topic: &str, publish: bool) -> bool {
        let pick = |q| {
            let (p, s) = self.dds_topics(q);
            if publish {
                p
            } else {
                s
            }
        };
        let matches = |patterns: Vec<String>| patterns.iter().any(|p| fnmatch(p, dds_topic));
        !matches(pick(Qualifier::Deny)) && matches(pick(Qualifier::Allow))
    }
}

const ACTION_SERVICES: [&str; 3] = ["cancel_goal", "get_result", "send_goal"];
const ACTION_TOPICS: [&str; 2] = ["feedback", "status"];

/// POSIX fnmatch without flags, as DDS Security matches topic expressions: `*`, `?`, `[...]`.
pub fn fnmatch(pattern: &str, text: &str) -> bool {
    glob::Pattern::new(pattern)
        .map(|p| {
            p.matches_with(
                text,
                glob::MatchOptions {
                    case_sensitive: true,
                    require_literal_separator: false,
                    require_literal_leading_dot: false,
                },
            )
        })
        .unwrap_or(false)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An ASN.1 time as sros2 writes it in a grant (`datetime.isoformat()`: `2026-12-24T03:35:07`).
fn iso(t: &openssl::asn1::Asn1TimeRef, what: &str) -> Result<String, SecurityError> {
    let epoch = openssl::asn1::Asn1Time::from_unix(0)
        .map_err(|e| SecurityError::Keystore(format!("{what}: {e}")))?;
    let d = epoch
        .diff(t)
        .map_err(|e| SecurityError::Keystore(format!("{what}: {e}")))?;
    let secs = i64::from(d.days) * 86_400 + i64::from(d.secs);
    let dt = chrono::DateTime::from_timestamp(secs, 0)
        .ok_or_else(|| SecurityError::Keystore(format!("{what}: out of range")))?;
    Ok(dt.format("%Y-%m-%dT%H:%M:%S").to_string())
}

/// Sets every `<domains><id>` of a governance document to `domain_id` (as sros2 does with
/// `ROS_DOMAIN_ID`); an `<id_range>` is kept.
pub fn with_domain(governance_xml: &str, domain_id: u16) -> Result<String, SecurityError> {
    roxmltree::Document::parse(governance_xml).map_err(|e| bad("governance", e))?;
    let mut out = String::new();
    let mut rest = governance_xml;
    while let Some(start) = rest.find("<domains>") {
        let end = rest[start..]
            .find("</domains>")
            .map(|e| start + e)
            .ok_or_else(|| bad("governance", "<domains> without </domains>"))?;
        out.push_str(&rest[..start]);
        let mut block = &rest[start..end];
        while let Some(i) = block.find("<id>") {
            let j = block[i..]
                .find("</id>")
                .map(|j| i + j)
                .ok_or_else(|| bad("governance", "<id> without </id>"))?;
            out.push_str(&block[..i + 4]);
            out.push_str(&domain_id.to_string());
            block = &block[j..];
        }
        out.push_str(block);
        rest = &rest[end..];
    }
    out.push_str(rest);
    Ok(out)
}

/// Checks that a permissions document has a grant for `subject` valid now.
pub fn check_permissions_grant(
    path: &Path,
    xml: &[u8],
    subject: &str,
) -> Result<(), SecurityError> {
    let origin = path.display().to_string();
    let text = String::from_utf8_lossy(xml);
    let doc = roxmltree::Document::parse(&text).map_err(|e| bad(&origin, e))?;
    let norm = |s: &str| s.replace(' ', "");
    let grant = doc
        .descendants()
        .filter(|n| n.has_tag_name("grant"))
        .find(|g| {
            g.children()
                .find(|c| c.has_tag_name("subject_name"))
                .and_then(|c| c.text())
                .is_some_and(|t| norm(t.trim()) == norm(subject))
        })
        .ok_or_else(|| {
            bad(
                &origin,
                format!("no grant for the certificate's subject {subject}"),
            )
        })?;
    let field = |name: &str| {
        grant
            .descendants()
            .find(|n| n.has_tag_name(name))
            .and_then(|n| n.text())
            .map(|t| t.trim().to_string())
    };
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let parse = |t: &str| {
        chrono::NaiveDateTime::parse_from_str(t.trim_end_matches('Z'), "%Y-%m-%dT%H:%M:%S")
            .map(|d| d.and_utc().timestamp())
            .map_err(|e| bad(&origin, format!("validity {t:?}: {e}")))
    };
    if let Some(b) = field("not_before") {
        if parse(&b)? > now {
            return Err(bad(
                &origin,
                format!("grant for {subject} not valid before {b}"),
            ));
        }
    }
    if let Some(a) = field("not_after") {
        if parse(&a)? < now {
            return Err(bad(&origin, format!("grant for {subject} expired on {a}")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const POLICY: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<policy version="0.2.0">
  <enclaves>
    <enclave path="/fly/fly_drive">
      <profiles>
        <profile ns="/fly" node="fly_drive">
          <topics publish="ALLOW"><topic>drive/samples</topic><topic>/clock</topic></topics>
          <topics subscribe="ALLOW"><topic>drive/command</topic></topics>
          <topics publish="DENY"><topic>drive/command</topic></topics>
          <services reply="ALLOW"><service>~/get_parameters</service></services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>"#;

    #[test]
    fn names_are_qualified_and_mangled_as_the_sros2_template_does() {
        let p = Policy::parse(POLICY, "t").unwrap();
        let e = p.enclave("/fly/fly_drive").unwrap();
        let (publish, subscribe) = e.dds_topics(Qualifier::Allow);
        assert_eq!(
            publish,
            [
                "rr/fly/fly_drive/get_parametersReply",
                "rt/clock",
                "rt/fly/drive/samples"
            ]
        );
        assert_eq!(
            subscribe,
            [
                "rq/fly/fly_drive/get_parametersRequest",
                "rt/fly/drive/command"
            ]
        );
        assert!(e.may("rt/fly/drive/samples", true));
        assert!(!e.may("rt/fly/drive/command", true), "denied first");
        assert!(!e.may("rt/fly/wing_angle", false), "default deny");
    }

    #[test]
    fn bad_qualifiers_and_unknown_groups_are_refused_naming_them() {
        let e = Policy::parse(&POLICY.replace("\"DENY\"", "\"MAYBE\""), "p.xml").unwrap_err();
        assert!(e.to_string().contains("MAYBE"), "{e}");
        let e = Policy::parse(
            &POLICY
                .replace("<services", "<srv")
                .replace("</services", "</srv"),
            "p.xml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("<srv>"), "{e}");
    }

    #[test]
    fn fnmatch_is_posix_style() {
        assert!(fnmatch("rt/fly/*", "rt/fly/drive/command"));
        assert!(fnmatch(
            "rq/fly/*Request",
            "rq/fly/fly_drive/get_parametersRequest"
        ));
        assert!(!fnmatch("rt/fly/drive/*", "rt/fly/wing_angle"));
    }

    #[test]
    fn the_domain_is_set_in_every_domains_block_only() {
        let g = "<dds><a><domains><id>0</id></domains><id>7</id><domains>\n<id>3</id></domains></a></dds>";
        assert_eq!(
            with_domain(g, 42).unwrap(),
            "<dds><a><domains><id>42</id></domains><id>7</id><domains>\n<id>42</id></domains></a></dds>"
        );
    }
}
