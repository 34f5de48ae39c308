//! Torque map: validation, inverse lookup with saturation, coupling, JSON file round trip and errors.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap fails the test

use fly_controller::torque_map::{
    Curve, Differential, MapError, MapFile as _, Saturation, TorqueMap,
};

fn map() -> TorqueMap {
    TorqueMap {
        differential: Differential::OneSided,
        frequency_hz: 80.0,
        amplitude_m: 300e-6,
        // A decreasing yaw curve: inversion must handle either direction.
        yaw: Curve::new("yaw", vec![-100e-6, 0.0, 100e-6], vec![2e-6, 0.0, -1e-6]).unwrap(),
        pitch: Curve::new("pitch", vec![-50e-6, 0.0, 50e-6], vec![-1e-6, 0.2e-6, 1e-6]).unwrap(),
        pitch_from_control: Some(
            Curve::coupling(
                "c",
                vec![-100e-6, 0.0, 100e-6],
                vec![0.1e-6, 0.2e-6, 0.5e-6],
            )
            .unwrap(),
        ),
        yaw_from_offset: None,
        source: "test".into(),
    }
}

#[test]
fn inverse_lookup_and_saturation() {
    let m = map();
    let (u, s) = m.yaw.input_for(1e-6);
    assert!((u - -50e-6).abs() < 1e-18 && s == Saturation::None);
    assert_eq!(m.yaw.input_for(3e-6), (-100e-6, Saturation::High));
    assert_eq!(m.yaw.input_for(-2e-6), (100e-6, Saturation::Low));
    let ff = m.feedforward(-0.5e-6, 0.6e-6);
    assert_eq!(
        (ff.delta2_m, ff.delta3_m),
        (50e-6, 0.0),
        "one-sided: delta3 stays 0"
    );
    // Coupling: u = 50 um adds 0.15 uN m of pitch, so the offset aims at 0.45 uN m.
    let (y, p) = m.torques_at(ff.delta2_m, ff.offset_m);
    assert!(
        (y - -0.5e-6).abs() < 1e-15 && (p - 0.6e-6).abs() < 1e-15,
        "{y} {p}"
    );
    assert!((m.pitch.torque_at(ff.offset_m) - 0.45e-6).abs() < 1e-15);
}

#[test]
fn bad_curves_are_refused_with_the_culprit() {
    assert!(matches!(
        Curve::new("yaw", vec![0.0], vec![0.0]),
        Err(MapError::Size { .. })
    ));
    assert!(matches!(
        Curve::new("yaw", vec![0.0, 0.0], vec![0.0, 1.0]),
        Err(MapError::NotIncreasing { index: 1, .. })
    ));
    let e = Curve::new("pitch", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 0.5]).unwrap_err();
    assert!(
        matches!(
            e,
            MapError::NotMonotone {
                curve: "pitch",
                index: 2,
                ..
            }
        ),
        "{e}"
    );
    assert!(matches!(
        Curve::new("yaw", vec![0.0, f64::NAN], vec![0.0, 1.0]),
        Err(MapError::NonFinite { .. })
    ));
    assert!(Curve::coupling("c", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 0.5]).is_ok());
}

#[test]
fn json_file_round_trips_and_bad_files_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.json");
    let m = map();
    m.save(&path).unwrap();
    let back = TorqueMap::load(&path).unwrap();
    assert_eq!(back.source, path.display().to_string());
    assert_eq!(
        TorqueMap {
            source: m.source.clone(),
            ..back
        },
        m
    );

    let text = std::fs::read_to_string(&path).unwrap();
    let wrong = text.replace("flystand.torque_map", "other");
    assert!(matches!(
        TorqueMap::from_json(&wrong, "x"),
        Err(MapError::Format { .. })
    ));
    let extra = text.replacen('{', "{ \"surprise\": 1,", 1);
    let e = TorqueMap::from_json(&extra, "x.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.json") && e.contains("surprise"), "{e}");
    let bad_freq = text.replace("\"frequency_hz\": 80.0", "\"frequency_hz\": -1.0");
    assert!(matches!(
        TorqueMap::from_json(&bad_freq, "x"),
        Err(MapError::OutOfRange {
            parameter: "frequency_hz",
            ..
        })
    ));
    assert!(matches!(
        TorqueMap::load(&dir.path().join("missing.json")),
        Err(MapError::Io { .. })
    ));
    // The documented example parses.
    let doc = r#"{ "format": "flystand.torque_map", "version": 1, "source": "", "differential": "antisymmetric",
        "frequency_hz": 80.0, "amplitude_m": 0.0003,
        "yaw":   { "control_m": [-1e-4, 0.0, 1e-4], "torque_yaw_nm":   [-1.5e-6, 0.0, 1.5e-6] },
        "pitch": { "offset_m":  [-1e-4, 0.0, 1e-4], "torque_pitch_nm": [-1.0e-6, 0.0, 1.0e-6] } }"#;
    let d = TorqueMap::from_json(doc, "doc").unwrap();
    assert_eq!(d.source, "doc");
    assert_eq!(d.differential, Differential::Antisymmetric);
    assert!(d.pitch_from_control.is_none());
}
