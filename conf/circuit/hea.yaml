# Hardware-efficient ansatz, re-uploaded: RY(atan(lambda s_q)), RY-RZ, CNOT chain (q, q+1).
# python -m qdrl_torchrl.train arch=pqc circuit=hea layers=20 env=3x3
name: hea
encoding: y
features: qubit
variational: yz
entangler: chain
entangler_gate: cnot
