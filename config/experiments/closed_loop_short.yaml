# Short closed-loop plan for the test suite (tests/stand_determinism.rs): two yaw steps with the
# model's feedforward, no characterization first.
name: closed_loop_short
description: test-suite plan (closed loop only, model feedforward, two steps)
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 4, stroke_tol_rad: 0.02, torque_tol_nm: 0.2e-6, max_strokes: 120}
measure_strokes: 10
sections:
  - name: steps_model
    closed_loop:
      feedforward: model
      hold_strokes: 30
      steps:
        - {yaw_nm: 0.0, pitch_nm: 0.0}
        - {yaw_nm: 0.5e-6, pitch_nm: 0.0}
