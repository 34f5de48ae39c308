# Golden bag bags/delta2_sweep (bags/golden.yaml): open-loop sweep of the left control actuator
# delta2 over its range at 80 Hz, +-300 um (yaw torque from the stroke amplitude, Fig. 8).
name: golden_delta2_sweep
description: golden bag - delta2 sweep -100..100 um at 80 Hz, 300 um (open loop)
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 4, stroke_tol_rad: 0.02, torque_tol_nm: 0.2e-6, max_strokes: 40}
measure_strokes: 6
sections:
  - name: delta2
    sweep:
      delta2_m: [-100.0e-6, -50.0e-6, 0.0, 50.0e-6, 100.0e-6]
