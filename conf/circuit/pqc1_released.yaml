# PQC-1 with the feature wiring of the paper's released code (see docs/MODELS.md).
# python -m qdrl_torchrl.train arch=pqc circuit=pqc1_released layers=36 env=3x3
name: pqc1_released
encoding: x
features: released_qubit
variational: xyz
entangler: ring
entangler_gate: cz
