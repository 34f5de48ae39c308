//! ROS 2 name resolution: namespaces, relative / absolute / `~` names, and remap rules
//! (<https://design.ros2.org/articles/topic_and_service_names.html>).

use thiserror::Error;

use crate::args::Remap;

/// An invalid node, namespace or topic name.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum NameError {
    /// Empty name.
    #[error("{what} is empty")]
    Empty { what: &'static str },
    /// A namespace that does not start with `/`.
    #[error("namespace `{ns}` must be absolute (start with `/`)")]
    RelativeNamespace { ns: String },
    /// A token with a character outside `[A-Za-z0-9_]`, a leading digit, `__`, or an empty token.
    #[error(
        "{what} `{name}`: token `{token}` is invalid (tokens are [A-Za-z_][A-Za-z0-9_]*, no `__`, no empty `//`)"
    )]
    BadToken {
        what: &'static str,
        name: String,
        token: String,
    },
    /// A node name containing `/` or other forbidden characters.
    #[error("node name `{name}` is invalid (must be [A-Za-z_][A-Za-z0-9_]*)")]
    BadNodeName { name: String },
    /// `~` not followed by `/` or end.
    #[error("name `{name}`: `~` must be alone or followed by `/`")]
    BadTilde { name: String },
}

fn check_token(what: &'static str, name: &str, token: &str) -> Result<(), NameError> {
    let ok = !token.is_empty()
        && token.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
        && token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !token.contains("__");
    if ok {
        Ok(())
    } else {
        Err(NameError::BadToken {
            what,
            name: name.to_string(),
            token: token.to_string(),
        })
    }
}

/// Check an absolute namespace (`/` or `/a/b`); returns it without a trailing slash.
pub fn validate_namespace(ns: &str) -> Result<String, NameError> {
    if ns.is_empty() {
        return Err(NameError::Empty { what: "namespace" });
    }
    let Some(rest) = ns.strip_prefix('/') else {
        return Err(NameError::RelativeNamespace { ns: ns.to_string() });
    };
    let rest = rest.strip_suffix('/').unwrap_or(rest);
    if rest.is_empty() {
        return Ok("/".to_string());
    }
    for tok in rest.split('/') {
        check_token("namespace", ns, tok)?;
    }
    Ok(format!("/{rest}"))
}

/// Check a node base name.
pub fn validate_node_name(name: &str) -> Result<(), NameError> {
    if name.is_empty() {
        return Err(NameError::Empty { what: "node name" });
    }
    check_token("node name", name, name).map_err(|_| NameError::BadNodeName {
        name: name.to_string(),
    })
}

/// `/ns/node` (or `/node` in the root namespace).
pub fn fully_qualified(ns: &str, node: &str) -> String {
    if ns == "/" {
        format!("/{node}")
    } else {
        format!("{ns}/{node}")
    }
}

/// Expand `name` to an absolute name in namespace `ns` for node `node` (no remapping).
pub fn expand(name: &str, ns: &str, node: &str) -> Result<String, NameError> {
    if name.is_empty() {
        return Err(NameError::Empty { what: "topic name" });
    }
    let full = if let Some(rest) = name.strip_prefix('~') {
        let base = fully_qualified(ns, node);
        match rest {
            "" => base,
            r if r.starts_with('/') => format!("{base}{r}"),
            _ => {
                return Err(NameError::BadTilde {
                    name: name.to_string(),
                })
            }
        }
    } else if name.starts_with('/') {
        name.to_string()
    } else if ns == "/" {
        format!("/{name}")
    } else {
        format!("{ns}/{name}")
    };
    let body = &full[1..];
    if body.is_empty() || full.ends_with('/') {
        return Err(NameError::BadToken {
            what: "topic name",
            name: name.to_string(),
            token: String::new(),
        });
    }
    for tok in body.split('/') {
        check_token("topic name", name, tok)?;
    }
    Ok(full)
}

/// The node's identity after `__ns` / `__node` remaps, and its topic remap rules.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeNames {
    /// Base name after `__node`.
    pub node: String,
    /// Namespace after `__ns` (absolute, no trailing slash except root).
    pub namespace: String,
    /// Topic remaps that apply to this node, in order (`from` and `to` still unexpanded).
    pub remaps: Vec<Remap>,
}

impl NodeNames {
    /// Apply the rules in `remaps` that target this node (its original `node` name or all
    /// nodes) to the default `node` / `namespace`.
    pub fn new(node: &str, namespace: &str, remaps: &[Remap]) -> Result<NodeNames, NameError> {
        validate_node_name(node)?;
        let mut out = NodeNames {
            node: node.to_string(),
            namespace: validate_namespace(namespace)?,
            remaps: Vec::new(),
        };
        for r in remaps
            .iter()
            .filter(|r| r.node.as_deref().is_none_or(|n| n == node))
        {
            match r.from.as_str() {
                "__ns" => out.namespace = validate_namespace(&r.to)?,
                "__node" | "__name" => {
                    validate_node_name(&r.to)?;
                    out.node = r.to.clone();
                }
                _ => out.remaps.push(r.clone()),
            }
        }
        Ok(out)
    }

    /// Fully qualified node name.
    pub fn fully_qualified(&self) -> String {
        fully_qualified(&self.namespace, &self.node)
    }

    /// Resolve a topic name: expand it, then apply the first remap whose expanded `from`
    /// equals it (rcl semantics).
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        let full = expand(name, &self.namespace, &self.node)?;
        for r in &self.remaps {
            if expand(&r.from, &self.namespace, &self.node)? == full {
                return expand(&r.to, &self.namespace, &self.node);
            }
        }
        Ok(full)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn remap(from: &str, to: &str) -> Remap {
        Remap {
            node: None,
            from: from.into(),
            to: to.into(),
        }
    }

    #[test]
    fn expansion_relative_absolute_private() {
        assert_eq!(
            expand("wing_angle", "/fly", "p").unwrap(),
            "/fly/wing_angle"
        );
        assert_eq!(
            expand("drive/state", "/fly", "p").unwrap(),
            "/fly/drive/state"
        );
        assert_eq!(expand("/clock", "/fly", "p").unwrap(), "/clock");
        assert_eq!(expand("~", "/fly", "p").unwrap(), "/fly/p");
        assert_eq!(expand("~/x", "/fly", "p").unwrap(), "/fly/p/x");
        assert_eq!(expand("x", "/", "p").unwrap(), "/x");
        assert_eq!(expand("~/x", "/", "p").unwrap(), "/p/x");
    }

    #[test]
    fn bad_names_are_rejected() {
        assert!(matches!(
            expand("~x", "/fly", "p"),
            Err(NameError::BadTilde { .. })
        ));
        assert!(expand("a//b", "/fly", "p").is_err());
        assert!(expand("a/", "/fly", "p").is_err());
        assert!(expand("1a", "/fly", "p").is_err());
        assert!(expand("a-b", "/fly", "p").is_err());
        assert!(validate_namespace("fly").is_err());
        assert_eq!(validate_namespace("/fly/").unwrap(), "/fly");
        assert!(validate_node_name("a/b").is_err());
    }

    #[test]
    fn ns_and_node_remaps_move_relative_topics_only() {
        let names = NodeNames::new(
            "fly_plant",
            "/fly",
            &[remap("__ns", "/fly2"), remap("__node", "plant_b")],
        )
        .unwrap();
        assert_eq!(names.fully_qualified(), "/fly2/plant_b");
        assert_eq!(names.resolve("wing_angle").unwrap(), "/fly2/wing_angle");
        assert_eq!(names.resolve("/clock").unwrap(), "/clock");
        assert_eq!(names.resolve("~/status").unwrap(), "/fly2/plant_b/status");
    }

    #[test]
    fn topic_remaps_match_after_expansion_first_wins() {
        let names = NodeNames::new(
            "n",
            "/fly",
            &[
                remap("wing_angle", "angles"),
                remap("/fly/wing_angle", "/never"),
                remap("/clock", "/sim/clock"),
            ],
        )
        .unwrap();
        assert_eq!(names.resolve("wing_angle").unwrap(), "/fly/angles");
        assert_eq!(names.resolve("/fly/wing_angle").unwrap(), "/fly/angles");
        assert_eq!(names.resolve("/clock").unwrap(), "/sim/clock");
        assert_eq!(names.resolve("stroke").unwrap(), "/fly/stroke");
    }

    #[test]
    fn node_specific_remaps_apply_to_that_node_only() {
        let rules = [Remap {
            node: Some("other".into()),
            from: "__ns".into(),
            to: "/x".into(),
        }];
        assert_eq!(
            NodeNames::new("n", "/fly", &rules).unwrap().namespace,
            "/fly"
        );
        assert_eq!(
            NodeNames::new("other", "/fly", &rules).unwrap().namespace,
            "/x"
        );
    }
}
