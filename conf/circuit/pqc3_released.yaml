# PQC-3 with the feature wiring of the paper's released code (see docs/MODELS.md).
# python -m qdrl_torchrl.train arch=pqc circuit=pqc3_released layers=24 env=3x3
name: pqc3_released
encoding: xyx
features: released_cyclic
variational: xyz
entangler: ring
entangler_gate: cz
