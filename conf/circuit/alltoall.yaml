# All-to-all CZ with an RY-RZ encoding of each qubit's feature (the layout of Jerbi et al. 2021).
# python -m qdrl_torchrl.train arch=pqc circuit=alltoall layers=12 env=3x3
name: alltoall
encoding: yz
features: qubit
variational: zy
entangler: all_to_all
entangler_gate: cz
