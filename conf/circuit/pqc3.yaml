# PQC-3 (Hohenfeld et al. 2024, Sec. III-B): RX-RY-RX of features (3q + k) mod F, RX-RY-RZ, CZ ring.
# python -m qdrl_torchrl.train arch=pqc circuit=pqc3 layers=24 env=3x3
name: pqc3
encoding: xyx
features: cyclic
variational: xyz
entangler: ring
entangler_gate: cz
