# Golden bag bags/nominal_80hz (bags/golden.yaml): nominal flapping at 80 Hz, +-300 um, no
# control input, open loop. Short on purpose (the golden bags stay under 5 MB together).
name: golden_nominal_80hz
description: golden bag - nominal flapping at 80 Hz, 300 um, controls at 0 (open loop)
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 4, stroke_tol_rad: 0.02, torque_tol_nm: 0.2e-6, max_strokes: 60}
measure_strokes: 80
sections:
  - name: nominal
    sweep:
      delta2_m: [0.0]
