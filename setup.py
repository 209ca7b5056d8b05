"""The package list: the code packages plus the configs. pyproject.toml maps ``qdrl_torchrl.conf``
to the top-level ``conf/`` directory; a mapped directory is not found by ``find_packages``, so its
config groups (any subdirectory, any depth) are listed here with their yaml files."""

from setuptools import find_namespace_packages, find_packages, setup

CONF = ["qdrl_torchrl.conf"] + [f"qdrl_torchrl.conf.{p}" for p in find_namespace_packages(where="conf")]

setup(
    packages=find_packages(include=["qdrl_torchrl*"]) + CONF,
    package_data={"qdrl_torchrl": ["envs/*.urdf"], **{p: ["*.yaml"] for p in CONF}},
)
