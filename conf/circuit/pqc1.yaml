# PQC-1 (Hohenfeld et al. 2024, Sec. III-B): RX(atan(lambda s_q)) on qubit q, RX-RY-RZ, CZ ring.
# python -m qdrl_torchrl.train arch=pqc circuit=pqc1 layers=36 env=3x3
name: pqc1
encoding: x
features: qubit
variational: xyz
entangler: ring
entangler_gate: cz
