# The golden bags: which plan and parameter file record each one. The single source of truth
# for `flystand bag bless` (re-records them), `flystand bag check` (replays them through the
# pure cores) and tests/golden_replay.rs, tests/golden_bless.rs. Paths are relative to the
# repository root. See bags/README.md. PENDING RE-BLESS: yaw_step_closed_loop is still the old
# real-time recording (bags/README.md says why); the other two are lockstep recordings.
params_file: config/stand.yaml
namespace: /fly
bags:
  - name: nominal_80hz
    plan: config/experiments/golden_nominal_80hz.yaml
    covers: nominal flapping at 80 Hz, 300 um, controls at 0, open loop
  - name: delta2_sweep
    plan: config/experiments/golden_delta2_sweep.yaml
    covers: open-loop delta2 sweep -100..100 um (5 points) at 80 Hz, 300 um
  - name: yaw_step_closed_loop
    plan: config/experiments/golden_yaw_step_closed_loop.yaml
    covers: closed-loop yaw torque step 0 -> 0.3 uN m with the model torque map (PI + feedforward)
