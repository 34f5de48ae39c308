//! The ROS 2 interface package files agree with msg/: CMakeLists.txt lists every .msg, and
//! CMakeLists.txt and package.xml declare every package the messages use.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use std::collections::BTreeSet;
use std::path::Path;

use fly_msgs::registry;
use fly_msgs::spec::BaseType;

fn read(name: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(name)).unwrap()
}

#[test]
fn cmakelists_generates_exactly_the_msg_files() {
    let cmake = read("CMakeLists.txt");
    let listed: BTreeSet<String> = cmake
        .lines()
        .filter_map(|l| l.trim().strip_prefix("\"msg/"))
        .filter_map(|l| l.strip_suffix(".msg\""))
        .map(String::from)
        .collect();
    let ours: BTreeSet<String> = registry()
        .iter()
        .filter(|t| t.package == "fly_msgs")
        .map(|t| t.name.to_string())
        .collect();
    assert_eq!(listed, ours);
    assert!(cmake.contains("rosidl_generate_interfaces(${PROJECT_NAME}"));
    assert!(cmake.contains("project(fly_msgs)"));
}

#[test]
fn every_used_package_is_a_declared_dependency() {
    let used: BTreeSet<String> = registry()
        .iter()
        .filter(|t| t.package == "fly_msgs")
        .flat_map(|t| t.spec().fields.iter())
        .filter_map(|f| match &f.base {
            BaseType::Nested(n) => n.split('/').next().map(String::from),
            _ => None,
        })
        .filter(|p| p != "fly_msgs")
        .collect();
    assert!(!used.is_empty());
    let cmake = read("CMakeLists.txt");
    let deps_line = cmake
        .lines()
        .find(|l| l.trim().starts_with("DEPENDENCIES"))
        .expect("DEPENDENCIES line");
    let xml = read("package.xml");
    assert!(xml.contains("<package format=\"3\">") && xml.contains("<name>fly_msgs</name>"));
    assert!(xml.contains("<member_of_group>rosidl_interface_packages</member_of_group>"));
    for p in &used {
        assert!(
            deps_line.split_whitespace().any(|w| w == p),
            "{p} not in DEPENDENCIES"
        );
        assert!(
            cmake.contains(&format!("find_package({p} REQUIRED)")),
            "{p} not found"
        );
        assert!(
            xml.contains(&format!("<depend>{p}</depend>")),
            "{p} not in package.xml"
        );
    }
}
