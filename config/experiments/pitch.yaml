# Pitch characterization: the power DC offset swept at 80 Hz, +-300 um (|offset| <= 50 um keeps
# the transmission clear of its toggle point at the stroke's ends).
name: pitch
drive: {frequency_hz: 80.0, amplitude_m: 300.0e-6, offset_m: 0.0}
settle: {window_strokes: 6, stroke_tol_rad: 0.0087, torque_tol_nm: 0.1e-6, max_strokes: 300}
measure_strokes: 40
sections:
  - name: pitch_offset
    sweep:
      offset_m: {from: -50.0e-6, to: 50.0e-6, steps: 11}
