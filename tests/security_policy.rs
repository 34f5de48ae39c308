//! The stand's SROS2 policy (`config/security/policy.xml`) and the topic table
//! (`msgs/src/topics.rs`) say the same thing: an enclave may publish a topic exactly when the
//! table names it a publisher, and may subscribe every topic the table names it a subscriber of
//! (the operator, the view, the recorder and the experiment read everything; nobody else reads
//! what the table does not give it). The governance encrypts the command topics (#15).

use std::path::Path;

use fly_msgs::topics::{self, Topic, DEFAULT_NAMESPACE};
use fly_node::security::policy::Policy;

/// The node set's enclaves.
const NODES: [&str; 6] = [
    "fly_drive",
    "fly_plant",
    "fly_torque_sensor",
    "fly_estimator",
    "fly_controller",
    "fly_state_publisher",
];
/// Enclaves that read the whole stand.
const READ_ALL: [&str; 4] = ["operator", "view", "fly_recorder", "experiment"];

fn enclave(short: &str) -> String {
    format!("/fly/{short}")
}

/// The enclaves a table entry (`fly_controller (open loop)`, `every lockstep node`, `users`)
/// stands for.
fn enclaves_of(entry: &str) -> Vec<String> {
    let e = entry.split(" (").next().unwrap_or(entry).trim();
    let list: Vec<&str> = match e {
        "operator" => vec!["operator"],
        "experiment" | "flystand experiment" => vec!["experiment"],
        "recorder" => vec!["fly_recorder"],
        "users" => READ_ALL.to_vec(),
        // The set and the recorder (it holds the stand until it has recorded).
        "every lockstep node" => NODES.iter().copied().chain(["fly_recorder"]).collect(),
        "every node" | "all nodes with use_sim_time" => {
            NODES.iter().chain(READ_ALL.iter()).copied().collect()
        }
        n if NODES.contains(&n) => vec![n],
        other => panic!("topic table entry {entry:?} ({other:?}) names no enclave"),
    };
    list.into_iter().map(enclave).collect()
}

fn policy() -> Policy {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/security/policy.xml");
    Policy::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

/// Every disagreement between the policy's `publish` (or subscribe) rights and `table` (the
/// enclaves that should have them, per topic), one line each.
fn disagreements(publish: bool, table: impl Fn(&Topic) -> Vec<String>) -> Vec<String> {
    let policy = policy();
    let verb = if publish { "publish" } else { "subscribe" };
    let mut wrong = Vec::new();
    for t in topics::all() {
        let dds = t.dds_name(DEFAULT_NAMESPACE);
        let should_have = table(t);
        for e in &policy.enclaves {
            let may = e.may(&dds, publish);
            let should = should_have.contains(&e.path);
            if may != should {
                wrong.push(format!(
                    "{}: policy {} {verb}ing {}, topic table says it does {}",
                    e.path,
                    if may { "allows" } else { "denies" },
                    t.resolve(DEFAULT_NAMESPACE),
                    if should { "" } else { "not" }
                ));
            }
        }
    }
    wrong
}

#[test]
fn every_enclave_publishes_exactly_the_topics_the_table_gives_it() {
    let wrong = disagreements(true, |t| {
        let mut v: Vec<String> = t.publishers.iter().flat_map(|p| enclaves_of(p)).collect();
        // Every participant writes its log and diagnostics.
        if matches!(t.name, "/rosout" | "/diagnostics") {
            v.extend(policy().enclaves.iter().map(|e| e.path.clone()));
        }
        v
    });
    assert!(
        wrong.is_empty(),
        "policy and topic table disagree:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn every_enclave_subscribes_what_the_table_gives_it_and_no_more() {
    let wrong = disagreements(false, |t| {
        t.subscribers
            .iter()
            .flat_map(|s| enclaves_of(s))
            .chain(READ_ALL.iter().map(|s| enclave(s)))
            .collect()
    });
    assert!(
        wrong.is_empty(),
        "policy and topic table disagree:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn only_the_enclaves_the_issue_names_publish_commands_samples_and_measurements() {
    let policy = policy();
    let who = |topic: &str| {
        let mut who: Vec<String> = policy
            .enclaves
            .iter()
            .filter(|e| e.may(topic, true))
            .map(|e| e.path.clone())
            .collect();
        who.sort();
        who
    };
    for topic in ["rt/fly/drive/command", "rt/fly/actuator_setpoint"] {
        let want: &[&str] = if topic.ends_with("drive/command") {
            &["/fly/fly_controller", "/fly/operator"]
        } else {
            &["/fly/experiment", "/fly/operator"]
        };
        assert_eq!(who(topic), want, "{topic}");
    }
    assert_eq!(who("rt/clock"), ["/fly/fly_drive"]);
    assert_eq!(who("rt/fly/drive/samples"), ["/fly/fly_drive"]);
    assert_eq!(who("rt/fly/wing_angle"), ["/fly/fly_plant"]);
    assert_eq!(who("rt/fly/wing_forces"), ["/fly/fly_plant"]);
    assert_eq!(
        who("rt/fly/torque_sensor/tare"),
        ["/fly/experiment", "/fly/operator"]
    );
}

#[test]
fn every_node_and_tool_has_an_enclave_in_the_policy() {
    let policy = policy();
    let mut have: Vec<&str> = policy.enclaves.iter().map(|e| e.path.as_str()).collect();
    have.sort();
    let mut want: Vec<String> = NODES
        .iter()
        .chain(READ_ALL.iter())
        .map(|s| enclave(s))
        .collect();
    want.sort();
    assert_eq!(have, want);
}

#[test]
fn the_governance_encrypts_exactly_the_command_topics() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config/security/governance.xml"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{e}"));
    let domain = doc
        .descendants()
        .find(|n| n.has_tag_name("domain_rule"))
        .unwrap_or_else(|| panic!("no domain_rule"));
    let field = |n: roxmltree::Node, tag: &str| {
        n.children()
            .find(|c| c.has_tag_name(tag))
            .and_then(|c| c.text())
            .map(str::trim)
            .unwrap_or_else(|| panic!("no {tag}"))
            .to_string()
    };
    assert_eq!(field(domain, "allow_unauthenticated_participants"), "false");
    assert_eq!(field(domain, "enable_join_access_control"), "true");
    let rules: Vec<(String, String, String, String, String)> = domain
        .descendants()
        .filter(|n| n.has_tag_name("topic_rule"))
        .map(|r| {
            (
                field(r, "topic_expression"),
                field(r, "data_protection_kind"),
                field(r, "metadata_protection_kind"),
                field(r, "enable_read_access_control"),
                field(r, "enable_write_access_control"),
            )
        })
        .collect();
    // The first matching rule applies (DDS Security 9.4.1.2.7).
    let rule_of = |dds: &str| {
        rules
            .iter()
            .find(|r| fly_node::security::policy::fnmatch(&r.0, dds))
            .unwrap_or_else(|| panic!("no governance rule matches {dds}"))
    };
    for t in topics::all() {
        let dds = t.dds_name(DEFAULT_NAMESPACE);
        let r = rule_of(&dds);
        assert_eq!(
            (r.3.as_str(), r.4.as_str()),
            ("true", "true"),
            "{dds}: access control"
        );
        let encrypted = t.operator_may_command();
        let want = if encrypted { "ENCRYPT" } else { "NONE" };
        assert_eq!(r.1, want, "{dds}: data protection");
        assert_eq!(r.2, want, "{dds}: metadata protection");
    }
}
