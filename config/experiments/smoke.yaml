# Short plan for the test suite: a 3-point delta2 sweep and a 3-point offset sweep at 80 Hz
# (enough for a torque map), then two closed-loop yaw steps with the measured map.
name: smoke
description: test-suite plan (characterize, build the map, one closed-loop step)
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 4, stroke_tol_rad: 0.02, torque_tol_nm: 0.2e-6, max_strokes: 120}
measure_strokes: 12
sections:
  - name: yaw_delta2
    sweep:
      delta2_m: [-100.0e-6, 0.0, 100.0e-6]
  - name: pitch_offset
    sweep:
      offset_m: [-50.0e-6, 0.0, 50.0e-6]
  - name: steps_measured
    closed_loop:
      feedforward: measured
      hold_strokes: 40
      steps:
        - {yaw_nm: 0.0, pitch_nm: 0.0}
        - {yaw_nm: 0.3e-6, pitch_nm: 0.0}
