//! The URDF in config/urdf shows the stand's joints: its joint names are exactly those the plant
//! publishes on /fly/wing_angle, the tree is rooted at `body`, and the stroke axes follow
//! docs/model.md (positive stroke moves either wing toward +z: left about +x, right about -x).

mod harness;

use std::process::Command;

#[test]
fn urdf_joints_match_wing_angle_names_and_frames() {
    let urdf = harness::repo_root().join("config/urdf/fly.urdf");
    let script = harness::repo_root().join("tests/python/check_urdf.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(&urdf)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["problems"], serde_json::json!([]), "{v}");
    assert_eq!(v["roots"], serde_json::json!(["body"]));
    let joints = v["joints"].as_object().unwrap();
    let mut names: Vec<&str> = joints.keys().map(String::as_str).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "left_rotation",
            "left_stroke",
            "right_rotation",
            "right_stroke"
        ]
    );
    for (n, j) in joints {
        assert_eq!(j["type"], "revolute", "{n}");
        assert_eq!(j["has_limit"], true, "{n}: revolute joints need limits");
    }
    assert_eq!(
        joints["left_stroke"]["axis"],
        serde_json::json!([1.0, 0.0, 0.0])
    );
    assert_eq!(
        joints["right_stroke"]["axis"],
        serde_json::json!([-1.0, 0.0, 0.0])
    );
    assert_eq!(joints["left_stroke"]["parent"], "body");
    assert_eq!(
        joints["left_rotation"]["parent"],
        joints["left_stroke"]["child"]
    );
    assert_eq!(
        joints["right_rotation"]["parent"],
        joints["right_stroke"]["child"]
    );
}
